// Sideslip identification: recovers a known slip gain from synthetic fixes, stays at zero
// without excitation or trust, and ignores non-finite data.
#include <gtest/gtest.h>

#include <random>

#include "control/model_adaptation.hpp"

#include <cmath>
#include <limits>
#include <random>
#include <vector>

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

namespace {
// Box-Muller on a fixed generator: the same draws on every standard library.
struct Noise {
  std::mt19937_64 rng{11};
  Scalar operator()(Scalar sigma) {
    const double u1 = (static_cast<double>(rng() >> 11) + 1) / 9007199254740992.0;
    const double u2 = static_cast<double>(rng() >> 11) / 9007199254740992.0;
    return static_cast<Scalar>(sigma * std::sqrt(-2 * std::log(u1)) * std::cos(2 * 3.14159265358979 * u2));
  }
};

// A car whose wheels point offset_rad off its angle sensor, understeering with k_us, driving a
// sequence of straights and left and right arcs at changing speed, in steady state each sample:
// sensor angle = atan((L + k_us v^2) r / v) - offset. Yaw-rate noise sigma_r (a MEMS gyro:
// 0.2 deg/s), angle noise sigma_d. Returns the estimate after each 0.1 s sample.
std::vector<Scalar> driveWithOffset(ModelAdaptation& a, Scalar offset_rad, Scalar k_us, int steps, Scalar sigma_r,
                                    Scalar sigma_d, bool straight_only = false, bool observe = false) {
  Noise n;
  std::vector<Scalar> est;
  const Scalar l = Scalar(2.6), t = Scalar(0.1);
  for (int i = 0; i < steps; ++i) {
    const Scalar time = t * i;
    const Scalar v = Scalar(11) + 3 * std::sin(Scalar(0.05) * time);  // 8-14 m/s
    // Curvature: straights, then arcs of R 60 m either way (a_y up to 3.3 m/s^2).
    const int phase = static_cast<int>(time / 4) % 4;
    const Scalar kappa = straight_only ? Scalar(0) : (phase == 1 ? Scalar(1) / 60 : phase == 3 ? Scalar(-1) / 60 : 0);
    const Scalar r = v * kappa;
    const Scalar steer = std::atan((l + k_us * v * v) * kappa) - offset_rad;
    if (observe) a.observe(v, r + n(sigma_r), steer + n(sigma_d), t);  // not engaged: odometry only
    else a.update(State(0, 0, 0), false, v, r + n(sigma_r), steer + n(sigma_d), t);
    est.push_back(a.correction().steer_offset_rad);
  }
  return est;
}

// First sample index from which |est - truth| < tol to the end (steps if never).
int settledFrom(const std::vector<Scalar>& est, Scalar truth, Scalar tol) {
  int from = static_cast<int>(est.size());
  for (int i = static_cast<int>(est.size()) - 1; i >= 0 && std::abs(est[i] - truth) < tol; --i) from = i;
  return from;
}
}  // namespace

TEST(ModelAdaptation, IdentifiesTheSteeringOffsetWithUndersteerFromNoisySamples) {
  for (Scalar offset : {Scalar(0.02), Scalar(-0.02), Scalar(0.045)}) {
    ModelAdaptation a(2.6);
    const std::vector<Scalar> est = driveWithOffset(a, offset, Scalar(0.0035), 600, Scalar(0.0035), Scalar(0.0005));
    EXPECT_LT(settledFrom(est, offset, Scalar(0.002)), 100) << offset;  // within 10 s, and it stays
    EXPECT_NEAR(est.back(), offset, 0.0005) << offset;
    EXPECT_FALSE(a.correction().steer_offset_at_bound);
    // The understeer is identified of the wheels' angle, as without an offset.
    EXPECT_NEAR(a.correction().understeer_s2pm, 0.0035, 0.0035 * 0.15) << offset;
  }
}

TEST(ModelAdaptation, SteeringOffsetIsObservableOnAStraightAlone) {
  ModelAdaptation a(2.6);
  const std::vector<Scalar> est = driveWithOffset(a, Scalar(-0.02), Scalar(0.0035), 100, Scalar(0.0035), 0, true);
  EXPECT_LT(settledFrom(est, Scalar(-0.02), Scalar(0.002)), 20);  // within 2 s
  EXPECT_EQ(a.correction().understeer_s2pm, 0);  // a straight says nothing of understeer
}

