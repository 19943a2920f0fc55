// Bounded-iteration dense QP solver of the MPC: Goldfarb-Idnani dual active-set method with a
// remembered (shiftable) active set as warm start. See docs/qp.md.
//   min 0.5 x'Hx + f'x   s.t.   lbA <= A x <= ubA,   lb <= x <= ub
#pragma once

#include <Eigen/Core>
#include <array>
#include <cstdint>
#include <cstring>
#include <limits>
#include <type_traits>

#include "control/qp_active_set.hpp"
#include "control/qp_types.hpp"
#include "control/scalar.hpp"

namespace lmpc {

// Relative tolerances per scalar type (docs/qp.md): feasibility ~ eps^(2/3), linear dependence
// of a new normal on the active ones ~ sqrt(eps), as a sine in the H^-1 metric.
template <typename T>
struct QpTolerances;
template <>
struct QpTolerances<double> {
  static constexpr double kFeasibility = 4e-11;
  static constexpr double kDependence = 1.5e-8;
};
template <>
struct QpTolerances<float> {
  static constexpr float kFeasibility = 2.5e-5f;
  static constexpr float kDependence = 1e-4f;
};

template <int N, int M, int MaxIter>
class QpSolver {
  static_assert(N > 0 && M > 0, "QpSolver needs at least one variable and one general row");
  static_assert(MaxIter >= 0, "iteration cap must be non-negative");

 public:
  using VecN = Eigen::Matrix<Scalar, N, 1>;
  using VecM = Eigen::Matrix<Scalar, M, 1>;
  static constexpr Scalar kFeasTol = QpTolerances<Scalar>::kFeasibility;
  static constexpr Scalar kDepTol = QpTolerances<Scalar>::kDependence;

  QpSolver() { setNan(); }

  QpStatus solve(const QpProblem<N, M>& p) {
    iterations_ = 0;
    pending_id_ = -1;
    if (!isValid(p)) {
      setNan();
      return QpStatus::InvalidProblem;
    }
    const QpStatus status = run(p);
    if (status == QpStatus::NumericalFailure) setNan();
    if (status == QpStatus::Solved || status == QpStatus::MaxIterations) {
      rememberActiveSet();
    } else {
      resetWarmStart();
    }
    return status;
  }

  const VecN& x() const { return x_; }
  const VecN& yBounds() const { return y_bounds_; }
  const VecM& yRows() const { return y_rows_; }
  int iterations() const { return iterations_; }
  int activeCount() const { return factor_.active(); }
  int warmStartSize() const { return warm_count_; }
  // Diagonal shift the last solve needed to factorize H (0: none; see run()).
  Scalar hessianShift() const { return shift_; }
  int maxIterations() const { return MaxIter; }

  // Index i of bounds and of rows becomes i - shift; constraints shifted out are forgotten.
  void shiftWarmStart(int shift) {
    int kept = 0;
    for (int k = 0; k < warm_count_; ++k) {
      const int id = warm_id_[k];
      const int shifted = id < N ? id - shift : N + (id - N - shift);
      const bool in_range = id < N ? (shifted >= 0 && shifted < N) : (shifted >= N && shifted < N + M);
      if (!in_range) continue;
      warm_id_[kept] = shifted;
      warm_side_[kept] = warm_side_[k];
      ++kept;
    }
    warm_count_ = kept;
  }

  void resetWarmStart() { warm_count_ = 0; }

 private:
  static constexpr int kLower = 1;   // active as n'x >= b with n = a, b = lower bound
  static constexpr int kUpper = -1;  // active as n'x >= b with n = -a, b = -upper bound
  // Remembered sets up to this size are filtered by violation (warmStart); larger ones are added
  // whole, as the shifted set of a large active set is mostly right (the drift steps: lmpc_bench
  // MpcStep QP p99 61 us with every set filtered, 46 us with this rule; docs/qp.md).
  static constexpr int kWarmFilterMax = 4;

