// The timing contract of the inputs (docs/integration.md, "Timing contract"): 10 Hz GNSS and
// odometry at any phase of the control period, at 100 ms and 20 ms loops; fixes too old to use;
// receive stamps that jump.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <memory>
#include <string>
#include <vector>

#include "app/control_loop.hpp"
#include "control/route_conditioning.hpp"
#include "loop_bench.hpp"

namespace lmpc::app::test {
namespace {

constexpr double kRadius_m = 60;      // the route: an arc about (0, kRadius_m) from the origin
constexpr double kAntenna_m = 1.585;  // kDefaultReferencePoint_m
constexpr double kWheelbase_m = 2.6;  // Car's

std::unique_ptr<BenchPath> arcPath() {
  auto p = std::make_unique<BenchPath>();
  static constexpr int kN = 1201;  // half a circle, 0.16 m apart
  auto xs = std::make_unique<Scalar[]>(kN);
  auto ys = std::make_unique<Scalar[]>(kN);
  for (int i = 0; i < kN; ++i) {
    const double a = M_PI * i / (kN - 1);
    xs[i] = static_cast<Scalar>(kRadius_m * std::sin(a));
    ys[i] = static_cast<Scalar>(kRadius_m * (1 - std::cos(a)));
  }
  auto cond = std::make_unique<RouteConditioner<kN>>();
  loadRoute(*p, *cond, xs.get(), ys.get(), kN, static_cast<Scalar>(kWheelbase_m));
  return p;
}

struct PhaseResult {
  double max_lat_m = 0;        // true antenna against the arc (the bench's own geometry)
  double max_est_err_m = 0;    // the loop's estimate against the true antenna at the step
  double max_raw_err_m = 0;    // the latest fix as received against the true antenna at the step
  double max_est_head_rad = 0;
  double max_steer_step_rad = 0;
  bool engaged = false, safe_stop = false, dead_reckoning = false;
  FaultCounters counters;
};

// 12 s on the arc at 30 km/h. GNSS (position and heading, back to back) is sampled every 100 ms
// at gnss_phase_us after the control step, odometry every 100 ms odo_lag_us later; each frame
// arrives at its sampling instant (stamp = that instant). The car (no actuator lag) is moved in
// 1 ms steps with the command of the last step.
// late_every > 0: every late_every-th wake-up of the loop comes late_us late (late_us > T: the
// periods in between are skipped, as lmpc-ecu's periodic runner does), the next one on its grid.
template <class Dims>
PhaseResult runPhase(std::uint64_t gnss_phase_us, std::uint64_t odo_lag_us, std::uint64_t input_period_us = 100000,
                     double steer_lag_s = 0, std::uint64_t late_every = 0, std::uint64_t late_us = 0) {
  using Loop = ControlLoop<Dims, BenchPath>;
  constexpr std::uint64_t kT_us = Dims::kPeriodUs;
  constexpr std::uint64_t kT0_us = 1000000;  // the clock's start
  auto path = arcPath();
  hal::ManualClock clock(kT0_us);
  Loop loop(benchConfig(), *path, clock);
  FrameSource src;
  Car car;
  car.v_mps = 30.0 / 3.6;
  const double rear_radius_m = std::sqrt(kRadius_m * kRadius_m - kAntenna_m * kAntenna_m);
  car.steer_rad = std::atan(kWheelbase_m / rear_radius_m);
  {
    // The antenna exactly on the arc at the origin, heading +x: the rear axle on its own circle
    // (radius rear_radius_m about the same centre), psi behind.
    const double psi = std::atan2(kAntenna_m, rear_radius_m);
    car.x_m = rear_radius_m * std::sin(-psi);
    car.y_m = kRadius_m - rear_radius_m * std::cos(-psi);
    car.phi_rad = -psi;
  }
  PhaseResult res;
  Input cmd(car.v_mps, car.steer_rad);
  double steer_rad = car.steer_rad;
  const auto antenna = [&]() {
    return State(static_cast<Scalar>(car.x_m + kAntenna_m * std::cos(car.phi_rad)),
                 static_cast<Scalar>(car.y_m + kAntenna_m * std::sin(car.phi_rad)), static_cast<Scalar>(car.phi_rad));
  };
  const std::uint64_t end_us = 12000000;
  // The loop's wake-ups: on the period's grid, or late_us late every late_every-th from 2 s on,
  // the next deadline then the first grid point after the late wake-up (lmpc-ecu's runPeriodic).
  std::vector<std::uint64_t> wakes;
  for (std::uint64_t d = 0, i = 0; d <= end_us; ++i) {
    const bool late = late_every > 0 && d >= 2000000 && i % late_every == 0;
    wakes.push_back(late ? d + late_us : d);
    const std::uint64_t missed = late && late_us > kT_us ? late_us / kT_us : 0;
    d += (missed + 1) * kT_us;
  }
  std::size_t next_wake = 0;
  for (std::uint64_t t = 0; t <= end_us; t += 1000) {
    const std::uint64_t now = kT0_us + t;
    if (t % input_period_us == gnss_phase_us % input_period_us) {
      const State a = antenna();
      loop.onFrame(src.position(a(kX), a(kY), now));
      loop.onFrame(src.heading(a(kPhi), now));
    }
    if (t % input_period_us == (gnss_phase_us + odo_lag_us) % input_period_us) {
      loop.onFrame(src.odometry(car.v_mps, car.yawRate(), car.steer_rad, now));
    }
    const bool wake = next_wake < wakes.size() && wakes[next_wake] == t;
    if (wake) ++next_wake;
    if (wake) {
      clock.set_us(now);
      const StepOutput& out = loop.step(now);
      const Decoded d = decodeOutputs(out);
      if (out.send_commands) {
        if (t >= 1000000) res.max_steer_step_rad = std::fmax(res.max_steer_step_rad, std::fabs(out.command(kDelta) - cmd(kDelta)));
        cmd = out.command;
      }
      res.engaged = res.engaged || loop.active();
      res.safe_stop = res.safe_stop || loop.safeStopLatched();
      const bool dr_now = d.has_status && d.status.verdict == protocol::Verdict::DeadReckoning;
      res.dead_reckoning = res.dead_reckoning || dr_now;
      if (loop.active() && t >= 1000000) {  // after the first second
        const State truth = antenna();
        const State est = loop.lastResult().estimate;
        res.max_est_err_m = std::fmax(res.max_est_err_m, std::hypot(est(kX) - truth(kX), est(kY) - truth(kY)));
        res.max_est_head_rad = std::fmax(res.max_est_head_rad, std::fabs(wrapAngle(est(kPhi) - truth(kPhi))));
        const State raw = loop.lastInputs().last_fix_pose;
        res.max_raw_err_m = std::fmax(res.max_raw_err_m, std::hypot(raw(kX) - truth(kX), raw(kY) - truth(kY)));
        const double lat = std::fabs(std::hypot(truth(kX), truth(kY) - kRadius_m) - kRadius_m);
        res.max_lat_m = std::fmax(res.max_lat_m, lat);
      }
    }
    // The road wheels follow the command at once, or through a first-order lag of steer_lag_s.
    steer_rad = steer_lag_s > 0 ? steer_rad + (cmd(kDelta) - steer_rad) * 1e-3 / steer_lag_s : cmd(kDelta);
    car.step(cmd(kV), steer_rad, 1e-3);
  }
  res.counters = loop.counters();
  return res;
}

// Estimate against truth at the step. The fix is moved over its age with the odometry's speed
// and yaw rate, and the steps between fixes are predicted with the latest odometry, which is up
// to one odometry period (100 ms, n_age control steps) old. The bench's car has no lag, so what
// can be missed is the yaw rate that changed since that odometry sample: at most n_age steering
// moves of s_max each (the largest step-to-step change of the command in the run), i.e.
// n_age v s_max / L rad/s, over up to n_gap steps of T between two fixes:
//   heading bound = n_age n_gap T v s_max / L (+ 1 mrad of the propagation's own rounding),
//   position bound = (a + v n_gap T / 2) heading bound (+ 5 mm), a the antenna's lever arm.
// That holds for a held yaw rate; the 20 ms loop carries the yaw rate on by the commanded change
// (ControlLoop::odometryAtStep), which on this lag-free car leaves only the CAN rounding, far
// inside the bound.
struct Bounds {
  double head_rad, pos_m;
};
Bounds estimateBounds(double period_s, double steer_step_rad) {
  const double n = std::ceil(0.1 / period_s - 1e-9), v = 30.0 / 3.6;
  const double head = 0.001 + n * n * period_s * v * steer_step_rad / kWheelbase_m;
  return {head, 0.005 + (kAntenna_m + v * n * period_s / 2) * head};
}

template <class Dims>
void checkPhases(const char* name) {
  constexpr std::uint64_t kT_us = Dims::kPeriodUs;
  double worst_lat = 0, worst_est = 0, worst_raw = 0, worst_bound = 0, worst_head = 0;
  for (int i = 0; i < 10; ++i) {
    const std::uint64_t phase_us = static_cast<std::uint64_t>(i) * kT_us / 10;
    for (std::uint64_t odo_lag_us : {std::uint64_t{0}, std::uint64_t{30000}, std::uint64_t{70000}}) {
      const PhaseResult r = runPhase<Dims>(phase_us, odo_lag_us);
      const std::string at = std::string(name) + " phase " + std::to_string(phase_us) + " us, odometry +" +
                             std::to_string(odo_lag_us) + " us";
      EXPECT_TRUE(r.engaged) << at;
      EXPECT_FALSE(r.safe_stop) << at;
      EXPECT_FALSE(r.dead_reckoning) << at;
      EXPECT_EQ(r.counters.gnss_timeouts, 0u) << at;
      EXPECT_EQ(r.counters.odometry_timeouts, 0u) << at;
      EXPECT_EQ(r.counters.gnss_missing_steps, 0u) << at;
      EXPECT_EQ(r.counters.gnss_unpaired + r.counters.gnss_too_old + r.counters.stamp_future, 0u) << at;
      const Bounds bound = estimateBounds(1e-6 * kT_us, r.max_steer_step_rad);
      EXPECT_LE(r.max_est_err_m, bound.pos_m) << at;
      EXPECT_LE(r.max_est_head_rad, bound.head_rad) << at;
      worst_bound = std::fmax(worst_bound, bound.pos_m);
      worst_head = std::fmax(worst_head, r.max_est_head_rad);
      EXPECT_LE(r.max_lat_m, 0.10) << at;
      worst_lat = std::fmax(worst_lat, r.max_lat_m);
      worst_est = std::fmax(worst_est, r.max_est_err_m);
      worst_raw = std::fmax(worst_raw, r.max_raw_err_m);
    }
  }
  // The raw fix is up to 0.1 s (0.83 m) old at a step: the bound is meaningful only if the
  // unpropagated fix breaks it.
  EXPECT_GT(worst_raw, 4 * worst_bound);
  std::printf("%s: 10 phases x 3 odometry lags: max |e_lat| %.4f m, estimate error %.4f m (bound %.4f m), heading "
              "%.4f rad, raw fix error %.4f m\n",
              name, worst_lat, worst_est, worst_bound, worst_head, worst_raw);
}

TEST(InputTiming, TenHertzInputsAtTenPhasesOfA100msPeriod) { checkPhases<PaperDims>("100 ms"); }

TEST(InputTiming, LateWakeUpsAndSkippedPeriodsAt20msArePredictedOverTheirRealLength) {
  // lmpc-ecu's loop wakes 7 or 27 ms late every 10th period (a loaded host; 27 ms skips one
  // period): the command acted for that long, and the supervisor predicts over it. Predicted
  // over one period instead, the estimate fell 0.06-0.22 m behind the car at each late wake-up,
  // the fixes were rejected (region) and the dead-reckoning budget ended in a safe stop.
  double worst = 0;
  for (std::uint64_t late_us : {std::uint64_t{7000}, std::uint64_t{27000}}) {
    for (int i = 0; i < 5; ++i) {
      const std::uint64_t phase_us = static_cast<std::uint64_t>(i) * 20000u + 3000u;
      const PhaseResult r = runPhase<FastDims>(phase_us, 30000, 100000, 0, 10, late_us);
      const std::string at = "late " + std::to_string(late_us) + " us, GNSS +" + std::to_string(phase_us) + " us";
      EXPECT_TRUE(r.engaged) << at;
      EXPECT_FALSE(r.safe_stop) << at;
      EXPECT_FALSE(r.dead_reckoning) << at;
      EXPECT_LE(r.max_lat_m, 0.10) << at;
      EXPECT_EQ(r.counters.gnss_missing_steps + r.counters.gnss_timeouts, 0u) << at;
      worst = std::fmax(worst, r.max_lat_m);
    }
  }
  std::printf("20 ms, late wake-ups of 7 / 27 ms every 10th period: max |e_lat| %.4f m\n", worst);
}

TEST(InputTiming, TenHertzInputsAtTenPhasesOfA20msPeriod) {
  checkPhases<FastDims>("20 ms");
  // And 4 of 5 steps are steps between fixes, counted as such
  const PhaseResult r = runPhase<FastDims>(6000, 30000);
  EXPECT_GT(r.counters.gnss_between_steps, 4u * 100u);
}

// ---- the input stage alone ------------------------------------------------------------------

TEST(InputTiming, TenPhasesWithASteeringLagAt100ms) {
  // A steering that follows through a 0.1 s lag: an Odometry SteerAngle that is up to 100 ms old
  // is not the actuator's state at the step. Taken as it (before kMaxSteerAge_us), the inputs
  // landing 10-20 ms after the step gave 0.52 / 0.36 m of |e_lat| here.
  double worst = 0;
  for (int i = 0; i < 10; ++i) {
    const PhaseResult r = runPhase<PaperDims>(static_cast<std::uint64_t>(i) * 10000u, 0, 100000, 0.1);
    EXPECT_FALSE(r.dead_reckoning || r.safe_stop) << i;
    EXPECT_LE(r.max_lat_m, 0.10) << i;
    worst = std::fmax(worst, r.max_lat_m);
  }
  std::printf("100 ms, 0.1 s steering lag: 10 phases: max |e_lat| %.4f m\n", worst);
}

TEST(InputTiming, TimeoutsAreMillisecondsAtAnyControlPeriod) {
  InputStage st;
  EXPECT_EQ(st.timeoutMs(InputId::GnssPosition), 300u);
  EXPECT_EQ(st.timeoutMs(InputId::GnssHeading), 300u);
  EXPECT_EQ(st.timeoutMs(InputId::Odometry), 300u);
  // A 10 Hz receiver at 20 ms steps (GNSS 7 ms, odometry 47 ms after each 100 ms): a fix, then
  // four steps between fixes, no timeout
  FaultCounters c;
  FrameSource src;
  for (int j = 0; j < 5; ++j) {
    const std::uint64_t t = 100000u * static_cast<std::uint64_t>(j) + 7000u;
    for (int k = 1; k <= 5; ++k) {
      const std::uint64_t now = 100000u * static_cast<std::uint64_t>(j) + 20000u * static_cast<std::uint64_t>(k);
      if (k == 1) {
        st.onFrame(src.position(1, 0, t), c);
        st.onFrame(src.heading(0, t + 200), c);
      }
      if (k == 3) st.onFrame(src.odometry(5, 0, 0, t + 40000), c);
      const InputSnapshot s = st.take(now, true, c);
      EXPECT_EQ(s.gnss_fresh, k == 1) << j << " " << k;
      EXPECT_EQ(s.gnss_between_fixes, k != 1) << j << " " << k;
      EXPECT_FALSE(s.gnss_timeout) << j << " " << k;
      EXPECT_EQ(s.odometry_timeout, j == 0 && k <= 2) << j << " " << k;  // none seen before 47 ms
      if (k == 1) {
        EXPECT_EQ(s.gnss_age_us, 20000u - 7000u);  // from the earlier stamp, the position's
      }
    }
  }
  EXPECT_EQ(c.gnss_timeouts, 0u);
}

TEST(InputTiming, AFixOlderThanItsMaxAgeIsNotUsedAndCounted) {
  InputStage st;
  FaultCounters c;
  FrameSource src;
  st.onFrame(src.position(1, 0, 100000), c);
  st.onFrame(src.heading(0, 100000), c);
  st.onFrame(src.odometry(5, 0, 0, 100000), c);
  EXPECT_TRUE(st.take(100000, true, c).gnss_fresh);
  // A pair whose stamps are 200 ms behind the step that takes it (> 150 ms)
  st.onFrame(src.position(2, 0, 300000), c);
  st.onFrame(src.heading(0, 300000), c);
  st.onFrame(src.odometry(5, 0, 0, 300000), c);
  const InputSnapshot s = st.take(500000, true, c);
  EXPECT_FALSE(s.gnss_fresh);
  EXPECT_TRUE(s.gnss_too_old);
  EXPECT_FALSE(s.gnss_between_fixes);  // a fix was due: dead reckoning, not a step between fixes
  EXPECT_EQ(c.gnss_too_old, 1u);
  EXPECT_NEAR(s.last_fix_pose(kX), 1, 1e-9);  // the last usable fix stays the one of t = 0.1 s
  // Odometry beyond its max age (but inside its timeout) is valid, not recent
  EXPECT_TRUE(s.odometry.valid);
  EXPECT_FALSE(s.odometry_recent);
  // A fix that is no longer younger than the GNSS timeout ends the steps between fixes
  InputStage st2;
  st2.onFrame(src.position(1, 0, 100000), c);
  st2.onFrame(src.heading(0, 100000), c);
  EXPECT_TRUE(st2.take(100000, false, c).gnss_fresh);
  EXPECT_TRUE(st2.take(400000, false, c).gnss_between_fixes);   // 300 ms: still
  EXPECT_FALSE(st2.take(400001, false, c).gnss_between_fixes);  // beyond: a missing fix
}

TEST(InputTiming, TheLoopMovesAFixWithTheLastCommandWhenOdometryIsTooOld) {
  // Given an active loop at 30 km/h on the straight
  Bench b;
  for (int k = 0; k < 10; ++k) b.tick();
  ASSERT_TRUE(b.loop->active());
  // When a fix of the car 60 ms ago arrives then, and the odometry is 200 ms old
  b.send_odometry = false;
  b.tick();  // odometry 100 ms old: still recent
  b.send_gnss = false;
  const Input u = b.loop->lastCommand();
  const std::uint64_t t_fix = b.now_us - 60000;
  const double x0 = b.car.x_m, y0 = b.car.y_m, phi0 = b.car.phi_rad, back_m = b.car.v_mps * 0.06;
  b.loop->onFrame(b.src.position(x0 - back_m * std::cos(phi0), y0 - back_m * std::sin(phi0), t_fix));
  b.loop->onFrame(b.src.heading(phi0, t_fix));
  b.clock.set_us(b.now_us);
  b.loop->step(b.now_us);
  // Then the fix is moved over its 60 ms with the command (the model's yaw rate), not the odometry
  const InputSnapshot& in = b.loop->lastInputs();
  ASSERT_TRUE(in.gnss_fresh);
  EXPECT_EQ(in.gnss_age_us, 60000u);
  EXPECT_FALSE(in.odometry_recent);
  const KinematicBicycle model{b.loop->config().mpc.wheelbase_m};
  const State want = propagatePose(in.gnss_pose, b.loop->config().mpc.reference_point_m, u(kV), model.yawRate(u),
                                   static_cast<Scalar>(0.06));
  const State got = b.loop->lastResult().estimate;
  EXPECT_NEAR(got(kX), want(kX), 1e-4);
  EXPECT_NEAR(got(kY), want(kY), 1e-4);
  EXPECT_NEAR(want(kX) - in.gnss_pose(kX), u(kV) * 0.06, 1e-3);  // it did move: 0.5 m along the straight
  EXPECT_NEAR(want(kX), x0, 0.01);                                 // to where the car is
}

TEST(InputTiming, ReceiveStampsInTheFutureOrBehindAreCountedAndBounded) {
  InputStage st;
  FaultCounters c;
  FrameSource src;
  // A stamp 10 s ahead of the step: pulled back to the step (age 0), counted per frame, and
  // the input still times out 300 ms later (it would never time out otherwise)
  st.onFrame(src.position(1, 0, 10100000), c);
  st.onFrame(src.heading(0, 10100000), c);
  st.onFrame(src.odometry(5, 0, 0, 100000), c);
  InputSnapshot s = st.take(100000, true, c);
  EXPECT_TRUE(s.gnss_fresh);
  EXPECT_EQ(s.gnss_age_us, 0u);
  EXPECT_EQ(c.stamp_future, 2u);
  EXPECT_FALSE(st.take(400000, true, c).gnss_timeout);
  s = st.take(400001, true, c);
  EXPECT_TRUE(s.gnss_timeout);
  EXPECT_EQ(c.stamp_future, 2u);  // once per wrong stamp
  // A stamp behind the input's previous one: raised to it, counted; the age is from there
  st.onFrame(src.odometry(5, 0, 0, 450000), c);
  st.onFrame(src.odometry(6, 0, 0, 300000), c);
  EXPECT_EQ(c.stamp_behind, 1u);
  s = st.take(470000, true, c);
  EXPECT_EQ(s.odometry_age_us, 20000u);
  EXPECT_NEAR(s.odometry.wheel_speed_mps, 6, 1e-9);  // the frame itself is used
}

TEST(InputTiming, AStepBetweenPositionAndHeadingEveryPeriodStillGetsEveryFix) {
  // Given a receiver whose position lands 0.1 ms before every step and its heading 0.1 ms after
  InputStage st;
  FaultCounters c;
  FrameSource src;
  int fixes = 0;
  for (int k = 1; k <= 20; ++k) {
    const std::uint64_t step_us = 100000u * static_cast<std::uint64_t>(k);
    st.onFrame(src.heading(0, step_us - 100000u + 100u), c);  // the previous pair's heading
    st.onFrame(src.position(k, 0, step_us - 100u), c);
    const InputSnapshot s = st.take(step_us, false, c);
    if (k > 1) {
      // Then every step from the second on has the fix whose heading came just after the
      // previous step, 100.1 ms old (from its position's stamp), and nothing is dropped
      EXPECT_TRUE(s.gnss_fresh) << k;
      EXPECT_EQ(s.gnss_age_us, 100100u) << k;
      EXPECT_NEAR(s.gnss_pose(kX), k - 1, 1e-9) << k;
    }
    fixes += s.gnss_fresh ? 1 : 0;
  }
  EXPECT_EQ(fixes, 19);
  EXPECT_EQ(c.gnss_unpaired, 1u);  // the very first heading, before any position
}

TEST(InputTiming, AHalfFixWithoutItsPartnerIsDroppedAndCounted) {
  InputStage st;
  FaultCounters c;
  FrameSource src;
  st.onFrame(src.position(1, 0, 100000), c);
  EXPECT_FALSE(st.take(120000, false, c).gnss_fresh);  // waits for its heading
  st.onFrame(src.heading(0, 190000), c);              // 90 ms later: not its partner
  EXPECT_FALSE(st.take(200000, false, c).gnss_fresh);
  EXPECT_EQ(c.gnss_unpaired, 1u);
  st.onFrame(src.position(2, 0, 195000), c);  // the heading's partner, 5 ms apart
  const InputSnapshot s = st.take(220000, false, c);
  EXPECT_TRUE(s.gnss_fresh);
  EXPECT_NEAR(s.gnss_pose(kX), 2, 1e-9);
  EXPECT_EQ(s.gnss_age_us, 30000u);  // from the heading's stamp, the earlier of the two
}

}  // namespace
}  // namespace lmpc::app::test

