// Sideslip identification: recovers a known slip gain from synthetic fixes, stays at zero
// without excitation or trust, and ignores non-finite data.
#include <gtest/gtest.h>

#include <random>

#include "control/model_adaptation.hpp"

#include <limits>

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

TEST(ModelAdaptation, IdentifiesUndersteer) {
  ModelAdaptation a(2.6);
  driveCircle(a, 0, Scalar(13.9), 40, 300, true, Scalar(0.0035));
  EXPECT_NEAR(a.correction().understeer_s2pm, 0.0035, 0.0035 * 0.1);
  EXPECT_NEAR(a.correction().wheelbaseAt(2.6, Scalar(13.9)), 2.6 + 0.0035 * 13.9 * 13.9, 0.1);
  AdaptationParams no_us;
  no_us.understeer = false;
  ModelAdaptation off(2.6, no_us);
  driveCircle(off, 0, Scalar(13.9), 40, 300, true, Scalar(0.0035));
  EXPECT_EQ(off.correction().understeer_s2pm, 0);
}

namespace {
Scalar relaxTo(Scalar x, Scalar target, Scalar tau, Scalar dt) { return target + (x - target) * std::exp(-dt / tau); }
}  // namespace

TEST(ModelAdaptation, IdentifiesTheSteeringLagOfAFirstOrderActuator) {
  for (Scalar period : {Scalar(0.1), Scalar(0.02)}) {
    for (Scalar tau : {Scalar(0.05), Scalar(0.12)}) {
      ModelAdaptation a(2.6);
      Scalar delta = 0, u_held = 0;
      for (int k = 0; k < static_cast<int>(40 / period); ++k) {
        // The loop's order: measure the angle, hand over the command held over the last period,
        // then hold the new command over the next one.
        a.updateSteering(delta, u_held, period);
        const Scalar t = period * k;
        u_held = Scalar(0.05) * std::sin(2 * kPi * Scalar(0.3) * t) + Scalar(0.03) * std::sin(2 * kPi * Scalar(0.8) * t);
        delta = relaxTo(delta, u_held, tau, period);
      }
      EXPECT_NEAR(a.correction().steer_lag_s, tau, tau * 0.05) << "T " << period << " tau " << tau;
    }
  }
}

TEST(ModelAdaptation, NoSteeringLagWhenTheAngleFollowsTheCommand) {
  ModelAdaptation a(2.6);
  Scalar prev_u = 0;
  for (int k = 0; k < 200; ++k) {
    const Scalar u = Scalar(0.05) * std::sin(Scalar(0.3) * k);
    a.updateSteering(prev_u, prev_u, Scalar(0.1));  // the angle reached last period's command
    prev_u = u;
  }
  EXPECT_EQ(a.correction().steer_lag_s, 0);
  ModelAdaptation still(2.6);  // the angle never moves: nothing to identify, no lag assumed
  for (int k = 0; k < 200; ++k) still.updateSteering(Scalar(0.02), Scalar(0.02), Scalar(0.1));
  EXPECT_EQ(still.correction().steer_lag_s, 0);
  const Scalar nan = std::numeric_limits<Scalar>::quiet_NaN();
  still.updateSteering(nan, 0, Scalar(0.1));
  still.updateSteering(0, nan, Scalar(0.1));
  still.updateSteering(0, 0, -1);
  EXPECT_TRUE(std::isfinite(still.correction().steer_lag_s));
}

