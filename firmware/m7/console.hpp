// Text output of the replay: one small interface, so the same runner prints through
// semihosting on the MCU and through stdout on a hosted target.
#pragma once

#include <cstdint>

namespace lmpc::m7 {

class Console {
 public:
  Console(const Console&) = delete;
  Console& operator=(const Console&) = delete;

  void print(const char* text) { driverWrite(text); }
  void printDec(std::int64_t value);
  void printHex(std::uint64_t value, int digits);

 protected:
  Console() = default;
  ~Console() = default;

 private:
  virtual void driverWrite(const char* text) = 0;  // NUL-terminated
};

}  // namespace lmpc::m7