  // Finite data and consistent bounds, each value read once: the vectors, then A column by
  // column in the pass that gives the row norms of the violation scaling (rows of A are
  // strided), and H (all of it: a non-finite entry in the triangle the solver does not read is still
  // corrupt data).
  bool isValid(const QpProblem<N, M>& p) {
    using F = ActiveSetFactor<N>;
    bool ok = F::template allFiniteFast<N>(p.f.data()) && F::template allFiniteFast<N>(p.lb.data()) &&
              F::template allFiniteFast<N>(p.ub.data()) && F::template allFiniteFast<M>(p.lbA.data()) &&
              F::template allFiniteFast<M>(p.ubA.data());
    for (int i = 0; i < N; ++i) ok &= p.lb(i) <= p.ub(i);
    for (int i = 0; i < M; ++i) ok &= p.lbA(i) <= p.ubA(i);
    if (!ok) return false;
    // Squared row norms: finite only if A is (a non-finite sum is a non-finite entry, or a
    // finite one above sqrt(max): told apart by the exact sweep, taken only then).
    VecM sq = VecM::Zero();
    if (declaredPatternHolds(p)) {
      // A is zero outside the declared entries: their squares, in column order, are the sums
      // over the whole row (the zeros add exactly nothing).
      for (int i = 0; i < M; ++i) {
        row_nnz_[i] = p.rows.count[i];
        for (int k = 0; k < row_nnz_[i]; ++k) {
          row_col_[i][k] = p.rows.col[i][k];
          const Scalar a = p.A(i, row_col_[i][k]);
          sq(i) += a * a;
        }
      }
      all_rows_sparse_ = true;
    } else {
      scanRows(p, sq);
    }
    if (!F::template allFiniteFast<M>(sq.data()) && !F::template allFiniteFast<M * N>(p.A.data())) return false;
    row_norm_ = sq.cwiseSqrt();
    return F::template allFiniteFast<N * N>(p.H.data());
  }

  // Sparsity of A's rows found from its entries, and the squared row norms.
  void scanRows(const QpProblem<N, M>& p, VecM& sq) {
    row_nnz_.fill(0);
    for (int k = 0; k < N; ++k) {
      const Scalar* a = &p.A(0, k);
      for (int i = 0; i < M; ++i) {
        sq(i) += a[i] * a[i];
        if (a[i] != 0) {  // up to kSparseRow column indices per row; more: the row is dense
          if (row_nnz_[i] < kSparseRow) row_col_[i][row_nnz_[i]] = static_cast<std::int16_t>(k);
          if (row_nnz_[i] <= kSparseRow) ++row_nnz_[i];
        }
      }
    }
    all_rows_sparse_ = true;
    for (int i = 0; i < M; ++i) all_rows_sparse_ &= row_nnz_[i] <= kSparseRow;
  }

  // The problem's declared row pattern is well formed (counts 0..kSparseRow, columns in range
  // and ascending) and A has no nonzero bit outside it (a NaN there is nonzero: the declaration
  // is then ignored and the scan finds what A holds). Column by column: a copy with the declared
  // entries cleared is OR-ed together as bits, over its whole length (no branch per entry).
  bool declaredPatternHolds(const QpProblem<N, M>& p) {
    static_assert(QpRowPattern<M>::kMaxNonzeros == kSparseRow, "one sparse-row width");
    if (!p.rows.declared()) return false;
    if (!samePattern(p.rows, pattern_) && !learnPattern(p.rows)) return false;
    Bits bits = 0;
    Scalar column[M];
    for (int k = 0; k < N; ++k) {
      std::memcpy(column, &p.A(0, k), sizeof column);
      for (int e = pattern_start_[k]; e < pattern_start_[k + 1]; ++e) column[pattern_rows_[e]] = 0;
      bits |= orOfBits(column);
    }
    constexpr Bits kMagnitude = ~(Bits(1) << (8 * sizeof(Bits) - 1));
    return (bits & kMagnitude) == 0;
  }

  static bool samePattern(const QpRowPattern<M>& a, const QpRowPattern<M>& b) {
    for (int i = 0; i < M; ++i) {
      if (a.count[i] != b.count[i]) return false;
      for (int k = 0; k < a.count[i]; ++k)
        if (a.col[i][k] != b.col[i][k]) return false;
    }
    return true;
  }

