// Transmit gate (firmware/app/transmit_gate.hpp): the raw table from the limits, each refusal
// class at its boundary (one raw step inside passes, one outside is refused), the references
// for rate and counter, and properties over seeded random command sequences fed through
// limitCommand + encode + gate, with frames corrupted after encoding.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <limits>
#include <random>

#include "app/safety_limits.hpp"
#include "app/transmit_gate.hpp"
#include "protocol/e2e.hpp"
#include "protocol/messages.hpp"

namespace lmpc::app {
namespace {

constexpr double kT = 0.1;
constexpr int kSteer = 0;
constexpr int kSpeed = 1;

const protocol::FrameSpec& specOf(int command) {
  return command == kSteer ? protocol::kSteeringCommand : protocol::kSpeedCommand;
}

// A frame of a command with raw value `raw` and alive counter `counter` (0..15), CRC valid:
// what a faulty encoder or a corrupted buffer with a recomputed CRC would hand over.
hal::CanFrame forged(int command, std::int32_t raw, std::uint8_t counter) {
  const protocol::FrameSpec& spec = specOf(command);
  hal::CanFrame f;
  f.id = spec.id;
  f.len = spec.dlc;
  const auto u = static_cast<std::uint16_t>(raw);
  f.data[1] = counter;
  f.data[2] = static_cast<std::uint8_t>(u & 0xFFu);
  f.data[3] = static_cast<std::uint8_t>(u >> 8);
  f.data[0] = protocol::e2eCrc(spec.data_id, f.data, f.len);
  return f;
}

hal::CanFrame encoded(int command, double value, std::uint8_t counter) {
  const protocol::EncodeResult e = command == kSteer ? protocol::encode(protocol::SteeringCommand{value}, counter)
                                                     : protocol::encode(protocol::SpeedCommand{value}, counter);
  EXPECT_EQ(e.status, protocol::Status::Ok);
  return e.frame;
}

// Checks f and, when it passes, records it as sent.
GateVerdict offer(TransmitGate& g, const hal::CanFrame& f) {
  const GateVerdict v = g.check(f);
  if (v == GateVerdict::Pass) g.sent(f);
  return v;
}

TEST(AppTransmitGate, TableIsTheLimitsInRawUnits) {
  const GateTable& t = kDefaultGateTable;
  EXPECT_EQ(t.frame[kSteer].id, protocol::kSteeringCommand.id);
  EXPECT_EQ(t.frame[kSpeed].id, protocol::kSpeedCommand.id);
  EXPECT_EQ(t.frame[kSteer].data_id, protocol::kSteeringCommand.data_id);
  EXPECT_EQ(t.frame[kSpeed].data_id, protocol::kSpeedCommand.data_id);
  EXPECT_EQ(t.frame[kSteer].value_byte, 2);
  EXPECT_EQ(t.frame[kSpeed].value_byte, 2);
  const protocol::FrameSpec* status[] = {&protocol::kControllerStatus, &protocol::kControllerDiag, &protocol::kHeartbeat};
  for (int i = 0; i < 3; ++i) {
    EXPECT_EQ(t.frame[2 + i].id, status[i]->id);
    EXPECT_EQ(t.frame[2 + i].data_id, status[i]->data_id);
    EXPECT_FALSE(t.frame[2 + i].has_value);
  }
  EXPECT_TRUE(t.frame[kSteer].has_value);
  EXPECT_TRUE(t.frame[kSpeed].has_value);
  // Other limits give other numbers: 0.2 rad at 1 rad/s, 2..10 m/s at +1/-3 m/s^2, at 0.05 s.
  SafetyLimits l;
  l.steer_max_rad = static_cast<Scalar>(0.2);
  l.steer_rate_max_rps = 1;
  l.speed_min_mps = -2;
  l.speed_max_mps = 10;
  l.accel_max_mps2 = 1;
  l.decel_max_mps2 = 3;
  const GateTable o = gateTableFor(l, 0.05);
  EXPECT_EQ(o.frame[kSteer].raw_min, -2000);
  EXPECT_EQ(o.frame[kSteer].raw_max, 2000);
  EXPECT_EQ(o.frame[kSteer].raw_rise_per_period, 501);
  EXPECT_EQ(o.frame[kSteer].raw_fall_per_period, 501);
  EXPECT_EQ(o.frame[kSpeed].raw_min, -200);
  EXPECT_EQ(o.frame[kSpeed].raw_max, 1000);
  EXPECT_EQ(o.frame[kSpeed].raw_rise_per_period, 6);
  EXPECT_EQ(o.frame[kSpeed].raw_fall_per_period, 16);
}

// A limit a whole number of steps per period, up to round-off, keeps that number (+1 for the
// rounding of the two frames): 1e-6 of a step decides. 999 - 1.5e-6 steps -> 999 + 1 - 1 = 999;
// 999 - 0.5e-6 steps (within 1e-6 of 999) -> 1000.
TEST(AppTransmitGate, RateStepIsFlooredWithAMillionthOfAStepTolerance) {
  for (double below : {1.5e-6, 0.5e-6}) {
    const std::int32_t want = below > 1e-6 ? 999 : 1000;
    SafetyLimits l;
    l.steer_rate_max_rps = static_cast<Scalar>((1000 - 1 - below) * 1e-4 / kT);
    l.accel_max_mps2 = static_cast<Scalar>((1000 - 1 - below) * 1e-2 / kT);
    l.decel_max_mps2 = static_cast<Scalar>((1000 - 1 - below) * 1e-2 / kT);
    const GateTable t = gateTableFor(l, kT);
    EXPECT_EQ(t.frame[kSteer].raw_rise_per_period, want) << below;
    EXPECT_EQ(t.frame[kSteer].raw_fall_per_period, want) << below;
    EXPECT_EQ(t.frame[kSpeed].raw_rise_per_period, want) << below;
    EXPECT_EQ(t.frame[kSpeed].raw_fall_per_period, want) << below;
  }
}

TEST(AppTransmitGate, OnlyWhole16BitSignedFieldsOnAByteAreReadable) {
  using gate_detail::isPlainInt16;
  constexpr protocol::SignalSpec plain{"S", 16, 16, true, 0.01, 0, -1, 1, ""};
  EXPECT_TRUE(isPlainInt16(plain));
  protocol::SignalSpec s = plain;
  s.start_bit = 12;  // not on a byte
  EXPECT_FALSE(isPlainInt16(s));
  s = plain;
  s.length = 12;
  EXPECT_FALSE(isPlainInt16(s));
  s = plain;
  s.is_signed = false;
  EXPECT_FALSE(isPlainInt16(s));
  s = plain;
  s.offset = 1;
  EXPECT_FALSE(isPlainInt16(s));
}

TEST(AppTransmitGate, EnvelopeBoundsArePassedAndOneStepBeyondIsRefused) {
  for (int c : {kSteer, kSpeed}) {
    const GateRule& r = kDefaultGateTable.frame[c];
    TransmitGate g(kDefaultGateTable);
    EXPECT_EQ(g.check(forged(c, r.raw_max, 0)), GateVerdict::Pass) << c;
    EXPECT_EQ(g.check(forged(c, r.raw_min, 0)), GateVerdict::Pass) << c;
    EXPECT_EQ(g.check(forged(c, r.raw_max + 1, 0)), GateVerdict::OutOfEnvelope) << c;
    EXPECT_EQ(g.check(forged(c, r.raw_min - 1, 0)), GateVerdict::OutOfEnvelope) << c;
    EXPECT_EQ(g.check(forged(c, 32767, 0)), GateVerdict::OutOfEnvelope) << c;
    EXPECT_EQ(g.check(forged(c, -32768, 0)), GateVerdict::OutOfEnvelope) << c;
  }
}

TEST(AppTransmitGate, RateAgainstTheLastSentFrameBothWays) {
  for (int c : {kSteer, kSpeed}) {
    const GateRule& r = kDefaultGateTable.frame[c];
    const std::int32_t mid = (r.raw_min + r.raw_max) / 2;
    TransmitGate g(kDefaultGateTable);
    ASSERT_EQ(offer(g, forged(c, mid, 0)), GateVerdict::Pass);
    g.newPeriod(true);
    EXPECT_EQ(g.check(forged(c, mid + r.raw_rise_per_period + 1, 1)), GateVerdict::RateExceeded) << c;
    EXPECT_EQ(g.check(forged(c, mid - r.raw_fall_per_period - 1, 1)), GateVerdict::RateExceeded) << c;
    EXPECT_EQ(g.check(forged(c, mid - r.raw_fall_per_period, 1)), GateVerdict::Pass) << c;
    ASSERT_EQ(offer(g, forged(c, mid + r.raw_rise_per_period, 1)), GateVerdict::Pass) << c;
    // The reference moved to the frame just sent.
    g.newPeriod(true);
    EXPECT_EQ(g.check(forged(c, mid + 2 * r.raw_rise_per_period + 1, 2)), GateVerdict::RateExceeded) << c;
    EXPECT_EQ(g.check(forged(c, mid + 2 * r.raw_rise_per_period, 2)), GateVerdict::Pass) << c;
    EXPECT_EQ(g.check(forged(c, mid + r.raw_rise_per_period - r.raw_fall_per_period, 2)), GateVerdict::Pass) << c;
    EXPECT_EQ(g.check(forged(c, mid + r.raw_rise_per_period - r.raw_fall_per_period - 1, 2)),
              GateVerdict::RateExceeded)
        << c;
  }
}

TEST(AppTransmitGate, ARefusedOrUnsentFrameIsNoReference) {
  const int c = kSpeed;
  const GateRule& r = kDefaultGateTable.frame[c];
  TransmitGate g(kDefaultGateTable);
  ASSERT_EQ(offer(g, forged(c, 1000, 3)), GateVerdict::Pass);
  g.newPeriod(true);
  // Checked but not sent (the bus refused it): the reference stays at 1000, counter 3.
  ASSERT_EQ(g.check(forged(c, 1000 + r.raw_rise_per_period, 4)), GateVerdict::Pass);
  g.newPeriod(true);
  // Two periods since the last sent frame: twice the rate, a counter step of 1 or 2.
  EXPECT_EQ(g.check(forged(c, 1000 + 2 * r.raw_rise_per_period, 5)), GateVerdict::Pass);
  EXPECT_EQ(g.check(forged(c, 1000 + 2 * r.raw_rise_per_period + 1, 5)), GateVerdict::RateExceeded);
  EXPECT_EQ(g.check(forged(c, 1000 - 2 * r.raw_fall_per_period - 1, 5)), GateVerdict::RateExceeded);
  EXPECT_EQ(g.check(forged(c, 1000, 4)), GateVerdict::Pass);
  EXPECT_EQ(g.check(forged(c, 1000, 6)), GateVerdict::BadCounter);
  EXPECT_EQ(g.check(forged(c, 1000, 3)), GateVerdict::BadCounter);
}

TEST(AppTransmitGate, ReferencesAreDroppedWithoutCommandsOrAfterTheCounterTolerance) {
  const int c = kSteer;
  const GateRule& r = kDefaultGateTable.frame[c];
  {
    TransmitGate g(kDefaultGateTable);
    ASSERT_EQ(offer(g, forged(c, r.raw_max, 0)), GateVerdict::Pass);
    g.newPeriod(false);  // not engaged this period: the next engagement starts anywhere
    EXPECT_EQ(g.check(forged(c, r.raw_min, 0)), GateVerdict::Pass);
  }
  {
    TransmitGate g(kDefaultGateTable);
    ASSERT_EQ(offer(g, forged(c, r.raw_max, 0)), GateVerdict::Pass);
    g.newPeriod(true);
    g.newPeriod(true);
    g.newPeriod(true);
    // Three periods since the last sent frame (the receiver's counter tolerance): still checked.
    EXPECT_EQ(g.check(forged(c, r.raw_max - 3 * r.raw_fall_per_period - 1, 3)), GateVerdict::RateExceeded);
    EXPECT_EQ(g.check(forged(c, r.raw_max - 3 * r.raw_fall_per_period, 3)), GateVerdict::Pass);
    EXPECT_EQ(g.check(forged(c, r.raw_max, 4)), GateVerdict::BadCounter);
    g.newPeriod(true);
    // Four: the actuator has timed out; envelope only.
    EXPECT_EQ(g.check(forged(c, r.raw_min, 9)), GateVerdict::Pass);
  }
  {
    // The status frames keep their counter reference while no command is sent.
    TransmitGate g(kDefaultGateTable);
    const hal::CanFrame sent[] = {protocol::encode(protocol::ControllerStatus{}, 5).frame,
                                  protocol::encode(protocol::ControllerDiag{}, 5).frame,
                                  protocol::encode(protocol::Heartbeat{}, 5).frame};
    const hal::CanFrame next[] = {protocol::encode(protocol::ControllerStatus{}, 6).frame,
                                  protocol::encode(protocol::ControllerDiag{}, 6).frame,
                                  protocol::encode(protocol::Heartbeat{}, 6).frame};
    const hal::CanFrame jump[] = {protocol::encode(protocol::ControllerStatus{}, 8).frame,
                                  protocol::encode(protocol::ControllerDiag{}, 8).frame,
                                  protocol::encode(protocol::Heartbeat{}, 8).frame};
    for (const hal::CanFrame& f : sent) ASSERT_EQ(offer(g, f), GateVerdict::Pass);
    g.newPeriod(false);
    for (int i = 0; i < 3; ++i) {
      EXPECT_EQ(g.check(sent[i]), GateVerdict::BadCounter) << i;
      EXPECT_EQ(g.check(next[i]), GateVerdict::Pass) << i;
      EXPECT_EQ(g.check(jump[i]), GateVerdict::BadCounter) << i;
    }
  }
}

TEST(AppTransmitGate, ANewEngagementDropsTheCommandReferencesOnly) {
  const GateRule& r = kDefaultGateTable.frame[kSteer];
  TransmitGate g(kDefaultGateTable);
  ASSERT_EQ(offer(g, forged(kSteer, r.raw_max, 0)), GateVerdict::Pass);
  ASSERT_EQ(offer(g, forged(kSpeed, 3000, 0)), GateVerdict::Pass);
  const hal::CanFrame diag = protocol::encode(protocol::ControllerDiag{}, 4).frame;
  ASSERT_EQ(offer(g, diag), GateVerdict::Pass);
  g.newPeriod(true);
  EXPECT_EQ(g.check(forged(kSteer, r.raw_min, 1)), GateVerdict::RateExceeded);
  g.newEngagement();
  EXPECT_EQ(g.check(forged(kSteer, r.raw_min, 7)), GateVerdict::Pass);
  EXPECT_EQ(g.check(forged(kSpeed, 0, 9)), GateVerdict::Pass);
  EXPECT_EQ(g.check(diag), GateVerdict::BadCounter);  // the status frames keep their reference
}

TEST(AppTransmitGate, CounterRepeatJumpAndFifteenAreRefused) {
  for (int c : {kSteer, kSpeed}) {
    TransmitGate g(kDefaultGateTable);
    EXPECT_EQ(g.check(forged(c, 0, 15)), GateVerdict::BadCounter) << c;  // even without a reference
    ASSERT_EQ(offer(g, forged(c, 0, 14)), GateVerdict::Pass);
    g.newPeriod(true);
    EXPECT_EQ(g.check(forged(c, 0, 14)), GateVerdict::BadCounter) << c;  // repeat
    EXPECT_EQ(g.check(forged(c, 0, 1)), GateVerdict::BadCounter) << c;   // jump of 2 in one period
    EXPECT_EQ(g.check(forged(c, 0, 15)), GateVerdict::BadCounter) << c;
    EXPECT_EQ(g.check(forged(c, 0, 0)), GateVerdict::Pass) << c;  // 14 -> 0 wraps
  }
}

TEST(AppTransmitGate, IdLengthAndEveryBitFlipAreRefused) {
  TransmitGate g(kDefaultGateTable);
  const hal::CanFrame frames[] = {encoded(kSteer, 0.1, 2), encoded(kSpeed, 5, 2),
                                  protocol::encode(protocol::ControllerStatus{}, 2).frame,
                                  protocol::encode(protocol::ControllerDiag{}, 2).frame,
                                  protocol::encode(protocol::Heartbeat{}, 2).frame};
  for (const hal::CanFrame& f : frames) {
    ASSERT_EQ(g.check(f), GateVerdict::Pass) << f.id;
    for (int bit = 0; bit < 64; ++bit) {
      hal::CanFrame bad = f;
      bad.data[bit / 8] = static_cast<std::uint8_t>(bad.data[bit / 8] ^ (1u << (bit % 8)));
      EXPECT_EQ(g.check(bad), GateVerdict::BadCrc) << f.id << " bit " << bit;
    }
    hal::CanFrame short_frame = f;
    short_frame.len = 7;
    EXPECT_EQ(g.check(short_frame), GateVerdict::WrongLength) << f.id;
    hal::CanFrame long_frame = f;
    long_frame.len = 9;
    EXPECT_EQ(g.check(long_frame), GateVerdict::WrongLength) << f.id;
    hal::CanFrame other = f;
    other.id = protocol::kOdometry.id;  // an input id: never ours to send
    EXPECT_EQ(g.check(other), GateVerdict::UnknownId) << f.id;
    other.id = f.id + 0x10;
    EXPECT_EQ(g.check(other), GateVerdict::UnknownId) << f.id;
    other.id = 0;  // the id of an all-zero table entry
    EXPECT_EQ(g.check(other), GateVerdict::UnknownId) << f.id;
  }
  // A steering frame's bytes under the speed id: the CRC over the other data ID fails.
  hal::CanFrame swapped = frames[0];
  swapped.id = protocol::kSpeedCommand.id;
  EXPECT_EQ(g.check(swapped), GateVerdict::BadCrc);
}

TEST(AppTransmitGate, CountsEveryVerdictInItsSlot) {
  TransmitGate g(kDefaultGateTable);
  const GateRule& r = kDefaultGateTable.frame[kSteer];
  hal::CanFrame f = forged(kSteer, 0, 0);
  ASSERT_EQ(offer(g, f), GateVerdict::Pass);
  g.newPeriod(true);
  hal::CanFrame unknown = f;
  unknown.id = 0x7FF;
  hal::CanFrame wrong_len = f;
  wrong_len.len = 0;
  hal::CanFrame bad_crc = f;
  bad_crc.data[0] ^= 1u;
  g.check(unknown);
  g.check(wrong_len);
  g.check(wrong_len);
  for (int i = 0; i < 3; ++i) g.check(bad_crc);
  for (int i = 0; i < 4; ++i) g.check(forged(kSteer, 0, 0));
  for (int i = 0; i < 5; ++i) g.check(forged(kSteer, r.raw_max + 1, 1));
  for (int i = 0; i < 6; ++i) g.check(forged(kSteer, r.raw_rise_per_period + 1, 1));
  const GateCounts& n = g.counts();
  EXPECT_EQ(n.by_verdict[static_cast<int>(GateVerdict::Pass)], 1u);
  EXPECT_EQ(n.by_verdict[static_cast<int>(GateVerdict::UnknownId)], 1u);
  EXPECT_EQ(n.by_verdict[static_cast<int>(GateVerdict::WrongLength)], 2u);
  EXPECT_EQ(n.by_verdict[static_cast<int>(GateVerdict::BadCrc)], 3u);
  EXPECT_EQ(n.by_verdict[static_cast<int>(GateVerdict::BadCounter)], 4u);
  EXPECT_EQ(n.by_verdict[static_cast<int>(GateVerdict::OutOfEnvelope)], 5u);
  EXPECT_EQ(n.by_verdict[static_cast<int>(GateVerdict::RateExceeded)], 6u);
}

// ---- Properties over seeded random sequences.

// The physical values a passed frame carries, checked against the limits in physical units:
// the envelope of SafetyLimits widened by half a CAN step, the rate by one step per period.
struct PhysicalOracle {
  const SafetyLimits& l;
  bool have = false;
  double last[2] = {0, 0};