namespace lmpc::app::test {
namespace {

// The product's lifecycle at 20 ms with a 10 Hz receiver: an Engage edge in any of the five steps
// between two fixes engages on the next fix (the pending window covers a GNSS period), at every
// phase of the fix against the step. Returns the steps from the edge to Active (-1: refused).
int stepsToEngage20ms(std::uint64_t gnss_phase_us, int press_step) {
  using Loop = ControlLoop<FastDims, BenchPath>;
  constexpr std::uint64_t kT_us = FastDims::kPeriodUs, kT0_us = 1000000;
  auto path = straightPath();
  hal::ManualClock clock(kT0_us);
  LoopConfig cfg;  // the product: Engage while Ready
  Loop loop(cfg, *path, clock);
  FrameSource src;
  Car car;
  car.v_mps = 30.0 / 3.6;
  car.x_m = 0;
  bool engage = false;
  int pressed_at = -1;
  for (int k = 0; k < 200; ++k) {
    const std::uint64_t t0 = kT0_us + static_cast<std::uint64_t>(k) * kT_us;
    for (std::uint64_t t = t0; t < t0 + kT_us; t += 1000) {
      if ((t - kT0_us) % 100000 == gnss_phase_us) {
        loop.onFrame(src.position(car.x_m + kAntenna_m, car.y_m, t));
        loop.onFrame(src.heading(car.phi_rad, t));
      }
      if ((t - kT0_us) % kT_us == 5000) {  // odometry and VehicleRequest at 50 Hz
        loop.onFrame(src.odometry(car.v_mps, 0, 0, t));
        protocol::VehicleRequest rq;
        rq.engage = engage;
        rq.speed_limit_mps = 80;
        loop.onFrame(src.request(rq, t));
      }
      car.step(car.v_mps, 0, 1e-3);
    }
    const std::uint64_t now = t0 + kT_us;
    clock.set_us(now);
    loop.step(now);
    if (loop.active()) return pressed_at < 0 ? -2 : k - pressed_at;
    // From 1 s on (Ready by then), press in the step press_step of a 100 ms GNSS period.
    if (!engage && k >= 50 && k % 5 == press_step && loop.notReadyReasons() == 0) {
      engage = true;
      pressed_at = k;
    }
    if (engage && (loop.notReadyReasons() & protocol::not_ready::kEngageHeld) != 0) return -1;
  }
  return -1;
}

TEST(InputTiming, AnEngageEdgeAt20msFindsTheNextFixOfA10HzReceiver) {
  for (std::uint64_t phase_us : {std::uint64_t{3000}, std::uint64_t{37000}, std::uint64_t{81000}}) {
    for (int press = 0; press < 5; ++press) {
      const int n = stepsToEngage20ms(phase_us, press);
      EXPECT_GE(n, 1) << "GNSS at +" << phase_us << " us, Engage in step " << press << " of 5";
      EXPECT_LE(n, 6) << "GNSS at +" << phase_us << " us, Engage in step " << press << " of 5";
    }
  }
}

}  // namespace
}  // namespace lmpc::app::test
