// Factorization of the active set of the Goldfarb-Idnani dual method (Goldfarb & Idnani 1983,
// Math. Prog. 27): H = L L', J = L^-T Q, and J' N = [R; 0] for the q active normals N.
// The first q columns J1 of J span H^-1 range(N); the rest J2 span the null space of N'.
#pragma once

#include <Eigen/Core>

#include "control/scalar.hpp"

namespace lmpc {

template <int N>
class ActiveSetFactor {
 public:
  using VecN = Eigen::Matrix<Scalar, N, 1>;
  using MatNN = Eigen::Matrix<Scalar, N, N>;

  // H = L L' (lower triangle of H read), then J = L^-T, no active constraint. R holds L
  // meanwhile; it is overwritten by the first add. False if H is not numerically SPD.
  // Cholesky of h + shift I (shift 0: h itself).
  bool factorize(const MatNN& h, Scalar shift = 0) {
    // Hand-written on purpose: Eigen's LLT and triangular solve on a 30x30 block go through
    // the blocked kernels, which link malloc into the bare-metal image (tools/memcheck).
    MatNN& l = r_;
    for (int j = 0; j < N; ++j) {
      Scalar pivot = h(j, j) + shift;
      for (int k = 0; k < j; ++k) pivot -= l(j, k) * l(j, k);
      if (!(pivot > 0) || !std::isfinite(pivot)) return false;
      const Scalar l_jj = std::sqrt(pivot);
      l(j, j) = l_jj;
      for (int i = j + 1; i < N; ++i) {
        Scalar s = h(i, j);
        for (int k = 0; k < j; ++k) s -= l(i, k) * l(j, k);
        l(i, j) = s / l_jj;
      }
    }
    // Column c of L^-1 by forward substitution L y = e_c; J = L^-T takes it as row c.
    j_.setZero();
    for (int c = 0; c < N; ++c) {
      j_(c, c) = 1 / l(c, c);
      for (int i = c + 1; i < N; ++i) {
        Scalar s = 0;
        for (int k = c; k < i; ++k) s -= l(i, k) * j_(c, k);
        j_(c, i) = s / l(i, i);
      }
    }
    q_ = 0;
    return j_.allFinite();
  }

  int active() const { return q_; }
  const MatNN& j() const { return j_; }

  // d = J' n for a general normal n.
  void project(const VecN& n, VecN& d) const { d.noalias() = j_.transpose() * n; }
  // d = J' (sign e_i) for a bound normal: one row of J.
  void projectUnit(int i, Scalar sign, VecN& d) const { d = sign * j_.row(i).transpose(); }

  // z = J2 d2 (primal step direction) and r = R^-1 d1 (dual step direction, first q entries).
  // Returns n'z = |d2|^2, which is >= 0 and 0 exactly when n is dependent on the active normals.
  Scalar stepDirections(const VecN& d, VecN& z, VecN& r) const {
    z.setZero();
    Scalar d2_sq = 0;
    for (int k = q_; k < N; ++k) {
      z += d(k) * j_.col(k);
      d2_sq += d(k) * d(k);
    }
    solveUpper(d, r);
    return d2_sq;
  }

  // r = R^-1 v on the first q entries (back substitution).
  void solveUpper(const VecN& v, VecN& r) const {
    for (int i = q_ - 1; i >= 0; --i) {
      Scalar s = v(i);
      for (int k = i + 1; k < q_; ++k) s -= r_(i, k) * r(k);
      r(i) = s / r_(i, i);
    }
  }

  // v = R^-T w on the first q entries (forward substitution, R' is lower triangular).
  void solveUpperTransposed(const VecN& w, VecN& v) const {
    for (int i = 0; i < q_; ++i) {
      Scalar s = w(i);
      for (int k = 0; k < i; ++k) s -= r_(k, i) * v(k);
      v(i) = s / r_(i, i);
    }
  }

  // x += J1 v: the move inside range(H^-1 N) used by the equality-constrained minimizer.
  void addRangeStep(const VecN& v, VecN& x) const {
    for (int k = 0; k < q_; ++k) x += v(k) * j_.col(k);
  }

  // Appends the normal whose projection is d = J' n: Givens rotations zero d(q+1..N-1) from the
  // bottom up (J <- J G'), d(0..q) becomes the new column of R. d is consumed.
  void add(VecN& d) {
    for (int k = N - 1; k > q_; --k) {
      Scalar c, s;
      if (!givens(d(k - 1), d(k), c, s)) continue;
      d(k - 1) = c * d(k - 1) + s * d(k);
      d(k) = 0;
      rotateColumns(k - 1, k, c, s);
    }
    r_.col(q_).head(q_ + 1) = d.head(q_ + 1);
    r_.col(q_).tail(N - q_ - 1).setZero();
    ++q_;
  }

  // Removes active normal at position k: shift R's columns left, then restore the upper
  // triangle of the Hessenberg part with row rotations (R <- G R, J <- J G').
  void drop(int k) {
    for (int c = k; c < q_ - 1; ++c) r_.col(c).head(c + 2) = r_.col(c + 1).head(c + 2);
    --q_;
    for (int i = k; i < q_; ++i) {
      Scalar c, s;
      if (!givens(r_(i, i), r_(i + 1, i), c, s)) continue;
      r_(i, i) = c * r_(i, i) + s * r_(i + 1, i);
      r_(i + 1, i) = 0;
      for (int col = i + 1; col < q_; ++col) {
        const Scalar a = r_(i, col);
        const Scalar b = r_(i + 1, col);
        r_(i, col) = c * a + s * b;
        r_(i + 1, col) = -s * a + c * b;
      }
      rotateColumns(i, i + 1, c, s);
    }
  }

 private:
  // Rotation [c s; -s c] mapping (a, b) to (h, 0); false when b is already zero.
  static bool givens(Scalar a, Scalar b, Scalar& c, Scalar& s) {
    if (b == 0) return false;
    Scalar h = std::sqrt(a * a + b * b);  // entries are O(1/sqrt(lambda_min)): no overflow
    if (!(h > 0)) h = std::hypot(a, b);  // both squares underflowed (float)
    if (!(h > 0)) return false;
    c = a / h;
    s = b / h;
    return true;
  }

  void rotateColumns(int i, int k, Scalar c, Scalar s) {
    for (int row = 0; row < N; ++row) {
      const Scalar a = j_(row, i);
      const Scalar b = j_(row, k);
      j_(row, i) = c * a + s * b;
      j_(row, k) = -s * a + c * b;
    }
  }

  MatNN j_;
  MatNN r_;
  int q_ = 0;
};

}  // namespace lmpc