  // A well-formed declaration becomes pattern_, with its rows listed by column (ascending rows
  // within a column); a malformed one is refused and pattern_ keeps no declaration.
  bool learnPattern(const QpRowPattern<M>& rows) {
    pattern_.clear();
    std::int16_t start[N + 1] = {};
    for (int i = 0; i < M; ++i) {
      const int c = rows.count[i];
      if (c < 0 || c > kSparseRow) return false;
      for (int k = 0; k < c; ++k) {
        const int col = rows.col[i][k];
        if (col < 0 || col >= N || (k > 0 && col <= rows.col[i][k - 1])) return false;
        ++start[col + 1];
      }
    }
    for (int k = 0; k < N; ++k) start[k + 1] = static_cast<std::int16_t>(start[k + 1] + start[k]);
    std::int16_t fill[N];
    for (int k = 0; k < N; ++k) fill[k] = start[k];
    for (int i = 0; i < M; ++i)
      for (int k = 0; k < rows.count[i]; ++k) pattern_rows_[fill[rows.col[i][k]]++] = static_cast<std::int16_t>(i);
    for (int k = 0; k <= N; ++k) pattern_start_[k] = start[k];
    pattern_ = rows;
    return true;
  }

  // OR of the bit images of M scalars (fixed length: the loop vectorizes).
  using Bits = std::conditional_t<sizeof(Scalar) == 8, std::uint64_t, std::uint32_t>;
  static Bits orOfBits(const Scalar* a) {
    static_assert(sizeof(Bits) == sizeof(Scalar), "bit image of one scalar");
    Bits bits = 0;
    for (int i = 0; i < M; ++i) {
      Bits b;
      std::memcpy(&b, a + i, sizeof b);
      bits |= b;
    }
    return bits;
  }

  void setNan() {
    x_.setConstant(std::numeric_limits<Scalar>::quiet_NaN());
    y_bounds_.setConstant(std::numeric_limits<Scalar>::quiet_NaN());
    y_rows_.setConstant(std::numeric_limits<Scalar>::quiet_NaN());
  }

  // Constraint ids: 0..N-1 bounds on x(i), N..N+M-1 rows of A.
  Scalar lowerOf(const QpProblem<N, M>& p, int id) const { return id < N ? p.lb(id) : p.lbA(id - N); }
  Scalar upperOf(const QpProblem<N, M>& p, int id) const { return id < N ? p.ub(id) : p.ubA(id - N); }
  bool isEquality(const QpProblem<N, M>& p, int id) const { return lowerOf(p, id) == upperOf(p, id); }
  // b of n'x >= b for the given side.
  Scalar rhsOf(const QpProblem<N, M>& p, int id, int side) const {
    return side == kLower ? lowerOf(p, id) : -upperOf(p, id);
  }
  // n'x for the given side.
  Scalar normalDot(const QpProblem<N, M>& p, int id, int side, const VecN& v) const {
    const Scalar ax = id < N ? v(id) : rowDot(p, id - N, v);
    return side == kLower ? ax : -ax;
  }
  // A.row(i) v; a row of at most kSparseRow nonzeros (the MPC's absolute-input form,
  // qp_input_form.hpp: two) is summed over them only, in column order as the dense product.
  Scalar rowDot(const QpProblem<N, M>& p, int i, const VecN& v) const {
    if (row_nnz_[i] > kSparseRow) return p.A.row(i).dot(v);
    Scalar sum = 0;
    for (int k = 0; k < row_nnz_[i]; ++k) sum += p.A(i, row_col_[i][k]) * v(row_col_[i][k]);
    return sum;
  }
  // d = J' n for the given side; bounds need one row of J only.
  void projectNormal(const QpProblem<N, M>& p, int id, int side, VecN& d) {
    if (id < N) {
      factor_.projectUnit(id, static_cast<Scalar>(side), d);
    } else {
      const int i = id - N;
      if (row_nnz_[i] <= kSparseRow) {  // J' n from the rows of J the normal's nonzeros select
        d.setZero();
        for (int k = 0; k < row_nnz_[i]; ++k) {
          const int c = row_col_[i][k];
          factor_.addRowOfJ(c, static_cast<Scalar>(side) * p.A(i, c), d);
        }
        return;
      }
      normal_ = static_cast<Scalar>(side) * p.A.row(i).transpose();
      factor_.project(normal_, d);
    }
  }

