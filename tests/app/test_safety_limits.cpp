// Safety layer: whatever the controller asks, the command is finite and inside the absolute and
// rate envelope; NaN/Inf hold the last safe value; the safe-stop ramp reaches zero and stays.
#include <gtest/gtest.h>

#include <limits>
#include <random>

#include "app/safety_limits.hpp"

namespace lmpc::app {
namespace {

constexpr Scalar kT = static_cast<Scalar>(0.1);

bool inside(const SafetyLimits& l, const Input& u, const Input& last) {
  const Scalar tol = static_cast<Scalar>(1e-12);
  return std::isfinite(u(kV)) && std::isfinite(u(kDelta)) && std::abs(u(kDelta)) <= l.steer_max_rad + tol &&
         u(kV) >= l.speed_min_mps - tol && u(kV) <= l.speed_max_mps + tol &&
         std::abs(u(kDelta) - last(kDelta)) <= l.steer_rate_max_rps * kT + tol &&
         u(kV) - last(kV) <= l.accel_max_mps2 * kT + tol && last(kV) - u(kV) <= l.decel_max_mps2 * kT + tol;
}

TEST(AppSafetyLimits, DefaultsAgreeWithTheMpcAndTheCodec) {
  EXPECT_TRUE(limitsValid(kDefaultSafetyLimits, MpcConfig{}));
  SafetyLimits wide = kDefaultSafetyLimits;
  wide.steer_max_rad = 2;  // more than SteerAngleCmd can carry
  EXPECT_FALSE(limitsValid(wide, MpcConfig{}));
  SafetyLimits ramp = kDefaultSafetyLimits;
  ramp.safe_stop_decel_mps2 = 3;  // the ramp would break the rate envelope
  EXPECT_FALSE(limitsValid(ramp, MpcConfig{}));
}

TEST(AppSafetyLimits, RandomAndNonFiniteRequestsAlwaysLeaveASafeCommand) {
  const SafetyLimits l = kDefaultSafetyLimits;
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> v(-50, 100), d(-3, 3), pick(0, 1);
  const Scalar nan = std::numeric_limits<Scalar>::quiet_NaN(), inf = std::numeric_limits<Scalar>::infinity();
  Input last(5, 0);
  int held = 0, clamped = 0;
  for (int k = 0; k < 20000; ++k) {
    Input want(static_cast<Scalar>(v(rng)), static_cast<Scalar>(d(rng)));
    const double p = pick(rng);
    if (p < 0.05) want(kV) = nan;
    else if (p < 0.10) want(kDelta) = -inf;
    else if (p < 0.3) want = last + Input(static_cast<Scalar>(0.01), static_cast<Scalar>(0.01));  // a fine one
    const LimitResult r = limitCommand(l, want, last, kT);
    ASSERT_TRUE(inside(l, r.u, last)) << k;
    if (r.non_finite) {
      ++held;
      const int bad = std::isfinite(want(kV)) ? kDelta : kV;
      EXPECT_EQ(r.u(bad), last(bad));  // held
    }
    clamped += r.clamped;
    last = r.u;
  }
  EXPECT_GT(held, 500);
  EXPECT_GT(clamped, 5000);
}

TEST(AppSafetyLimits, CommandInsideTheEnvelopePassesUnchanged) {
  const Input last(8, static_cast<Scalar>(0.1));
  const Input want(static_cast<Scalar>(8.04), static_cast<Scalar>(0.2));
  const LimitResult r = limitCommand(kDefaultSafetyLimits, want, last, kT);
  EXPECT_EQ(r.u, want);
  EXPECT_FALSE(r.clamped || r.non_finite);
}

TEST(AppSafetyLimits, SafeStopRampReachesZeroAndStays) {
  Scalar v = 10;
  int steps = 0;
  while (v > 0 && steps < 1000) {
    const Scalar next = safeStopSpeed(kDefaultSafetyLimits, v, kT);
    EXPECT_NEAR(v - next, std::min<Scalar>(v, static_cast<Scalar>(0.2)), 1e-12);
    v = next;
    ++steps;
  }
  EXPECT_EQ(steps, 50);  // 10 m/s at 2 m/s^2
  EXPECT_EQ(safeStopSpeed(kDefaultSafetyLimits, 0, kT), 0);
}

// The MPC bounds equal to the limits: the mpc_inside part of limitsValid() holds with equality.
MpcConfig mpcAt(const SafetyLimits& l) {
  MpcConfig m;
  m.steer_max_rad = l.steer_max_rad;
  m.speed_min_mps = l.speed_min_mps;
  m.speed_max_mps = l.speed_max_mps;
  m.steer_rate_max_rps = l.steer_rate_max_rps;
  m.accel_max_mps2 = l.accel_max_mps2;
  m.decel_max_mps2 = l.decel_max_mps2;
  return m;
}

bool validAlone(const SafetyLimits& l) { return limitsValid(l, mpcAt(l)); }

TEST(AppSafetyLimits, DefaultsAreTheMpcEnvelopeAndTheDocumentedValues) {
  const SafetyLimits& l = kDefaultSafetyLimits;
  const MpcConfig m;
  EXPECT_EQ(l.steer_max_rad, m.steer_max_rad);
  EXPECT_EQ(l.speed_min_mps, m.speed_min_mps);
  EXPECT_EQ(l.speed_max_mps, m.speed_max_mps);
  EXPECT_EQ(l.steer_rate_max_rps, m.steer_rate_max_rps);
  EXPECT_EQ(l.accel_max_mps2, m.accel_max_mps2);
  EXPECT_EQ(l.decel_max_mps2, productMpcConfig().decel_max_mps2);
  EXPECT_EQ(l.decel_max_mps2, 2);
  EXPECT_EQ(l.safe_stop_decel_mps2, 2);
  EXPECT_EQ(l.max_consecutive_fallbacks, 3);
  EXPECT_EQ(l.step_budget_us, 0u);
  EXPECT_EQ(l.max_step_gap_us, 0u);
  EXPECT_TRUE(limitsValid(l, productMpcConfig()));
}

// Each bound of limitsValid at its edge: the edge itself as documented, one step beyond not.
TEST(AppSafetyLimits, EveryRangeOfTheLimitsIsCheckedAtItsEdge) {
  struct Edge {
    const char* name;
    void (*set)(SafetyLimits&, double);
    double ok;
    double bad;
  };
  const Edge edges[] = {
      {"steer_max_rad > 0", [](SafetyLimits& l, double v) { l.steer_max_rad = static_cast<Scalar>(v); }, 0.5, 0},
      {"steer_max_rad <= 1", [](SafetyLimits& l, double v) { l.steer_max_rad = static_cast<Scalar>(v); }, 1, 1.001},
      {"speed_min_mps >= -20", [](SafetyLimits& l, double v) { l.speed_min_mps = static_cast<Scalar>(v); }, -20, -20.01},
      {"speed_min_mps <= 0", [](SafetyLimits& l, double v) { l.speed_min_mps = static_cast<Scalar>(v); }, 0, 0.5},
      {"speed_max_mps > 0", [](SafetyLimits& l, double v) { l.speed_max_mps = static_cast<Scalar>(v); }, 0.5, 0},
      {"speed_max_mps <= 80", [](SafetyLimits& l, double v) { l.speed_max_mps = static_cast<Scalar>(v); }, 80, 80.01},
      {"steer_rate_max_rps > 0", [](SafetyLimits& l, double v) { l.steer_rate_max_rps = static_cast<Scalar>(v); }, 0.5, 0},
      {"accel_max_mps2 > 0", [](SafetyLimits& l, double v) { l.accel_max_mps2 = static_cast<Scalar>(v); }, 0.5, 0},
      {"safe_stop_decel_mps2 > 0", [](SafetyLimits& l, double v) { l.safe_stop_decel_mps2 = static_cast<Scalar>(v); }, 0.5, 0},
      {"safe_stop_decel_mps2 <= decel_max_mps2", [](SafetyLimits& l, double v) { l.safe_stop_decel_mps2 = static_cast<Scalar>(v); }, 2, 2.01},
      {"max_consecutive_fallbacks >= 1", [](SafetyLimits& l, double v) { l.max_consecutive_fallbacks = static_cast<int>(v); }, 1, 0},
  };
  for (const Edge& e : edges) {
    SafetyLimits ok = kDefaultSafetyLimits, bad = kDefaultSafetyLimits;
    e.set(ok, e.ok);
    e.set(bad, e.bad);
    EXPECT_TRUE(validAlone(ok)) << e.name << " = " << e.ok;
    EXPECT_FALSE(validAlone(bad)) << e.name << " = " << e.bad;
  }
}

TEST(AppSafetyLimits, TheMpcBoundsMustLieInsideTheLimits) {
  const SafetyLimits l = kDefaultSafetyLimits;
  EXPECT_TRUE(limitsValid(l, mpcAt(l)));  // equal is inside
  const auto outside = [&](void (*widen)(MpcConfig&)) {
    MpcConfig m = mpcAt(l);
    widen(m);
    return !limitsValid(l, m);
  };
  EXPECT_TRUE(outside([](MpcConfig& m) { m.steer_max_rad += static_cast<Scalar>(0.001); }));
  EXPECT_TRUE(outside([](MpcConfig& m) { m.speed_min_mps -= static_cast<Scalar>(0.01); }));
  EXPECT_TRUE(outside([](MpcConfig& m) { m.speed_max_mps += static_cast<Scalar>(0.01); }));
  EXPECT_TRUE(outside([](MpcConfig& m) { m.steer_rate_max_rps += static_cast<Scalar>(0.001); }));
  EXPECT_TRUE(outside([](MpcConfig& m) { m.accel_max_mps2 += static_cast<Scalar>(0.01); }));
  EXPECT_TRUE(outside([](MpcConfig& m) { m.decel_max_mps2 += static_cast<Scalar>(0.01); }));
}

// A clamp is reported when the command moved by more than kClampReportTol (1e-9), not at it.
TEST(AppSafetyLimits, ClampReportToleranceIsExact) {
  const Input last(0, 0);  // speed window [0, 0.05]: a request below 0 is moved to 0
  const LimitResult at = limitCommand(kDefaultSafetyLimits, Input(static_cast<Scalar>(-1e-9), 0), last, kT);
  EXPECT_EQ(at.u(kV), 0);
  EXPECT_FALSE(at.clamped);
  const LimitResult above = limitCommand(kDefaultSafetyLimits, Input(static_cast<Scalar>(-1.5e-9), 0), last, kT);
  EXPECT_EQ(above.u(kV), 0);
  EXPECT_TRUE(above.clamped);
  const LimitResult steer = limitCommand(kDefaultSafetyLimits, Input(0, static_cast<Scalar>(0.2)), last, kT);
  EXPECT_TRUE(steer.clamped);  // 0.2 rad asked, 0.113 allowed in one period
  EXPECT_NEAR(steer.u(kDelta), kDefaultSafetyLimits.steer_rate_max_rps * kT, 1e-15);
}

// A non-finite last command (never produced by the loop, guarded anyway) with a non-finite
// request: speed falls back to speed_min_mps, steering to 0.
TEST(AppSafetyLimits, NonFiniteLastAndRequestFallBackToTheSafeEnd) {
  SafetyLimits l = kDefaultSafetyLimits;
  l.speed_min_mps = -1;
  const Scalar nan = std::numeric_limits<Scalar>::quiet_NaN();
  const LimitResult r = limitCommand(l, Input(nan, nan), Input(nan, nan), kT);
  EXPECT_TRUE(r.non_finite);
  EXPECT_EQ(r.u(kV), -1);
  EXPECT_EQ(r.u(kDelta), 0);
  // A finite request against a non-finite last command: only the envelope applies.
  const LimitResult f = limitCommand(l, Input(50, -3), Input(nan, nan), kT);
  EXPECT_FALSE(f.non_finite);
  EXPECT_EQ(f.u(kV), l.speed_max_mps);
  EXPECT_EQ(f.u(kDelta), -l.steer_max_rad);
}

TEST(AppSafetyLimits, RateWindowsAreAroundTheLastCommandBothWays) {
  const SafetyLimits& l = kDefaultSafetyLimits;
  const Input last(10, 0);
  const LimitResult down = limitCommand(l, Input(0, -1), last, kT);
  EXPECT_NEAR(down.u(kV), 10 - l.decel_max_mps2 * kT, 1e-12);
  EXPECT_NEAR(down.u(kDelta), -l.steer_rate_max_rps * kT, 1e-12);
  const LimitResult up = limitCommand(l, Input(20, 1), last, kT);
  EXPECT_NEAR(up.u(kV), 10 + l.accel_max_mps2 * kT, 1e-12);
  EXPECT_NEAR(up.u(kDelta), l.steer_rate_max_rps * kT, 1e-12);
  EXPECT_TRUE(down.clamped && up.clamped);
}

TEST(AppSafetyLimits, SafeStopRampEndsBelowTheReportTolerance) {
  EXPECT_EQ(safeStopSpeed(kDefaultSafetyLimits, static_cast<Scalar>(1e-9), 0), 0);  // at it: 0
  EXPECT_EQ(safeStopSpeed(kDefaultSafetyLimits, static_cast<Scalar>(2e-9), 0), static_cast<Scalar>(2e-9));
}

}  // namespace
}  // namespace lmpc::app