TEST(ModelAdaptation, SteeringOffsetStaysAtZeroWithoutOffset) {
  ModelAdaptation a(2.6);
  const std::vector<Scalar> est = driveWithOffset(a, 0, Scalar(0.0035), 600, Scalar(0.0035), Scalar(0.0005));
  Scalar worst = 0;
  for (size_t i = 10; i < est.size(); ++i) worst = std::max(worst, std::abs(est[i]));
  EXPECT_LT(worst, 0.001);
  EXPECT_EQ(a.counters().steer_offset_bounded_steps, 0u);
}

TEST(ModelAdaptation, SteeringOffsetOffChangesNothingOfTheUndersteer) {
  AdaptationParams no_offset;
  no_offset.steer_offset = false;
  ModelAdaptation off(2.6, no_offset);
  driveWithOffset(off, Scalar(0.02), Scalar(0.0035), 300, 0, 0);
  EXPECT_EQ(off.correction().steer_offset_rad, 0);
  // Without the offset the understeer regression is the plain one: on the circle as before.
  ModelAdaptation plain(2.6, no_offset);
  driveCircle(plain, 0, Scalar(13.9), 40, 300, true, Scalar(0.0035));
  EXPECT_NEAR(plain.correction().understeer_s2pm, 0.0035, 0.0035 * 0.1);
}

TEST(ModelAdaptation, SteeringOffsetIsBoundedAndCountedOnJunk) {
  // A yaw-rate sensor stuck at 0 on an arc: the angle seems to turn nothing, o runs to its bound.
  ModelAdaptation stuck(2.6);
  for (int i = 0; i < 200; ++i) stuck.update(State(0, 0, 0), false, 12, 0, Scalar(0.08), Scalar(0.1));
  EXPECT_NEAR(std::abs(stuck.correction().steer_offset_rad), AdaptationParams{}.steer_offset_max_rad, 1e-6);
  EXPECT_TRUE(stuck.correction().steer_offset_at_bound);
  EXPECT_GT(stuck.counters().steer_offset_bounded_steps, 0u);
  // Random junk: within the bounds, finite.
  ModelAdaptation junk(2.6);
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> uni(-1, 1);
  for (int i = 0; i < 2000; ++i) {
    junk.update(State(0, 0, 0), false, Scalar(15 + 15 * uni(rng)), Scalar(uni(rng)), Scalar(0.4 * uni(rng)),
                Scalar(0.1));
    ASSERT_TRUE(std::isfinite(junk.correction().steer_offset_rad));
    ASSERT_LE(std::abs(junk.correction().steer_offset_rad), AdaptationParams{}.steer_offset_max_rad + 1e-6);
    ASSERT_GE(junk.correction().understeer_s2pm, 0);
    ASSERT_LE(junk.correction().understeer_s2pm, AdaptationParams{}.understeer_max_s2pm + 1e-9);
  }
  // A non-finite or implausible angle is no sample: counted, the estimate kept.
  ModelAdaptation a(2.6);
  driveWithOffset(a, Scalar(0.02), 0, 50, 0, 0, true);
  const Scalar before = a.correction().steer_offset_rad;
  const unsigned long rejected = a.counters().steer_samples_rejected;
  a.update(State(0, 0, 0), false, 12, 0, std::numeric_limits<Scalar>::quiet_NaN(), Scalar(0.1));
  a.update(State(0, 0, 0), false, 12, 0, Scalar(0.9), Scalar(0.1));
  EXPECT_EQ(a.counters().steer_samples_rejected, rejected + 2);
  EXPECT_EQ(a.correction().steer_offset_rad, before);
  // Below the minimum speed: no sample, no count.
  a.update(State(0, 0, 0), false, 1, 0, Scalar(0.3), Scalar(0.1));
  EXPECT_EQ(a.counters().steer_samples_rejected, rejected + 2);
  EXPECT_EQ(a.correction().steer_offset_rad, before);
}

// ---- the offset while not engaged, across engagements, stored across power cycles -----------