  QpStatus run(const QpProblem<N, M>& p) {
    shift_ = 0;
    if (!factorizeAndMinimize(p, 0)) {
      // Rounding can make a positive definite H look indefinite: in single precision the MPC's
      // QPs have cond(H) x eps ~ 1 (docs/qp.md "Float"). One retry on H + shift I, the shift of
      // the size of that rounding (N eps max|H_ii|: 2.7 at the MPC's 1.5e6 in float, 1e-8 in
      // double). A truly indefinite H stays indefinite and is reported.
      const Scalar shift = static_cast<Scalar>(N) * std::numeric_limits<Scalar>::epsilon() *
                           p.H.diagonal().cwiseAbs().maxCoeff();
      if (!(shift > 0) || !std::isfinite(shift) || !factorizeAndMinimize(p, shift)) return QpStatus::NumericalFailure;
      shift_ = shift;
    }
    x_ = x_unc_;
    is_active_.fill(0);
    const QpStatus warm = warmStart(p);
    if (warm != QpStatus::Solved) return finish(warm);
    return finish(dualIterations(p));
  }

  // H + shift I = L L', J = L^-T and the unconstrained minimizer x_unc = -J J' f. False when the
  // Cholesky factorization fails or J is not finite (checked only when x_unc is not: see
  // ActiveSetFactor::jFinite).
  bool factorizeAndMinimize(const QpProblem<N, M>& p, Scalar shift) {
    if (!factor_.factorize(p.H, shift)) return false;
    factor_.unconstrainedMinimizer(p.f, tmp_, x_unc_);
    return ActiveSetFactor<N>::template allFiniteFast<N>(x_unc_.data()) || factor_.jFinite();
  }

  // Adds the remembered constraints that the current point violates (equalities always; a set
  // of more than kWarmFilterMax: all of them) as equalities, then drops wrong-sign multipliers
  // one at a time until the equality-constrained minimizer is dual feasible; again from that
  // point with the remembered constraints not yet tried, until no more is violated. Solved here means "go on". A remembered constraint that
  // holds is left to the dual iterations: where the set moved (the shifted set is the wrong
  // one, docs/qp.md "Warm start") adding it costs an add and a drop, and the cold start
  // spends nothing on it.
  QpStatus warmStart(const QpProblem<N, M>& p) {
    const bool filter = warm_count_ <= kWarmFilterMax;
    bool tried[N] = {};
    for (;;) {
      bool added = false;
      for (int k = 0; k < warm_count_; ++k) {
        if (tried[k]) continue;
        const int id = warm_id_[k];
        const int side = warm_side_[k];
        if (filter && !isEquality(p, id)) {
          const Scalar b = rhsOf(p, id, side);
          if (!(b - normalDot(p, id, side, x_) > kFeasTol * (1 + std::abs(b)))) continue;
        }
        tried[k] = true;
        projectNormal(p, id, side, d_);
        const int q = factor_.active();
        const Scalar d2_sq = d_.tail(N - q).squaredNorm();
        if (!(d2_sq > kDepTol * kDepTol * d_.squaredNorm())) continue;  // dependent: skip
        factor_.add(d_);
        active_id_[q] = id;
        active_side_[q] = static_cast<std::int8_t>(side);
        is_active_[id] = static_cast<std::int8_t>(side);
        added = true;
      }
      if (!added) break;
      while (factor_.active() > 0) {
        equalityMinimizer(p);
        int worst = -1;
        Scalar worst_u = 0;
        const Scalar u_tol = kFeasTol * (1 + u_.head(factor_.active()).cwiseAbs().maxCoeff());
        for (int k = 0; k < factor_.active(); ++k) {
          if (isEquality(p, active_id_[k])) continue;
          if (u_(k) < -u_tol && u_(k) < worst_u) {
            worst_u = u_(k);
            worst = k;
          }
        }
        if (worst < 0) break;
        if (iterations_ >= MaxIter) return QpStatus::MaxIterations;
        dropActive(worst);
        ++iterations_;
      }
      if (factor_.active() == 0) x_ = x_unc_;  // every remembered constraint was dropped
    }
    for (int k = 0; k < factor_.active(); ++k)
      if (!isEquality(p, active_id_[k])) u_(k) = u_(k) > 0 ? u_(k) : 0;
    return QpStatus::Solved;
  }

