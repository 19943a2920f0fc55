// Randomized properties of QpSolver's status semantics over feasible, infeasible, degenerate
// and invalid bound sets (the KKT certificate of qp_kkt.hpp is the independent check).
// Given random SPD problems, When solved, Then:
//   feasible sets   -> Solved (KKT holds, x inside every bound) or MaxIterations (x finite),
//                      never Infeasible;
//   infeasible sets -> never Solved;
//   invalid data    -> InvalidProblem before any iteration, x NaN;
//   any status      -> x NaN exactly for InvalidProblem and NumericalFailure.
#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <cmath>
#include <limits>
#include <random>

#include "control/qp_solver.hpp"
#include "qp_kkt.hpp"

namespace lmpc {
namespace {

enum class BoundSet { Feasible, Degenerate, Infeasible, Invalid };

template <int N, int M>
struct Generator {
  using P = QpProblem<N, M>;
  std::mt19937_64 rng;
  explicit Generator(std::uint64_t seed) : rng(seed) {}

  double uni(double lo, double hi) { return std::uniform_real_distribution<double>(lo, hi)(rng); }
  double logUni(double lo_exp, double hi_exp) { return std::pow(10.0, uni(lo_exp, hi_exp)); }

  // H = Q diag(10^[0, c]) Q' with a random orthogonal Q, scaled: condition up to 10^c.
  void hessian(P& p, double cond_exp) {
    Eigen::Matrix<double, N, N> g;
    for (int i = 0; i < N; ++i)
      for (int j = 0; j < N; ++j) g(i, j) = uni(-1, 1);
    const Eigen::HouseholderQR<Eigen::Matrix<double, N, N>> qr(g);
    const Eigen::Matrix<double, N, N> q = qr.householderQ();
    Eigen::Matrix<double, N, 1> d;
    for (int i = 0; i < N; ++i) d(i) = std::pow(10.0, uni(0, cond_exp));
    const double scale = logUni(-2, 2);
    const Eigen::Matrix<double, N, N> h = scale * q * d.asDiagonal() * q.transpose();
    p.H = (0.5 * (h + h.transpose())).template cast<Scalar>();
  }