TEST(ModelAdaptation, SteeringOffsetIsIdentifiedWhileNotEngaged) {
  // The driver drives (observe(): odometry only, no fix, no command): straights and arcs both
  // ways, both signs, with the gyro's and the angle sensor's noise; and a straight alone.
  for (Scalar offset : {Scalar(0.02), Scalar(-0.02)}) {
    ModelAdaptation a(2.6);
    EXPECT_FALSE(a.correction().steer_offset_identified);
    const std::vector<Scalar> est =
        driveWithOffset(a, offset, Scalar(0.0035), 600, Scalar(0.0035), Scalar(0.0005), false, true);
    EXPECT_LT(settledFrom(est, offset, Scalar(0.002)), 100) << offset;
    EXPECT_NEAR(est.back(), offset, 0.0005) << offset;
    EXPECT_TRUE(a.correction().steer_offset_identified);
    ModelAdaptation straight(2.6);
    const std::vector<Scalar> s2 = driveWithOffset(straight, offset, 0, 40, Scalar(0.0035), Scalar(0.0005), true, true);
    EXPECT_LT(settledFrom(s2, offset, Scalar(0.002)), 20) << offset;  // the lead-in of a drive: 2 s
    EXPECT_TRUE(straight.correction().steer_offset_identified);
  }
}

TEST(ModelAdaptation, SteeringOffsetIsKeptAcrossEngagementsAndForgottenByReset) {
  ModelAdaptation a(2.6);
  driveWithOffset(a, Scalar(0.02), 0, 40, 0, 0, true, true);
  const Scalar o = a.correction().steer_offset_rad;
  ASSERT_NEAR(o, 0.02, 0.001);
  a.updateSpeedResponse(5, 8, Scalar(0.1));
  a.newEngagement();
  EXPECT_EQ(a.correction().steer_offset_rad, o);
  EXPECT_TRUE(a.correction().steer_offset_identified);
  // The next sample continues the same regression: no jump back towards the prior.
  a.observe(10, 0, Scalar(-0.02), Scalar(0.1));
  EXPECT_NEAR(a.correction().steer_offset_rad, o, 2e-4);
  a.reset();
  EXPECT_EQ(a.correction().steer_offset_rad, 0);
  EXPECT_FALSE(a.correction().steer_offset_identified);
}

TEST(ModelAdaptation, AStoredSteeringOffsetStartsTheIdentificationAndDoesNotDriftWithoutSamples) {
  AdaptationParams p;
  p.steer_offset_stored = true;
  p.steer_offset_stored_rad = Scalar(-0.015);
  ModelAdaptation a(2.6, p);
  // The stored value against the prior's 0.1 pseudo-samples: 20 / 20.1 of it, identified.
  EXPECT_NEAR(a.correction().steer_offset_rad, -0.015 * 20 / 20.1, 1e-6);
  EXPECT_TRUE(a.correction().steer_offset_identified);
  // Standing, crawling, or an implausible angle: no sample, the estimate stays.
  const Scalar o0 = a.correction().steer_offset_rad;
  for (int i = 0; i < 600; ++i) {
    a.observe(0, 0, Scalar(0.3), Scalar(0.1));
    a.observe(1, Scalar(0.01), Scalar(0.3), Scalar(0.1));
    a.observe(10, 0, Scalar(0.8), Scalar(0.1));
    a.observe(std::numeric_limits<Scalar>::quiet_NaN(), 0, 0, Scalar(0.1));
  }
  EXPECT_NEAR(a.correction().steer_offset_rad, o0, 1e-7);  // the same solve, in two parametrisations
  // The car was realigned since (the true offset is now +0.01): its own samples take over.
  const std::vector<Scalar> est = driveWithOffset(a, Scalar(0.01), Scalar(0.0035), 600, Scalar(0.0035), Scalar(0.0005),
                                                  false, true);
  EXPECT_NEAR(est.back(), 0.01, 0.001);
  // Without the flag the value is ignored: the prior alone.
  AdaptationParams q;
  q.steer_offset_stored_rad = Scalar(-0.015);
  EXPECT_EQ(ModelAdaptation(2.6, q).correction().steer_offset_rad, 0);
  EXPECT_FALSE(ModelAdaptation(2.6, q).correction().steer_offset_identified);
}
