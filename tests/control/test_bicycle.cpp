// Kinematic bicycle: Jacobians against central finite differences, RK4 against the exact arc.
#include <gtest/gtest.h>

#include <limits>

#include "control/bicycle.hpp"

using namespace lmpc;

namespace {
const Scalar kTol = sizeof(Scalar) == 8 ? 1e-6 : 2e-2;
const Scalar kFdStep = sizeof(Scalar) == 8 ? 1e-6 : 1e-2;

struct Case { State chi; Input u; };
const Case kCases[] = {
    {State(0, 0, 0), Input(8.33, 0)},
    {State(3, -2, 0.7), Input(11.1, 0.2)},
    {State(-5, 4, -2.9), Input(13.9, -0.43)},
    {State(1, 1, 3.1), Input(0.5, 0.1)},
};
}  // namespace

TEST(KinematicBicycle, StateJacobianMatchesFiniteDifferences) {
  const KinematicBicycle m{2.6};
  for (const Case& c : kCases) {
    const MatA a = m.jacobianState(c.chi, c.u);
    for (int j = 0; j < kNx; ++j) {
      State dp = c.chi, dm = c.chi;
      dp(j) += kFdStep;
      dm(j) -= kFdStep;
      const State col = (m.f(dp, c.u) - m.f(dm, c.u)) / (2 * kFdStep);
      for (int i = 0; i < kNx; ++i) EXPECT_NEAR(a(i, j), col(i), kTol * (1 + std::abs(col(i))));
    }
  }
}

TEST(KinematicBicycle, InputJacobianMatchesFiniteDifferences) {
  const KinematicBicycle m{2.6};
  for (const Case& c : kCases) {
    const MatB b = m.jacobianInput(c.chi, c.u);
    for (int j = 0; j < kNu; ++j) {
      Input up = c.u, um = c.u;
      up(j) += kFdStep;
      um(j) -= kFdStep;
      const State col = (m.f(c.chi, up) - m.f(c.chi, um)) / (2 * kFdStep);
      for (int i = 0; i < kNx; ++i) EXPECT_NEAR(b(i, j), col(i), kTol * (1 + std::abs(col(i))));
    }
  }
}

TEST(KinematicBicycle, EulerDiscretizationIsIdentityPlusTA) {
  const KinematicBicycle m{2.6};
  MatA ak;
  MatB bk;
  m.discretize(kCases[1].chi, kCases[1].u, Scalar(0.1), ak, bk);
  EXPECT_TRUE(ak.isApprox(MatA::Identity() + Scalar(0.1) * m.jacobianState(kCases[1].chi, kCases[1].u)));
  EXPECT_TRUE(bk.isApprox(Scalar(0.1) * m.jacobianInput(kCases[1].chi, kCases[1].u)));
}

// Constant v and delta drive an exact circle of radius L / tan(delta).
TEST(KinematicBicycle, Rk4FollowsTheExactArcWithFourthOrderError) {
  const KinematicBicycle m{2.6};
  const Input u(10, 0.1);
  const Scalar radius = 2.6 / std::tan(Scalar(0.1));
  const Scalar duration = 2;
  auto errorWithSteps = [&](int n) {
    State chi(0, 0, 0);
    for (int k = 0; k < n; ++k) chi = m.rk4Step(chi, u, duration / n);
    const Scalar th = 10 * duration / radius;
    return std::hypot(chi(kX) - radius * std::sin(th), chi(kY) - radius * (1 - std::cos(th)));
  };
  const Scalar e1 = errorWithSteps(5), e2 = errorWithSteps(10);
  EXPECT_LT(e1, 1e-3);
  if (sizeof(Scalar) == 8) {
    EXPECT_NEAR(e1 / e2, 16, 2);  // halving the step: 2^4
  }
}

TEST(KinematicBicycle, CombinedLinearizationEqualsTheSeparateFunctions) {
  KinematicBicycle m{2.6, Scalar(0.02)};
  for (const Case& c : kCases) {
    MatA a1, a2;
    MatB b1, b2;
    State f;
    m.discretize(c.chi, c.u, Scalar(0.1), a1, b1);
    m.linearize(c.chi, c.u, Scalar(0.1), a2, b2, f);
    EXPECT_TRUE(a1.isApprox(a2));
    EXPECT_TRUE(b1.isApprox(b2));
    EXPECT_TRUE(f.isApprox(m.f(c.chi, c.u)));
  }
}

// The reference point (antenna, CG) lies point_m ahead of the rear axle along the body axis.
TEST(ReferencePoint, MovesAlongTheBodyAxisAndBack) {
  for (const Case& c : kCases) {
    const Scalar a = Scalar(1.585);
    const State p = pointFromRearAxle(c.chi, a);
    EXPECT_NEAR(std::hypot(p(kX) - c.chi(kX), p(kY) - c.chi(kY)), a, kTol);
    EXPECT_NEAR(std::atan2(p(kY) - c.chi(kY), p(kX) - c.chi(kX)), c.chi(kPhi), kTol);
    EXPECT_EQ(p(kPhi), c.chi(kPhi));
    const State back = rearAxleFromPoint(p, a);
    EXPECT_NEAR((back - c.chi).norm(), 0, kTol);
    // point_m = 0 is the identity, bit for bit (the paper's controllers)
    EXPECT_TRUE((rearAxleFromPoint(c.chi, 0).array() == c.chi.array()).all());
    EXPECT_TRUE((pointFromRearAxle(c.chi, 0).array() == c.chi.array()).all());
  }
  const Scalar nan = std::numeric_limits<Scalar>::quiet_NaN();
  EXPECT_FALSE(std::isfinite(rearAxleFromPoint(State(nan, 0, 0), 1)(kX)));
  EXPECT_FALSE(std::isfinite(rearAxleFromPoint(State(0, 0, nan), 1)(kY)));
}
