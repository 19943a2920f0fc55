// A row pattern declared with the QP (control/qp_types.hpp QpRowPattern) changes nothing but the
// work of finding A's sparsity: with a declaration that holds, one that is malformed, one that
// A contradicts, or none, the solver returns the same status, iterate and iteration count, bit
// for bit, on the absolute-input form of random MPC QPs. Corrupt data is refused with or without
// a declaration.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>

#include "../../tools/qpgen/random_qp.hpp"
#include "control/qp_input_form.hpp"
#include "control/qp_solver.hpp"

using namespace lmpc;

namespace {

constexpr int kN = qpgen::kVars;
using Problem = qpgen::MpcQp;
using Solver = QpSolver<kN, kN, 100>;

// The absolute form of a random MPC QP, with the pattern fromIncrements() declares.
Problem absoluteForm(unsigned seed) {
  Problem p = qpgen::randomMpcQp(seed);
  AbsoluteInputForm<kN, kN, kNu> form;
  form.fromIncrements(p);
  return p;
}

struct Outcome {
  QpStatus status;
  int iterations;
  Eigen::Matrix<Scalar, kN, 1> x;
};

// A fresh solver each time (no warm start carried between the compared solves).
Outcome solveFresh(const Problem& p) {
  Solver s;
  const QpStatus st = s.solve(p);
  return {st, s.iterations(), s.x()};
}

void expectSame(const Outcome& a, const Outcome& b, const char* what, unsigned seed) {
  EXPECT_EQ(a.status, b.status) << what << " seed " << seed;
  EXPECT_EQ(a.iterations, b.iterations) << what << " seed " << seed;
  for (int i = 0; i < kN; ++i) {
    if (std::isnan(a.x(i))) {
      EXPECT_TRUE(std::isnan(b.x(i))) << what << " seed " << seed << " x(" << i << ")";
    } else {
      EXPECT_EQ(a.x(i), b.x(i)) << what << " seed " << seed << " x(" << i << ")";
    }
  }
}

TEST(QpRowPattern, DeclaredPatternIsExactlyTheNonzerosOfA) {
  for (unsigned seed = 1; seed <= 10; ++seed) {
    const Problem p = absoluteForm(seed);
    ASSERT_TRUE(p.rows.declared());
    for (int i = 0; i < kN; ++i) {
      int nonzeros = 0;
      for (int k = 0; k < kN; ++k) {
        if (p.A(i, k) == 0) continue;
        ASSERT_LT(nonzeros, p.rows.count[i]) << "row " << i << " has an undeclared nonzero at " << k;
        EXPECT_EQ(p.rows.col[i][nonzeros], k) << "row " << i;
        ++nonzeros;
      }
      EXPECT_EQ(nonzeros, p.rows.count[i]) << "row " << i;
    }
  }
}

TEST(QpRowPattern, DeclaredOrNotTheSolveIsBitForBitTheSame) {
  for (unsigned seed = 1; seed <= 60; ++seed) {
    const Problem declared = absoluteForm(seed);
    Problem undeclared = declared;
    undeclared.rows.clear();
    ASSERT_FALSE(undeclared.rows.declared());
    expectSame(solveFresh(undeclared), solveFresh(declared), "declared", seed);
  }
}

TEST(QpRowPattern, AContradictingOrMalformedDeclarationIsIgnored) {
  for (unsigned seed = 1; seed <= 20; ++seed) {
    const Problem base = absoluteForm(seed);
    // A nonzero A has outside the declaration: the scan must see it.
    Problem contradicted = base;
    contradicted.A(kN - 1, 0) = 0.25;
    Problem reference = contradicted;
    reference.rows.clear();
    expectSame(solveFresh(reference), solveFresh(contradicted), "contradicted", seed);
    // Malformed declarations: a count above two, columns out of order, a column out of range.
    Problem too_many = base;
    too_many.rows.count[5] = 3;
    Problem unordered = base;
    std::swap(unordered.rows.col[7][0], unordered.rows.col[7][1]);
    Problem out_of_range = base;
    out_of_range.rows.col[9][1] = kN;
    const Outcome want = solveFresh(base);
    for (const Problem* p : {&too_many, &unordered, &out_of_range}) expectSame(want, solveFresh(*p), "malformed", seed);
  }
}

TEST(QpRowPattern, OneSolverFollowsAChangingDeclaration) {
  // The solver keeps the last declaration's column lists: a new or withdrawn one must be taken.
  Solver s;
  for (unsigned seed = 4; seed <= 40; ++seed) {
    Problem p = absoluteForm(seed);
    switch (seed % 4) {
      case 0: break;  // the true declaration fromIncrements() made
      case 1:         // after a true one: a declaration that leaves out a nonzero A still has
        p.rows.count[4] = 1;
        p.rows.col[4][0] = 4;
        break;
      case 2: p.rows.clear(); break;
      case 3:  // a different, still true declaration: row 4's nonzeros moved to columns 0 and 4
        p.A(4, 0) = 0.5;
        p.A(4, 2) = 0;
        p.rows.col[4][0] = 0;
        break;
    }
    s.resetWarmStart();
    const QpStatus st = s.solve(p);
    Problem reference = p;
    reference.rows.clear();
    const Outcome want = solveFresh(reference);
    EXPECT_EQ(want.status, st) << "seed " << seed;
    EXPECT_EQ(want.iterations, s.iterations()) << "seed " << seed;
    for (int i = 0; i < kN; ++i) EXPECT_EQ(want.x(i), s.x()(i)) << "seed " << seed << " x(" << i << ")";
  }
}

TEST(QpRowPattern, CorruptDataIsRefusedWithADeclaration) {
  const Scalar nan = std::numeric_limits<Scalar>::quiet_NaN();
  const Scalar inf = std::numeric_limits<Scalar>::infinity();
  const Problem base = absoluteForm(3);
  Problem nan_declared = base;  // a declared entry
  nan_declared.A(6, 6) = nan;
  Problem nan_outside = base;  // outside the declaration
  nan_outside.A(0, kN - 1) = nan;
  Problem inf_declared = base;
  inf_declared.A(10, 8) = -inf;
  for (const Problem* p : {&nan_declared, &nan_outside, &inf_declared}) {
    Solver s;
    EXPECT_EQ(QpStatus::InvalidProblem, s.solve(*p));
    EXPECT_TRUE(std::isnan(s.x()(0)));
  }
}

}  // namespace
