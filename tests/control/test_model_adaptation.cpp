// Sideslip identification: recovers a known slip gain from synthetic fixes, stays at zero
// without excitation or trust, and ignores non-finite data.
#include <gtest/gtest.h>

#include "control/model_adaptation.hpp"

using namespace lmpc;

namespace {
// A car on a circle whose rear axle slips: course = heading + beta, beta = -k v r.
// The road-wheel angle is that of a car understeering with gain k_us: tan(delta) = (L + k_us v^2)/R.
void driveCircle(ModelAdaptation& a, Scalar k_true, Scalar v, Scalar radius, int steps, bool trusted,
                 Scalar k_us = 0) {
  const Scalar t = Scalar(0.1), r = v / radius, beta = -k_true * v * r;
  const Scalar steer = std::atan((Scalar(2.6) + k_us * v * v) / radius);
  Scalar th = 0;
  for (int i = 0; i < steps; ++i) {
    const Scalar course = th + r * t * i;  // direction of travel
    const Scalar ang = course - kPi / 2;   // position angle on the circle (centre at origin)
    const State fix(radius * std::cos(ang), radius * std::sin(ang), wrapAngle(course - beta));
    a.update(fix, trusted, v, r, steer, t);
  }
}
}  // namespace

TEST(ModelAdaptation, IdentifiesTheSlipGainOnACircle) {
  ModelAdaptation a(2.6);
  driveCircle(a, Scalar(0.0062), Scalar(13.9), 40, 300, true);
  EXPECT_NEAR(a.correction().slip_gain_s2pm, 0.0062, 0.0062 * 0.1);
  // Rear slip at 4.8 m/s^2 of lateral acceleration: about -1.7 deg.
  EXPECT_NEAR(radToDeg(a.correction().slipAt(Scalar(13.9), Scalar(1) / 40)), -1.7, 0.2);
}

TEST(ModelAdaptation, StaysAtZeroWithoutExcitationOrTrust) {
  ModelAdaptation straight(2.6);
  driveCircle(straight, Scalar(0.0062), Scalar(13.9), 1e6, 300, true);  // a_y ~ 0
  EXPECT_EQ(straight.correction().slip_gain_s2pm, 0);
  ModelAdaptation untrusted(2.6);
  driveCircle(untrusted, Scalar(0.0062), Scalar(13.9), 40, 300, false);
  EXPECT_EQ(untrusted.correction().slip_gain_s2pm, 0);
  AdaptationParams off;
  off.enabled = false;
  ModelAdaptation disabled(2.6, off);
  driveCircle(disabled, Scalar(0.0062), Scalar(13.9), 40, 300, true);
  EXPECT_EQ(disabled.correction().slip_gain_s2pm, 0);
}

TEST(ModelAdaptation, BoundedAndFiniteUnderBadData) {
  ModelAdaptation a(2.6);
  driveCircle(a, Scalar(0.5), Scalar(13.9), 40, 300, true);  // absurd slip: clamped
  EXPECT_LE(a.correction().slip_gain_s2pm, AdaptationParams{}.slip_gain_max_s2pm);
  const Scalar nan = std::numeric_limits<Scalar>::quiet_NaN();
  a.update(State(nan, 0, 0), true, 10, Scalar(0.3), 0, Scalar(0.1));
  a.update(State(0, 0, 0), true, nan, Scalar(0.3), 0, Scalar(0.1));
  a.update(State(0, 0, 0), true, 10, Scalar(0.3), nan, Scalar(0.1));
  a.update(State(0, 0, 0), true, 10, Scalar(0.3), 0, -1);
  EXPECT_TRUE(std::isfinite(a.correction().slip_gain_s2pm));
}

TEST(ModelAdaptation, IdentifiesUndersteerWhenEnabled) {
  AdaptationParams p;
  p.understeer = true;
  ModelAdaptation a(2.6, p);
  driveCircle(a, 0, Scalar(13.9), 40, 300, true, Scalar(0.0035));
  EXPECT_NEAR(a.correction().understeer_s2pm, 0.0035, 0.0035 * 0.1);
  EXPECT_NEAR(a.correction().wheelbaseAt(2.6, Scalar(13.9)), 2.6 + 0.0035 * 13.9 * 13.9, 0.1);
  ModelAdaptation off(2.6);  // default: not identified
  driveCircle(off, 0, Scalar(13.9), 40, 300, true, Scalar(0.0035));
  EXPECT_EQ(off.correction().understeer_s2pm, 0);
}
