// Table types that describe a frame as data, and compile-time checks of a table's consistency.
#pragma once

#include <cstddef>
#include <cstdint>

namespace lmpc::protocol {

// One entry of a value table (DBC VAL_): raw value and its name.
struct ValueName {
  std::int32_t value;
  const char* name;
};

// One signal, Intel byte order. phys = raw * factor + offset; [min, max] are physical limits and
// must lie on the raw grid. A raw value outside [min, max] is rejected on decode and on encode.
struct SignalSpec {
  const char* name;
  std::uint8_t start_bit;  // LSB position, DBC numbering for @1
  std::uint8_t length;     // bits, 1..32
  bool is_signed;          // two's complement
  double factor;
  double offset;
  double min;
  double max;
  const char* unit;
  const ValueName* values = nullptr;  // enumeration, nullptr if none
  std::uint8_t value_count = 0;
};

// Every frame starts with the E2E signals: signals[0] is the CRC (0|8), signals[1] the alive
// counter (8|4, 0..14).
struct FrameSpec {
  const char* name;
  std::uint32_t id;          // 11-bit standard id
  std::uint8_t dlc;
  std::uint16_t period_ms;   // nominal cycle time at the default control period
  std::uint16_t timeout_ms;  // frame counts as lost when no valid one arrived for this long
  std::uint16_t data_id;     // E2E data ID, fed to the CRC low byte first
  const char* sender;        // DBC node
  const SignalSpec* signals;
  std::uint8_t signal_count;
};

inline constexpr std::uint8_t kCrcSignal = 0;
inline constexpr std::uint8_t kCounterSignal = 1;
inline constexpr std::uint8_t kMaxSignals = 12;
inline constexpr std::uint8_t kCounterMax = 14;  // E2E Profile 1: 0..14, 15 is never sent

// Half away from zero, usable in constant expressions (std::round is not constexpr in C++17).
constexpr std::int64_t roundToInt(double v) {
  return v >= 0 ? static_cast<std::int64_t>(v + 0.5) : -static_cast<std::int64_t>(-v + 0.5);
}

constexpr std::int64_t rawMin(const SignalSpec& s) { return roundToInt((s.min - s.offset) / s.factor); }
constexpr std::int64_t rawMax(const SignalSpec& s) { return roundToInt((s.max - s.offset) / s.factor); }

// Range the bit field itself can hold.
constexpr std::int64_t fieldMin(const SignalSpec& s) {
  return s.is_signed ? -(std::int64_t{1} << (s.length - 1)) : 0;
}
constexpr std::int64_t fieldMax(const SignalSpec& s) {
  return s.is_signed ? (std::int64_t{1} << (s.length - 1)) - 1 : (std::int64_t{1} << s.length) - 1;
}

constexpr bool sameName(const char* a, const char* b) {
  while (*a != '\0' && *a == *b) {
    ++a;
    ++b;
  }
  return *a == *b;
}

// Index of the named signal, or signal_count when absent; used to bind struct fields to names.
constexpr std::uint8_t signalIndex(const FrameSpec& f, const char* name) {
  for (std::uint8_t i = 0; i < f.signal_count; ++i)
    if (sameName(f.signals[i].name, name)) return i;
  return f.signal_count;
}

constexpr bool onGrid(double phys, std::int64_t raw, const SignalSpec& s) {
  const double d = phys - (static_cast<double>(raw) * s.factor + s.offset);
  return (d < 0 ? -d : d) < s.factor * 1e-6;
}

constexpr bool isValidSignal(const SignalSpec& s, std::uint8_t dlc) {
  if (s.length < 1 || s.length > 32 || s.start_bit + s.length > dlc * 8) return false;
  if (!(s.factor > 0) || !(s.min <= s.max)) return false;
  const std::int64_t lo = rawMin(s), hi = rawMax(s);
  if (lo < fieldMin(s) || hi > fieldMax(s)) return false;
  if (!onGrid(s.min, lo, s) || !onGrid(s.max, hi, s)) return false;
  if (s.value_count > 0) {  // enumerations are contiguous and span exactly [min, max]
    if (s.values == nullptr || s.values[0].value != lo || s.values[s.value_count - 1].value != hi)
      return false;
    for (std::uint8_t i = 0; i < s.value_count; ++i)
      if (s.values[i].value != lo + i) return false;
  }
  return true;
}

// Static layout rules: E2E header in place, signals inside the payload, no overlap, unique names.
constexpr bool isValidFrame(const FrameSpec& f) {
  if (f.id > 0x7FF || f.dlc != 8 || f.signal_count < 2 || f.signal_count > kMaxSignals) return false;
  if (f.timeout_ms <= f.period_ms) return false;
  const SignalSpec& crc = f.signals[kCrcSignal];
  const SignalSpec& ctr = f.signals[kCounterSignal];
  if (crc.start_bit != 0 || crc.length != 8 || crc.is_signed || rawMin(crc) != 0 || rawMax(crc) != 255)
    return false;
  if (ctr.start_bit != 8 || ctr.length != 4 || ctr.is_signed || rawMin(ctr) != 0 || rawMax(ctr) != kCounterMax)
    return false;
  std::uint64_t used = 0;
  for (std::uint8_t i = 0; i < f.signal_count; ++i) {
    const SignalSpec& s = f.signals[i];
    if (!isValidSignal(s, f.dlc)) return false;
    const std::uint64_t bits = ((std::uint64_t{1} << s.length) - 1) << s.start_bit;
    if ((used & bits) != 0) return false;
    used |= bits;
    if (signalIndex(f, s.name) != i) return false;
  }
  return true;
}

}  // namespace lmpc::protocol
