// The absolute-input form of the MPC's QP (control/qp_input_form.hpp) against its definition
// written out with dense matrices (S, its inverse by Eigen, the diagonal scaling), and the
// solutions of both forms against each other through the original problem's cost and
// constraints.
#include <gtest/gtest.h>

#include <cmath>

#include "../../tools/qpgen/random_qp.hpp"
#include "control/qp_input_form.hpp"
#include "control/qp_solver.hpp"

using namespace lmpc;

namespace {

constexpr int kN = qpgen::kVars;
using Form = AbsoluteInputForm<kN, kN, kNu>;
using Problem = qpgen::MpcQp;
using MatNN = Eigen::Matrix<double, kN, kN>;
using VecN = Eigen::Matrix<double, kN, 1>;
constexpr bool kDouble = sizeof(Scalar) == 8;
// Relative agreement of the two forms: rounding of the transform (double), or what the scaled
// form's conditioning (~1e5) leaves of float's 6e-8.
constexpr double kTol = kDouble ? 1e-9 : 2e-2;

MatNN cumulativeSum() {
  MatNN s = MatNN::Zero();
  for (int i = 0; i < kN; ++i)
    for (int j = i % kNu; j <= i; j += kNu) s(i, j) = 1;
  return s;
}

double cost(const Problem& p, const VecN& x) {
  const MatNN h = p.H.cast<double>();
  return 0.5 * x.dot(h * x) + p.f.cast<double>().dot(x);
}

// Largest violation of the increment form's bounds and rows by x.
double violation(const Problem& p, const VecN& x) {
  const VecN ax = p.A.cast<double>() * x;
  double v = 0;
  for (int i = 0; i < kN; ++i) {
    v = std::max({v, p.lb(i) - x(i), x(i) - p.ub(i), p.lbA(i) - ax(i), ax(i) - p.ubA(i)});
  }
  return v;
}

TEST(QpInputForm, TransformEqualsItsDefinitionWithDenseMatrices) {
  const MatNN s = cumulativeSum(), s_inv = s.inverse();
  for (unsigned seed = 1; seed <= 20; ++seed) {
    const Problem inc = qpgen::randomMpcQp(seed);
    ASSERT_TRUE(inc.A.cast<double>().isApprox(s)) << "the generator's rows are the cumulative sum";
    Problem abs = inc;
    Form form;
    form.fromIncrements(abs);
    const MatNN d = form.d.cast<double>().asDiagonal();
    const MatNN h_ref = d * s_inv.transpose() * inc.H.cast<double>() * s_inv * d;
    const VecN f_ref = d * s_inv.transpose() * inc.f.cast<double>();
    EXPECT_LT((abs.H.cast<double>() - h_ref).norm(), (kDouble ? 1e-12 : 1e-6) * h_ref.norm()) << "seed " << seed;
    EXPECT_LT((abs.f.cast<double>() - f_ref).norm(), (kDouble ? 1e-12 : 1e-6) * (1 + f_ref.norm())) << "seed " << seed;
    EXPECT_LT((abs.A.cast<double>() - s_inv * d).norm(), 1e-12) << "seed " << seed;
    for (int i = 0; i < kN; ++i) {
      int e = 0;
      EXPECT_EQ(std::frexp(static_cast<double>(form.d(i)), &e), 0.5) << "d is a power of two";
      // Scaled diagonal within a factor 4 of 1: d ~ 1 / sqrt(H_y(i,i)).
      EXPECT_GT(abs.H(i, i), 0.24);
      EXPECT_LT(abs.H(i, i), 4.01);
      EXPECT_DOUBLE_EQ(abs.lb(i) * form.d(i), inc.lbA(i));
      EXPECT_DOUBLE_EQ(abs.ub(i) * form.d(i), inc.ubA(i));
      EXPECT_EQ(abs.lbA(i), inc.lb(i));
      EXPECT_EQ(abs.ubA(i), inc.ub(i));
    }
  }
}

TEST(QpInputForm, BothFormsHaveTheSameSolution) {
  int constrained = 0;
  for (unsigned seed = 1; seed <= 200; ++seed) {
    qpgen::MpcSequence seq(seed);
    QpSolver<kN, kN, 100> inc_solver, abs_solver;
    for (int step = 0; step < 5; ++step) {
      const Problem inc = seq.problem();
      Problem abs = inc;
      Form form;
      form.fromIncrements(abs);
      if (step > 0) {
        inc_solver.shiftWarmStart(kNu);
        abs_solver.shiftWarmStart(kNu);
      }
      const QpStatus si = inc_solver.solve(inc), sa = abs_solver.solve(abs);
      ASSERT_EQ(sa, QpStatus::Solved) << "seed " << seed;
      if (!kDouble && si != QpStatus::Solved) continue;  // the increment form is what float cannot do
      ASSERT_EQ(si, QpStatus::Solved) << "seed " << seed;
      const VecN xi = inc_solver.x().cast<double>(), xa = form.incrementsOf(abs_solver.x()).cast<double>();
      EXPECT_LT(violation(inc, xa), kDouble ? 1e-9 : 1e-4) << "seed " << seed << " step " << step;
      const double ci = cost(inc, xi), ca = cost(inc, xa);
      EXPECT_NEAR(ca, ci, kTol * (1 + std::abs(ci))) << "seed " << seed << " step " << step;
      EXPECT_LT((xa - xi).norm(), (kDouble ? 1e-6 : 0.5) * (1 + xi.norm())) << "seed " << seed << " step " << step;
      if (abs_solver.activeCount() > 0) ++constrained;
      seq.advance(inc_solver.x().head<kNu>());
    }
  }
  EXPECT_GT(constrained, 50) << "the generated problems must exercise active constraints";
}

TEST(QpInputForm, ScaledAndIncrementsRoundTrip) {
  const Problem inc = qpgen::randomMpcQp(3);
  Problem abs = inc;
  Form form;
  form.fromIncrements(abs);
  VecN x;
  for (int i = 0; i < kN; ++i) x(i) = std::sin(1.7 * i) * (i % kNu == 0 ? 0.05 : 0.01);
  const Eigen::Matrix<Scalar, kN, 1> xs = x.cast<Scalar>();
  const Eigen::Matrix<Scalar, kN, 1> back = form.incrementsOf(form.scaledOf(xs));
  EXPECT_LT((back - xs).cast<double>().norm(), kDouble ? 1e-12 : 1e-6);
  // z's rows reproduce the increments, as the solver sees them.
  EXPECT_LT((abs.A * form.scaledOf(xs) - xs).cast<double>().norm(), kDouble ? 1e-12 : 1e-6);
}

TEST(QpInputForm, NonPositiveDiagonalKeepsUnitScale) {
  Problem p = qpgen::randomMpcQp(5);
  p.H.setZero();
  p.H(0, 0) = std::numeric_limits<Scalar>::quiet_NaN();
  Form form;
  form.fromIncrements(p);
  for (int i = 0; i < kN; ++i) EXPECT_EQ(form.d(i), 1) << i;
  QpSolver<kN, kN, 100> solver;
  EXPECT_EQ(solver.solve(p), QpStatus::InvalidProblem) << "the solver still sees the bad data";
}

}  // namespace
