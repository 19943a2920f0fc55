// ControlLoop: start-up, nominal tracking, every fault class with its counted and reported
// reaction, the safe-stop ramp, timeouts, time jumps, overruns. Given/When/Then per test.
#include <gtest/gtest.h>

#include "app/bus_io.hpp"
#include "hal/loopback/loopback_pair.hpp"
#include "loop_bench.hpp"

namespace lmpc::app::test {
namespace {

constexpr double kT = 1e-6 * kPeriodUs;
constexpr double kTol = 1e-9;

// Every command of a run stays inside the safety envelope, rates included.
struct EnvelopeCheck {
  SafetyLimits l = kDefaultSafetyLimits;
  bool have = false;
  Input last = Input::Zero();
  int violations = 0;
  void check(const BenchLoop& loop) {
    const Input u = loop.lastCommand();
    if (!std::isfinite(u(kV)) || !std::isfinite(u(kDelta))) ++violations;
    if (std::abs(u(kDelta)) > l.steer_max_rad + kTol) ++violations;
    if (u(kV) < l.speed_min_mps - kTol || u(kV) > l.speed_max_mps + kTol) ++violations;
    if (have) {
      if (std::abs(u(kDelta) - last(kDelta)) > l.steer_rate_max_rps * kT + kTol) ++violations;
      if (u(kV) - last(kV) > l.accel_max_mps2 * kT + kTol) ++violations;
      if (last(kV) - u(kV) > l.decel_max_mps2 * kT + kTol) ++violations;
    }
    last = u;
    have = true;
  }
};

TEST(AppControlLoop, StandbyUntilEveryInputArrivedThenActive) {
  // Given a loop that has seen only GNSS
  Bench b;
  b.send_odometry = false;
  // When it steps
  Decoded d = b.tick();
  // Then it stays in Standby, reports status and heartbeat, sends no command
  EXPECT_FALSE(d.has_steer);
  EXPECT_FALSE(d.has_speed);
  ASSERT_TRUE(d.has_status);
  EXPECT_EQ(d.status.verdict, protocol::Verdict::Init);
  ASSERT_TRUE(d.has_heartbeat);
  EXPECT_EQ(d.heartbeat.state, protocol::EcuState::Standby);
  EXPECT_EQ(d.heartbeat.control_period_ms, 100);
  EXPECT_EQ(b.loop->counters().odometry_timeouts, 0u);  // not active: nothing is late yet
  // When odometry arrives too, Then the loop is active and commands
  b.send_odometry = true;
  d = b.tick();
  EXPECT_TRUE(b.loop->active());
  EXPECT_TRUE(d.has_steer && d.has_speed);
  EXPECT_EQ(d.status.verdict, protocol::Verdict::Trusted);
  EXPECT_EQ(d.status.qp_status, protocol::QpStatusCode::Solved);
}

// An open route ends at a standstill: the speed profile ramps to 0 at the last point, the loop
// reports RouteComplete and holds there (speed command 0) while it keeps commanding.
TEST(AppControlLoop, OpenRouteEndsAtAStandstillAndHoldsInRouteComplete) {
  // Given a 60 m straight route from the car's place, the car on it at 5 m/s
  Bench b(benchConfig(), 5.0);
  auto xs = std::make_unique<Scalar[]>(121), ys = std::make_unique<Scalar[]>(121);
  for (int i = 0; i <= 120; ++i) xs[i] = static_cast<Scalar>(0.5 * i), ys[i] = 0;
  auto path = std::make_unique<BenchPath>();
  auto cond = std::make_unique<RouteConditioner<121>>();
  ASSERT_EQ(loadRoute(*path, *cond, xs.get(), ys.get(), 121, Scalar(2.6)).status, PathStatus::Ok);
  b.loop = std::make_unique<BenchLoop>(benchConfig(), *path, b.clock);
  b.path = std::move(path);
  EnvelopeCheck env;
  bool complete_seen = false;
  int ticks_after = 0;
  // When it drives for 40 s
  for (int k = 0; k < 400; ++k) {
    const Decoded d = b.tick();
    if (b.loop->active()) env.check(*b.loop);
    if (d.has_heartbeat && d.heartbeat.state == protocol::EcuState::RouteComplete) complete_seen = true;
    if (b.loop->routeComplete()) {
      ++ticks_after;
      EXPECT_TRUE(d.has_speed && d.has_steer) << k;  // still commanding: holding, not released
    }
  }
  // Then it stopped within 1 m of the last point, reported it on the bus, and holds at 0
  EXPECT_TRUE(b.loop->routeComplete());
  EXPECT_TRUE(complete_seen);
  EXPECT_GT(ticks_after, 20);
  EXPECT_NEAR(b.car.x_m, 60, 1.0);
  EXPECT_NEAR(b.car.v_mps, 0, 0.05);
  EXPECT_EQ(b.loop->lastCommand()(kV), 0);
  EXPECT_FALSE(b.loop->safeStopLatched());
  EXPECT_EQ(env.violations, 0);
  // When the loop is reset, Then it leaves the state
  b.loop->reset();
  EXPECT_FALSE(b.loop->routeComplete());
}

TEST(AppControlLoop, NominalRunTracksWithinLimitsAndHeartbeatsOncePerSecond) {
  Bench b;
  b.car.y_m = 0.5;  // start off the path: the MPC has to work
  EnvelopeCheck env;
  int heartbeats = 0;
  for (int k = 0; k < 100; ++k) {
    const Decoded d = b.tick();
    env.check(*b.loop);
    heartbeats += d.has_heartbeat;
    ASSERT_TRUE(d.has_status);
    EXPECT_EQ(d.status.fault_flags, 0) << "step " << k;
    EXPECT_FALSE(d.status.odometry_implausible) << "step " << k;
    EXPECT_NEAR(d.steer.steer_rad, b.loop->lastCommand()(kDelta), 0.5e-4 + 1e-12);
    EXPECT_NEAR(d.speed.speed_mps, b.loop->lastCommand()(kV), 0.5e-2 + 1e-12);
  }
  EXPECT_EQ(env.violations, 0);
  EXPECT_EQ(heartbeats, 10);
  EXPECT_LT(std::abs(b.car.y_m), 0.05);
  EXPECT_FALSE(b.loop->safeStopLatched());
  const FaultCounters& c = b.loop->counters();
  EXPECT_EQ(c.bad_crc + c.wrong_length + c.counter_jump + c.counter_repeated + c.out_of_range, 0u);
  EXPECT_EQ(c.gnss_timeouts + c.odometry_timeouts + c.safe_stops + c.non_finite_commands, 0u);
  EXPECT_EQ(c.overruns, 0u);  // ManualClock: no time passes inside a step
}

// A wheel speed twice the truth in valid frames: reported in ControllerStatus.OdometryImplausible
// within 1 s, counted once, the car keeps tracking on GNSS without a safe stop.
TEST(AppControlLoop, InRangeWheelSpeedLieIsReportedCountedAndTrackingContinues) {
  Bench b;
  for (int k = 0; k < 30; ++k) ASSERT_FALSE(b.tick().status.odometry_implausible) << "step " << k;
  int reported_at = -1;
  for (int k = 0; k < 50; ++k) {
    b.odometry_speed_mps = 2 * b.car.v_mps;
    const Decoded d = b.tick();
    ASSERT_TRUE(d.has_status);
    if (d.status.odometry_implausible && reported_at < 0) reported_at = k;
    if (reported_at >= 0) {
      EXPECT_TRUE(d.status.odometry_implausible) << "latched, step " << k;
    }
    EXPECT_LT(std::abs(b.car.y_m), 0.1) << "step " << k;
  }
  ASSERT_GE(reported_at, 0);
  EXPECT_LE(reported_at, 10);  // 10 periods of 100 ms
  const FaultCounters& c = b.loop->counters();
  EXPECT_EQ(c.wheel_speed_implausible, 1u);
  EXPECT_EQ(c.yaw_rate_implausible + c.steer_angle_implausible, 0u);
  EXPECT_FALSE(b.loop->safeStopLatched());
}

// One corrupted input frame per case: counted in its class, flagged in the status frame, and
// the frame's data is not used (the GNSS pose of that step is dead-reckoned).
struct RxFault {
  const char* name;
  void (*corrupt)(hal::CanFrame&);
  std::uint32_t FaultCounters::*counter;
};

TEST(AppControlLoop, EveryReceiveRejectionIsCountedAndFlagged) {
  const RxFault faults[] = {
      {"wrong_length", [](hal::CanFrame& f) { f.len = 7; }, &FaultCounters::wrong_length},
      {"bad_crc", [](hal::CanFrame& f) { f.data[0] ^= 0x5A; }, &FaultCounters::bad_crc},
      {"out_of_range", [](hal::CanFrame& f) {  // counter 15 with a correct CRC
         f.data[1] = static_cast<std::uint8_t>(f.data[1] | 0x0F);
         f.data[0] = protocol::e2eCrc(protocol::kGnssPosition.data_id, f.data, f.len);
       }, &FaultCounters::out_of_range},
  };
  for (const RxFault& fault : faults) {
    SCOPED_TRACE(fault.name);
    Bench b;
    for (int k = 0; k < 5; ++k) b.tick();
    // When this period's GNSS position frame is corrupted
    hal::CanFrame pos = b.src.position(b.car.x_m, b.car.y_m, b.now_us);
    fault.corrupt(pos);
    b.loop->onFrame(pos);
    b.loop->onFrame(b.src.heading(b.car.phi_rad, b.now_us));
    b.loop->onFrame(b.src.odometry(b.car.v_mps, b.car.yawRate(), b.car.steer_rad, b.now_us));
    const Decoded d = decodeOutputs(b.loop->step(b.now_us));
    // Then it is counted in its class and flagged, and the step dead-reckons
    EXPECT_EQ(b.loop->counters().*fault.counter, 1u);
    EXPECT_TRUE(d.status.fault_flags & protocol::fault::kGnssE2e);
    EXPECT_EQ(d.status.verdict, protocol::Verdict::DeadReckoning);
    EXPECT_TRUE(d.status.drift_reasons & drift_reason::kNonFinite);
    EXPECT_EQ(b.loop->counters().gnss_missing_steps, 1u);
    EXPECT_TRUE(d.has_steer && d.has_speed);
  }
}

TEST(AppControlLoop, CounterFaultsAndUnknownIdsAreCounted) {
  Bench b;
  for (int k = 0; k < 3; ++k) b.tick();
  // Repeated odometry frame (same counter twice) in one period
  const hal::CanFrame odo = b.src.odometry(b.car.v_mps, 0, 0, b.now_us);
  b.loop->onFrame(odo);
  b.loop->onFrame(odo);
  // A jump of the heading counter by 5
  b.src.c_head = static_cast<std::uint8_t>((b.src.c_head + 4) % protocol::kCounterModulo);
  b.loop->onFrame(b.src.position(b.car.x_m, b.car.y_m, b.now_us));
  b.loop->onFrame(b.src.heading(b.car.phi_rad, b.now_us));
  // A frame nobody declared, and one of our own commands echoed back
  hal::CanFrame foreign;
  foreign.id = 0x123;
  foreign.len = 8;
  b.loop->onFrame(foreign);
  foreign.id = protocol::kSteeringCommand.id;
  b.loop->onFrame(foreign);
  const Decoded d = decodeOutputs(b.loop->step(b.now_us));
  const FaultCounters& c = b.loop->counters();
  EXPECT_EQ(c.counter_repeated, 1u);
  EXPECT_EQ(c.counter_jump, 1u);
  EXPECT_EQ(c.unknown_id, 2u);
  EXPECT_TRUE(d.status.fault_flags & protocol::fault::kOdometryE2e);
  EXPECT_TRUE(d.status.fault_flags & protocol::fault::kGnssE2e);
  EXPECT_EQ(b.loop->inputs().receiver(InputId::GnssHeading).counter_jump, 1u);
}

TEST(AppControlLoop, GnssWithoutFixIsNotUsed) {
  Bench b;
  for (int k = 0; k < 3; ++k) b.tick();
  b.loop->onFrame(b.src.position(b.car.x_m, b.car.y_m, b.now_us, protocol::FixQuality::NoFix));
  b.loop->onFrame(b.src.heading(b.car.phi_rad, b.now_us));
  b.loop->onFrame(b.src.odometry(b.car.v_mps, 0, 0, b.now_us));
  const Decoded d = decodeOutputs(b.loop->step(b.now_us));
  EXPECT_EQ(b.loop->counters().gnss_no_fix, 1u);
  EXPECT_EQ(d.status.verdict, protocol::Verdict::DeadReckoning);
}

TEST(AppControlLoop, GnssTimeoutDeadReckonsWithinBudgetThenSafeStopRamp) {
  // Given an active loop at 30 km/h
  Bench b;
  for (int k = 0; k < 10; ++k) b.tick();
  // When GNSS stops
  b.send_gnss = false;
  EnvelopeCheck env;
  const double budget_s = static_cast<double>(SupervisorParams{}.dr_budget_time_s);
  int k = 0;
  int first_timeout_step = -1;
  for (; k < 100 && !b.loop->safeStopLatched(); ++k) {
    const Decoded d = b.tick();
    env.check(*b.loop);
    if (first_timeout_step < 0 && (d.status.fault_flags & protocol::fault::kGnssTimeout)) first_timeout_step = k;
    if (!b.loop->safeStopLatched()) {
      // The first two missing periods are steps between fixes (the last fix is younger than the
      // 300 ms timeout): predicted, not drift; from the timeout on, dead reckoning.
      EXPECT_EQ(d.status.verdict, k < 2 ? protocol::Verdict::Trusted : protocol::Verdict::DeadReckoning) << k;
      EXPECT_FALSE(d.status.safe_stop_request);
      EXPECT_GT(d.speed.speed_mps, 8.0);  // still driving on the dead-reckoned pose
    }
  }
  // Then the timeout is flagged once the third period is missing, and counted once per frame
  EXPECT_EQ(first_timeout_step, 2);
  EXPECT_EQ(b.loop->counters().gnss_timeouts, 2u);  // position and heading
  // And the safe stop latches when the dead-reckoning budget is spent: 3 s = 30 steps from the
  // last fix (the two steps between fixes before the timeout count once dead reckoning starts)
  ASSERT_TRUE(b.loop->safeStopLatched());
  EXPECT_EQ(b.loop->safeStopCause(), SafeStopCause::DeadReckonBudget);
  EXPECT_EQ(k, static_cast<int>(std::lround(budget_s / kT)));
  EXPECT_EQ(b.loop->counters().gnss_between_steps, 2u);
  EXPECT_TRUE(b.last.status.safe_stop_request);
  EXPECT_EQ(b.last.status.verdict, protocol::Verdict::SafeStop);
  EXPECT_TRUE(b.last.status.drift_reasons & drift_reason::kDeadReckonBudget);
  // And the speed ramps to zero at 2 m/s^2, staying on the path
  double v_prev = b.loop->lastCommand()(kV);
  int ramp_steps = 0;
  while (b.loop->lastCommand()(kV) > 0 && ramp_steps < 100) {
    const Decoded d = b.tick();
    env.check(*b.loop);
    const double v = b.loop->lastCommand()(kV);
    EXPECT_NEAR(v, std::max(0.0, v_prev - 2.0 * kT), 1e-12);
    EXPECT_EQ(d.heartbeat.state, d.has_heartbeat ? protocol::EcuState::SafeStop : d.heartbeat.state);
    v_prev = v;
    ++ramp_steps;
  }
  EXPECT_EQ(ramp_steps, static_cast<int>(std::ceil((30.0 / 3.6 - 2.0 * kT) / (2.0 * kT) - 1e-9)));
  EXPECT_LT(std::abs(b.car.y_m), 0.1);
  // Latched: GNSS coming back does not restart the car
  b.send_gnss = true;
  for (int j = 0; j < 20; ++j) b.tick();
  EXPECT_TRUE(b.loop->safeStopLatched());
  EXPECT_EQ(b.loop->lastCommand()(kV), 0);
  EXPECT_EQ(env.violations, 0);
  EXPECT_EQ(b.loop->counters().safe_stops, 1u);
}

TEST(AppControlLoop, OdometryTimeoutLatchesSafeStop) {
  Bench b;
  for (int k = 0; k < 10; ++k) b.tick();
  b.send_odometry = false;
  EnvelopeCheck env;
  for (int k = 0; k < 3; ++k) {  // two missing periods are tolerated
    b.tick();
    env.check(*b.loop);
    EXPECT_EQ(b.loop->safeStopLatched(), k == 2) << k;
  }
  EXPECT_EQ(b.loop->safeStopCause(), SafeStopCause::OdometryTimeout);
  EXPECT_TRUE(b.last.status.fault_flags & protocol::fault::kOdometryTimeout);
  EXPECT_EQ(b.loop->counters().odometry_timeouts, 1u);
  const double v0 = b.loop->lastCommand()(kV);
  for (int k = 0; k < 60; ++k) {
    b.tick();
    env.check(*b.loop);
  }
  EXPECT_LT(b.loop->lastCommand()(kV), v0);
  EXPECT_EQ(b.loop->lastCommand()(kV), 0);
  EXPECT_EQ(env.violations, 0);
  // reset() is the only way back: Standby, then active again from the next complete set
  b.send_odometry = true;
  b.loop->reset();
  b.tick();
  EXPECT_TRUE(b.loop->active());
  EXPECT_FALSE(b.loop->safeStopLatched());
}

TEST(AppControlLoop, TimeRunningBackwardsOrJumpingForwardFailsClosed) {
  for (int backwards = 0; backwards < 2; ++backwards) {
    SCOPED_TRACE(backwards ? "backwards" : "forward");
    Bench b;
    for (int k = 0; k < 5; ++k) b.tick();
    b.now_us = backwards ? b.now_us - 2 * kPeriodUs : b.now_us + 5000000;  // -200 ms or +5 s
    b.clock.set_us(b.now_us);
    const Decoded d = b.tick();
    const FaultCounters& c = b.loop->counters();
    EXPECT_EQ(backwards ? c.time_backward : c.time_forward_jump, 1u);
    EXPECT_TRUE(b.loop->safeStopLatched());
    EXPECT_EQ(b.loop->safeStopCause(), SafeStopCause::TimeJump);
    EXPECT_TRUE(d.status.safe_stop_request);
    EXPECT_TRUE(d.has_steer && d.has_speed);  // still commanding: the ramp
    EXPECT_LT(d.speed.speed_mps, 30.0 / 3.6);
  }
}

TEST(AppControlLoop, TimeJumpBeforeActivationIsOnlyCounted) {
  Bench b;
  b.send_odometry = false;
  b.tick();
  b.now_us -= 3 * kPeriodUs;
  b.tick();
  EXPECT_EQ(b.loop->counters().time_backward, 1u);
  b.send_odometry = true;
  b.tick();
  EXPECT_TRUE(b.loop->active());
  EXPECT_FALSE(b.loop->safeStopLatched());
}

// A clock that advances on every read: a step "takes" advance_us.
class SlowClock final : public hal::MonotonicClock {
 public:
  explicit SlowClock(std::uint64_t advance_us) : advance_us_(advance_us) {}
 private:
  std::uint64_t driverNow_us() const override { return t_us_ += advance_us_; }
  hal::Status driverSleepUntil_us(std::uint64_t) override { return hal::kOk; }
  std::uint64_t advance_us_;
  mutable std::uint64_t t_us_ = 0;
};

TEST(AppControlLoop, OverrunIsMeasuredCountedAndReportedSaturated) {
  for (const std::uint64_t step_us : {std::uint64_t{40000}, std::uint64_t{150000}, std::uint64_t{90000000}}) {
    SlowClock clock(step_us);
    auto path = straightPath();
    BenchLoop loop(benchConfig(), *path, clock);
    FrameSource src;
    loop.onFrame(src.position(0, 0, 1000));
    loop.onFrame(src.heading(0, 1000));
    loop.onFrame(src.odometry(8, 0, 0, 1000));
    const Decoded d = decodeOutputs(loop.step(1000));
    const bool over = step_us > kPeriodUs;
    EXPECT_EQ(loop.counters().overruns, over ? 1u : 0u);
    EXPECT_EQ((d.status.fault_flags & protocol::fault::kOverrun) != 0, over);
    EXPECT_EQ(d.status.step_time_us, std::min<std::uint64_t>(step_us, 65535));
  }
}

TEST(AppControlLoop, InvalidConfigurationIsFaultAndNeverCommands) {
  LoopConfig bad = benchConfig();
  bad.v_ref_mps = 40;  // above the MPC's speed_max_mps
  Bench b(bad);
  for (int k = 0; k < 3; ++k) {
    const Decoded d = b.tick();
    EXPECT_FALSE(d.has_steer || d.has_speed);
    if (d.has_heartbeat) {
      EXPECT_EQ(d.heartbeat.state, protocol::EcuState::Fault);
    }
  }
  LoopConfig loose = benchConfig();
  loose.limits.steer_max_rad = degToRad(20);  // tighter than the MPC's 25 deg: inconsistent
  Bench b2(loose);
  b2.tick();
  EXPECT_FALSE(b2.loop->configValid());
  EXPECT_FALSE(b2.loop->active());
  // The antenna lever arm: finite, not behind the rear axle, at most 10 m.
  for (Scalar point : {Scalar(-0.1), Scalar(10.5), std::numeric_limits<Scalar>::quiet_NaN()}) {
    LoopConfig lever = benchConfig();
    lever.mpc.reference_point_m = point;
    Bench b3(lever);
    b3.tick();
    EXPECT_FALSE(b3.loop->configValid()) << point;
  }
  LoopConfig ok;
  EXPECT_EQ(ok.mpc.reference_point_m, kDefaultReferencePoint_m);
  EXPECT_EQ(loopConfigFor(ControllerMode::Mpc).mpc.reference_point_m, kDefaultReferencePoint_m);
  EXPECT_EQ(loopConfigFor(ControllerMode::LmpcPaper).mpc.reference_point_m, kDefaultReferencePoint_m);
}

TEST(AppControlLoop, ExternalStopRequestRampsDown) {
  Bench b;
  for (int k = 0; k < 5; ++k) b.tick();
  b.loop->requestSafeStop();
  const double v0 = b.loop->lastCommand()(kV);
  b.tick();
  EXPECT_EQ(b.loop->safeStopCause(), SafeStopCause::External);
  EXPECT_NEAR(b.loop->lastCommand()(kV), v0 - 2.0 * kT, 1e-12);
}

TEST(AppControlLoop, BusOffLatchesSafeStopAndIsReportedInTheHeartbeat) {
  // Given an active, tracking loop
  Bench b;
  for (int k = 0; k < 5; ++k) b.tick();
  hal::CanCounters bus;
  b.loop->onBusState(bus);  // nothing new: no reaction
  b.tick();
  EXPECT_FALSE(b.loop->safeStopLatched());
  // When the bus reports a bus-off event
  bus.bus_off = 1;
  bus.in_bus_off = true;
  b.loop->onBusState(bus);
  EXPECT_TRUE(b.loop->inBusOff());
  const double v0 = b.loop->lastCommand()(kV);
  b.tick();
  // Then the safe stop latches with its cause, is counted once and the speed ramps down
  EXPECT_TRUE(b.loop->safeStopLatched());
  EXPECT_EQ(b.loop->safeStopCause(), SafeStopCause::BusOff);
  EXPECT_EQ(b.last.status.verdict, protocol::Verdict::SafeStop);
  EXPECT_NEAR(b.loop->lastCommand()(kV), v0 - 2.0 * kT, 1e-12);
  // When the controller restarts (same count), Then nothing more is counted; the heartbeat
  // carries the count
  bus.in_bus_off = false;
  b.loop->onBusState(bus);
  EXPECT_FALSE(b.loop->inBusOff());
  bool heartbeat = false;
  for (int k = 0; k < 12 && !heartbeat; ++k) {
    b.tick();
    heartbeat = b.last.has_heartbeat;
  }
  ASSERT_TRUE(heartbeat);
  EXPECT_EQ(b.last.heartbeat.bus_off_count, 1);
  EXPECT_EQ(b.last.heartbeat.state, protocol::EcuState::SafeStop);
  EXPECT_EQ(b.loop->counters().bus_off, 1u);
  EXPECT_EQ(b.loop->counters().safe_stops, 1u);
  // Several events between two receive passes are all counted; the heartbeat saturates at 255
  bus.bus_off = 400;
  b.loop->onBusState(bus);
  EXPECT_EQ(b.loop->counters().bus_off, 400u);
  heartbeat = false;
  for (int k = 0; k < 12 && !heartbeat; ++k) {
    b.tick();
    heartbeat = b.last.has_heartbeat;
  }
  EXPECT_EQ(b.last.heartbeat.bus_off_count, 255);
}

TEST(AppControlLoop, BusOffBeforeActivationIsOnlyCounted) {
  Bench b;
  b.send_odometry = false;
  b.tick();  // Standby
  hal::CanCounters bus;
  bus.bus_off = 1;
  b.loop->onBusState(bus);
  b.send_odometry = true;
  for (int k = 0; k < 3; ++k) b.tick();
  EXPECT_TRUE(b.loop->active());
  EXPECT_FALSE(b.loop->safeStopLatched());
  EXPECT_EQ(b.loop->counters().bus_off, 1u);
}

TEST(AppControlLoop, ControllerModesTreatADriftedFixAsThePaperSays) {
  // Given the three modes tracking a straight road, When GNSS jumps 10 m sideways for one step
  for (ControllerMode mode : {ControllerMode::Lmpc, ControllerMode::LmpcPaper, ControllerMode::Mpc}) {
    LoopConfig mc = loopConfigFor(mode);
    mc.auto_engage = true;
    Bench b(mc);
    for (int k = 0; k < 5; ++k) b.tick();
    b.gnss_offset_m = 0;
    const hal::CanFrame pos = b.src.position(b.car.x_m, b.car.y_m + 10, b.now_us - kPeriodUs / 2);
    b.loop->onFrame(pos);
    b.loop->onFrame(b.src.heading(b.car.phi_rad, b.now_us - kPeriodUs / 2));
    b.loop->onFrame(b.src.odometry(b.car.v_mps, b.car.yawRate(), b.car.steer_rad, b.now_us - kPeriodUs / 2));
    b.loop->step(b.now_us);
    const LmpcStepResult& r = b.loop->lastResult();
    // Then both supervised modes dead-reckon, and the plain MPC takes the fix as it is
    if (mode == ControllerMode::Mpc) {
      EXPECT_FALSE(r.verdict.drifted) << toString(mode);
      EXPECT_NEAR(r.estimate(kY), b.car.y_m + 10, 1e-3) << toString(mode);
    } else {
      EXPECT_TRUE(r.verdict.drifted) << toString(mode);
      EXPECT_LT(std::abs(r.estimate(kY) - b.car.y_m), 0.1) << toString(mode);
    }
  }
  // The paper's methods use the paper's MPC weights without delay compensation or adaptation
  const LoopConfig paper = loopConfigFor(ControllerMode::LmpcPaper);
  EXPECT_EQ(paper.supervisor.mode, SupervisorMode::Paper);
  EXPECT_FALSE(paper.adaptation.enabled);
  EXPECT_EQ(paper.mpc.delay_compensation_s, MpcConfig{}.delay_compensation_s);
  EXPECT_EQ(loopConfigFor(ControllerMode::Lmpc).mpc.delay_compensation_s, productMpcConfig().delay_compensation_s);
}

TEST(AppControlLoop, QpCountersMatchTheControllerResults) {
  // Given a hard start (1.5 m off, 20 deg heading error), When it runs, Then every non-solved
  // status, fallback and projection the MPC reported is counted.
  Bench b;
  b.car.y_m = 1.5;
  b.car.phi_rad = degToRad(20);
  std::uint32_t not_solved = 0, fallbacks = 0, projections = 0;
  for (int k = 0; k < 80; ++k) {
    b.tick();
    const MpcStepResult& m = b.loop->lastResult().mpc;
    not_solved += m.status != QpStatus::Solved;
    fallbacks += m.fallback;
    projections += m.projected;
    EXPECT_EQ(static_cast<int>(b.last.status.qp_status), static_cast<int>(m.status));
    EXPECT_EQ(b.last.status.qp_iterations, std::min(m.iterations, 127));
  }
  EXPECT_EQ(b.loop->counters().qp_not_solved, not_solved);
  EXPECT_EQ(b.loop->counters().qp_fallbacks, fallbacks);
  EXPECT_EQ(b.loop->counters().projections, projections);
}

// The bench with its frames sent through sendOutputs (and so the transmit gate) over a
// loopback bus; the vehicle side counts what arrived.
struct BusBench {
  explicit BusBench(const LoopConfig& cfg = benchConfig()) : b(cfg) {}
  int send(const StepOutput& out) { return sendOutputs(pair.a(), out, *b.loop); }
  // One step, its frames offered to the gate; true when every frame went out.
  bool tickAndSend() {
    b.tick();
    return send(*b.last_out) == b.last_out->frame_count;
  }
  int received(std::uint32_t id) {  // frames of id on the bus since the last call
    int n = 0;
    hal::CanFrame rx;
    while (pair.b().receive(rx) == hal::kOk) n += rx.id == id;
    return n;
  }
  Bench b;
  hal::ManualClock bus_clock{1};
  hal::LoopbackPair<64> pair{bus_clock};
};

TEST(AppControlLoop, TransmitGateRefusalIsNotSentCountedReportedAndLatchesASafeStop) {
  // Given an active loop whose frames go out through the gate
  BusBench bb;
  Bench& b = bb.b;
  for (int k = 0; k < 5; ++k) ASSERT_TRUE(bb.tickAndSend());
  EXPECT_EQ(bb.received(protocol::kSteeringCommand.id), 5);
  EXPECT_EQ(b.loop->counters().tx_refused, 0u);
  EXPECT_FALSE(b.loop->safeStopLatched());
  // When this step's steering frame is corrupted between the encoder and the bus
  b.tick();
  StepOutput bad = *b.last_out;
  ASSERT_EQ(bad.frames[0].id, protocol::kSteeringCommand.id);
  bad.frames[0].data[2] ^= 0x40u;
  // Then it is refused (the rest goes out), counted, and the engaged loop latches a safe stop
  EXPECT_EQ(bb.send(bad), bad.frame_count - 1);
  EXPECT_EQ(bb.received(protocol::kSteeringCommand.id), 0);
  EXPECT_EQ(b.loop->counters().tx_refused, 1u);
  EXPECT_EQ(b.loop->transmitGate().counts().by_verdict[static_cast<int>(GateVerdict::BadCrc)], 1u);
  EXPECT_TRUE(b.loop->safeStopLatched());
  EXPECT_EQ(b.loop->safeStopCause(), SafeStopCause::TransmitGate);
  // And the next ControllerStatus reports it once; the ramp's frames pass the gate (the counter
  // of the refused frame was skipped: two periods since the last steering frame sent)
  EXPECT_TRUE(bb.tickAndSend());
  EXPECT_TRUE((b.last.status.fault_flags & protocol::fault::kCommandRejected) != 0);
  EXPECT_EQ(b.last.status.verdict, protocol::Verdict::SafeStop);
  EXPECT_TRUE(bb.tickAndSend());
  EXPECT_EQ(b.last.status.fault_flags & protocol::fault::kCommandRejected, 0);
  EXPECT_EQ(bb.received(protocol::kSteeringCommand.id), 2);
  EXPECT_EQ(b.loop->counters().tx_refused, 1u);
}

TEST(AppControlLoop, ARestartEngagesFromTheMeasurementThroughTheGate) {
  // Given an engaged loop sending through the gate, stopped and reset at once (lmpc_longrun's
  // restart after a safe stop), with the wheels turned far from the last steering command
  BusBench bb;
  Bench& b = bb.b;
  for (int k = 0; k < 5; ++k) ASSERT_TRUE(bb.tickAndSend());
  b.loop->reset();
  b.car.steer_rad = 0.4;
  b.car.v_mps = 0;
  // When it engages again in the next step, from the measured angle
  b.tick();
  ASSERT_TRUE(b.loop->active());
  EXPECT_NEAR(b.loop->lastCommand()(kDelta), 0.4, 0.12);
  // Then its commands pass the gate: the new engagement is not rate-checked against the old one
  EXPECT_EQ(bb.send(*b.last_out), b.last_out->frame_count);
  EXPECT_EQ(b.loop->counters().tx_refused, 0u);
  EXPECT_FALSE(b.loop->safeStopLatched());
}

TEST(AppControlLoop, TransmitGateRefusalWhileNotEngagedIsCountedWithoutASafeStop) {
  BusBench bb(LoopConfig{});  // the product: Standby without a VehicleRequest, status frames only
  Bench& b = bb.b;
  b.tick();
  ASSERT_FALSE(b.loop->active());
  StepOutput bad = *b.last_out;
  ASSERT_GT(bad.frame_count, 0);
  bad.frames[0].len = 4;
  EXPECT_EQ(bb.send(bad), bad.frame_count - 1);
  EXPECT_EQ(b.loop->counters().tx_refused, 1u);
  EXPECT_EQ(b.loop->transmitGate().counts().by_verdict[static_cast<int>(GateVerdict::WrongLength)], 1u);
  EXPECT_FALSE(b.loop->safeStopLatched());
  b.tick();
  EXPECT_TRUE((b.last.status.fault_flags & protocol::fault::kCommandRejected) != 0);
}

}  // namespace
}  // namespace lmpc::app::test

