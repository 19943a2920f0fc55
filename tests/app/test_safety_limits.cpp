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

}  // namespace
}  // namespace lmpc::app