  bool allows(int c, double v, int periods = 1) const {
    const double q = specOf(c).signals[2].factor;
    const double hi = c == kSteer ? static_cast<double>(l.steer_max_rad) : static_cast<double>(l.speed_max_mps);
    const double lo = c == kSteer ? -static_cast<double>(l.steer_max_rad) : static_cast<double>(l.speed_min_mps);
    if (v > hi + q / 2 + 1e-9 || v < lo - q / 2 - 1e-9) return false;
    if (!have) return true;
    const double up = (c == kSteer ? static_cast<double>(l.steer_rate_max_rps) : static_cast<double>(l.accel_max_mps2)) * kT;
    const double down = (c == kSteer ? static_cast<double>(l.steer_rate_max_rps) : static_cast<double>(l.decel_max_mps2)) * kT;
    return v - last[c] <= (up + q) * periods + 1e-9 && last[c] - v <= (down + q) * periods + 1e-9;
  }
};

double decodedValue(int c, const hal::CanFrame& f) {
  if (c == kSteer) return protocol::decode<protocol::SteeringCommand>(f).value.steer_rad;
  return protocol::decode<protocol::SpeedCommand>(f).value.speed_mps;
}

TEST(AppTransmitGate, PropertyLimitedCommandsPassAndNothingOutsideTheEnvelopeOrRateDoes) {
  const SafetyLimits& l = kDefaultSafetyLimits;
  std::mt19937_64 rng(15);
  std::uniform_real_distribution<double> v(-60, 120), d(-4, 4), pick(0, 1);
  std::uniform_int_distribution<int> any_raw(-32768, 32767), bit(0, 63), counter(0, 15);
  const Scalar nan = std::numeric_limits<Scalar>::quiet_NaN(), inf = std::numeric_limits<Scalar>::infinity();
  TransmitGate g(kDefaultGateTable);
  PhysicalOracle oracle{l};
  Input last(5, 0);
  std::uint8_t ctr[2] = {0, 0};
  int passed = 0, forged_refused = 0, corrupt = 0;
  for (int k = 0; k < 20000; ++k) {
    Input want(static_cast<Scalar>(v(rng)), static_cast<Scalar>(d(rng)));
    const double p = pick(rng);
    if (p < 0.05) want(kV) = nan;
    else if (p < 0.1) want(kDelta) = -inf;
    else if (p < 0.15) want(kV) = static_cast<Scalar>(1e30);
    else if (p < 0.4) want = last + Input(static_cast<Scalar>(0.03), static_cast<Scalar>(-0.05));
    const LimitResult lim = limitCommand(l, want, last, static_cast<Scalar>(kT));
    last = lim.u;
    g.newPeriod(true);
    const double value[2] = {static_cast<double>(lim.u(kDelta)), static_cast<double>(lim.u(kV))};
    for (int c : {kSteer, kSpeed}) {
      const hal::CanFrame good = encoded(c, value[c], ctr[c]);
      ctr[c] = protocol::nextCounter(ctr[c]);
      // A corrupted copy (bit flip or forged value with a fresh CRC) is offered first.
      hal::CanFrame bad = good;
      if (pick(rng) < 0.5) {
        bad.data[bit(rng) / 8] ^= static_cast<std::uint8_t>(1u << (bit(rng) % 8));
        ASSERT_EQ(g.check(bad), GateVerdict::BadCrc) << k;
        ++corrupt;
      } else {
        bad = forged(c, any_raw(rng), static_cast<std::uint8_t>(counter(rng)));
        const GateVerdict verdict = g.check(bad);
        const std::uint8_t bad_counter = bad.data[1] & 0x0Fu;
        const double bad_value = static_cast<double>(static_cast<std::int16_t>(bad.data[2] | (bad.data[3] << 8))) *
                                 specOf(c).signals[2].factor;
        if (verdict == GateVerdict::Pass) {
          ASSERT_TRUE(oracle.allows(c, bad_value)) << k << " " << bad_value;
          if (oracle.have) {
            ASSERT_EQ(bad_counter, good.data[1] & 0x0Fu) << k;
          }
        } else {
          ++forged_refused;
        }
      }
      // The limited command itself always passes, and what passes is inside the limits.
      ASSERT_EQ(offer(g, good), GateVerdict::Pass) << k << " command " << c << " " << value[c];
      const double carried = decodedValue(c, good);
      ASSERT_TRUE(oracle.allows(c, carried)) << k << " " << carried;
      oracle.last[c] = carried;
      ++passed;
    }
    oracle.have = true;
  }
  EXPECT_EQ(passed, 40000);
  EXPECT_GT(corrupt, 15000);
  EXPECT_GT(forged_refused, 15000);
}

TEST(AppTransmitGate, PropertyAnUnlimitedCommandSequenceIsStoppedByTheGate) {
  // The same random controller without limitCommand in between (the safety layer broken):
  // every frame the gate lets through is still inside the envelope and the rate.
  const SafetyLimits& l = kDefaultSafetyLimits;
  std::mt19937_64 rng(16);
  std::uniform_real_distribution<double> v(-20, 80), d(-1, 1), pick(0, 1);
  TransmitGate g(kDefaultGateTable);
  PhysicalOracle oracle{l};
  std::uint8_t ctr[2] = {0, 0};
  bool have_sent[2] = {false, false};
  int age[2] = {0, 0};  // periods since the last sent frame, as the gate counts them
  int refused = 0, passed = 0;
  double value[2] = {0, 5};
  for (int k = 0; k < 20000; ++k) {
    g.newPeriod(true);
    for (int c : {kSteer, kSpeed}) {
      if (have_sent[c] && age[c] >= protocol::kDefaultMaxDeltaCounter) have_sent[c] = false;  // actuator timed out
      ++age[c];
      value[c] = pick(rng) < 0.8 ? value[c] + (c == kSteer ? d(rng) * 0.15 : (pick(rng) - 0.5) * 0.6)
                                 : (c == kSteer ? d(rng) : v(rng));
      const protocol::EncodeResult e = c == kSteer ? protocol::encode(protocol::SteeringCommand{value[c]}, ctr[c])
                                                   : protocol::encode(protocol::SpeedCommand{value[c]}, ctr[c]);
      if (e.status != protocol::Status::Ok) continue;  // the codec's own range refused it
      ctr[c] = protocol::nextCounter(ctr[c]);
      const GateVerdict verdict = offer(g, e.frame);
      oracle.have = have_sent[c];
      if (verdict != GateVerdict::Pass) {
        ++refused;
        continue;
      }
      const double carried = decodedValue(c, e.frame);
      ASSERT_TRUE(oracle.allows(c, carried, age[c])) << k << " " << c << " " << carried << " after " << oracle.last[c];
      oracle.last[c] = carried;
      have_sent[c] = true;
      age[c] = 0;
      ++passed;
    }
  }
  EXPECT_GT(refused, 5000);
  EXPECT_GT(passed, 5000);
}

}  // namespace
}  // namespace lmpc::app
