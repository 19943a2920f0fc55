// Odometry plausibility monitor: each in-range lie blamed on its channel within 1 s, noise at
// the documented levels never blamed over long seeded runs, GNSS drifts never blamed on the
// odometry, repeated fixes (GNSS slower than the loop) not taken as a standstill.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <random>

#include "control/odometry_monitor.hpp"

namespace lmpc {
namespace {

namespace of = odometry_fault;
constexpr Scalar kL = static_cast<Scalar>(2.6);

enum class Lie { None, Speed2x, Speed0, Yaw0, Yaw03, Steer02 };
enum class GnssDrift { None, Step, Ramp, Walk, Outlier, Heading };

struct RunCfg {
  Lie lie = Lie::None;
  GnssDrift drift = GnssDrift::None;
  double period_s = 0.1;
  int gnss_every = 1;  // a new fix every this many steps (the same fix repeated between)
  double duration_s = 40;
  double t0_s = 20;  // lie or drift from here
  std::uint64_t seed = 1;
  double hold_prob = 0;  // per step: no new odometry frame, the last sample held (fresh = false)
};

struct RunOut {
  std::uint8_t faults = 0;
  double first_s = -1;  // first step with any fault, -1: none
};

// Kinematic car on a weaving, speed-varying command: steering lag 0.05 s, speed lag 0.5 s (the
// monitor's models are 0.08 s and 0.5 s), sensors with the documented noise (SupervisorParams:
// GNSS 0.02 m, 0.1 deg; wheel speed 0.05 m/s; yaw rate 0.2 deg/s; steering angle 0.001 rad).
RunOut run(const RunCfg& c) {
  OdometryMonitor mon(kL);
  std::mt19937_64 rng(c.seed);
  std::normal_distribution<double> n01(0.0, 1.0);
  const double deg = 3.14159265358979323846 / 180;
  double x = 0, y = 0, phi = 0, v = 10, delta = 0;
  Input u_prev(static_cast<Scalar>(v), 0);
  State fix = State::Zero();
  double walk_x = 0, walk_y = 0;
  Odometry held;
  bool have_held = false;
  std::uniform_real_distribution<double> u01(0.0, 1.0);
  RunOut out;
  const int steps = static_cast<int>(std::lround(c.duration_s / c.period_s));
  for (int k = 0; k <= steps; ++k) {
    const double t = k * c.period_s;
    const bool after = t >= c.t0_s;
    if (k % c.gnss_every == 0) {
      double dx = 0, dy = 0, dh = 0;
      if (after && t < c.t0_s + 3) {
        if (c.drift == GnssDrift::Step) dx = dy = 10;
        if (c.drift == GnssDrift::Ramp) dx = dy = 0.5 * (t - c.t0_s);
        if (c.drift == GnssDrift::Walk) {
          walk_x += 0.05 * n01(rng);
          walk_y += 0.05 * n01(rng);
          dx = walk_x;
          dy = walk_y;
        }
        if (c.drift == GnssDrift::Outlier && n01(rng) > 0.84) dx = 5;  // p ~ 0.2
        if (c.drift == GnssDrift::Heading) dh = 20 * deg;
      }
      fix = State(static_cast<Scalar>(x + 0.02 * n01(rng) + dx), static_cast<Scalar>(y + 0.02 * n01(rng) + dy),
                  wrapAngle(static_cast<Scalar>(phi + 0.1 * deg * n01(rng) + dh)));
    }
    const double r = v * std::tan(delta) / kL;
    Odometry odo;
    odo.valid = true;
    odo.wheel_speed_mps = static_cast<Scalar>(std::max(0.0, v + 0.05 * n01(rng)));
    odo.yaw_rate_rps = static_cast<Scalar>(r + 0.2 * deg * n01(rng));
    Scalar steer = static_cast<Scalar>(delta + 0.001 * n01(rng));
    if (after) {
      if (c.lie == Lie::Speed2x) odo.wheel_speed_mps *= 2;
      if (c.lie == Lie::Speed0) odo.wheel_speed_mps = 0;
      if (c.lie == Lie::Yaw0) odo.yaw_rate_rps = 0;
      if (c.lie == Lie::Yaw03) odo.yaw_rate_rps = static_cast<Scalar>(0.3);
      if (c.lie == Lie::Steer02) steer = static_cast<Scalar>(0.2);
    }
    if (c.hold_prob > 0 && have_held && u01(rng) < c.hold_prob) {
      odo = held;
      odo.fresh = false;
    } else {
      held = odo;
      have_held = true;
    }
    mon.update(fix, odo, steer, u_prev, static_cast<Scalar>(c.period_s));
    if (mon.faults() != of::kNone && out.first_s < 0) out.first_s = t;
    // The command of this step, applied over the next period.
    const double d_cmd = 0.08 * std::sin(2 * 3.14159265358979323846 * t / 9) + 0.04 * std::sin(2 * 3.14159265358979323846 * t / 3.7);
    const double v_cmd = 10 + 3 * std::sin(2 * 3.14159265358979323846 * t / 25);
    u_prev = Input(static_cast<Scalar>(v_cmd), static_cast<Scalar>(d_cmd));
    const int sub = 10;
    const double h = c.period_s / sub;
    for (int i = 0; i < sub; ++i) {
      delta += (1 - std::exp(-h / 0.05)) * (d_cmd - delta);
      v += (1 - std::exp(-h / 0.5)) * (v_cmd - v);
      x += v * std::cos(phi) * h;
      y += v * std::sin(phi) * h;
      phi += v * std::tan(delta) / kL * h;
    }
  }
  out.faults = mon.faults();
  return out;
}

struct LieCase {
  Lie lie;
  std::uint8_t bit;
  const char* name;
};

TEST(OdometryMonitor, EachLieIsBlamedOnItsChannelWithinOneSecond) {
  const LieCase cases[] = {{Lie::Speed2x, of::kWheelSpeed, "speed 2x"},
                           {Lie::Speed0, of::kWheelSpeed, "speed 0"},
                           {Lie::Yaw0, of::kYawRate, "yaw rate stuck at 0"},
                           {Lie::Yaw03, of::kYawRate, "yaw rate stuck at 0.3 rad/s"},
                           {Lie::Steer02, of::kSteerAngle, "steering angle stuck at 0.2 rad"}};
  for (double period : {0.1, 0.02})
    for (const LieCase& lc : cases)
      for (std::uint64_t seed = 1; seed <= 5; ++seed) {
        RunCfg c;
        c.lie = lc.lie;
        c.period_s = period;
        c.seed = seed;
        c.duration_s = 25;
        const RunOut o = run(c);
        EXPECT_EQ(o.faults, lc.bit) << lc.name << " T=" << period << " seed " << seed;
        EXPECT_GE(o.first_s, c.t0_s) << lc.name << " T=" << period << " seed " << seed;
        EXPECT_LE(o.first_s, c.t0_s + 1.0 + 1e-9) << lc.name << " T=" << period << " seed " << seed;
      }
}

// 20 seeds x 600 s at 10 Hz and 4 x 600 s at 50 Hz: noise at the documented levels, steering
// and speed moving all the time, never blamed.
TEST(OdometryMonitor, NoiseOnlyNeverBlamesOverLongRuns) {
  for (std::uint64_t seed = 1; seed <= 20; ++seed) {
    RunCfg c;
    c.duration_s = 600;
    c.t0_s = 1e9;
    c.seed = seed;
    const RunOut o = run(c);
    EXPECT_EQ(o.faults, of::kNone) << "seed " << seed << " first at " << o.first_s << " s";
  }
  for (std::uint64_t seed = 1; seed <= 4; ++seed) {
    RunCfg c;
    c.duration_s = 600;
    c.t0_s = 1e9;
    c.period_s = 0.02;
    c.seed = 100 + seed;
    const RunOut o = run(c);
    EXPECT_EQ(o.faults, of::kNone) << "50 Hz seed " << seed << " first at " << o.first_s << " s";
  }
}

// 30 % of the periods without a new odometry frame (the loop holds the last sample, fresh =
// false): the held samples are not compared, nothing is blamed; a lie is still found, later
// (about half the fix intervals are compared: 1.2-2.9 s after T0 over 10 seeds).
TEST(OdometryMonitor, HeldSamplesAreNotComparedAndLiesAreStillFound) {
  for (std::uint64_t seed = 1; seed <= 10; ++seed) {
    RunCfg c;
    c.hold_prob = 0.3;
    c.duration_s = 300;
    c.t0_s = 1e9;
    c.seed = seed;
    EXPECT_EQ(run(c).faults, of::kNone) << "seed " << seed;
    c.lie = Lie::Yaw03;
    c.t0_s = 100;
    c.duration_s = 110;
    const RunOut o = run(c);
    EXPECT_EQ(o.faults, of::kYawRate) << "seed " << seed;
    EXPECT_LE(o.first_s, 103.0) << "seed " << seed;
  }
}

// 10 Hz GNSS under a 50 Hz loop: a repeated fix is not a new one (no standstill seen).
TEST(OdometryMonitor, RepeatedFixesAreNotAStandstill) {
  for (std::uint64_t seed = 1; seed <= 5; ++seed) {
    RunCfg c;
    c.period_s = 0.02;
    c.gnss_every = 5;
    c.duration_s = 120;
    c.t0_s = 1e9;
    c.seed = seed;
    EXPECT_EQ(run(c).faults, of::kNone) << "seed " << seed;
    c.lie = Lie::Speed2x;
    c.t0_s = 60;
    const RunOut o = run(c);
    EXPECT_EQ(o.faults, of::kWheelSpeed) << "seed " << seed;
    EXPECT_LE(o.first_s, 61.0) << "seed " << seed;
  }
}

// GNSS drifts of the SIL's drift suite (step, ramp, walk, outliers, heading offset) with a
// truthful odometry: the fixes disagree with the command model too, the odometry is never blamed.
TEST(OdometryMonitor, GnssDriftsAreNeverBlamedOnTheOdometry) {
  for (GnssDrift d : {GnssDrift::Step, GnssDrift::Ramp, GnssDrift::Walk, GnssDrift::Outlier, GnssDrift::Heading})
    for (double period : {0.1, 0.02})
      for (std::uint64_t seed = 1; seed <= 10; ++seed) {
        RunCfg c;
        c.drift = d;
        c.period_s = period;
        c.seed = seed;
        EXPECT_EQ(run(c).faults, of::kNone) << "drift " << static_cast<int>(d) << " T=" << period << " seed " << seed;
      }
}

TEST(OdometryMonitor, ResetForgetsTheLatchAndInvalidInputsAreSkipped) {
  OdometryMonitor mon(kL);
  Odometry odo;
  odo.valid = true;
  odo.wheel_speed_mps = 20;  // 2x
  const Input u(10, 0);
  for (int k = 0; k < 20; ++k) mon.update(State(static_cast<Scalar>(k), 0, 0), odo, 0, u, static_cast<Scalar>(0.1));
  EXPECT_EQ(mon.faults(), of::kWheelSpeed);
  mon.reset();
  EXPECT_EQ(mon.faults(), of::kNone);
  // Non-finite fixes, invalid odometry, a non-finite command and a zero period change nothing.
  const Scalar nan = std::numeric_limits<Scalar>::quiet_NaN();
  Odometry bad = odo;
  bad.valid = false;
  for (int k = 0; k < 20; ++k) {
    mon.update(State(nan, 0, 0), odo, 0, u, static_cast<Scalar>(0.1));
    mon.update(State(static_cast<Scalar>(k), 0, 0), bad, nan, Input(nan, 0), static_cast<Scalar>(0.1));
    mon.update(State(static_cast<Scalar>(k), 0, 0), odo, 0, u, 0);
  }
  EXPECT_EQ(mon.faults(), of::kNone);
}

}  // namespace
}  // namespace lmpc
