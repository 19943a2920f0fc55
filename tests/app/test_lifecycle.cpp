// The loop's lifecycle over VehicleRequest (docs/integration.md): Standby -> Ready -> engaged only
// on an Engage edge while Ready; Engage = 0 and DriverOverride disengage at once; ResetSafeStop
// clears a latched safe stop only at a standstill; SpeedLimit caps the reference; a lost request
// while engaged is a controlled stop. The product configuration (LoopConfig{}) unless named.
#include <gtest/gtest.h>

#include "loop_bench.hpp"

namespace lmpc::app::test {
namespace {

namespace nr = protocol::not_ready;
using protocol::EcuState;

constexpr double kT = 1e-6 * kPeriodUs;

// The bench's vehicle sends VehicleRequest every period (Engage 0, no limit).
void sendRequests(Bench& b) {
  b.send_request = true;
  b.request = protocol::VehicleRequest{false, false, false, 80};
}

// Engages: a period with Engage 0 (Ready), then the edge. Returns the engaging step's output.
Decoded engage(Bench& b) {
  b.request.engage = false;
  b.tick();
  b.request.engage = true;
  return b.tick();
}

TEST(AppLifecycle, ReadyButNoCommandFrameBeforeEngage) {
  // Given fresh inputs on the path and a vehicle that sends Engage 0
  Bench b{LoopConfig{}};
  sendRequests(b);
  for (int k = 0; k < 20; ++k) {
    // When the loop steps, Then it is Ready, with no reason against it, and sends no command
    const Decoded d = b.tick();
    EXPECT_FALSE(d.has_steer || d.has_speed) << k;
    ASSERT_TRUE(d.has_diag && d.has_status) << k;
    EXPECT_EQ(d.diag.state, EcuState::Ready) << k;
    EXPECT_EQ(d.diag.not_ready_reasons, 0) << k;
    EXPECT_FALSE(d.diag.request_timeout);
    if (d.has_heartbeat) {
      EXPECT_EQ(d.heartbeat.state, EcuState::Ready);
    }
    EXPECT_FALSE(b.loop->active());
  }
  // When Engage goes 0 -> 1, Then the same step commands and reports Active
  b.request.engage = true;
  const Decoded d = b.tick();
  EXPECT_TRUE(d.has_steer && d.has_speed);
  EXPECT_EQ(d.diag.state, EcuState::Active);
  EXPECT_TRUE(b.loop->active());
  EXPECT_EQ(b.loop->counters().engage_refused, 0u);
}

TEST(AppLifecycle, WithoutVehicleRequestStandbyWithTheReasonAndNoCommand) {
  // Given fresh GNSS and odometry but no VehicleRequest (the product supervises it from the start)
  Bench b(LoopConfig{});
  for (int k = 0; k < 10; ++k) {
    const Decoded d = b.tick();
    // Then Standby, NotReadyReasons bit 4, RequestTimeout, no command
    EXPECT_FALSE(d.has_steer || d.has_speed);
    EXPECT_EQ(d.diag.state, EcuState::Standby);
    EXPECT_EQ(d.diag.not_ready_reasons, nr::kNoRequest);
    EXPECT_TRUE(d.diag.request_timeout);
  }
  EXPECT_FALSE(b.loop->active());
}

TEST(AppLifecycle, EngageHeldFromBeforeReadyDoesNotEngageUntilReleasedAndPressedAgain) {
  // Given a vehicle that sends Engage 1 from its first frame on
  Bench b{LoopConfig{}};
  sendRequests(b);
  b.request.engage = true;
  for (int k = 0; k < 5; ++k) {
    const Decoded d = b.tick();
    // Then no edge was seen: Standby with bit 7, no command
    EXPECT_FALSE(d.has_steer || d.has_speed);
    EXPECT_EQ(d.diag.state, EcuState::Standby);
    EXPECT_EQ(d.diag.not_ready_reasons, nr::kEngageHeld);
  }
  // When it sends 0 (Ready) and then 1, Then it engages on the edge
  const Decoded d = engage(b);
  EXPECT_TRUE(d.has_steer && d.has_speed);
  EXPECT_TRUE(b.loop->active());
}

TEST(AppLifecycle, EngageWhileNotReadyIsRefusedCountedAndMustBePressedAgain) {
  // Given a vehicle without odometry (not Ready)
  Bench b{LoopConfig{}};
  sendRequests(b);
  b.send_odometry = false;
  b.tick();
  // When Engage goes 0 -> 1
  b.request.engage = true;
  Decoded d = b.tick();
  // Then refused and counted; no command
  EXPECT_FALSE(d.has_steer || d.has_speed);
  EXPECT_EQ(b.loop->counters().engage_refused, 1u);
  EXPECT_EQ(d.diag.not_ready_reasons & nr::kOdometry, nr::kOdometry);
  // When odometry returns with Engage still 1, Then it stays out (held), until a new edge
  b.send_odometry = true;
  d = b.tick();
  EXPECT_FALSE(b.loop->active());
  EXPECT_EQ(d.diag.not_ready_reasons, nr::kEngageHeld);
  engage(b);
  EXPECT_TRUE(b.loop->active());
}

TEST(AppLifecycle, DriverOverrideDisengagesInTheSameStepAndKeepsOut) {
  // Given an engaged loop
  Bench b{LoopConfig{}};
  sendRequests(b);
  engage(b);
  for (int k = 0; k < 5; ++k) ASSERT_TRUE(b.tick().has_steer);
  // When the vehicle reports DriverOverride (Engage still 1)
  b.request.driver_override = true;
  Decoded d = b.tick();
  // Then the step that follows the frame sends no command frame, and the override is counted
  EXPECT_FALSE(d.has_steer || d.has_speed);
  EXPECT_FALSE(b.loop->active());
  EXPECT_EQ(b.loop->counters().driver_overrides, 1u);
  EXPECT_EQ(d.diag.state, EcuState::Standby);
  EXPECT_EQ(d.diag.not_ready_reasons & nr::kOverride, nr::kOverride);
  // When the override ends with Engage still 1, Then it does not re-engage by itself
  b.request.driver_override = false;
  for (int k = 0; k < 3; ++k) {
    d = b.tick();
    EXPECT_FALSE(d.has_steer || d.has_speed);
    EXPECT_EQ(d.diag.not_ready_reasons, nr::kEngageHeld);
  }
  // When Engage is released and pressed again, Then it engages again (from the measurements)
  d = engage(b);
  EXPECT_TRUE(d.has_steer && d.has_speed);
  EXPECT_NEAR(d.speed.speed_mps, b.car.v_mps, 0.05 + 0.5 * kT);
}

TEST(AppLifecycle, OverrideInOneFrameOfThePeriodIsEnough) {
  // Given an engaged loop, When one of two frames in a period carries DriverOverride
  Bench b{LoopConfig{}};
  sendRequests(b);
  engage(b);
  b.tick();
  protocol::VehicleRequest r = b.request;
  r.driver_override = true;
  b.loop->onFrame(b.src.request(r, b.now_us - kPeriodUs + 10));
  const Decoded d = b.tick();  // the regular frame: no override
  // Then it disengaged
  EXPECT_FALSE(d.has_steer || d.has_speed);
  EXPECT_EQ(b.loop->counters().driver_overrides, 1u);
}

TEST(AppLifecycle, EngageZeroDisengagesAtOnce) {
  Bench b{LoopConfig{}};
  sendRequests(b);
  engage(b);
  for (int k = 0; k < 3; ++k) ASSERT_TRUE(b.tick().has_speed);
  // When Engage goes 0
  b.request.engage = false;
  const Decoded d = b.tick();
  // Then no command in that step; Ready again (on the path, everything fresh)
  EXPECT_FALSE(d.has_steer || d.has_speed);
  EXPECT_EQ(b.loop->counters().disengages, 1u);
  EXPECT_EQ(d.diag.state, EcuState::Ready);
}

TEST(AppLifecycle, RefusesReady30mOffThePathWithTheReasonAndTheDistance) {
  // Given the car 30 m to the left of the straight path, heading along it
  Bench b{LoopConfig{}};
  sendRequests(b);
  b.car.y_m = 30;
  b.tick();
  // When Engage goes 0 -> 1
  b.request.engage = true;
  const Decoded d = b.tick();
  // Then refused: off-path bit, the distance on the bus, no command
  EXPECT_FALSE(d.has_steer || d.has_speed);
  EXPECT_FALSE(b.loop->active());
  EXPECT_EQ(b.loop->counters().engage_refused, 1u);
  EXPECT_EQ(d.diag.state, EcuState::Standby);
  EXPECT_EQ(d.diag.not_ready_reasons & (nr::kOffPath | nr::kHeading), nr::kOffPath);
  EXPECT_NEAR(d.diag.lateral_error_m, 30.0, 0.01);
  EXPECT_NEAR(d.diag.heading_error_rad, 0.0, 0.002);
}

TEST(AppLifecycle, RefusesReadyFacingBackwardsOnThePathWithTheHeadingReason) {
  // Given the car on the path, facing against it
  Bench b(LoopConfig{}, 0.0);
  sendRequests(b);
  b.car.phi_rad = kPi;
  b.tick();
  b.request.engage = true;
  const Decoded d = b.tick();
  // Then refused with the heading bit (not the distance), the error about pi on the bus
  EXPECT_FALSE(d.has_steer || d.has_speed);
  EXPECT_EQ(b.loop->counters().engage_refused, 1u);
  EXPECT_EQ(d.diag.not_ready_reasons & (nr::kOffPath | nr::kHeading), nr::kHeading);
  EXPECT_NEAR(std::fabs(d.diag.heading_error_rad), kPi, 0.002);
  EXPECT_NEAR(d.diag.lateral_error_m, 0.0, 0.01);
}

TEST(AppLifecycle, ReadyLimitsAreTheConfiguredOnes) {
  // Given 0.8 m off and 10 deg off: Ready with the defaults (1 m, 15 deg), not with 0.5 m / 5 deg
  for (const bool tight : {false, true}) {
    LoopConfig c;
    if (tight) {
      c.ready_distance_m = static_cast<Scalar>(0.5);
      c.ready_heading_rad = degToRad(5);
    }
    Bench b(c, 0.0);
    b.send_request = true;
    b.request = protocol::VehicleRequest{false, false, false, 80};
    b.car.y_m = 0.8;
    b.car.phi_rad = degToRad(10);
    const Decoded d = b.tick();
    EXPECT_EQ(d.diag.state, tight ? EcuState::Standby : EcuState::Ready);
    EXPECT_EQ(d.diag.not_ready_reasons, tight ? (nr::kOffPath | nr::kHeading) : 0);
  }
  // Limits outside (0, 10 m] and (0, 90 deg]: Fault, never a command
  for (const Scalar dist : {Scalar(0), Scalar(10.5), std::numeric_limits<Scalar>::quiet_NaN()}) {
    LoopConfig c;
    c.ready_distance_m = dist;
    Bench b(c);
    EXPECT_FALSE(b.loop->configValid()) << dist;
  }
  LoopConfig c;
  c.ready_heading_rad = degToRad(91);
  Bench b(c);
  EXPECT_FALSE(b.loop->configValid());
}

TEST(AppLifecycle, ResetSafeStopClearsTheLatchOnlyAtAStandstill) {
  // Given an engaged loop at 8.3 m/s in a latched safe stop
  Bench b{LoopConfig{}};
  sendRequests(b);
  engage(b);
  for (int k = 0; k < 3; ++k) b.tick();
  b.loop->requestSafeStop();
  Decoded d = b.tick();
  ASSERT_TRUE(b.loop->safeStopLatched());
  EXPECT_EQ(d.diag.state, EcuState::SafeStop);
  // When ResetSafeStop goes 0 -> 1 while moving, Then refused, counted, still latched and ramping
  b.request.reset_safe_stop = true;
  d = b.tick();
  EXPECT_TRUE(b.loop->safeStopLatched());
  EXPECT_EQ(b.loop->counters().reset_refused, 1u);
  EXPECT_TRUE(d.has_speed);
  EXPECT_GT(d.speed.speed_mps, 0.5);
  b.request.reset_safe_stop = false;
  // When the ramp ends (command 0) but the wheels still turn, Then a reset is refused too
  for (int k = 0; k < 60 && b.loop->lastCommand()(kV) > 0; ++k) b.tick();
  ASSERT_EQ(b.loop->lastCommand()(kV), 0);
  b.odometry_speed_mps = 0.5;
  b.tick();
  b.request.reset_safe_stop = true;
  b.tick();
  EXPECT_TRUE(b.loop->safeStopLatched());
  EXPECT_EQ(b.loop->counters().reset_refused, 2u);
  // When the car stands (measured 0) and the reset is sent again, Then the latch clears
  b.odometry_speed_mps = std::nan("");
  b.request.reset_safe_stop = false;
  b.tick();
  b.request.reset_safe_stop = true;
  d = b.tick();
  EXPECT_FALSE(b.loop->safeStopLatched());
  EXPECT_EQ(b.loop->counters().safe_stop_resets, 1u);
  EXPECT_FALSE(b.loop->active());  // disengaged: a new Engage edge is needed
  EXPECT_FALSE(d.has_steer || d.has_speed);
  EXPECT_EQ(d.diag.not_ready_reasons, nr::kEngageHeld);
  EXPECT_EQ(b.loop->safeStopCause(), SafeStopCause::None);
  // And it can be engaged again
  b.request.reset_safe_stop = false;
  d = engage(b);
  EXPECT_TRUE(d.has_steer && d.has_speed);
  EXPECT_FALSE(b.loop->safeStopLatched());
}

TEST(AppLifecycle, LatchedStopKeepsTheLoopOutOfReadyAfterAnOverride) {
  // Given a latched stop, When the driver takes over, Then disengaged, and not Ready until reset
  Bench b{LoopConfig{}};
  sendRequests(b);
  engage(b);
  b.loop->requestSafeStop();
  b.tick();
  b.request.driver_override = true;
  b.request.engage = false;
  b.tick();
  b.request.driver_override = false;
  b.car.v_mps = 0;
  const Decoded d = b.tick();
  EXPECT_FALSE(b.loop->active());
  EXPECT_EQ(d.diag.not_ready_reasons, nr::kSafeStop);
  EXPECT_EQ(d.diag.state, EcuState::Standby);
  b.request.reset_safe_stop = true;
  EXPECT_EQ(b.tick().diag.state, EcuState::Ready);
}

TEST(AppLifecycle, SpeedLimitCapsTheReferenceAtRunTime) {
  // Given an engaged loop cruising at 30 km/h
  Bench b{LoopConfig{}};
  sendRequests(b);
  engage(b);
  for (int k = 0; k < 10; ++k) b.tick();
  const double cruise = b.loop->lastCommand()(kV);
  ASSERT_NEAR(cruise, 30.0 / 3.6, 0.05);
  // When the vehicle sets SpeedLimit 3 m/s
  b.request.speed_limit_mps = 3.0;
  Decoded d = b.tick();
  EXPECT_TRUE(d.diag.speed_limited);
  EXPECT_LT(d.speed.speed_mps, cruise);
  // Then the speed command comes down within the deceleration limit and stays at or under it
  double prev = d.speed.speed_mps;
  bool reached = false;
  for (int k = 0; k < 100; ++k) {
    d = b.tick();
    ASSERT_TRUE(d.has_speed);
    EXPECT_GE(d.speed.speed_mps, prev - kDefaultSafetyLimits.decel_max_mps2 * kT - 0.011) << k;
    prev = d.speed.speed_mps;
    if (d.speed.speed_mps <= 3.0 + 0.005) reached = true;
    if (reached) {
      EXPECT_LE(d.speed.speed_mps, 3.0 + 0.005) << k;
    }
  }
  EXPECT_TRUE(reached);
  EXPECT_GT(prev, 2.5);  // capped, not stopped
  // When the limit rises above the cruise speed, Then the cruise speed returns (at 0.5 m/s^2)
  b.request.speed_limit_mps = 20.0;
  for (int k = 0; k < 150; ++k) d = b.tick();
  EXPECT_FALSE(d.diag.speed_limited);
  EXPECT_NEAR(d.speed.speed_mps, cruise, 0.05);
}

TEST(AppLifecycle, LostRequestWhileEngagedIsACountedControlledStop) {
  // Given an engaged loop
  Bench b{LoopConfig{}};
  sendRequests(b);
  engage(b);
  for (int k = 0; k < 3; ++k) b.tick();
  // When VehicleRequest stops (3 periods is the timeout)
  b.send_request = false;
  Decoded d;
  int k = 0;
  for (; k < 5 && !b.loop->safeStopLatched(); ++k) d = b.tick();
  // Then the third silent period latches a safe stop, counted once, flagged; it keeps commanding
  EXPECT_EQ(k, 3);
  EXPECT_EQ(b.loop->safeStopCause(), SafeStopCause::RequestTimeout);
  EXPECT_EQ(b.loop->counters().request_timeouts, 1u);
  EXPECT_TRUE(d.diag.request_timeout);
  EXPECT_EQ(d.diag.state, EcuState::SafeStop);
  EXPECT_TRUE(d.has_speed && d.has_steer);
  double prev = d.speed.speed_mps;
  for (int j = 0; j < 60; ++j) {
    d = b.tick();
    EXPECT_LE(d.speed.speed_mps, prev + 1e-9);
    prev = d.speed.speed_mps;
  }
  EXPECT_EQ(prev, 0.0);
  EXPECT_EQ(b.loop->counters().request_timeouts, 1u);  // one outage, one count
}

TEST(AppLifecycle, RejectedRequestFramesAreCountedFlaggedAndChangeNothing) {
  // Given a Ready loop, When an Engage edge arrives in a frame with a broken CRC
  Bench b{LoopConfig{}};
  sendRequests(b);
  b.tick();
  protocol::VehicleRequest r = b.request;
  r.engage = true;
  hal::CanFrame bad = b.src.request(r, b.now_us - kPeriodUs / 2);
  bad.data[0] ^= 0x5A;
  b.send_request = false;  // this period only the broken frame
  b.loop->onFrame(bad);
  const Decoded d = b.tick();
  // Then it is dropped and counted, the step flags it, nothing engaged
  EXPECT_EQ(b.loop->counters().bad_crc, 1u);
  EXPECT_TRUE(d.diag.request_rejected);
  EXPECT_FALSE(b.loop->active());
  EXPECT_FALSE(d.has_steer || d.has_speed);
  EXPECT_EQ(b.loop->inputs().requestReceiver().bad_crc, 1u);
}

TEST(AppLifecycle, AutoEngageStartsByItselfButAnOverrideStillDisengages) {
  // Given --auto-engage and no VehicleRequest
  Bench b;  // benchConfig(): auto_engage
  Decoded d = b.tick();
  EXPECT_TRUE(d.has_steer && d.has_speed);
  EXPECT_EQ(d.diag.not_ready_reasons & nr::kNoRequest, 0);
  // When a VehicleRequest with DriverOverride arrives, Then disengaged in that step
  b.send_request = true;
  b.request = protocol::VehicleRequest{false, true, false, 80};
  d = b.tick();
  EXPECT_FALSE(d.has_steer || d.has_speed);
  EXPECT_EQ(b.loop->counters().driver_overrides, 1u);
  // When the override ends, Then it engages by itself again (Engage is not needed)
  b.request.driver_override = false;
  d = b.tick();
  EXPECT_TRUE(d.has_steer && d.has_speed);
}

TEST(AppLifecycle, DiagCarriesTheTrackingErrorsAndTheRouteId) {
  // Given an engaged loop 0.4 m left of the path, route id 7
  LoopConfig c;
  c.route_id = 7;
  Bench b(c);
  b.send_request = true;
  b.request = protocol::VehicleRequest{false, false, false, 80};
  b.car.y_m = 0.4;
  Decoded d = engage(b);
  EXPECT_EQ(d.diag.route_id, 7);
  EXPECT_NEAR(d.diag.lateral_error_m, 0.4, 0.01);
  // When it tracks for 10 s, Then the reported error goes to about 0
  for (int k = 0; k < 100; ++k) d = b.tick();
  EXPECT_LT(std::fabs(d.diag.lateral_error_m), 0.02);
  EXPECT_LT(std::fabs(d.diag.heading_error_rad), 0.01);
  EXPECT_EQ(d.diag.state, EcuState::Active);
}

TEST(AppLifecycle, ReleaseSendsTheReleasedStateAndNoCommand) {
  Bench b{LoopConfig{}};
  sendRequests(b);
  engage(b);
  b.tick();
  const Decoded d = decodeOutputs(b.loop->release(b.now_us));
  EXPECT_FALSE(d.has_steer || d.has_speed || d.has_status);
  ASSERT_TRUE(d.has_heartbeat && d.has_diag);
  EXPECT_EQ(d.heartbeat.state, EcuState::Released);
  EXPECT_EQ(d.diag.state, EcuState::Released);
  EXPECT_FALSE(b.loop->active());
}

TEST(AppLifecycle, PositionAndHeadingStraddlingThePeriodBoundaryAreOneFix) {
  // Given a receiver whose position lands just before a wake-up and its heading just after
  InputStage st;
  FaultCounters c;
  FrameSource src;
  st.onFrame(src.position(1, 0, 99900), c);
  InputSnapshot a = st.take(100000, false, c);
  EXPECT_FALSE(a.gnss_fresh);
  st.onFrame(src.heading(0, 100100), c);
  st.onFrame(src.odometry(0, 0, 0, 100100), c);
  // Then the next period has the fix (0.2 ms apart), once
  InputSnapshot b = st.take(200000, false, c);
  EXPECT_TRUE(b.gnss_fresh);
  EXPECT_NEAR(b.gnss_pose(0), 1.0, 1e-9);
  EXPECT_EQ(b.fix_age_us, 100100u);  // from the earlier stamp, the position's
  EXPECT_FALSE(st.take(300000, false, c).gnss_fresh);
  // A position and a heading a whole period apart are not one fix
  st.onFrame(src.position(2, 0, 350000), c);
  EXPECT_FALSE(st.take(400000, false, c).gnss_fresh);
  st.onFrame(src.heading(0, 450000), c);
  EXPECT_FALSE(st.take(500000, false, c).gnss_fresh);
  EXPECT_EQ(st.take(500000, false, c).fix_age_us, 400100u);  // still the fix of t = 0.1 s
}

TEST(AppLifecycle, EngageInAPeriodWithoutAFreshFixEngagesWithTheNextFix) {
  // Given a Ready loop, When the Engage edge comes in a period whose GNSS frames are late
  LoopConfig cfg;
  Bench b(cfg, 0.0);
  sendRequests(b);
  b.tick();
  ASSERT_EQ(b.last.diag.state, EcuState::Ready);
  b.send_gnss = false;
  b.request.engage = true;
  Decoded d = b.tick();
  // Then still Ready (one missing fix), no command yet, the engagement pending
  EXPECT_EQ(d.diag.state, EcuState::Ready);
  EXPECT_FALSE(d.has_steer || d.has_speed);
  EXPECT_EQ(d.diag.not_ready_reasons, 0);
  // When the fix returns, Then it engages on it
  b.send_gnss = true;
  d = b.tick();
  EXPECT_TRUE(d.has_steer && d.has_speed);
  EXPECT_EQ(b.loop->counters().engage_refused, 0u);
  // When GNSS stays away longer than the pending window, Then the edge is refused
  Bench b2(cfg, 0.0);
  sendRequests(b2);
  b2.tick();
  b2.send_gnss = false;
  b2.request.engage = true;
  for (int k = 0; k < 4; ++k) d = b2.tick();
  EXPECT_FALSE(b2.loop->active());
  EXPECT_EQ(b2.loop->counters().engage_refused, 1u);
  EXPECT_EQ(d.diag.not_ready_reasons & nr::kGnss, nr::kGnss);
  b2.send_gnss = true;
  d = b2.tick();
  EXPECT_FALSE(b2.loop->active());  // Engage is held now: a new edge is needed
  EXPECT_EQ(d.diag.not_ready_reasons, nr::kEngageHeld);
}

TEST(AppLifecycle, RequestTimeoutIs300MsAtEitherControlPeriod) {
  EXPECT_EQ(InputStage().requestTimeoutMs(), 300u);  // no control period in it (kRequestTiming)
  // Given a request accepted at t = 0, Then it is present up to the timeout and stale after it,
  // counted once
  InputStage st;
  FaultCounters c;
  FrameSource src;
  st.onFrame(src.request(protocol::VehicleRequest{false, false, false, 5}, 0), c);
  EXPECT_TRUE(st.takeRequest(300000).present);
  const RequestSnapshot late = st.takeRequest(300001);
  EXPECT_FALSE(late.present);
  EXPECT_TRUE(late.ever && late.timed_out_now);
  EXPECT_FALSE(st.takeRequest(400000).timed_out_now);
  EXPECT_EQ(st.requestReceiver().timeouts, 1u);
}

}  // namespace
}  // namespace lmpc::app::test
