// The MPC's QP in absolute inputs, scaled: the same problem, conditioned for single precision.
//
// LtvMpc condenses in the paper's increment form (eqs. 36-40): x = [du_0; ...; du_{Nc-1}],
// bounds du_min <= x_i <= du_max, rows u_min - u_prev <= S x <= u_max - u_prev with
// S = kron(lower-triangular ones(Nc), I_m). The steering increments enter every later step
// through S, so H has one eigenvalue ~1e7 above its smallest (cond(H) 6e5..4e7 on the closed-loop
// dumps, docs/qp.md "Float"): beyond a float Cholesky (cond x eps ~ 1).
//
// In y = S x (the inputs relative to u_prev) the roles swap: the input box becomes a bound on y
// and the increment box a row, x = S^-1 y, with S^-1 = I - E (E: one block of m below the
// diagonal). With y = d . z (d a power of two per variable, 1/sqrt(H_y(i,i)) rounded to the
// nearest power, so every scaling is exact in binary floating point), the solver works on
//   H_z = D S^-T H S^-1 D,  f_z = D S^-T f,  lbA/d <= z <= ubA/d,  lb <= S^-1 D z <= ub,
// the same dimensions, the same warm-start indices one horizon step apart. Measured on 101 dumped
// QPs of dlc 50 km/h lmpc: cond 2.1e7 median -> 1.2e5 (tools: docs/qp.md "Input form").
// Cost: O(N^2), about 4 N^2 additions, no allocation.
#pragma once

#include <cmath>
#include <cstdint>

#include "control/qp_types.hpp"

namespace lmpc {

template <int N, int M, int Nu>
struct AbsoluteInputForm {
  static_assert(N == M, "the absolute form swaps the N bounds and the M rows: needs N == M");
  static_assert(N % Nu == 0, "variables are whole horizon steps of Nu inputs");
  using Problem = QpProblem<N, M>;
  using VecN = Eigen::Matrix<Scalar, N, 1>;

  VecN d = VecN::Ones();  // y = d . z, powers of two

  // In place: p holds the increment form with A = S on entry, the scaled absolute form on return.
  void fromIncrements(Problem& p) {
    // H_y = S^-T H S^-1: G = H S^-1 (column j minus column j + Nu), then H_y = S^-T G (row i
    // minus row i + Nu), then D H_y D. One pass down each column (contiguous) with the same
    // operations on each entry as the textbook order: column, then row, then scale.
    Scalar* const h = p.H.data();
    for (int i = 0; i < N; ++i) d(i) = powerOfTwoScale(diagonalOfHy(h, i));
    Scalar g[N];
    for (int j = 0; j < N; ++j) {
      Scalar* const hj = h + j * N;
      if (j + Nu < N) {
        const Scalar* const hn = h + (j + Nu) * N;
        for (int i = 0; i < N; ++i) g[i] = hj[i] - hn[i];
      } else {
        for (int i = 0; i < N; ++i) g[i] = hj[i];
      }
      for (int i = 0; i + Nu < N; ++i) g[i] -= g[i + Nu];
      const Scalar dj = d(j);
      for (int i = 0; i < N; ++i) hj[i] = g[i] * (d(i) * dj);
    }
    for (int i = 0; i + Nu < N; ++i) p.f(i) -= p.f(i + Nu);
    p.f = p.f.cwiseProduct(d);
    // Swap the boxes: the input box (rows) becomes the bound on z, the increment box the rows.
    for (int i = 0; i < N; ++i) {
      const Scalar lo_inc = p.lb(i), hi_inc = p.ub(i);
      p.lb(i) = p.lbA(i) / d(i);
      p.ub(i) = p.ubA(i) / d(i);
      p.lbA(i) = lo_inc;
      p.ubA(i) = hi_inc;
    }
    // Rows S^-1 D: x_i = d_i z_i - d_{i-Nu} z_{i-Nu}. A was S (ones on and below the block
    // diagonal); only these two entries per row stay.
    p.A.setZero();
    for (int i = 0; i < N; ++i) {
      p.A(i, i) = d(i);
      if (i >= Nu) p.A(i, i - Nu) = -d(i - Nu);
    }
    // ... and so declared to the solver (qp_types.hpp), which then need not look for them.
    for (int i = 0; i < N; ++i) {
      p.rows.count[i] = static_cast<std::int8_t>(i >= Nu ? 2 : 1);
      p.rows.col[i][0] = static_cast<std::int16_t>(i >= Nu ? i - Nu : i);
      p.rows.col[i][1] = static_cast<std::int16_t>(i);
    }
  }

  // The increments x = S^-1 (d . z) of a solution z of the scaled absolute form.
  VecN incrementsOf(const VecN& z) const {
    VecN x;
    for (int i = 0; i < N; ++i) x(i) = d(i) * z(i) - (i >= Nu ? d(i - Nu) * z(i - Nu) : Scalar(0));
    return x;
  }

  // The scaled absolute form's z of increments x (for a warm plan, tests).
  VecN scaledOf(const VecN& x) const {
    VecN z;
    Scalar y[Nu] = {};
    for (int i = 0; i < N; ++i) {
      y[i % Nu] += x(i);
      z(i) = y[i % Nu] / d(i);
    }
    return z;
  }

 private:
  // H_y(i, i) from H, in the order fromIncrements() computes it: G(i, i) = H(i, i) - H(i, i + Nu),
  // G(i + Nu, i) = H(i + Nu, i) - H(i + Nu, i + Nu), H_y(i, i) = G(i, i) - G(i + Nu, i).
  static Scalar diagonalOfHy(const Scalar* h, int i) {
    if (i + Nu >= N) return h[i + i * N];
    const int n = i + Nu;
    return (h[i + i * N] - h[i + n * N]) - (h[n + i * N] - h[n + n * N]);
  }

  // 2^round(-log2(sqrt(h))): exact to apply; 1 for a diagonal that is not positive and finite
  // (the solver then reports the problem as it would have).
  static Scalar powerOfTwoScale(Scalar h) {
    if (!(h > 0) || !std::isfinite(h)) return 1;
    int e = 0;
    (void)std::frexp(h, &e);  // h = m 2^e, m in [0.5, 1)
    return std::ldexp(Scalar(1), -(e / 2));
  }
};

}  // namespace lmpc
