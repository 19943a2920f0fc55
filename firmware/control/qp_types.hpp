// Problem and result types of the bounded-iteration QP solver.
//   min 0.5 x'Hx + f'x   s.t.   lbA <= A x <= ubA,   lb <= x <= ub
#pragma once

#include <Eigen/Core>
#include <cstdint>

#include "control/scalar.hpp"

namespace lmpc {

// Where A's nonzeros may be, declared by whoever builds A: row i has count[i] nonzeros at
// columns col[i][0] < col[i][1] (count -1: no declaration). The solver checks the declaration
// against A on every solve (one branch-free pass over the entries outside it) and then skips its
// own sparsity scan; a declaration that does not hold is ignored. Rows with more than
// kMaxNonzeros nonzeros cannot be declared.
template <int M>
struct QpRowPattern {
  static constexpr int kMaxNonzeros = 2;
  std::int8_t count[M];
  std::int16_t col[M][kMaxNonzeros];
  QpRowPattern() { clear(); }
  void clear() {
    for (int i = 0; i < M; ++i) count[i] = -1;
  }
  bool declared() const { return count[0] >= 0; }
};

template <int N, int M>
struct QpProblem {
  static constexpr int kVars = N;
  static constexpr int kRows = M;
  Eigen::Matrix<Scalar, N, N> H;  // symmetric positive definite
  Eigen::Matrix<Scalar, N, 1> f;
  Eigen::Matrix<Scalar, M, N> A;
  Eigen::Matrix<Scalar, M, 1> lbA;
  Eigen::Matrix<Scalar, M, 1> ubA;
  Eigen::Matrix<Scalar, N, 1> lb;
  Eigen::Matrix<Scalar, N, 1> ub;
  QpRowPattern<M> rows;  // optional: A's sparsity as its builder knows it
};

// Outcome of a solve. A bad problem (non-finite data, lb > ub) is reported as InvalidProblem
// before any iteration; it is not a solve outcome the caller may act on as a solution.
enum class QpStatus : std::uint8_t {
  Solved = 0,
  MaxIterations = 1,     // compile-time cap hit; x is the last (dual-feasible) iterate
  Infeasible = 2,        // constraints cannot all hold
  NumericalFailure = 3,  // factorization lost positive definiteness or produced non-finite values
  InvalidProblem = 4,    // non-finite data or inconsistent bounds; no iteration was made
};

constexpr const char* toString(QpStatus s) {
  switch (s) {
    case QpStatus::Solved: return "solved";
    case QpStatus::MaxIterations: return "max_iterations";
    case QpStatus::Infeasible: return "infeasible";
    case QpStatus::NumericalFailure: return "numerical_failure";
    case QpStatus::InvalidProblem: return "invalid_problem";
  }
  return "unknown";
}

}  // namespace lmpc