  // Minimizer of the objective with the active constraints as equalities N'x = b:
  // u = R^-1 R^-T (b - N'x_unc), x = x_unc + J1 R^-T (b - N'x_unc).
  void equalityMinimizer(const QpProblem<N, M>& p) {
    const int q = factor_.active();
    for (int k = 0; k < q; ++k)
      w_(k) = rhsOf(p, active_id_[k], active_side_[k]) - normalDot(p, active_id_[k], active_side_[k], x_unc_);
    factor_.solveUpperTransposed(w_, v_);
    factor_.solveUpper(v_, u_);
    x_ = x_unc_;
    factor_.addRangeStep(v_, x_);
  }

  void dropActive(int k) {
    const int q = factor_.active();
    is_active_[active_id_[k]] = 0;
    for (int j = k; j < q - 1; ++j) {
      active_id_[j] = active_id_[j + 1];
      active_side_[j] = active_side_[j + 1];
      u_(j) = u_(j + 1);
    }
    factor_.drop(k);
  }

  // Most violated inactive constraint, violation scaled by |n|; -1 if none beyond tolerance.
  int mostViolated(const QpProblem<N, M>& p, int& side) {
    int best = -1;
    Scalar best_viol = 0;
    for (int i = 0; i < N; ++i) {
      if (is_active_[i] != 0) continue;
      const Scalar below = p.lb(i) - x_(i);
      const Scalar above = x_(i) - p.ub(i);
      if (below > kFeasTol * (1 + std::abs(p.lb(i))) && below > best_viol) {
        best = i, side = kLower, best_viol = below;
      } else if (above > kFeasTol * (1 + std::abs(p.ub(i))) && above > best_viol) {
        best = i, side = kUpper, best_viol = above;
      }
    }
    if (all_rows_sparse_) {
      for (int i = 0; i < M; ++i) ax_(i) = rowDot(p, i, x_);
    } else {
      ax_.noalias() = p.A * x_;
    }
    for (int i = 0; i < M; ++i) {
      if (is_active_[N + i] != 0) continue;
      const Scalar ax = ax_(i);
      const Scalar below = p.lbA(i) - ax;
      const Scalar above = ax - p.ubA(i);
      const Scalar scale = row_norm_(i) > 0 ? 1 / row_norm_(i) : 1;  // a zero row stays selectable
      if (below > kFeasTol * (1 + std::abs(p.lbA(i))) && below * scale > best_viol) {
        best = N + i, side = kLower, best_viol = below * scale;
      } else if (above > kFeasTol * (1 + std::abs(p.ubA(i))) && above * scale > best_viol) {
        best = N + i, side = kUpper, best_viol = above * scale;
      }
    }
    return best;
  }

