// Sideslip identification: recovers a known slip gain from synthetic fixes, stays at zero
// without excitation or trust, and ignores non-finite data.
#include <gtest/gtest.h>

#include "control/model_adaptation.hpp"

using namespace lmpc;

namespace {
// A car on a circle whose rear axle slips: course = heading + beta, beta = -k v r.
void driveCircle(ModelAdaptation& a, Scalar k_true, Scalar v, Scalar radius, int steps, bool trusted) {
  const Scalar t = Scalar(0.1), r = v / radius, beta = -k_true * v * r;
  Scalar th = 0;
  for (int i = 0; i < steps; ++i) {
    const Scalar course = th + r * t * i;  // direction of travel
    const Scalar ang = course - kPi / 2;   // position angle on the circle (centre at origin)
    const State fix(radius * std::cos(ang), radius * std::sin(ang), wrapAngle(course - beta));
    a.update(fix, trusted, v, r, t);
  }
}
}  // namespace

TEST(ModelAdaptation, IdentifiesTheSlipGainOnACircle) {
  ModelAdaptation a;
  driveCircle(a, Scalar(0.0062), Scalar(13.9), 40, 300, true);
  EXPECT_NEAR(a.correction().slip_gain_s2pm, 0.0062, 0.0062 * 0.1);
  // Rear slip at 4.8 m/s^2 of lateral acceleration: about -1.7 deg.
  EXPECT_NEAR(radToDeg(a.correction().slipAt(Scalar(13.9), Scalar(1) / 40)), -1.7, 0.2);
}

TEST(ModelAdaptation, StaysAtZeroWithoutExcitationOrTrust) {
  ModelAdaptation straight;
  driveCircle(straight, Scalar(0.0062), Scalar(13.9), 1e6, 300, true);  // a_y ~ 0
  EXPECT_EQ(straight.correction().slip_gain_s2pm, 0);
  ModelAdaptation untrusted;
  driveCircle(untrusted, Scalar(0.0062), Scalar(13.9), 40, 300, false);
  EXPECT_EQ(untrusted.correction().slip_gain_s2pm, 0);
  AdaptationParams off;
  off.enabled = false;
  ModelAdaptation disabled(off);
  driveCircle(disabled, Scalar(0.0062), Scalar(13.9), 40, 300, true);
  EXPECT_EQ(disabled.correction().slip_gain_s2pm, 0);
}

TEST(ModelAdaptation, BoundedAndFiniteUnderBadData) {
  ModelAdaptation a;
  driveCircle(a, Scalar(0.5), Scalar(13.9), 40, 300, true);  // absurd slip: clamped
  EXPECT_LE(a.correction().slip_gain_s2pm, AdaptationParams{}.slip_gain_max_s2pm);
  const Scalar nan = std::numeric_limits<Scalar>::quiet_NaN();
  a.update(State(nan, 0, 0), true, 10, Scalar(0.3), Scalar(0.1));
  a.update(State(0, 0, 0), true, nan, Scalar(0.3), Scalar(0.1));
  a.update(State(0, 0, 0), true, 10, Scalar(0.3), -1);
  EXPECT_TRUE(std::isfinite(a.correction().slip_gain_s2pm));
}
