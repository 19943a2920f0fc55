// The transmit gate (the habit of panda's safety_tx_hook): the last check of every frame the ECU
// sends, immediately before CanBus::send (app::sendOutputs), on the encoded bytes in raw CAN
// units. It shares no code with limitCommand (safety_limits.hpp): only the one limit table,
// SafetyLimits, from which gateTableFor() derives the raw envelope and rate once, at start-up.
// A frame that fails is refused (not sent); the loop counts it, reports it and reacts
// (docs/can.md, "Transmit gate").
#pragma once

#include <cstdint>

#include "app/safety_limits.hpp"
#include "hal/can_frame.hpp"
#include "protocol/e2e.hpp"
#include "protocol/frames.hpp"

namespace lmpc::app {

// Why the gate refused a frame (Pass: it did not). Indexes GateCounts::by_verdict.
enum class GateVerdict : std::uint8_t {
  Pass,            // 0
  UnknownId,       // not a frame this ECU sends
  WrongLength,     // dlc other than the table's
  BadCrc,          // byte 0 is not the E2E CRC of the frame
  BadCounter,      // counter 15, a repeat, or a jump beyond the periods since the last sent frame
  OutOfEnvelope,   // command value outside [raw_min, raw_max]
  RateExceeded,    // command value too far from the last sent one
  Count            // the number of verdicts, for tables indexed by verdict
};
inline constexpr int kGateVerdicts = static_cast<int>(GateVerdict::Count);

// One frame the ECU may send. A command (has_value) carries its value as a 16-bit
// little-endian two's-complement field at value_byte, checked in raw units against the
// envelope and the rise and fall per period (one quantisation step included); the status
// frames are checked for id, length, CRC and counter only. No default member values:
// gateTableFor() sets every field of the commands, GateTable{} is all zero.
struct GateRule {
  std::uint32_t id;
  std::uint16_t data_id;
  bool has_value;
  std::uint8_t value_byte;
  std::int32_t raw_min;
  std::int32_t raw_max;
  std::int32_t raw_rise_per_period;
  std::int32_t raw_fall_per_period;
};

// [0] SteeringCommand, [1] SpeedCommand, [2] ControllerStatus, [3] ControllerDiag, [4] Heartbeat,
// [5] RouteStatus, [6] ModelStatus.
inline constexpr int kGateFrames = 7;
inline constexpr std::uint8_t kGateDlc = 8;

struct GateTable {
  GateRule frame[kGateFrames];
};

namespace gate_detail {
// floor() for the non-negative values it is used on (std::floor is not constexpr in C++17).
constexpr std::int32_t floorNonNegative(double v) { return static_cast<std::int32_t>(v); }
constexpr std::int32_t nearestRaw(double phys, double factor) {
  return static_cast<std::int32_t>(protocol::roundToInt(phys / factor));
}
// A signal the gate can read: a whole 16-bit two's-complement field on a byte boundary.
constexpr bool isPlainInt16(const protocol::SignalSpec& s) {
  return s.start_bit % 8 == 0 && s.length == 16 && s.is_signed && s.offset == 0;
}
constexpr const protocol::SignalSpec& signalOf(const protocol::FrameSpec& f, const char* name) {
  return f.signals[protocol::signalIndex(f, name)];
}
// A command: value of signal s in [lo, hi] (physical), changing by at most rise/fall steps per
// period before the rounding step is added: floor(step + 1), where the 1e-6 keeps a limit that
// is a whole number of steps up to round-off at that number.
constexpr GateRule commandRule(const protocol::FrameSpec& f, const protocol::SignalSpec& s, double lo, double hi,
                               double rise_steps, double fall_steps) {
  return {f.id,
          f.data_id,
          true,
          static_cast<std::uint8_t>(s.start_bit / 8),
          nearestRaw(lo, s.factor),
          nearestRaw(hi, s.factor),
          floorNonNegative(rise_steps + 1 + 1e-6),
          floorNonNegative(fall_steps + 1 + 1e-6)};
}
// A status frame: id, length, CRC and counter only (every other field zero).
constexpr GateRule statusRule(const protocol::FrameSpec& f) {
  GateRule r{};
  r.id = f.id;
  r.data_id = f.data_id;
  return r;
}
}  // namespace gate_detail

// The raw table of limits l at control period period_s. Envelope: the limits rounded to the
// nearest CAN step (as the encoder rounds a command that meets them). Rate: the change the
// limits allow in one period, plus one step for the rounding of the two frames compared.
constexpr GateTable gateTableFor(const SafetyLimits& l, double period_s) {
  using gate_detail::commandRule;
  using gate_detail::statusRule;
  const protocol::SignalSpec& steer = gate_detail::signalOf(protocol::kSteeringCommand, "SteerAngleCmd");
  const protocol::SignalSpec& speed = gate_detail::signalOf(protocol::kSpeedCommand, "SpeedCmd");
  const double steer_max = static_cast<double>(l.steer_max_rad);
  const double steer_steps = static_cast<double>(l.steer_rate_max_rps) * period_s / steer.factor;
  const double rise_steps = static_cast<double>(l.accel_max_mps2) * period_s / speed.factor;
  const double fall_steps = static_cast<double>(l.decel_max_mps2) * period_s / speed.factor;
  return GateTable{{commandRule(protocol::kSteeringCommand, steer, -steer_max, steer_max, steer_steps, steer_steps),
                    commandRule(protocol::kSpeedCommand, speed, static_cast<double>(l.speed_min_mps),
                                static_cast<double>(l.speed_max_mps), rise_steps, fall_steps),
                    statusRule(protocol::kControllerStatus), statusRule(protocol::kControllerDiag),
                    statusRule(protocol::kHeartbeat), statusRule(protocol::kRouteStatus),
                    statusRule(protocol::kModelStatus)}};
}

static_assert(gate_detail::isPlainInt16(gate_detail::signalOf(protocol::kSteeringCommand, "SteerAngleCmd")) &&
                  gate_detail::isPlainInt16(gate_detail::signalOf(protocol::kSpeedCommand, "SpeedCmd")),
              "the gate reads the command values as plain 16-bit fields");
static_assert(protocol::kSteeringCommand.dlc == kGateDlc && protocol::kSpeedCommand.dlc == kGateDlc &&
                  protocol::kControllerStatus.dlc == kGateDlc && protocol::kControllerDiag.dlc == kGateDlc &&
                  protocol::kHeartbeat.dlc == kGateDlc && protocol::kRouteStatus.dlc == kGateDlc &&
                  protocol::kModelStatus.dlc == kGateDlc,
              "every frame the ECU sends has the gate's length");

// The product's table at the 0.1 s period (docs/can.md lists these numbers).
inline constexpr GateTable kDefaultGateTable = gateTableFor(kDefaultSafetyLimits, 0.1);
static_assert(kDefaultGateTable.frame[0].raw_min == -4363 && kDefaultGateTable.frame[0].raw_max == 4363 &&
                  kDefaultGateTable.frame[0].raw_rise_per_period == 1130 &&
                  kDefaultGateTable.frame[0].raw_fall_per_period == 1130,
              "SteeringCommand: +-25 deg, 64.7 deg/s at 0.1 s");
static_assert(kDefaultGateTable.frame[1].raw_min == 0 && kDefaultGateTable.frame[1].raw_max == 3000 &&
                  kDefaultGateTable.frame[1].raw_rise_per_period == 6 &&
                  kDefaultGateTable.frame[1].raw_fall_per_period == 21,
              "SpeedCommand: 0..30 m/s, +0.5 / -2 m/s^2 at 0.1 s");

// Refusals by verdict (index GateVerdict; [Pass] counts the frames let through). Saturating.
struct GateCounts {
  std::uint32_t by_verdict[kGateVerdicts] = {};
};

class TransmitGate {
 public:
  explicit TransmitGate(const GateTable& table) : table_(table) {}

