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
  // meanwhile; it is overwritten by the first add. False if H is not numerically SPD (a
  // non-positive or non-finite pivot: any non-finite value in L's row i reaches pivot i, so a
  // true return means L and the lower triangle of H are finite). J is not checked here: see
  // jFinite(). Cholesky of h + shift I (shift 0: h itself).
  bool factorize(const MatNN& h, Scalar shift = 0) {
    // Hand-written on purpose: Eigen's LLT and triangular solve on a 30x30 block go through
    // the blocked kernels, which link malloc into the bare-metal image (tools/memcheck).
    // Column-major throughout: blocks of kBlock consecutive rows of one column are accumulated
    // in registers over all the columns before it (loads only, contiguous, vectorized), in the
    // textbook order of operations (each entry sums its terms in the same order, so the
    // rounding of the row-wise loops).
    Scalar* const l = r_.data();
    for (int j = 0; j < N; ++j) {
      // Left-looking: column j of L = (h(j:N, j) - sum_k l(j, k) l(j:N, k)) / l(j, j).
      Scalar* const lj = l + j * N;
      const Scalar* const hj = h.data() + j * N;
      for (int i0 = j; i0 < N; i0 += kBlock)
        forBlock(N - i0, [&](auto b) { choleskyBlock<decltype(b)::value>(l, j, i0, hj, lj, i0 == j ? shift : Scalar(0)); });
      const Scalar pivot = lj[j];
      if (!(pivot > 0) || !std::isfinite(pivot)) return false;
      const Scalar l_jj = std::sqrt(pivot);
      lj[j] = l_jj;
      for (int i = j + 1; i < N; ++i) lj[i] /= l_jj;
    }
    // J = L^-T is upper triangular: L' J = I gives column i of J from the columns before it,
    // J(0:i, i) = -(sum_k l(i, k) J(0:i, k)) / l(i, i), J(i, i) = 1 / l(i, i). Each entry sums
    // in the order of the forward substitution L y = e_c (terms of the zeros below J's diagonal
    // inside a block add nothing).
    Scalar* const jm = j_.data();
    for (int i = 0; i < N; ++i) {
      Scalar* const ji = jm + i * N;
      const Scalar l_ii = l[i + i * N];
      for (int c0 = 0; c0 < i; c0 += kBlock)
        forBlock(i - c0, [&](auto b) { inverseBlock<decltype(b)::value>(l, jm, i, c0, l_ii, ji); });
      ji[i] = 1 / l_ii;
      for (int c = i + 1; c < N; ++c) ji[c] = 0;
    }
    q_ = 0;
    return true;
  }

  // Every entry of J finite. After a successful factorize() only a non-finite J can make
  // the unconstrained minimizer -J J' f of finite f non-finite (J(c, c) > 0 multiplies every
  // column's contribution), so callers check that vector and ask this only when it fails.
  bool jFinite() const { return allFiniteFast<N * N>(j_.data()); }

  // Unconstrained minimizer x = -H^-1 f = -J J' f right after factorize(): J is upper
  // triangular then, so only its upper triangle is read. tmp is scratch.
  void unconstrainedMinimizer(const VecN& f, VecN& tmp, VecN& x) const {
    for (int c = 0; c < N; ++c) tmp(c) = j_.col(c).head(c + 1).dot(f.head(c + 1));
    x.setZero();
    for (int c = 0; c < N; ++c) x.head(c + 1) -= tmp(c) * j_.col(c).head(c + 1);
  }

  // Finiteness of n values in one sweep: v * 0 is 0 for a finite v and NaN otherwise; four
  // independent sums so that the loop vectorizes without reassociating anything.
  template <int Count>
  static bool allFiniteFast(const Scalar* v) {
    constexpr int kQuads = Count / 4 * 4;
    Scalar s0 = 0, s1 = 0, s2 = 0, s3 = 0;
    for (int i = 0; i < kQuads; i += 4) {
      s0 += v[i] * 0;
      s1 += v[i + 1] * 0;
      s2 += v[i + 2] * 0;
      s3 += v[i + 3] * 0;
    }
    for (int i = kQuads; i < Count; ++i) s0 += v[i] * 0;
    return (s0 + s1) + (s2 + s3) == 0;
  }

  int active() const { return q_; }
  const MatNN& j() const { return j_; }

  // d = J' n for a general normal n.
  void project(const VecN& n, VecN& d) const { d.noalias() = j_.transpose() * n; }
  // d = J' (sign e_i) for a bound normal: one row of J.
  void projectUnit(int i, Scalar sign, VecN& d) const { d = sign * j_.row(i).transpose(); }
  // d += a J(i, :)': one nonzero a at i of a sparse normal.
  void addRowOfJ(int i, Scalar a, VecN& d) const { d += a * j_.row(i).transpose(); }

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
  static constexpr int kBlock = 8;  // rows held in registers by the factorization's blocks

  template <int B>
  struct BlockSize {
    static constexpr int value = B;
  };
  // f(BlockSize<min(n, kBlock)>) with the size known at compile time (n >= 1).
  template <class F>
  static void forBlock(int n, F&& f) {
    switch (n < kBlock ? n : kBlock) {
      case 1: f(BlockSize<1>{}); break;
      case 2: f(BlockSize<2>{}); break;
      case 3: f(BlockSize<3>{}); break;
      case 4: f(BlockSize<4>{}); break;
      case 5: f(BlockSize<5>{}); break;
      case 6: f(BlockSize<6>{}); break;
      case 7: f(BlockSize<7>{}); break;
      default: f(BlockSize<kBlock>{}); break;
    }
  }
  static_assert(kBlock == 8, "forBlock dispatches 1..8");

  // Rows i0..i0+B-1 of column j of L before the division by l(j, j): h(i, j) (plus `add`
  // on the first row) minus l(i, k) l(j, k) for k = 0..j-1 in that order.
  template <int B>
  static void choleskyBlock(const Scalar* l, int j, int i0, const Scalar* hj, Scalar* lj, Scalar add) {
    Scalar acc[B];
    for (int t = 0; t < B; ++t) acc[t] = hj[i0 + t];
    acc[0] += add;
    for (int k = 0; k < j; ++k) {
      const Scalar m = l[j + k * N];
      const Scalar* lk = l + k * N + i0;
      for (int t = 0; t < B; ++t) acc[t] -= lk[t] * m;
    }
    for (int t = 0; t < B; ++t) lj[i0 + t] = acc[t];
  }

  // Rows c0..c0+B-1 of column i of J: -(sum over k = c0..i-1 of l(i, k) J(c, k)) / l(i, i).
  template <int B>
  static void inverseBlock(const Scalar* l, const Scalar* jm, int i, int c0, Scalar l_ii, Scalar* ji) {
    Scalar acc[B] = {};
    for (int k = c0; k < i; ++k) {
      const Scalar m = l[i + k * N];
      const Scalar* jk = jm + k * N + c0;
      for (int t = 0; t < B; ++t) acc[t] -= m * jk[t];
    }
    for (int t = 0; t < B; ++t) ji[c0 + t] = acc[t] / l_ii;
  }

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
