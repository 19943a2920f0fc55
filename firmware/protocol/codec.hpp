// Generic table-driven codec: every frame is encoded and checked by these routines alone.
#pragma once

#include <cstdint>

#include "hal/can_frame.hpp"
#include "protocol/e2e.hpp"
#include "protocol/frame_spec.hpp"
#include "protocol/status.hpp"

namespace lmpc::protocol {

// Physical values indexed like FrameSpec::signals (CRC and counter included).
struct SignalValues {
  double v[kMaxSignals] = {};
};

// Raw bit field access, Intel byte order over the 8 data bytes; start_bit + length <= 64.
std::uint64_t readBits(const std::uint8_t* data, std::uint8_t start_bit, std::uint8_t length);
void writeBits(std::uint8_t* data, std::uint8_t start_bit, std::uint8_t length, std::uint64_t raw);

// Signed raw value of signal s in data (sign-extended when s.is_signed).
std::int64_t readRaw(const SignalSpec& s, const std::uint8_t* data);

// Physical -> raw by rounding to the nearest step. NonFinite or OutOfRange, never clamped.
Status physToRaw(const SignalSpec& s, double phys, std::int64_t& raw);
// Raw -> physical; OutOfRange when raw is outside [min, max].
Status rawToPhys(const SignalSpec& s, std::int64_t raw, double& phys);

// Encodes values.v[2..] with the given counter and the E2E CRC. On any error out is an empty
// frame (id 0, len 0) so that nothing half-encoded can be sent.
Status encodeFrame(const FrameSpec& spec, const SignalValues& values, std::uint8_t counter,
                   hal::CanFrame& out);

// Stateless checks in order: id, length, CRC, every signal's range (counter 15 included).
Status decodeFrame(const FrameSpec& spec, const hal::CanFrame& frame, SignalValues& out);

// decodeFrame, then the counter sequence; counts the outcome in rx and, when valid, stamps
// rx.last_valid_us with frame.stamp_us.
Status receive(const FrameSpec& spec, const hal::CanFrame& frame, E2eReceiver& rx, SignalValues& out);

// Table entry for a CAN id, nullptr when the id is not ours.
const FrameSpec* findFrame(std::uint32_t id);

}  // namespace lmpc::protocol
