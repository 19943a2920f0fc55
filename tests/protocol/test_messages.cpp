// Typed messages: round trips of every frame at min, max and random values, fail-closed encode,
// and the receive path with its counted rejection classes.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <limits>
#include <random>

#include "protocol/messages.hpp"

namespace {

using namespace lmpc::protocol;
using lmpc::hal::CanFrame;

const SignalSpec& sig(const FrameSpec& f, const char* name) { return f.signals[signalIndex(f, name)]; }
double halfStep(const FrameSpec& f, const char* name) { return sig(f, name).factor / 2 * (1 + 1e-9); }

template <class Msg>
Msg roundTrip(const Msg& m, std::uint8_t counter = 7) {
  const EncodeResult e = encode(m, counter);
  EXPECT_EQ(e.status, Status::Ok);
  EXPECT_EQ(e.frame.id, FrameOf<Msg>::spec.id);
  const DecodeResult<Msg> d = decode<Msg>(e.frame);
  EXPECT_EQ(d.status, Status::Ok);
  return d.value;
}

// Value at fraction t in [0, 1] of a signal's physical range.
double at(const FrameSpec& f, const char* name, double t) {
  const SignalSpec& s = sig(f, name);
  return s.min + t * (s.max - s.min);
}

class ProtocolRoundTrip : public ::testing::TestWithParam<double> {};  // 0 = min, 1 = max, else random

double fraction(double p, std::mt19937& rng) {
  std::uniform_real_distribution<double> u(0.0, 1.0);
  return (p >= 0.0) ? p : u(rng);
}

TEST_P(ProtocolRoundTrip, GnssPosition) {
  std::mt19937 rng(1);
  for (int i = 0; i < (GetParam() < 0 ? 500 : 1); ++i) {
    const auto& f = kGnssPosition;
    GnssPosition m{at(f, "PosX", fraction(GetParam(), rng)), at(f, "PosY", fraction(GetParam(), rng)),
                   static_cast<FixQuality>(std::lround(at(f, "FixQuality", fraction(GetParam(), rng))))};
    const GnssPosition r = roundTrip(m);
    EXPECT_NEAR(r.x_m, m.x_m, halfStep(f, "PosX"));
    EXPECT_NEAR(r.y_m, m.y_m, halfStep(f, "PosY"));
    EXPECT_EQ(r.fix, m.fix);
  }
}

TEST_P(ProtocolRoundTrip, GnssHeading) {
  std::mt19937 rng(2);
  for (int i = 0; i < (GetParam() < 0 ? 500 : 1); ++i) {
    const auto& f = kGnssHeading;
    GnssHeading m{at(f, "Heading", fraction(GetParam(), rng)), at(f, "HeadingAccuracy", fraction(GetParam(), rng)),
                  static_cast<HeadingQuality>(std::lround(at(f, "HeadingQuality", fraction(GetParam(), rng))))};
    const GnssHeading r = roundTrip(m);
    EXPECT_NEAR(r.heading_rad, m.heading_rad, halfStep(f, "Heading"));
    EXPECT_NEAR(r.heading_accuracy_rad, m.heading_accuracy_rad, halfStep(f, "HeadingAccuracy"));
    EXPECT_EQ(r.quality, m.quality);
  }
}

TEST_P(ProtocolRoundTrip, Odometry) {
  std::mt19937 rng(3);
  for (int i = 0; i < (GetParam() < 0 ? 500 : 1); ++i) {
    const auto& f = kOdometry;
    Odometry m{at(f, "WheelSpeed", fraction(GetParam(), rng)), at(f, "YawRate", fraction(GetParam(), rng)),
               at(f, "SteerAngle", fraction(GetParam(), rng))};
    const Odometry r = roundTrip(m);
    EXPECT_NEAR(r.wheel_speed_mps, m.wheel_speed_mps, halfStep(f, "WheelSpeed"));
    EXPECT_NEAR(r.yaw_rate_rps, m.yaw_rate_rps, halfStep(f, "YawRate"));
    EXPECT_NEAR(r.steer_rad, m.steer_rad, halfStep(f, "SteerAngle"));
  }
}

TEST_P(ProtocolRoundTrip, Commands) {
  std::mt19937 rng(4);
  for (int i = 0; i < (GetParam() < 0 ? 500 : 1); ++i) {
    const SteeringCommand s{at(kSteeringCommand, "SteerAngleCmd", fraction(GetParam(), rng))};
    EXPECT_NEAR(roundTrip(s).steer_rad, s.steer_rad, halfStep(kSteeringCommand, "SteerAngleCmd"));
    const SpeedCommand v{at(kSpeedCommand, "SpeedCmd", fraction(GetParam(), rng))};
    EXPECT_NEAR(roundTrip(v).speed_mps, v.speed_mps, halfStep(kSpeedCommand, "SpeedCmd"));
  }
}

TEST_P(ProtocolRoundTrip, ControllerStatus) {
  std::mt19937 rng(5);
  for (int i = 0; i < (GetParam() < 0 ? 500 : 1); ++i) {
    const auto& f = kControllerStatus;
    auto pick = [&](const char* name) { return std::lround(at(f, name, fraction(GetParam(), rng))); };
    ControllerStatus m;
    m.verdict = static_cast<Verdict>(pick("Verdict"));
    m.safe_stop_request = pick("SafeStopRequest") != 0;
    m.qp_status = static_cast<QpStatusCode>(pick("QpStatus"));
    m.drift_reasons = static_cast<std::uint16_t>(pick("DriftReasons"));
    m.dead_reckoning_s = at(f, "DeadReckoningTime", fraction(GetParam(), rng));
    m.qp_iterations = static_cast<std::uint16_t>(pick("QpIterations"));
    m.fault_flags = static_cast<std::uint8_t>(pick("FaultFlags"));
    m.step_time_us = static_cast<std::uint32_t>(pick("StepTime"));
    m.odometry_implausible = pick("OdometryImplausible") != 0;
    const ControllerStatus r = roundTrip(m);
    EXPECT_EQ(r.verdict, m.verdict);
    EXPECT_EQ(r.safe_stop_request, m.safe_stop_request);
    EXPECT_EQ(r.drift_reasons, m.drift_reasons);
    EXPECT_EQ(r.qp_status, m.qp_status);
    EXPECT_NEAR(r.dead_reckoning_s, m.dead_reckoning_s, halfStep(f, "DeadReckoningTime"));
    EXPECT_EQ(r.qp_iterations, m.qp_iterations);
    EXPECT_EQ(r.fault_flags, m.fault_flags);
    EXPECT_EQ(r.step_time_us, m.step_time_us);
    EXPECT_EQ(r.odometry_implausible, m.odometry_implausible);
  }
}

TEST_P(ProtocolRoundTrip, SilTick) {
  std::mt19937 rng(7);
  for (int i = 0; i < (GetParam() < 0 ? 500 : 1); ++i) {
    const SilTick m{static_cast<std::uint32_t>(std::llround(at(kSilTick, "SimTime", fraction(GetParam(), rng))))};
    EXPECT_EQ(roundTrip(m).sim_time_ms, m.sim_time_ms);
  }
}

TEST_P(ProtocolRoundTrip, Heartbeat) {
  std::mt19937 rng(6);
  for (int i = 0; i < (GetParam() < 0 ? 500 : 1); ++i) {
    const auto& f = kHeartbeat;
    Heartbeat m{static_cast<EcuState>(std::lround(at(f, "EcuState", fraction(GetParam(), rng)))),
                static_cast<std::uint32_t>(std::llround(at(f, "Uptime", fraction(GetParam(), rng)))),
                static_cast<std::uint8_t>(std::lround(at(f, "ControlPeriod", fraction(GetParam(), rng)))),
                static_cast<std::uint8_t>(std::lround(at(f, "BusOffCount", fraction(GetParam(), rng))))};
    const Heartbeat r = roundTrip(m);
    EXPECT_EQ(r.state, m.state);
    EXPECT_EQ(r.uptime_ms, m.uptime_ms);
    EXPECT_EQ(r.control_period_ms, m.control_period_ms);
    EXPECT_EQ(r.bus_off_count, m.bus_off_count);
  }
}

TEST_P(ProtocolRoundTrip, VehicleRequest) {
  std::mt19937 rng(8);
  for (int i = 0; i < (GetParam() < 0 ? 500 : 1); ++i) {
    const auto& f = kVehicleRequest;
    const auto bit = [&](const char* n) { return std::lround(at(f, n, fraction(GetParam(), rng))) != 0; };
    VehicleRequest m{bit("Engage"), bit("DriverOverride"), bit("ResetSafeStop"),
                     at(f, "SpeedLimit", fraction(GetParam(), rng))};
    const VehicleRequest r = roundTrip(m);
    EXPECT_EQ(r.engage, m.engage);
    EXPECT_EQ(r.driver_override, m.driver_override);
    EXPECT_EQ(r.reset_safe_stop, m.reset_safe_stop);
    EXPECT_NEAR(r.speed_limit_mps, m.speed_limit_mps, halfStep(f, "SpeedLimit"));
  }
}

TEST_P(ProtocolRoundTrip, ControllerDiag) {
  std::mt19937 rng(9);
  for (int i = 0; i < (GetParam() < 0 ? 500 : 1); ++i) {
    const auto& f = kControllerDiag;
    const auto pick = [&](const char* n) { return std::lround(at(f, n, fraction(GetParam(), rng))); };
    ControllerDiag m;
    m.state = static_cast<EcuState>(pick("EcuState"));
    m.not_ready_reasons = static_cast<std::uint8_t>(pick("NotReadyReasons"));
    m.lateral_error_m = at(f, "LateralError", fraction(GetParam(), rng));
    m.heading_error_rad = at(f, "HeadingError", fraction(GetParam(), rng));
    m.request_timeout = pick("RequestTimeout") != 0;
    m.request_rejected = pick("RequestRejected") != 0;
    m.speed_limited = pick("SpeedLimited") != 0;
    m.route_id = static_cast<std::uint8_t>(pick("RouteId"));
    const ControllerDiag r = roundTrip(m);
    EXPECT_EQ(r.state, m.state);
    EXPECT_EQ(r.not_ready_reasons, m.not_ready_reasons);
    EXPECT_NEAR(r.lateral_error_m, m.lateral_error_m, halfStep(f, "LateralError"));
    EXPECT_NEAR(r.heading_error_rad, m.heading_error_rad, halfStep(f, "HeadingError"));
    EXPECT_EQ(r.request_timeout, m.request_timeout);
    EXPECT_EQ(r.request_rejected, m.request_rejected);
    EXPECT_EQ(r.speed_limited, m.speed_limited);
    EXPECT_EQ(r.route_id, m.route_id);
  }
}

INSTANTIATE_TEST_SUITE_P(MinMaxRandom, ProtocolRoundTrip, ::testing::Values(0.0, 1.0, -1.0),
                         [](const ::testing::TestParamInfo<double>& p) {
                           return p.param == 0.0 ? "Min" : (p.param == 1.0 ? "Max" : "Random");
                         });

TEST(ProtocolEncode, GivenNonFiniteField_ThenNonFiniteAndNoFrame) {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const double inf = std::numeric_limits<double>::infinity();
  EXPECT_EQ(encode(GnssPosition{nan, 0, FixQuality::Single}, 0).status, Status::NonFinite);
  EXPECT_EQ(encode(GnssPosition{0, -inf, FixQuality::Single}, 0).status, Status::NonFinite);
  EXPECT_EQ(encode(GnssHeading{inf, 0, HeadingQuality::None}, 0).status, Status::NonFinite);
  EXPECT_EQ(encode(Odometry{0, nan, 0}, 0).status, Status::NonFinite);
  EXPECT_EQ(encode(SteeringCommand{nan}, 0).status, Status::NonFinite);
  const EncodeResult r = encode(SpeedCommand{inf}, 0);
  EXPECT_EQ(r.status, Status::NonFinite);
  EXPECT_EQ(r.frame.id, 0u);
  EXPECT_EQ(r.frame.len, 0);
  ControllerStatus st;
  st.dead_reckoning_s = nan;
  EXPECT_EQ(encode(st, 0).status, Status::NonFinite);
}

TEST(ProtocolEncode, GivenOutOfRangeField_ThenOutOfRangeAndNoFrame) {
  EXPECT_EQ(encode(GnssPosition{8388.6081, 0, FixQuality::Single}, 0).status, Status::OutOfRange);
  EXPECT_EQ(encode(GnssPosition{0, 0, static_cast<FixQuality>(6)}, 0).status, Status::OutOfRange);
  EXPECT_EQ(encode(GnssHeading{3.2, 0, HeadingQuality::None}, 0).status, Status::OutOfRange);
  EXPECT_EQ(encode(GnssHeading{0, -0.001, HeadingQuality::None}, 0).status, Status::OutOfRange);
  EXPECT_EQ(encode(Odometry{0, 0, 1.01}, 0).status, Status::OutOfRange);
  EXPECT_EQ(encode(SteeringCommand{-1.0001}, 0).status, Status::OutOfRange);
  const EncodeResult r = encode(SpeedCommand{-20.01}, 0);
  EXPECT_EQ(r.status, Status::OutOfRange);
  EXPECT_EQ(r.frame.len, 0);
  ControllerStatus st;
  st.step_time_us = 65536;
  EXPECT_EQ(encode(st, 0).status, Status::OutOfRange);
  st = ControllerStatus{};
  st.qp_iterations = 128;
  EXPECT_EQ(encode(st, 0).status, Status::OutOfRange);
  st = ControllerStatus{};
  st.drift_reasons = 0x100;  // a supervisor bit the frame cannot carry
  EXPECT_EQ(encode(st, 0).status, Status::OutOfRange);
  st = ControllerStatus{};
  st.fault_flags = 64;
  EXPECT_EQ(encode(st, 0).status, Status::OutOfRange);
  st = ControllerStatus{};
  st.verdict = static_cast<Verdict>(4);
  EXPECT_EQ(encode(st, 0).status, Status::OutOfRange);
  st = ControllerStatus{};
  st.dead_reckoning_s = 12.8;
  EXPECT_EQ(encode(st, 0).status, Status::OutOfRange);
  EXPECT_EQ(encode(Heartbeat{EcuState::Active, 0, 0}, 0).status, Status::OutOfRange);  // period 0 ms
  EXPECT_EQ(encode(SpeedCommand{1}, 15).status, Status::OutOfRange);                    // counter 15
  EXPECT_EQ(encode(Heartbeat{static_cast<EcuState>(8), 0, 100}, 0).status, Status::OutOfRange);
  EXPECT_EQ(encode(VehicleRequest{true, false, false, -0.01}, 0).status, Status::OutOfRange);
  EXPECT_EQ(encode(VehicleRequest{true, false, false, 80.01}, 0).status, Status::OutOfRange);
  EXPECT_EQ(encode(VehicleRequest{true, false, false, std::nan("")}, 0).status, Status::NonFinite);
  ControllerDiag dg;
  dg.lateral_error_m = 32.768;  // the app saturates before it encodes
  EXPECT_EQ(encode(dg, 0).status, Status::OutOfRange);
  dg = ControllerDiag{};
  dg.heading_error_rad = -3.1425;
  EXPECT_EQ(encode(dg, 0).status, Status::OutOfRange);
}

TEST(ProtocolEncode, GivenHeadingOfPi_ThenEncodes) {  // (-pi, pi] fits the table's +-3.1416
  EXPECT_EQ(encode(GnssHeading{3.14159265358979, 0.01, HeadingQuality::DualAntennaFixed}, 0).status, Status::Ok);
  EXPECT_EQ(encode(GnssHeading{-3.14159265358979, 0.01, HeadingQuality::DualAntennaFixed}, 0).status, Status::Ok);
}

CanFrame odo(std::uint8_t counter, double v = 10.0) {
  const EncodeResult e = encode(Odometry{v, 0.1, -0.05}, counter);
  EXPECT_EQ(e.status, Status::Ok);
  return e.frame;
}

void reseal(CanFrame& f) { f.data[0] = e2eCrc(kOdometry.data_id, f.data, f.len); }

TEST(ProtocolReceive, GivenStreamThroughCounterWrap_ThenAllAccepted) {
  E2eReceiver rx;
  std::uint8_t c = 12;
  for (int i = 0; i < 20; ++i, c = nextCounter(c)) {
    CanFrame f = odo(c, 0.5 * i);
    f.stamp_us = 100'000u * static_cast<unsigned>(i);
    const DecodeResult<Odometry> r = decode<Odometry>(f, rx);
    ASSERT_EQ(r.status, Status::Ok) << "frame " << i << " counter " << int(c);
    EXPECT_NEAR(r.value.wheel_speed_mps, 0.5 * i, 0.005);
  }
  EXPECT_EQ(rx.valid, 20u);
  EXPECT_EQ(rx.last_valid_us, 1'900'000u);
}

TEST(ProtocolReceive, GivenEachRejectionClass_ThenDistinctCountAndDefaultValue) {
  E2eReceiver rx;
  ASSERT_EQ(decode<Odometry>(odo(14), rx).status, Status::Ok);

  CanFrame wrong_id = encode(SpeedCommand{1}, 0).frame;
  EXPECT_EQ(decode<Odometry>(wrong_id, rx).status, Status::UnknownId);

  CanFrame short_frame = odo(0);
  short_frame.len = 6;
  EXPECT_EQ(decode<Odometry>(short_frame, rx).status, Status::WrongLength);

  CanFrame corrupt = odo(0);
  corrupt.data[5] ^= 0x10;
  EXPECT_EQ(decode<Odometry>(corrupt, rx).status, Status::BadCrc);

  CanFrame range = odo(0);
  range.data[2] = 0x41;  // wheel speed raw 0x1F41 = 80.01 m/s
  range.data[3] = 0x1F;
  reseal(range);
  const DecodeResult<Odometry> r = decode<Odometry>(range, rx);
  EXPECT_EQ(r.status, Status::OutOfRange);
  EXPECT_EQ(r.value.wheel_speed_mps, 0.0);

  EXPECT_EQ(decode<Odometry>(odo(14), rx).status, Status::CounterRepeated);
  EXPECT_EQ(decode<Odometry>(odo(4), rx).status, Status::CounterJump);  // 14 -> 4: delta 5
  EXPECT_EQ(decode<Odometry>(odo(5), rx).status, Status::Ok);

  EXPECT_EQ(rx.valid, 2u);
  EXPECT_EQ(rx.unknown_id, 1u);
  EXPECT_EQ(rx.wrong_length, 1u);
  EXPECT_EQ(rx.bad_crc, 1u);
  EXPECT_EQ(rx.out_of_range, 1u);
  EXPECT_EQ(rx.counter_repeated, 1u);
  EXPECT_EQ(rx.counter_jump, 1u);
  EXPECT_EQ(rx.lost_frames, 0u);
}

TEST(ProtocolReceive, GivenFrameOfOtherMessageResealedWithOurId_ThenBadCrcFromDataId) {
  CanFrame f = encode(SteeringCommand{0.3}, 2).frame;
  f.id = kSpeedCommand.id;  // masquerade: same layout, other data ID
  E2eReceiver rx;
  EXPECT_EQ(decode<SpeedCommand>(f, rx).status, Status::BadCrc);
}

TEST(ProtocolReceive, GivenOutage_ThenTimeoutOnceAndNextFrameStartsNewSequence) {
  E2eReceiver rx;
  CanFrame f = odo(3);
  f.stamp_us = 1'000'000;
  ASSERT_EQ(decode<Odometry>(f, rx).status, Status::Ok);
  const std::uint32_t timeout_ms = kOdometry.timeout_ms;
  EXPECT_EQ(checkTimeout(rx, timeout_ms, 1'250'000), Status::Ok);
  EXPECT_EQ(checkTimeout(rx, timeout_ms, 1'400'000), Status::Timeout);
  EXPECT_EQ(checkTimeout(rx, timeout_ms, 1'500'000), Status::Timeout);
  CanFrame back = odo(11);  // counter far from 3: not a jump after an outage
  back.stamp_us = 1'600'000;
  EXPECT_EQ(decode<Odometry>(back, rx).status, Status::Ok);
  EXPECT_EQ(checkTimeout(rx, timeout_ms, 1'700'000), Status::Ok);
  EXPECT_EQ(rx.timeouts, 1u);
  EXPECT_EQ(rx.counter_jump, 0u);
}

TEST(ProtocolDecode, GivenStatelessDecode_ThenNoSequenceCheck) {
  const CanFrame f = odo(6);
  EXPECT_EQ(decode<Odometry>(f).status, Status::Ok);
  EXPECT_EQ(decode<Odometry>(f).status, Status::Ok);  // repeats are fine for log decoding
}

}  // namespace
