// Independent optimality certificate for the QP tests: scaled KKT residuals, computed in double
// from the problem data and the solver's (x, yBounds, yRows) only.
#pragma once

#include <Eigen/Core>
#include <algorithm>
#include <cmath>

#include "control/qp_types.hpp"

namespace lmpc::test {

struct KktResiduals {
  double stationarity = 0;     // |Hx + f + A'yRows + yBounds|inf / (1 + |H|inf|x|inf + |f|inf + |A'|inf|yRows|inf + |yBounds|inf)
  double primal = 0;           // worst bound or row violation / (1 + largest |bound|)
  double complementarity = 0;  // worst y>0 * (ub - v) or -y * (v - lb) / ((1 + |y|inf) (1 + largest |bound|))
  double worst() const { return std::max({stationarity, primal, complementarity}); }
};

template <int N, int M>
KktResiduals kktResiduals(const QpProblem<N, M>& p, const Eigen::Matrix<Scalar, N, 1>& x_s,
                          const Eigen::Matrix<Scalar, N, 1>& yb_s, const Eigen::Matrix<Scalar, M, 1>& yr_s) {
  const Eigen::Matrix<double, N, N> h = p.H.template cast<double>();
  const Eigen::Matrix<double, M, N> a = p.A.template cast<double>();
  const Eigen::Matrix<double, N, 1> f = p.f.template cast<double>(), x = x_s.template cast<double>();
  const Eigen::Matrix<double, N, 1> yb = yb_s.template cast<double>();
  const Eigen::Matrix<double, M, 1> yr = yr_s.template cast<double>();
  const Eigen::Matrix<double, N, 1> lb = p.lb.template cast<double>(), ub = p.ub.template cast<double>();
  const Eigen::Matrix<double, M, 1> lba = p.lbA.template cast<double>(), uba = p.ubA.template cast<double>();
  const Eigen::Matrix<double, M, 1> ax = a * x;
  auto infNorm = [](const auto& m) { return m.rows() * m.cols() == 0 ? 0.0 : m.cwiseAbs().rowwise().sum().maxCoeff(); };

  KktResiduals r;
  const Eigen::Matrix<double, N, 1> grad = h * x + f + a.transpose() * yr + yb;
  r.stationarity = grad.cwiseAbs().maxCoeff() /
                   (1 + infNorm(h) * x.cwiseAbs().maxCoeff() + f.cwiseAbs().maxCoeff() +
                    infNorm(a.transpose()) * yr.cwiseAbs().maxCoeff() + yb.cwiseAbs().maxCoeff());
  const double bound_scale = 1 + std::max({lb.cwiseAbs().maxCoeff(), ub.cwiseAbs().maxCoeff(),
                                           lba.cwiseAbs().maxCoeff(), uba.cwiseAbs().maxCoeff()});
  double viol = 0, comp = 0;
  auto visit = [&](double v, double lo, double hi, double y) {
    viol = std::max({viol, lo - v, v - hi});
    if (y > 0) comp = std::max(comp, y * std::abs(hi - v));
    if (y < 0) comp = std::max(comp, -y * std::abs(v - lo));
  };
  for (int i = 0; i < N; ++i) visit(x(i), lb(i), ub(i), yb(i));
  for (int i = 0; i < M; ++i) visit(ax(i), lba(i), uba(i), yr(i));
  r.primal = viol / bound_scale;
  const double y_scale = 1 + std::max(yb.cwiseAbs().maxCoeff(), yr.cwiseAbs().maxCoeff());
  r.complementarity = comp / (y_scale * bound_scale);
  return r;
}

template <typename Solver, int N, int M>
KktResiduals kktResiduals(const QpProblem<N, M>& p, const Solver& s) {
  return kktResiduals<N, M>(p, s.x(), s.yBounds(), s.yRows());
}

}  // namespace lmpc::test
