#include "protocol/codec.hpp"

#include <cmath>

#include "protocol/frames.hpp"

namespace lmpc::protocol {
namespace {

constexpr std::uint64_t mask(std::uint8_t length) {
  return length >= 64 ? ~std::uint64_t{0} : (std::uint64_t{1} << length) - 1;
}

std::uint64_t load(const std::uint8_t* data) {
  std::uint64_t w = 0;
  for (int i = 7; i >= 0; --i) w = (w << 8) | data[i];
  return w;
}

void store(std::uint8_t* data, std::uint64_t w) {
  for (int i = 0; i < 8; ++i) data[i] = static_cast<std::uint8_t>(w >> (8 * i));
}

}  // namespace

std::uint64_t readBits(const std::uint8_t* data, std::uint8_t start_bit, std::uint8_t length) {
  return (load(data) >> start_bit) & mask(length);
}

void writeBits(std::uint8_t* data, std::uint8_t start_bit, std::uint8_t length, std::uint64_t raw) {
  const std::uint64_t m = mask(length) << start_bit;
  store(data, (load(data) & ~m) | ((raw << start_bit) & m));
}

std::int64_t readRaw(const SignalSpec& s, const std::uint8_t* data) {
  const std::uint64_t u = readBits(data, s.start_bit, s.length);
  if (s.is_signed && ((u >> (s.length - 1)) & 1u) != 0)
    return static_cast<std::int64_t>(u) - (std::int64_t{1} << s.length);
  return static_cast<std::int64_t>(u);
}

Status physToRaw(const SignalSpec& s, double phys, std::int64_t& raw) {
  if (!std::isfinite(phys)) return Status::NonFinite;
  const double q = std::round((phys - s.offset) / s.factor);
  // Compared as doubles first, so a huge value cannot overflow the integer conversion.
  if (!(q >= static_cast<double>(rawMin(s)) && q <= static_cast<double>(rawMax(s)))) return Status::OutOfRange;
  raw = static_cast<std::int64_t>(q);
  return Status::Ok;
}

Status rawToPhys(const SignalSpec& s, std::int64_t raw, double& phys) {
  if (raw < rawMin(s) || raw > rawMax(s)) return Status::OutOfRange;
  phys = static_cast<double>(raw) * s.factor + s.offset;
  return Status::Ok;
}

Status encodeFrame(const FrameSpec& spec, const SignalValues& values, std::uint8_t counter,
                   hal::CanFrame& out) {
  out = hal::CanFrame{};
  hal::CanFrame f{};
  f.id = spec.id;
  f.len = spec.dlc;
  Status status = Status::Ok;
  for (std::uint8_t i = kCounterSignal; i < spec.signal_count; ++i) {
    const SignalSpec& s = spec.signals[i];
    const double phys = (i == kCounterSignal) ? static_cast<double>(counter) : values.v[i];
    std::int64_t raw = 0;
    const Status st = physToRaw(s, phys, raw);
    if (st != Status::Ok) {
      if (status == Status::Ok) status = st;  // report the first, check all
      continue;
    }
    writeBits(f.data, s.start_bit, s.length, static_cast<std::uint64_t>(raw));
  }
  if (status != Status::Ok) return status;
  f.data[0] = e2eCrc(spec.data_id, f.data, f.len);
  out = f;
  return Status::Ok;
}

Status decodeFrame(const FrameSpec& spec, const hal::CanFrame& frame, SignalValues& out) {
  out = SignalValues{};
  if (frame.id != spec.id) return Status::UnknownId;
  if (frame.len != spec.dlc) return Status::WrongLength;
  if (e2eCrc(spec.data_id, frame.data, frame.len) != frame.data[0]) return Status::BadCrc;
  SignalValues v{};
  for (std::uint8_t i = 0; i < spec.signal_count; ++i) {
    const SignalSpec& s = spec.signals[i];
    if (rawToPhys(s, readRaw(s, frame.data), v.v[i]) != Status::Ok) return Status::OutOfRange;
  }
  out = v;
  return Status::Ok;
}

Status receive(const FrameSpec& spec, const hal::CanFrame& frame, E2eReceiver& rx, SignalValues& out) {
  Status st = decodeFrame(spec, frame, out);
  if (st == Status::Ok) st = checkSequence(rx, static_cast<std::uint8_t>(out.v[kCounterSignal]));
  if (st == Status::Ok) {
    rx.last_valid_us = frame.stamp_us;
    rx.timed_out = false;
  } else {
    out = SignalValues{};
  }
  count(rx, st);
  return st;
}

const FrameSpec* findFrame(std::uint32_t id) {
  for (const FrameSpec* f : kFrames)
    if (f->id == id) return f;
  return nullptr;
}

}  // namespace lmpc::protocol