// A speed loop that lags its command by tau_v, driven through speed changes at the MPC's
// acceleration bounds (0.5 up, 2 m/s^2 down) with wheel-speed noise of 0.05 m/s and long
// cruises between them: the lag is identified within 10 %; cruising on noise alone identifies none.
TEST(ModelAdaptation, IdentifiesTheSpeedLagThroughSpeedChangesWithNoise) {
  std::mt19937 rng(5);
  std::normal_distribution<double> noise(0, 0.05);
  for (Scalar period : {Scalar(0.1), Scalar(0.02)}) {
    for (Scalar tau : {Scalar(0.4), Scalar(0.8)}) {
      ModelAdaptation a(2.6);
      Scalar v = Scalar(8.33), u_held = v;
      for (int k = 0; k < static_cast<int>(120 / period); ++k) {
        a.updateSpeedResponse(v + Scalar(noise(rng)), u_held, period);
        const Scalar t = period * k;
        const Scalar phase = std::fmod(t, Scalar(40));  // 15 s cruise, 11 s up, 4 s cruise, 3 s down, cruise
        const Scalar rate = phase > 15 && phase < 26 ? Scalar(0.5) : (phase > 30 && phase < 32.75 ? Scalar(-2) : 0);
        u_held += rate * period;
        v = relaxTo(v, u_held, tau, period);
      }
      EXPECT_NEAR(a.correction().speed_lag_s, tau, tau * 0.1) << "T " << period << " tau " << tau;
    }
    ModelAdaptation cruise(2.6);
    for (int k = 0; k < static_cast<int>(600 / period); ++k)
      cruise.updateSpeedResponse(Scalar(13.9) + Scalar(noise(rng)), Scalar(13.9), period);
    EXPECT_LT(cruise.correction().speed_lag_s, 0.05) << "T " << period;
  }
  ModelAdaptation junk(2.6);
  const Scalar nan = std::numeric_limits<Scalar>::quiet_NaN();
  for (int k = 0; k < 50; ++k) junk.updateSpeedResponse(k % 2 ? Scalar(1e6) : nan, Scalar(k % 3), Scalar(0.1));
  EXPECT_TRUE(std::isfinite(junk.correction().speed_lag_s));
  EXPECT_LE(junk.correction().speed_lag_s, AdaptationParams{}.speed_lag_max_s + Scalar(1e-3));
}

TEST(ModelAdaptation, SteeringLagIsBounded) {
  AdaptationParams p;
  ModelAdaptation a(2.6, p);
  Scalar delta = 0, u_held = 0;
  for (int k = 0; k < 400; ++k) {  // an actuator ten times slower than the bound
    a.updateSteering(delta, u_held, Scalar(0.1));
    u_held = Scalar(0.05) * std::sin(Scalar(0.2) * k);
    delta = relaxTo(delta, u_held, 10 * p.steer_lag_max_s, Scalar(0.1));
  }
  EXPECT_LE(a.correction().steer_lag_s, p.steer_lag_max_s * 1.0001);
}

// The yaw rate of a car lagging first-order behind v tan(delta) / L, the angle a sum of sines.
TEST(ModelAdaptation, IdentifiesTheYawLagAgainstTheSteadyStateYawRate) {
  for (Scalar period : {Scalar(0.1), Scalar(0.02)}) {
    const Scalar tau_r = Scalar(0.08), v = Scalar(13.9), l = Scalar(2.6);
    ModelAdaptation a(l);
    Scalar r = 0, delta = 0;
    const int sub = 50;
    for (int k = 0; k < static_cast<int>(40 / period); ++k) {
      a.updateYawResponse(v, r, delta, period);
      // Integrate over the period with the angle moving linearly (the estimator's trapezoid).
      const Scalar t1 = period * (k + 1);
      const Scalar delta1 = Scalar(0.04) * std::sin(2 * kPi * Scalar(0.4) * t1) +
                            Scalar(0.02) * std::sin(2 * kPi * Scalar(1.1) * t1);
      const Scalar r_ss = v * std::tan((delta + delta1) / 2) / l;
      for (int j = 0; j < sub; ++j) r = relaxTo(r, r_ss, tau_r, period / sub);
      delta = delta1;
    }
    EXPECT_NEAR(a.correction().yaw_lag_s, tau_r, tau_r * 0.05) << "T " << period;
  }
}
