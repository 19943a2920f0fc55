// QpSolver against independent certificates: scaled KKT residuals, analytic solutions, and the
// documented meaning of x() for every status.
#include "control/qp_solver.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <limits>
#include <random>
#include <vector>

#include "../../tools/qpgen/random_qp.hpp"
#include "qp_kkt.hpp"

namespace lmpc {
namespace {

constexpr bool kSingle = sizeof(Scalar) == sizeof(float);
// Scaled KKT tolerance: well-conditioned data, and H with condition number ~1e7.
constexpr double kKktTol = kSingle ? 2e-4 : 1e-9;
constexpr double kKktTolIll = kSingle ? 5e-3 : 1e-7;

using Mpc = QpSolver<qpgen::kVars, qpgen::kRows, 200>;

// Constraints with a nonzero multiplier that do not hold with equality on the side its sign
// names. A stopped dual iterate has at most one: the constraint that was being added.
template <typename Solver, int N, int M>
int untightMultipliers(const QpProblem<N, M>& p, const Solver& s) {
  const Eigen::Matrix<Scalar, M, 1> ax = p.A * s.x();
  const double tol = kSingle ? 1e-2 : 1e-8;  // float: drift of ~cond * eps over many steps
  int count = 0;
  auto visit = [&](Scalar v, Scalar lo, Scalar hi, Scalar y) {
    if (y > 0 && std::abs(hi - v) > tol * (1 + std::abs(hi))) ++count;
    if (y < 0 && std::abs(v - lo) > tol * (1 + std::abs(lo))) ++count;
  };
  for (int i = 0; i < N; ++i) visit(s.x()(i), p.lb(i), p.ub(i), s.yBounds()(i));
  for (int i = 0; i < M; ++i) visit(ax(i), p.lbA(i), p.ubA(i), s.yRows()(i));
  return count;
}

template <int N, int M>
void expectSolvedKkt(QpStatus st, const QpProblem<N, M>& p, const Eigen::Matrix<Scalar, N, 1>& x,
                     const Eigen::Matrix<Scalar, N, 1>& yb, const Eigen::Matrix<Scalar, M, 1>& yr, double tol) {
  ASSERT_EQ(st, QpStatus::Solved);
  const test::KktResiduals r = test::kktResiduals<N, M>(p, x, yb, yr);
  EXPECT_LE(r.stationarity, tol);
  EXPECT_LE(r.primal, tol);
  EXPECT_LE(r.complementarity, tol);
}

TEST(QpSolver, GivenRandomFeasibleProblemsWhenSolvedThenKktHoldsWithManyActive) {
  std::mt19937 rng(1);
  QpSolver<12, 8, 100> small;
  QpSolver<30, 30, 200> full;
  int active_total = 0;
  for (int trial = 0; trial < 300; ++trial) {
    const auto ps = qpgen::randomFeasibleQp<12, 8>(rng, 20);
    expectSolvedKkt<12, 8>(small.solve(ps), ps, small.x(), small.yBounds(), small.yRows(), kKktTol);
    small.resetWarmStart();
    const auto pf = qpgen::randomFeasibleQp<30, 30>(rng, 50);
    expectSolvedKkt<30, 30>(full.solve(pf), pf, full.x(), full.yBounds(), full.yRows(), kKktTol);
    active_total += full.activeCount();
    full.resetWarmStart();
  }
  EXPECT_GT(active_total, 300 * 5);  // the boxes really bind
}

TEST(QpSolver, GivenDiagonalHessianAndBoxesThenSolutionIsTheClampedMinimizer) {
  // x* = clamp(-f / h, lb, ub), yBounds = -(h x* + f); the rows are slack.
  QpProblem<4, 1> p;
  p.H = Eigen::Matrix<Scalar, 4, 1>(1, 2, 4, 8).asDiagonal();
  p.f << -3, 1, -2, 0;
  p.lb << -1, -1, 0, -1;
  p.ub << 1, 1, 1, 1;
  p.A << 1, 0, 0, 0;
  p.lbA << -10;
  p.ubA << 10;
  QpSolver<4, 1, 20> s;
  ASSERT_EQ(s.solve(p), QpStatus::Solved);
  const Eigen::Matrix<Scalar, 4, 1> expected(1, -0.5, 0.5, 0);
  EXPECT_LE((s.x() - expected).cwiseAbs().maxCoeff(), 1e-6);
  EXPECT_NEAR(s.yBounds()(0), 2, 1e-5);  // upper active: positive
  EXPECT_EQ(s.yBounds()(1), 0);
  EXPECT_EQ(s.yRows()(0), 0);
  EXPECT_EQ(s.iterations(), 1);
}

TEST(QpSolver, GivenEqualityRowAndEqualBoundsThenAnalyticSolution) {
  // min 0.5|x|^2 - x0  s.t. x0 + x1 + x2 = 3 (equal row bounds), x2 = 2 (equal box bounds):
  // x2 = 2, then x0 + x1 = 1 with x0 - x1 = 1 -> x = (1, 0, 2).
  QpProblem<3, 1> p;
  p.H.setIdentity();
  p.f << -1, 0, 0;
  p.A << 1, 1, 1;
  p.lbA << 3;
  p.ubA << 3;
  p.lb << -5, -5, 2;
  p.ub << 5, 5, 2;
  QpSolver<3, 1, 20> s;
  ASSERT_EQ(s.solve(p), QpStatus::Solved);
  EXPECT_NEAR(s.x()(0), 1, 1e-5);
  EXPECT_NEAR(s.x()(1), 0, 1e-5);
  EXPECT_NEAR(s.x()(2), 2, 1e-5);
  // Stationarity: x + f + a yRow + yBounds = 0 -> yRow = 0 - x1 = 0 ... x0 - 1 + yRow = 0 -> yRow = 0.
  EXPECT_LE(test::kktResiduals(p, s).worst(), kKktTol);
}

TEST(QpSolver, GivenEqualBoundsEverywhereThenSolutionIsThePinnedPoint) {
  std::mt19937 rng(7);
  auto p = qpgen::randomFeasibleQp<10, 4>(rng, 5);
  const Eigen::Matrix<Scalar, 10, 1> pin = 0.5 * (p.lb + p.ub);
  p.lb = pin;
  p.ub = pin;
  p.lbA = p.A * pin - Eigen::Matrix<Scalar, 4, 1>::Constant(1);
  p.ubA = p.A * pin + Eigen::Matrix<Scalar, 4, 1>::Constant(1);
  QpSolver<10, 4, 50> s;
  expectSolvedKkt<10, 4>(s.solve(p), p, s.x(), s.yBounds(), s.yRows(), kKktTol);
  EXPECT_LE((s.x() - pin).cwiseAbs().maxCoeff(), 1e-5);
}

TEST(QpSolver, GivenConditionNumber1e7ThenKktHolds) {
  if (sizeof(Scalar) == 4) {
    // cond(H) * eps_float = 1e7 * 6e-8 ~ 0.6: single precision cannot certify this problem.
    GTEST_SKIP() << "condition 1e7 is beyond single precision (docs/qp.md)";
  }
  std::mt19937 rng(3);
  QpSolver<30, 30, 200> s;
  for (int trial = 0; trial < 50; ++trial) {
    auto p = qpgen::randomFeasibleQp<30, 30>(rng, 1);
    p.H = qpgen::spdWithCondition<30>(rng, kSingle ? 1e4 : 1e7);
    expectSolvedKkt<30, 30>(s.solve(p), p, s.x(), s.yBounds(), s.yRows(), kKktTolIll);
    s.resetWarmStart();
  }
}

TEST(QpSolver, GivenMpcShapedProblemsThenConditioningIsRealisticAndKktHolds) {
  Mpc s;
  double cond_max = 0;
  for (unsigned seed = 0; seed < 100; ++seed) {
    const auto p = qpgen::randomMpcQp(seed);
    cond_max = std::max(cond_max, qpgen::conditionNumber<qpgen::kVars>(p.H));
    expectSolvedKkt<30, 30>(s.solve(p), p, s.x(), s.yBounds(), s.yRows(), kKktTolIll);
    s.resetWarmStart();
  }
  EXPECT_GT(cond_max, 1e6);
}

TEST(QpSolver, GivenRowsContradictingTheBoxesThenInfeasibleWithDualFeasibleIterate) {
  // sum(x) >= 1.5 N while every x(i) <= 1.
  QpProblem<6, 2> p;
  p.H.setIdentity();
  p.f.setZero();
  p.A.setZero();
  p.A.row(0).setOnes();
  p.A(1, 0) = 1;
  p.lbA << 9, -1;
  p.ubA << 100, 1;
  p.lb.setConstant(-1);
  p.ub.setConstant(1);
  QpSolver<6, 2, 50> s;
  ASSERT_EQ(s.solve(p), QpStatus::Infeasible);
  EXPECT_TRUE(s.x().allFinite());
  EXPECT_LE(test::kktResiduals(p, s).stationarity, kKktTol);  // x() minimizes over its active set
  EXPECT_EQ(s.warmStartSize(), 0);
}

TEST(QpSolver, GivenMpcRowsThatContradictTheIncrementBoxesThenInfeasible) {
  auto p = qpgen::randomMpcQp(11);
  // The last absolute speed must rise by more than Nc * 0.05 m/s.
  p.lbA(qpgen::kRows - 2) = qpgen::kNc * qpgen::kSpeedIncrement_mps + static_cast<Scalar>(0.1);
  p.ubA(qpgen::kRows - 2) = p.lbA(qpgen::kRows - 2) + 1;
  Mpc s;
  EXPECT_EQ(s.solve(p), QpStatus::Infeasible);
}

TEST(QpSolver, GivenNonFiniteOrInconsistentDataThenInvalidProblemWithoutIteration) {
  const auto good = qpgen::randomMpcQp(5);
  const Scalar nan = std::numeric_limits<Scalar>::quiet_NaN();
  const Scalar inf = std::numeric_limits<Scalar>::infinity();
  std::vector<qpgen::MpcQp> bad(8, good);
  bad[0].H(3, 4) = nan;
  bad[1].f(0) = nan;
  bad[2].A(2, 2) = inf;
  bad[3].lb(1) = -inf;
  bad[4].ubA(7) = nan;
  bad[5].lb(4) = bad[5].ub(4) + static_cast<Scalar>(1e-3);
  bad[6].lbA(0) = bad[6].ubA(0) + 1;
  bad[7].ub(29) = nan;
  Mpc s;
  ASSERT_EQ(s.solve(good), QpStatus::Solved);
  ASSERT_GT(s.warmStartSize(), 0);
  for (const auto& p : bad) {
    EXPECT_EQ(s.solve(p), QpStatus::InvalidProblem);
    EXPECT_EQ(s.iterations(), 0);
    EXPECT_TRUE(s.x().array().isNaN().all());
    EXPECT_GT(s.warmStartSize(), 0);  // a usage error leaves the remembered active set alone
  }
}

TEST(QpSolver, GivenIndefiniteHessianThenNumericalFailureAndNanOutput) {
  auto p = qpgen::randomMpcQp(6);
  p.H(0, 0) = -p.H.diagonal().cwiseAbs().maxCoeff();  // indefinite far beyond any rounding
  Mpc s;
  EXPECT_EQ(s.solve(p), QpStatus::NumericalFailure);
  EXPECT_TRUE(s.x().array().isNaN().all());
  EXPECT_TRUE(s.yBounds().array().isNaN().all());
}

TEST(QpSolver, GivenHessianIndefiniteWithinRoundingThenShiftedSolveOfTheShiftedProblem) {
  // Given a Hessian whose last pivot is negative by less than N eps max|H_ii|
  auto p = qpgen::randomMpcQp(6);
  const int n = qpgen::kVars;
  const Scalar big = 1e6;
  const Scalar shift = static_cast<Scalar>(n) * std::numeric_limits<Scalar>::epsilon() * big;
  p.H.setZero();
  p.H.diagonal().setConstant(big);
  p.H(n - 1, n - 1) = -shift / 2;
  Mpc s;
  // When solved, Then it is solved as H + shift I, and the shift is reported
  ASSERT_EQ(s.solve(p), QpStatus::Solved);
  EXPECT_EQ(s.hessianShift(), shift);
  auto shifted = p;
  shifted.H.diagonal().array() += shift;
  const test::KktResiduals r = test::kktResiduals(shifted, s);
  EXPECT_LE(r.stationarity, kKktTolIll * big);  // cond 1e6 / shift: an ill-conditioned problem
  EXPECT_LE(r.primal, kKktTolIll);
  // A positive definite Hessian needs no shift
  Mpc t;
  ASSERT_EQ(t.solve(shifted), QpStatus::Solved);
  EXPECT_EQ(t.hessianShift(), 0);
}

TEST(QpSolver, GivenTinyCapThenMaxIterationsWithStationaryDualFeasibleIterate) {
  std::mt19937 rng(9);
  const auto p = qpgen::randomFeasibleQp<30, 30>(rng, 50);
  QpSolver<30, 30, 3> capped;
  ASSERT_EQ(capped.solve(p), QpStatus::MaxIterations);
  EXPECT_EQ(capped.iterations(), 3);
  EXPECT_LE(capped.activeCount(), 3);
  const test::KktResiduals r = test::kktResiduals(p, capped);
  EXPECT_LE(r.stationarity, kKktTol);            // dual feasible: stationary with signed multipliers
  EXPECT_LE(untightMultipliers(p, capped), 1);  // active constraints hold; one may be pending
  EXPECT_GT(r.primal, kKktTol);                  // but it is not yet feasible
  QpSolver<30, 30, 0> none;
  ASSERT_EQ(none.solve(p), QpStatus::MaxIterations);
  EXPECT_EQ(none.iterations(), 0);
  EXPECT_EQ(none.maxIterations(), 0);
}

TEST(QpSolver, GivenShiftedSequenceWhenWarmStartedThenSameSolutionWithFewerIterations) {
  qpgen::MpcSequence seq(42);
  Mpc cold, warm;
  long cold_iter = 0, warm_iter = 0;
  std::vector<int> warm_counts;
  for (int step = 0; step < 300; ++step) {
    const auto p = seq.problem();
    cold.resetWarmStart();
    ASSERT_EQ(cold.solve(p), QpStatus::Solved) << step;
    ASSERT_EQ(warm.solve(p), QpStatus::Solved) << step;
    EXPECT_LE(test::kktResiduals(p, warm).worst(), kKktTolIll) << step;
    const double x_scale = 1 + cold.x().cwiseAbs().maxCoeff();
    EXPECT_LE((warm.x() - cold.x()).cwiseAbs().maxCoeff() / x_scale, kSingle ? 5e-2 : 1e-5) << step;
    cold_iter += cold.iterations();
    warm_iter += warm.iterations();
    warm_counts.push_back(warm.iterations());
    warm.shiftWarmStart(kNu);
    seq.advance(warm.x().head<kNu>());
  }
  EXPECT_LT(warm_iter * 4, cold_iter * 3);
  std::nth_element(warm_counts.begin(), warm_counts.begin() + 150, warm_counts.end());
  EXPECT_LE(warm_counts[150], 6);
}

TEST(QpSolver, GivenShiftThenRememberedIndicesMoveAndTailIsForgotten) {
  // Only x0 and x3 at their bounds (diagonal H): remembered set {bound 0, bound 3}.
  QpProblem<4, 1> p;
  p.H.setIdentity();
  p.f << -5, 0, 0, 5;
  p.lb.setConstant(-1);
  p.ub.setConstant(1);
  p.A.setZero();
  p.lbA << -1;
  p.ubA << 1;
  QpSolver<4, 1, 20> s;
  ASSERT_EQ(s.solve(p), QpStatus::Solved);
  EXPECT_EQ(s.warmStartSize(), 2);
  s.shiftWarmStart(1);  // bound 0 shifted out, bound 3 -> bound 2
  EXPECT_EQ(s.warmStartSize(), 1);
  p.f << 0, 0, 5, 0;  // bound 2 lower active: the warm start is exactly right
  ASSERT_EQ(s.solve(p), QpStatus::Solved);
  EXPECT_EQ(s.iterations(), 0);
  EXPECT_NEAR(s.x()(2), -1, 1e-6);
  EXPECT_LT(s.yBounds()(2), 0);
  s.resetWarmStart();
  EXPECT_EQ(s.warmStartSize(), 0);
}

TEST(QpSolver, GivenWrongWarmStartThenItIsNotAddedAndCostsWhatColdDoes) {
  QpProblem<4, 1> p;
  p.H.setIdentity();
  p.f << -5, 0, 0, 5;
  p.lb.setConstant(-1);
  p.ub.setConstant(1);
  p.A.setZero();
  p.lbA << -1;
  p.ubA << 1;
  QpSolver<4, 1, 20> s;
  ASSERT_EQ(s.solve(p), QpStatus::Solved);
  p.f = -p.f;  // both remembered sides are now wrong: the unconstrained minimizer meets them
  ASSERT_EQ(s.solve(p), QpStatus::Solved);
  EXPECT_EQ(s.iterations(), 2);  // nothing added from the warm start, two adds as cold
  EXPECT_LE(test::kktResiduals(p, s).worst(), kKktTol);
  QpSolver<4, 1, 20> cold;
  ASSERT_EQ(cold.solve(p), QpStatus::Solved);
  EXPECT_EQ(cold.iterations(), 2);
  EXPECT_LE((s.x() - cold.x()).cwiseAbs().maxCoeff(), kSingle ? 1e-6 : 1e-12);
}

TEST(QpSolver, GivenRememberedConstraintViolatedButNotActiveThenWarmStartDropsIt) {
  // min 0.5 |x - c|^2  s.t.  x0 <= 1.5 (bound), x0 + x1 <= 1 (row).
  QpProblem<2, 1> p;
  p.H.setIdentity();
  p.lb.setConstant(-10);
  p.ub << 1.5, 10;
  p.A << 1, 1;
  p.lbA << -10;
  p.ubA << 1;
  p.f << -3, 0;  // c = (3, 0): both active, x = (1.5, -0.5)
  QpSolver<2, 1, 20> s;
  ASSERT_EQ(s.solve(p), QpStatus::Solved);
  ASSERT_EQ(s.warmStartSize(), 2);
  // c = (2, 2): x_unc violates both remembered constraints, but only the row is active at
  // x = (0.5, 0.5); together as equalities the bound's multiplier is negative: one drop.
  p.f << -2, -2;
  ASSERT_EQ(s.solve(p), QpStatus::Solved);
  EXPECT_EQ(s.iterations(), 1);
  EXPECT_EQ(s.activeCount(), 1);
  EXPECT_NEAR(s.x()(0), 0.5, kSingle ? 1e-6 : 1e-12);
  EXPECT_NEAR(s.x()(1), 0.5, kSingle ? 1e-6 : 1e-12);
  EXPECT_LE(test::kktResiduals(p, s).worst(), kKktTol);
}

// Whatever the status, x() has the documented meaning (docs/qp.md).
template <typename Solver>
void checkDocumentedMeaning(const QpProblem<30, 30>& p, Solver& s, int* seen) {
  const QpStatus st = s.solve(p);
  ++seen[static_cast<int>(st)];
  const test::KktResiduals r = test::kktResiduals(p, s);
  EXPECT_LE(s.iterations(), s.maxIterations());
  switch (st) {
    case QpStatus::Solved:  // optimal primal-dual pair
      EXPECT_LE(r.worst(), kKktTol);
      break;
    case QpStatus::MaxIterations:  // stationary with signed multipliers, not yet feasible
    case QpStatus::Infeasible:
      EXPECT_TRUE(s.x().allFinite());
      EXPECT_LE(r.stationarity, kKktTol);
      EXPECT_LE(untightMultipliers(p, s), 1) << toString(st);
      break;
    case QpStatus::NumericalFailure:  // NaN everywhere: any use fails closed downstream
    case QpStatus::InvalidProblem:
      EXPECT_TRUE(s.x().array().isNaN().all());
      EXPECT_TRUE(s.yRows().array().isNaN().all());
      EXPECT_TRUE(s.yBounds().array().isNaN().all());
      break;
  }
}

TEST(QpSolver, PropertyWhateverTheStatusXHasItsDocumentedMeaning) {
  std::mt19937 rng(2024);
  int seen[5] = {};
  QpSolver<30, 30, 8> capped;
  QpSolver<30, 30, 200> roomy;
  for (int trial = 0; trial < 400; ++trial) {
    auto p = qpgen::randomFeasibleQp<30, 30>(rng, qpgen::uniform(rng, 0.1, 60));
    const int kind = trial % 5;
    const int i = trial % 30;
    if (kind == 1) p.lbA(i) = p.ubA(i) + 50;  // inconsistent bounds
    if (kind == 2) p.H(i, i) = -p.H(i, i);    // indefinite
    if (kind == 3) {                          // rows contradict the boxes
      p.A.row(0).setOnes();
      p.lbA(0) = p.ub.sum() + 1;
      p.ubA(0) = p.lbA(0) + 1;
    }
    if (kind == 4) capped.shiftWarmStart(2), roomy.shiftWarmStart(2);
    checkDocumentedMeaning(p, capped, seen);
    checkDocumentedMeaning(p, roomy, seen);
  }
  for (int k = 0; k < 5; ++k) EXPECT_GT(seen[k], 0) << toString(static_cast<QpStatus>(k));
}

TEST(QpSolver, GivenTwoInstancesThenTheyDoNotShareState) {
  Mpc a, b;
  const auto p1 = qpgen::randomMpcQp(1);
  const auto p2 = qpgen::randomMpcQp(2);
  ASSERT_EQ(a.solve(p1), QpStatus::Solved);
  ASSERT_EQ(b.solve(p2), QpStatus::Solved);
  const Eigen::Matrix<Scalar, 30, 1> xa = a.x();
  Mpc c;
  ASSERT_EQ(c.solve(p1), QpStatus::Solved);
  EXPECT_EQ(c.x(), xa);
}

}  // namespace
}  // namespace lmpc