  // Goldfarb-Idnani steps 1-3 from a dual-feasible start (x minimizes over the active set).
  QpStatus dualIterations(const QpProblem<N, M>& p) {
    for (;;) {
      int side = kLower;
      const int id = mostViolated(p, side);  // step 1: choose violated constraint
      if (id < 0) return QpStatus::Solved;
      // The constraint being added carries a multiplier from its first partial step on.
      pending_id_ = id;
      pending_side_ = side;
      pending_u_ = 0;
      for (;;) {
        if (iterations_ >= MaxIter) return QpStatus::MaxIterations;
        // step 2a: primal direction z = J2 d2, dual direction r = R^-1 d1, d = J'n.
        projectNormal(p, id, side, d_);
        const Scalar nz = factor_.stepDirections(d_, z_, r_);
        if (!std::isfinite(nz)) return QpStatus::NumericalFailure;
        const int q = factor_.active();
        // step 2b: partial (dual) step t1 keeps active inequality multipliers >= 0.
        Scalar t1 = std::numeric_limits<Scalar>::infinity();
        int blocking = -1;
        for (int k = 0; k < q; ++k) {
          if (r_(k) > 0 && !isEquality(p, active_id_[k]) && u_(k) / r_(k) < t1) {
            t1 = u_(k) / r_(k);
            blocking = k;
          }
        }
        // Full (primal) step t2 = -s / n'z makes the constraint hold with equality.
        const bool dependent = !(nz > kDepTol * kDepTol * d_.squaredNorm());
        const Scalar slack = normalDot(p, id, side, x_) - rhsOf(p, id, side);
        const Scalar t2 = dependent ? std::numeric_limits<Scalar>::infinity() : -slack / nz;
        if (dependent && blocking < 0) return QpStatus::Infeasible;  // step 2c: no dual ray bound
        const Scalar t = t2 < t1 ? t2 : t1;
        if (!dependent) x_ += t * z_;
        for (int k = 0; k < q; ++k) {
          u_(k) -= t * r_(k);
          if (u_(k) < 0 && !isEquality(p, active_id_[k])) u_(k) = 0;
        }
        pending_u_ += t;
        ++iterations_;
        if (!dependent && t2 <= t1) {
          factor_.add(d_);  // full step: the violated constraint joins the active set
          active_id_[q] = id;
          active_side_[q] = static_cast<std::int8_t>(side);
          u_(q) = pending_u_;
          pending_id_ = -1;
          is_active_[id] = static_cast<std::int8_t>(side);
          break;
        }
        dropActive(blocking);  // partial step: blocking constraint leaves, same id again
      }
      if (!x_.allFinite()) return QpStatus::NumericalFailure;
    }
  }

  // Multipliers in the caller's convention y = -side * u, and a final finiteness check. A
  // constraint still being added when the iterations stopped reports its partial multiplier.
  QpStatus finish(QpStatus status) {
    y_bounds_.setZero();
    y_rows_.setZero();
    for (int k = 0; k < factor_.active(); ++k) setMultiplier(active_id_[k], active_side_[k], u_(k));
    if (pending_id_ >= 0) setMultiplier(pending_id_, pending_side_, pending_u_);
    if (status != QpStatus::NumericalFailure &&
        !(x_.allFinite() && y_bounds_.allFinite() && y_rows_.allFinite())) {
      return QpStatus::NumericalFailure;
    }
    return status;
  }

  void setMultiplier(int id, int side, Scalar u) {
    const Scalar y = -static_cast<Scalar>(side) * u;
    if (id < N) {
      y_bounds_(id) = y;
    } else {
      y_rows_(id - N) = y;
    }
  }

  void rememberActiveSet() {
    warm_count_ = factor_.active();
    for (int k = 0; k < warm_count_; ++k) {
      warm_id_[k] = active_id_[k];
      warm_side_[k] = active_side_[k];
    }
  }

  ActiveSetFactor<N> factor_;
  VecN x_, x_unc_, y_bounds_;
  VecM y_rows_, row_norm_, ax_;
  // Sparsity of A's rows, found by isValid(): nonzero count (kSparseRow + 1: dense) and columns.
  static constexpr int kSparseRow = 2;
  std::array<std::int8_t, M> row_nnz_ = {};
  std::int16_t row_col_[M][kSparseRow] = {};
  bool all_rows_sparse_ = false;
  // The last well-formed declared row pattern and its rows by column (declaredPatternHolds()).
  QpRowPattern<M> pattern_;
  std::int16_t pattern_start_[N + 1] = {};
  std::int16_t pattern_rows_[M * kSparseRow] = {};
  VecN d_, z_, r_, u_, w_, v_, tmp_, normal_;  // scratch of one iteration
  std::int16_t active_id_[N] = {};
  std::int8_t active_side_[N] = {};
  std::array<std::int8_t, N + M> is_active_ = {};  // side of each active constraint, 0 inactive
  std::int16_t warm_id_[N] = {};
  std::int8_t warm_side_[N] = {};
  int warm_count_ = 0;
  int iterations_ = 0;
  Scalar shift_ = 0;
  int pending_id_ = -1;
  int pending_side_ = kLower;
  Scalar pending_u_ = 0;
};

}  // namespace lmpc