namespace lmpc::app::test {
namespace {

// Drives the bench into a dead-reckoning budget stop on a GNSS offset that does not end, until
// the car stands (latched, command 0, speed 0) for 2 s: the state lmpc_longrun restarts from.
void stopOnAnEndlessDrift(Bench& b, double offset_m) {
  for (int k = 0; k < 20; ++k) b.tick();
  b.gnss_offset_m = offset_m;
  for (int k = 0; k < 200 && !(b.loop->safeStopLatched() && b.car.v_mps == 0); ++k) b.tick();
  ASSERT_TRUE(b.loop->safeStopLatched());
  ASSERT_EQ(b.loop->safeStopCause(), SafeStopCause::DeadReckonBudget);
  for (int k = 0; k < 20; ++k) b.tick();
  ASSERT_EQ(b.car.v_mps, 0);
}

double estimateOff_m(const Bench& b) {
  const State& e = b.loop->lastResult().estimate;
  return std::hypot(static_cast<double>(e(kX)) - b.car.x_m, static_cast<double>(e(kY)) - b.car.y_m);
}

}  // namespace

// docs/supervisor.md "Restart": a safe stop reset at a standstill engages again from the pose
// carried through the stop, so the fix at that moment (still 4 m off here) is judged, refused
// with the reason and counted, not taken as the start.
TEST(AppControlLoop, ARestartAfterAStopJudgesTheFixAgainstThePoseCarriedThroughIt) {
  // Given a car stopped by the budget on a 4 m GNSS offset that is still on
  Bench b;
  stopOnAnEndlessDrift(b, 4.0);
  // When the driver restarts it
  b.loop->reset();
  b.tick();
  // Then it engages from the carried pose: the estimate is where the car stands, the fix refused
  ASSERT_TRUE(b.loop->active());
  EXPECT_EQ(b.loop->counters().restarts_carried, 1u);
  // (the carried pose was dead-reckoned for 7 s through the stop: within 1 m, the fix 4 m off)
  EXPECT_LT(estimateOff_m(b), 1.0);
  EXPECT_TRUE(b.loop->lastResult().verdict.has(drift_reason::kRestartUnconfirmed));
  EXPECT_EQ(b.last.status.verdict, protocol::Verdict::DeadReckoning);
  for (int k = 0; k < 9; ++k) b.tick();
  EXPECT_LT(estimateOff_m(b), 1.0);
  EXPECT_EQ(b.loop->counters().restart_fixes_refused, 10u);
  // And when the offset ends, the true fixes are re-acquired (reacquire_count of them, inside
  // the dead-reckoned pose's widened gate) and the reason goes
  b.gnss_offset_m = 0;
  int ticks = 0;
  while (ticks < 10 && (ticks == 0 || b.loop->lastResult().verdict.drifted)) b.tick(), ++ticks;
  EXPECT_LE(ticks, SupervisorParams{}.reacquire_count);
  EXPECT_FALSE(b.loop->lastResult().verdict.has(drift_reason::kRestartUnconfirmed));
  EXPECT_LT(estimateOff_m(b), 0.15);  // the fix's (the car is moving off: a step's motion apart)
  EXPECT_EQ(b.loop->counters().restart_fixes_refused, 10u + static_cast<unsigned>(ticks - 1));
  EXPECT_FALSE(b.loop->safeStopLatched());
}

// A car that moved between the reset and the engagement (the odometry saw it) has no carried
// pose: the engagement starts from the fix, as a first engagement does.
TEST(AppControlLoop, ARestartAfterTheCarMovedStartsFromTheFix) {
  Bench b;
  stopOnAnEndlessDrift(b, 4.0);
  b.loop->reset();
  b.send_gnss = false;  // not engaged (auto-engage waits for a fresh fix) while the car rolls
  b.odometry_speed_mps = 1.0;
  b.tick();
  ASSERT_FALSE(b.loop->active());
  b.send_gnss = true;
  b.odometry_speed_mps = std::nan("");
  b.tick();
  ASSERT_TRUE(b.loop->active());
  EXPECT_EQ(b.loop->counters().restarts_carried, 0u);
  EXPECT_NEAR(estimateOff_m(b), 4.0, 0.3);  // the fix, offset and all: nothing else to go by
  EXPECT_FALSE(b.loop->lastResult().verdict.has(drift_reason::kRestartUnconfirmed));
}

}  // namespace lmpc::app::test