  // A new control period (called before its frames are checked): every id's last sent frame is
  // one period older. Without command frames this period (not engaged) the commands'
  // references are dropped: the next engagement starts from the measurement
  // (docs/integration.md), checked against the envelope only. More periods than the receiver's
  // counter tolerance after the last sent frame, its receiver has timed out: dropped too.
  void newPeriod(bool commanding) {
    for (int k = 0; k < kGateFrames; ++k) {
      Memory& m = memory_[k];
      if ((table_.frame[k].has_value && !commanding) || m.age_periods >= protocol::kDefaultMaxDeltaCounter) {
        m = Memory{};
      } else if (m.valid) {
        ++m.age_periods;
      }
    }
  }

  // A new engagement (ControlLoop::activate): its first commands start from the measurement,
  // not from the last command of the previous engagement; the commands' references are dropped
  // (the status frames keep theirs).
  void newEngagement() {
    for (int k = 0; k < kGateFrames; ++k)
      if (table_.frame[k].has_value) memory_[k] = Memory{};
  }

  // The verdict on f as the next frame of its id; changes nothing but the counts.
  GateVerdict check(const hal::CanFrame& f) {
    const GateVerdict v = judge(f);
    std::uint32_t& c = counts_.by_verdict[static_cast<int>(v)];
    if (c != UINT32_MAX) ++c;
    return v;
  }

