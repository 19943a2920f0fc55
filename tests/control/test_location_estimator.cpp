// Location estimator: RK4 against the exact arc, 4th-order convergence, and the linearized
// form (eq. 22) against the nonlinear model by finite differences.
#include <gtest/gtest.h>

#include <cmath>
#include <type_traits>

#include "control/location_estimator.hpp"

namespace lmpc {
namespace {

constexpr bool kDouble = std::is_same<Scalar, double>::value;
const KinematicBicycle kCar{static_cast<Scalar>(2.6)};
constexpr Scalar kT2 = static_cast<Scalar>(0.1);

// Exact solution of eq. 3 for constant v and delta (a circular arc of the rear axle).
State exactArc(const State& x0, Scalar v, Scalar w, Scalar t) {
  State x;
  x(kX) = x0(kX) + v / w * (std::sin(x0(kPhi) + w * t) - std::sin(x0(kPhi)));
  x(kY) = x0(kY) - v / w * (std::cos(x0(kPhi) + w * t) - std::cos(x0(kPhi)));
  x(kPhi) = wrapAngle(x0(kPhi) + w * t);
  return x;
}

Scalar poseError(const State& a, const State& b) {
  const Scalar ex = a(kX) - b(kX), ey = a(kY) - b(kY);
  return std::sqrt(ex * ex + ey * ey) + std::fabs(wrapAngle(a(kPhi) - b(kPhi)));
}

template <typename StepFn>
Scalar integrateError(StepFn step, const State& x0, Scalar v, Scalar w, Scalar horizon_s, int n) {
  State x = x0;
  const Scalar h = horizon_s / static_cast<Scalar>(n);
  for (int i = 0; i < n; ++i) x = step(x, h);
  return poseError(x, exactArc(x0, v, w, horizon_s));
}

TEST(LocationEstimator, NonlinearRk4MatchesExactArcWithFourthOrderConvergence) {
  const LocationEstimator est(kCar);
  const State x0(1, 2, static_cast<Scalar>(0.3));
  const Input u(static_cast<Scalar>(13.9), static_cast<Scalar>(0.25));
  const Scalar w = kCar.yawRate(u);
  auto step = [&](const State& x, Scalar h) { return est.predictNonlinear(x, u, h); };
  // One 0.1 s control period: far below the supervisor's centimetre scale.
  EXPECT_LT(integrateError(step, x0, u(kV), w, static_cast<Scalar>(0.1), 1), 1e-5);
  if (!kDouble) GTEST_SKIP() << "convergence order needs double precision";
  const Scalar e1 = integrateError(step, x0, u(kV), w, 4, 10);
  const Scalar e2 = integrateError(step, x0, u(kV), w, 4, 20);
  const Scalar e3 = integrateError(step, x0, u(kV), w, 4, 40);
  EXPECT_NEAR(std::log2(e1 / e2), 4.0, 0.3);
  EXPECT_NEAR(std::log2(e2 / e3), 4.0, 0.3);
}

TEST(LocationEstimator, OdometryRk4MatchesExactArcWithFourthOrderConvergence) {
  const LocationEstimator est(kCar);
  const State x0(-5, 3, static_cast<Scalar>(3.0));  // crosses +-pi during the run
  Odometry odo;
  odo.wheel_speed_mps = static_cast<Scalar>(11.1);
  odo.yaw_rate_rps = static_cast<Scalar>(0.4);
  odo.valid = true;
  auto step = [&](const State& x, Scalar h) { return est.predictOdometry(x, odo, h); };
  EXPECT_LT(integrateError(step, x0, odo.wheel_speed_mps, odo.yaw_rate_rps, static_cast<Scalar>(0.1), 1),
            1e-5);
  const State one = est.predictOdometry(x0, odo, static_cast<Scalar>(0.5));
  EXPECT_GT(one(kPhi), -kPi);
  EXPECT_LE(one(kPhi), kPi);
  if (!kDouble) GTEST_SKIP() << "convergence order needs double precision";
  const Scalar e1 = integrateError(step, x0, odo.wheel_speed_mps, odo.yaw_rate_rps, 4, 10);
  const Scalar e2 = integrateError(step, x0, odo.wheel_speed_mps, odo.yaw_rate_rps, 4, 20);
  EXPECT_NEAR(std::log2(e1 / e2), 4.0, 0.3);
}

TEST(LocationEstimator, TwoSampleOdometryWithSlipMatchesExactArcAndLinearYawRate) {
  const LocationEstimator est(kCar);
  const State x0(1, 2, static_cast<Scalar>(0.3));
  const Scalar v = 12, w = static_cast<Scalar>(0.4), beta = static_cast<Scalar>(-0.05), t = kT2;
  Odometry o;
  o.wheel_speed_mps = v;
  o.yaw_rate_rps = w;
  o.valid = true;
  // Constant v, r, beta: an arc of the course phi + beta at the ground speed v / cos(beta).
  const Scalar vg = v / std::cos(beta);
  State exact;
  exact(kX) = x0(kX) + vg / w * (std::sin(x0(kPhi) + beta + w * t) - std::sin(x0(kPhi) + beta));
  exact(kY) = x0(kY) - vg / w * (std::cos(x0(kPhi) + beta + w * t) - std::cos(x0(kPhi) + beta));
  exact(kPhi) = x0(kPhi) + w * t;
  EXPECT_LT(poseError(est.predictOdometry(x0, o, o, beta, beta, t), exact), kDouble ? 1e-7 : 1e-4);
  // Without slip and with equal samples it is the one-sample model.
  EXPECT_LT(poseError(est.predictOdometry(x0, o, o, 0, 0, t), est.predictOdometry(x0, o, t)),
            kDouble ? 1e-12 : 1e-5);
  // Yaw rate linear over the period: the heading change is its mean times T, exactly.
  Odometry o1 = o;
  o1.yaw_rate_rps = static_cast<Scalar>(-0.3);
  const State p = est.predictOdometry(x0, o, o1, 0, 0, t);
  EXPECT_NEAR(p(kPhi), x0(kPhi) + (w + o1.yaw_rate_rps) / 2 * t, kDouble ? 1e-12 : 1e-6);
  // Holding the end sample instead misses half the change times T (0.035 rad here).
  EXPECT_GT(std::fabs(est.predictOdometry(x0, o1, t)(kPhi) - p(kPhi)), 0.03);
}

TEST(LocationEstimator, LinearizedDerivativeEqualsModelAtReferenceAndToFirstOrder) {
  const LocationEstimator est(kCar);
  LinearizationPoint ref;
  ref.chi_r = State(10, -4, static_cast<Scalar>(0.7));
  ref.u_r = Input(12, static_cast<Scalar>(0.08));
  const State at_ref = est.linearizedDerivative(ref.chi_r, ref.u_r, ref);
  EXPECT_LT((at_ref - kCar.f(ref.chi_r, ref.u_r)).norm(), 1e-6);

  // Nonlinear minus linearized right-hand side is second order in the perturbation.
  const State dx(static_cast<Scalar>(0.3), static_cast<Scalar>(-0.2), static_cast<Scalar>(0.1));
  const Input du(static_cast<Scalar>(0.5), static_cast<Scalar>(0.02));
  auto gap = [&](Scalar e) {
    const State chi = ref.chi_r + e * dx;
    const Input u = ref.u_r + e * du;
    return (kCar.f(chi, u) - est.linearizedDerivative(chi, u, ref)).norm();
  };
  const Scalar e = kDouble ? static_cast<Scalar>(1e-2) : static_cast<Scalar>(1e-1);
  EXPECT_NEAR(gap(e) / gap(e / 2), 4.0, 0.3);

  // Central difference of the nonlinear model equals the linearized slope A dx + B du.
  const Scalar h = kDouble ? static_cast<Scalar>(1e-5) : static_cast<Scalar>(1e-2);
  const State fd = (kCar.f(ref.chi_r + h * dx, ref.u_r + h * du) -
                    kCar.f(ref.chi_r - h * dx, ref.u_r - h * du)) / (2 * h);
  const State slope = est.linearizedDerivative(ref.chi_r + dx, ref.u_r + du, ref) - at_ref;
  EXPECT_LT((fd - slope).norm(), kDouble ? 1e-7 : 1e-3);
}

TEST(LocationEstimator, LinearizedPredictionFromReferenceAgreesToThirdOrderInPeriod) {
  // Along the trajectory the linear and nonlinear models share chi_dot and chi_ddot at the
  // reference, so one step from it differs by O(T^3).
  const LocationEstimator est(kCar);
  LinearizationPoint ref;
  ref.chi_r = State(0, 0, static_cast<Scalar>(-0.4));
  ref.u_r = Input(14, static_cast<Scalar>(0.1));
  auto diff = [&](Scalar t) {
    return (est.predictLinearized(ref.chi_r, ref.u_r, ref, t) -
            est.predictNonlinear(ref.chi_r, ref.u_r, t)).norm();
  };
  EXPECT_LT(diff(static_cast<Scalar>(0.1)), 5e-3);
  if (!kDouble) GTEST_SKIP() << "order check needs double precision";
  EXPECT_NEAR(std::log2(diff(0.2) / diff(0.1)), 3.0, 0.3);
}

TEST(LocationEstimator, PredictUsesOdometryOnlyWhenUsable) {
  const LocationEstimator est(kCar);
  const State x0(0, 0, 0);
  const Input u(10, 0);  // commanded 10 m/s straight
  Odometry odo;
  odo.wheel_speed_mps = 8;
  odo.yaw_rate_rps = static_cast<Scalar>(0.1);
  odo.valid = true;
  const Scalar t = static_cast<Scalar>(0.1);
  EXPECT_LT((est.predict(x0, u, odo, t) - est.predictOdometry(x0, odo, t)).norm(), 1e-6);
  EXPECT_NEAR(est.predict(x0, u, odo, t)(kPhi), 0.01, 1e-6);
  odo.valid = false;
  EXPECT_LT((est.predict(x0, u, odo, t) - est.predictNonlinear(x0, u, t)).norm(), 1e-6);
  odo.valid = true;
  odo.yaw_rate_rps = std::nan("");
  EXPECT_FALSE(odometryUsable(odo));
  EXPECT_TRUE(est.predict(x0, u, odo, t).allFinite());
  EXPECT_NEAR(est.predict(x0, u, odo, t)(kX), 1.0, 1e-5);
}

}  // namespace
}  // namespace lmpc
