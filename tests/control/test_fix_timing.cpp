// A fix moved to the step's instant (propagatePose) against an independent integration and a
// closed-form circle, and the robust supervisor's steps between fixes (FixInput::NoNewFix).
#include <gtest/gtest.h>

#include <cmath>

#include "control/drift_supervisor.hpp"
#include "control/fix_propagation.hpp"

namespace lmpc {
namespace {

// The antenna's own motion, integrated by RK4 in small steps: d/dt p = v e(phi) + a r e_perp(phi),
// d/dt phi = r (a rigid body whose rear axle moves at v along its heading).
State integratePoint(State p, Scalar a_m, Scalar v, Scalar r, Scalar t_s, int n) {
  const Scalar h = t_s / n;
  auto f = [&](const State& s) {
    return State(v * std::cos(s(kPhi)) - a_m * r * std::sin(s(kPhi)), v * std::sin(s(kPhi)) + a_m * r * std::cos(s(kPhi)),
                 r);
  };
  for (int i = 0; i < n; ++i) {
    const State k1 = f(p), k2 = f(p + h / 2 * k1), k3 = f(p + h / 2 * k2), k4 = f(p + h * k3);
    p += h / 6 * (k1 + 2 * k2 + 2 * k3 + k4);
  }
  return p;
}

// Single precision: positions near 10 m carry 1e-6 m of rounding per operation, and the
// reference integration's 200 steps accumulate it (up to ~1e-4 m).
double tol(double dbl, double flt) { return sizeof(Scalar) == sizeof(double) ? dbl : flt; }

TEST(FixPropagation, MatchesAnIndependentIntegrationOnArcsAndStraights) {
  const Scalar a_m = static_cast<Scalar>(1.585);
  const State p0(10, -3, static_cast<Scalar>(0.7));
  for (Scalar r : {Scalar(0), Scalar(0.3), Scalar(-0.8), Scalar(1e-5)}) {
    for (Scalar age : {Scalar(0.001), Scalar(0.05), Scalar(0.15)}) {
      const State got = propagatePose(p0, a_m, 14, r, age);
      const State want = integratePoint(p0, a_m, 14, r, age, 200);
      EXPECT_NEAR(got(kX), want(kX), tol(1e-9, 3e-4)) << r << " " << age;
      EXPECT_NEAR(got(kY), want(kY), tol(1e-9, 3e-4)) << r << " " << age;
      EXPECT_NEAR(got(kPhi), want(kPhi), tol(1e-12, 1e-5)) << r << " " << age;
    }
  }
}

TEST(FixPropagation, AQuarterTurnLandsWhereTheCircleSays) {
  // Rear axle on a circle of radius R = v / r about (0, R): after a quarter turn it is at (R, R)
  // heading +y; the antenna a ahead of it at (R, R + a).
  const Scalar v = 10, r = static_cast<Scalar>(0.25), R = v / r, a_m = 2;
  const Scalar t = static_cast<Scalar>(M_PI / 2) / r;
  const State got = propagatePose(State(a_m, 0, 0), a_m, v, r, t);
  EXPECT_NEAR(got(kX), R, tol(1e-9, 1e-4));
  EXPECT_NEAR(got(kY), R + a_m, tol(1e-9, 1e-4));
  EXPECT_NEAR(got(kPhi), M_PI / 2, tol(1e-12, 1e-6));
}

TEST(FixPropagation, NoMoveBelowTheStampResolutionOrOnBadInputs) {
  const State p0(1, 2, 3);
  const Scalar nan = std::numeric_limits<Scalar>::quiet_NaN();
  for (Scalar age : {Scalar(0), Scalar(-0.1), kMinPropagationAge_s / 2, nan}) {
    EXPECT_EQ(propagatePose(p0, 1, 10, 0, age), p0) << age;
  }
  EXPECT_EQ(propagatePose(p0, 1, nan, 0, static_cast<Scalar>(0.05)), p0);
  EXPECT_EQ(propagatePose(p0, 1, 10, nan, static_cast<Scalar>(0.05)), p0);
  EXPECT_NE(propagatePose(p0, 1, 10, 0, kMinPropagationAge_s), p0);
}

// ---- steps between fixes -------------------------------------------------------------------

const KinematicBicycle kCar{static_cast<Scalar>(2.6)};
constexpr Scalar kFastT = static_cast<Scalar>(0.02);  // 50 Hz loop
constexpr int kStepsPerFix = 5;                       // 10 Hz GNSS

struct CircleTruth {
  Scalar v = 10, r = static_cast<Scalar>(0.2);  // R = 50 m
  State at(int k) const {  // rear axle at step k, exact arc from the origin heading +x
    const Scalar t = k * kFastT, R = v / r;
    return State(R * std::sin(r * t), R * (1 - std::cos(r * t)), wrapAngle(r * t));
  }
  Odometry odo() const {
    Odometry o;
    o.wheel_speed_mps = v;
    o.yaw_rate_rps = r;
    o.valid = true;
    return o;
  }
  Input u() const { return Input(v, std::atan(kCar.wheelbase_m * r / v)); }
};

struct BetweenRun {
  int drifted_steps = 0, no_new_fix_steps = 0, rejected_fixes = 0;
  Scalar max_dr_time_s = 0, max_err_m = 0;
  bool safe_stop = false;
};

// The truth has no sideslip: the slip model's prior (about 13 cm over 1 s of dead reckoning at
// 2 m/s^2 here) is switched off, so the errors below are those of the steps between fixes alone.
SupervisorParams noSlipParams() {
  SupervisorParams p;
  p.slip_model = false;
  return p;
}

// 10 s on the circle at 50 Hz, a fix every fifth step (jump_m added to x from 4 s to 5 s); the
// steps between pass FixInput::NoNewFix when between is true, else a NaN fix (today's rule).
BetweenRun runBetween(bool between, Scalar jump_m = 0) {
  const CircleTruth c;
  DriftSupervisor sup(kCar, noSlipParams());
  State est = c.at(0);
  BetweenRun out;
  const Scalar nan = std::numeric_limits<Scalar>::quiet_NaN();
  for (int k = 1; k <= 500; ++k) {
    const bool fix_due = k % kStepsPerFix == 0;
    State meas = fix_due ? c.at(k) : State::Constant(nan);
    const bool jumped = fix_due && k >= 200 && k < 250;
    if (jumped) meas(kX) += jump_m;
    const FixInput fi = !fix_due && between ? FixInput::NoNewFix : FixInput::Measured;
    const SupervisorVerdict v = sup.update(meas, est, c.u(), c.odo(), kFastT, fi);
    est = v.estimate;
    out.drifted_steps += v.drifted ? 1 : 0;
    out.no_new_fix_steps += v.no_new_fix ? 1 : 0;
    out.rejected_fixes += fix_due && v.drifted ? 1 : 0;
    out.max_dr_time_s = std::fmax(out.max_dr_time_s, v.dead_reckon_time_s);
    out.safe_stop = out.safe_stop || v.safe_stop_requested;
    if (!jumped) {
      const State t = c.at(k);
      out.max_err_m = std::fmax(out.max_err_m, std::hypot(est(kX) - t(kX), est(kY) - t(kY)));
    }
  }
  return out;
}

TEST(SupervisorBetweenFixes, TenHertzFixesAtAFiftyHertzLoopAreNotDrift) {
  // Given 10 Hz fixes at a 50 Hz loop, When the steps between are NoNewFix
  const BetweenRun b = runBetween(true);
  // Then no step is drifted, no dead-reckoning time runs, the estimate follows the truth
  EXPECT_EQ(b.drifted_steps, 0);
  EXPECT_EQ(b.no_new_fix_steps, 400);
  EXPECT_EQ(b.max_dr_time_s, 0);
  EXPECT_FALSE(b.safe_stop);
  EXPECT_LT(b.max_err_m, 0.001);  // exact odometry on an exact arc: the prediction's own error
  // And the same fixes with NaN between (a missing fix each step, the rule before) are drift
  const BetweenRun nan_between = runBetween(false);
  EXPECT_EQ(nan_between.drifted_steps, 400);
  EXPECT_GT(nan_between.max_dr_time_s, 0.07);
}

TEST(SupervisorBetweenFixes, AJumpInTheFixesIsStillRejectedAcrossTheGaps) {
  // Given a 10 m jump of the fixes for 1 s between the NoNewFix steps
  const BetweenRun b = runBetween(true, 10);
  // Then every jumped fix is rejected (the widened gates stay far below 10 m), dead reckoning
  // runs over the jump only, and the returning fixes are taken again
  EXPECT_EQ(b.rejected_fixes, 10);
  EXPECT_GT(b.max_dr_time_s, 0.9);
  EXPECT_LT(b.max_dr_time_s, 1.2);
  EXPECT_FALSE(b.safe_stop);
  EXPECT_LT(b.max_err_m, 0.001);
}

TEST(SupervisorBetweenFixes, DeadReckoningAfterStepsBetweenFixesCountsFromTheLastFix) {
  const CircleTruth c;
  DriftSupervisor sup(kCar, noSlipParams());
  State est = c.at(0);
  const Scalar nan = std::numeric_limits<Scalar>::quiet_NaN();
  // Given a fix, then four steps between fixes: no budget
  SupervisorVerdict v = sup.update(c.at(1), est, c.u(), c.odo(), kFastT);
  est = v.estimate;
  for (int k = 2; k <= 5; ++k) {
    v = sup.update(State::Constant(nan), est, c.u(), c.odo(), kFastT, FixInput::NoNewFix);
    est = v.estimate;
    EXPECT_FALSE(v.drifted);
    EXPECT_EQ(v.dead_reckon_time_s, 0);
  }
  // When the fix due then is missing, Then dead reckoning counts from the last fix (5 steps)
  v = sup.update(State::Constant(nan), est, c.u(), c.odo(), kFastT);
  EXPECT_TRUE(v.drifted);
  EXPECT_NEAR(v.dead_reckon_time_s, 5 * kFastT, 1e-5);
  EXPECT_NEAR(v.dead_reckon_distance_m, 5 * kFastT * c.v, 1e-4);
}

TEST(SupervisorBetweenFixes, WhileDeadReckoningNoNewFixSpendsTheBudgetAsBefore) {
  const CircleTruth c;
  DriftSupervisor sup(kCar, noSlipParams());
  State est = c.at(0);
  const Scalar nan = std::numeric_limits<Scalar>::quiet_NaN();
  // Given dead reckoning after a missing fix
  SupervisorVerdict v = sup.update(State::Constant(nan), est, c.u(), c.odo(), kFastT);
  ASSERT_TRUE(v.drifted);
  est = v.estimate;
  // When the next steps say NoNewFix, Then they are dead reckoning: drifted, the time runs
  for (int k = 2; k <= 5; ++k) {
    v = sup.update(State::Constant(nan), est, c.u(), c.odo(), kFastT, FixInput::NoNewFix);
    est = v.estimate;
    EXPECT_TRUE(v.drifted);
    EXPECT_FALSE(v.no_new_fix);
    EXPECT_NEAR(v.dead_reckon_time_s, k * kFastT, 1e-5);
  }
}

TEST(SupervisorBetweenFixes, DeadReckoningAtAFiftyHertzLoopEndsWithTheReturningFixes) {
  // Given 10 Hz fixes at a 50 Hz loop, none from 4 s to 5 s (the fixes due there missing), and the
  // wheel speed 6 % high meanwhile: the dead-reckoned pose ends about 0.6 m ahead, outside the
  // un-widened gate, so the returning fixes need reacquire_count consistent ones in a row.
  const CircleTruth c;
  DriftSupervisor sup(kCar, noSlipParams());
  State est = c.at(0);
  const Scalar nan = std::numeric_limits<Scalar>::quiet_NaN();
  Scalar max_dr_s = 0, last_err_m = 0;
  bool safe_stop = false, reacquiring_seen = false;
  int back_at = -1;
  for (int k = 1; k <= 500; ++k) {
    const bool fix_due = k % kStepsPerFix == 0, outage = k >= 200 && k < 250;
    const State meas = fix_due && !outage ? c.at(k) : State::Constant(nan);
    Odometry odo = c.odo();
    if (outage) odo.wheel_speed_mps *= static_cast<Scalar>(1.06);
    const SupervisorVerdict v = sup.update(meas, est, c.u(), odo, kFastT, fix_due ? FixInput::Measured : FixInput::NoNewFix);
    est = v.estimate;
    max_dr_s = std::fmax(max_dr_s, v.dead_reckon_time_s);
    safe_stop = safe_stop || v.safe_stop_requested;
    reacquiring_seen = reacquiring_seen || v.reacquire_progress > 1;
    if (k >= 250 && back_at < 0 && !v.drifted) back_at = k;
    const State t = c.at(k);
    last_err_m = std::hypot(est(kX) - t(kX), est(kY) - t(kY));
  }
  // Then the chain of consistent fixes builds across the steps between them, dead reckoning ends
  // within a few fixes of the return, long before its budget, and the estimate is the truth again.
  // (Counting each step between as an inconsistent fix, the chain never passed 1 and the
  // budget, 3 s, ended in a safe stop.)
  EXPECT_TRUE(reacquiring_seen);
  EXPECT_FALSE(safe_stop);
  ASSERT_GE(back_at, 250);
  EXPECT_LE(back_at, 250 + (SupervisorParams{}.reacquire_count + 1) * kStepsPerFix);
  EXPECT_LT(max_dr_s, 1.5);
  EXPECT_LT(last_err_m, 0.001);
}

}  // namespace
}  // namespace lmpc