  // f (which passed) went out: the reference of its id for the rate and the counter.
  void sent(const hal::CanFrame& f) {
    const int k = find(f.id);
    if (k == kGateFrames) return;
    Memory& m = memory_[k];
    m.valid = true;
    m.age_periods = 0;
    m.counter = static_cast<std::uint8_t>(f.data[1] & 0x0Fu);
    m.raw = rawValue(f, table_.frame[k].value_byte);  // meaningful for the commands only
  }

  const GateCounts& counts() const { return counts_; }
  const GateTable& table() const { return table_; }

 private:
  struct Memory {  // all zero (Memory{}): no reference
    bool valid;
    std::uint8_t age_periods;  // newPeriod() calls since it was sent (0: this period)
    std::uint8_t counter;
    std::int32_t raw;
  };

  static std::int32_t rawValue(const hal::CanFrame& f, std::uint8_t byte) {
    const auto u = static_cast<std::uint16_t>(f.data[byte] | (f.data[byte + 1] << 8));
    return static_cast<std::int16_t>(u);  // two's complement (the only representation GCC and Clang use)
  }

  // Index into the table, kGateFrames when the id is not one this ECU sends.
  int find(std::uint32_t id) const {
    for (int k = 0; k < kGateFrames; ++k)
      if (table_.frame[k].id == id) return k;
    return kGateFrames;
  }

  GateVerdict judge(const hal::CanFrame& f) const {
    const int k = find(f.id);
    if (k == kGateFrames) return GateVerdict::UnknownId;
    const GateRule& rule = table_.frame[k];
    if (f.len != kGateDlc) return GateVerdict::WrongLength;
    if (protocol::e2eCrc(rule.data_id, f.data, f.len) != f.data[0]) return GateVerdict::BadCrc;
    const std::uint8_t counter = static_cast<std::uint8_t>(f.data[1] & 0x0Fu);
    if (counter >= protocol::kCounterModulo) return GateVerdict::BadCounter;
    const Memory& m = memory_[k];
    const int periods = m.age_periods;  // since the last sent frame (0: one was sent this period)
    if (m.valid) {
      const int delta = protocol::counterDelta(m.counter, counter);
      if (delta < 1 || delta > periods) return GateVerdict::BadCounter;
    }
    if (!rule.has_value) return GateVerdict::Pass;
    const std::int32_t raw = rawValue(f, rule.value_byte);
    if (raw < rule.raw_min || raw > rule.raw_max) return GateVerdict::OutOfEnvelope;
    if (m.valid) {
      if (raw - m.raw > rule.raw_rise_per_period * periods) return GateVerdict::RateExceeded;
      if (m.raw - raw > rule.raw_fall_per_period * periods) return GateVerdict::RateExceeded;
    }
    return GateVerdict::Pass;
  }

  GateTable table_;
  Memory memory_[kGateFrames] = {};
  GateCounts counts_;
};

}  // namespace lmpc::app
