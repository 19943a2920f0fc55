#include "m7/console.hpp"

namespace lmpc::m7 {

void Console::printDec(std::int64_t value) {
  char buf[24];
  int i = sizeof(buf) - 1;
  buf[i] = '\0';
  const bool negative = value < 0;
  // Work on the magnitude as unsigned so INT64_MIN does not overflow.
  std::uint64_t mag = negative ? 0 - static_cast<std::uint64_t>(value) : static_cast<std::uint64_t>(value);
  do {
    buf[--i] = static_cast<char>('0' + mag % 10);
    mag /= 10;
  } while (mag != 0);
  if (negative) buf[--i] = '-';
  driverWrite(&buf[i]);
}

void Console::printHex(std::uint64_t value, int digits) {
  char buf[17];
  if (digits < 1) digits = 1;
  if (digits > 16) digits = 16;
  for (int i = digits - 1; i >= 0; --i) {
    buf[i] = "0123456789abcdef"[value & 0xF];
    value >>= 4;
  }
  buf[digits] = '\0';
  driverWrite(buf);
}

}  // namespace lmpc::m7