  P problem(BoundSet kind, bool cumulative_rows) {
    P p;
    hessian(p, uni(0, 5));
    const double fs = logUni(-3, 3);
    for (int i = 0; i < N; ++i) p.f(i) = static_cast<Scalar>(uni(-fs, fs));
    p.A.setZero();
    for (int i = 0; i < M; ++i)
      for (int j = 0; j < N; ++j)
        p.A(i, j) = cumulative_rows ? (j <= i && (i - j) % 2 == 0 ? 1 : 0) : static_cast<Scalar>(uni(-1, 1));
    // Feasible by construction around x0, with margins.
    Eigen::Matrix<double, N, 1> x0;
    for (int i = 0; i < N; ++i) x0(i) = uni(-2, 2);
    for (int i = 0; i < N; ++i) {
      p.lb(i) = static_cast<Scalar>(x0(i) - logUni(-2, 1));
      p.ub(i) = static_cast<Scalar>(x0(i) + logUni(-2, 1));
    }
    const Eigen::Matrix<double, M, 1> ax = p.A.template cast<double>() * x0;
    for (int i = 0; i < M; ++i) {
      p.lbA(i) = static_cast<Scalar>(ax(i) - logUni(-2, 1));
      p.ubA(i) = static_cast<Scalar>(ax(i) + logUni(-2, 1));
    }
    if (kind == BoundSet::Degenerate) {  // pinned variables and equality rows through x0
      for (int i = 0; i < N; i += 3) p.lb(i) = p.ub(i) = static_cast<Scalar>(x0(i));
      p.lbA(M / 2) = p.ubA(M / 2) = static_cast<Scalar>(ax(M / 2));
    } else if (kind == BoundSet::Infeasible) {
      // One row demands more than the box allows: max over the box of a'x, plus a margin.
      const int r = static_cast<int>(rng() % M);
      double top = 0;
      for (int j = 0; j < N; ++j) top += std::max(p.A(r, j) * p.lb(j), p.A(r, j) * p.ub(j));
      const double margin = std::max(0.1, 0.1 * std::abs(top));
      if (p.A.row(r).cwiseAbs().sum() == 0) p.A(r, 0) = 1;  // a zero row cannot contradict
      top = 0;
      for (int j = 0; j < N; ++j) top += std::max(p.A(r, j) * p.lb(j), p.A(r, j) * p.ub(j));
      p.lbA(r) = static_cast<Scalar>(top + margin);
      p.ubA(r) = static_cast<Scalar>(top + 2 * margin);
    } else if (kind == BoundSet::Invalid) {
      const int k = static_cast<int>(rng() % 4);
      const int i = static_cast<int>(rng() % N);
      if (k == 0) std::swap(p.lb(i), p.ub(i));
      if (k == 0 && p.lb(i) == p.ub(i)) p.lb(i) += 1;
      if (k == 1) p.f(i) = std::numeric_limits<Scalar>::quiet_NaN();
      if (k == 2) p.H(i, i) = std::numeric_limits<Scalar>::infinity();
      if (k == 3) p.ubA(i % M) = p.lbA(i % M) - 1;
    }
    return p;
  }
};

// Scaled KKT residual a solved problem must meet; single precision gets its own bound.
constexpr double kKktTol = sizeof(Scalar) == 8 ? 1e-6 : 1e-3;

template <int N, int M, int MaxIter>
void checkStatusSemantics(std::uint64_t seed, int cases) {
  Generator<N, M> gen(seed);
  QpSolver<N, M, MaxIter> solver;
  int solved = 0, infeasible_found = 0;
  for (int c = 0; c < cases; ++c) {
    const BoundSet kind = static_cast<BoundSet>(c % 4);
    const QpProblem<N, M> p = gen.problem(kind, (c / 4) % 2 == 1);
    if (c % 7 == 0) solver.resetWarmStart();  // otherwise warm-started from an unrelated problem
    const QpStatus st = solver.solve(p);
    const bool x_finite = solver.x().allFinite();
    SCOPED_TRACE(::testing::Message() << "seed " << seed << " case " << c << " status " << toString(st));
    // Infeasible keeps its last dual-feasible iterate; only the two failures blank x.
    EXPECT_EQ(x_finite, st != QpStatus::InvalidProblem && st != QpStatus::NumericalFailure);
    EXPECT_LE(solver.iterations(), MaxIter);
    switch (kind) {
      case BoundSet::Feasible:
      case BoundSet::Degenerate:
        EXPECT_TRUE(st == QpStatus::Solved || st == QpStatus::MaxIterations);
        if (st == QpStatus::Solved) {
          ++solved;
          EXPECT_LT(test::kktResiduals(p, solver).worst(), kKktTol);
        }
        break;
      case BoundSet::Infeasible:
        EXPECT_NE(st, QpStatus::Solved);
        infeasible_found += st == QpStatus::Infeasible;
        break;
      case BoundSet::Invalid:
        EXPECT_EQ(st, QpStatus::InvalidProblem);
        EXPECT_EQ(solver.iterations(), 0);
        EXPECT_TRUE(solver.x().array().isNaN().all());
        break;
    }
  }
  EXPECT_GT(solved, cases / 4);            // most feasible problems solve within the cap
  EXPECT_GT(infeasible_found, cases / 8);  // most contradictions are diagnosed, not run out
}

TEST(QpProperties, GivenRandomBoundSetsOfSmallProblemsThenStatusesKeepTheirMeaning) {
  for (std::uint64_t seed : {1u, 2u, 3u}) checkStatusSemantics<6, 6, 100>(seed, 2000);
}

TEST(QpProperties, GivenRandomBoundSetsOfMpcSizedProblemsThenStatusesKeepTheirMeaning) {
  checkStatusSemantics<30, 30, 200>(11, 1000);
}

TEST(QpProperties, GivenTinyIterationCapThenMaxIterationsIsFiniteNeverAClaimOfOptimality) {
  Generator<12, 12> gen(5);
  QpSolver<12, 12, 2> solver;
  int capped = 0;
  for (int c = 0; c < 200; ++c) {
    const QpProblem<12, 12> p = gen.problem(BoundSet::Feasible, c % 2 == 0);
    solver.resetWarmStart();
    const QpStatus st = solver.solve(p);
    if (st == QpStatus::MaxIterations) {
      ++capped;
      EXPECT_TRUE(solver.x().allFinite());
      EXPECT_EQ(solver.iterations(), 2);
    } else {
      EXPECT_EQ(st, QpStatus::Solved);
      EXPECT_LT(test::kktResiduals(p, solver).worst(), kKktTol);
    }
  }
  EXPECT_GT(capped, 20);
}

}  // namespace
}  // namespace lmpc
