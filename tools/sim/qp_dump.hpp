// --dump-qp: one step's QP as one JSON line (H, f, A, bounds, the solver's x and multipliers),
// for tools/qp_check.py and tools/qp_conditioning.py. The same writer for the firmware loop's
// controller (the default run) and the bare controllers (--direct).
#pragma once

#include <iomanip>
#include <ostream>

#include <Eigen/Core>

#include "control/ltv_mpc.hpp"
#include "control/qp_types.hpp"

namespace lmpc::sim {

template <class Derived>
void writeMatrix(std::ostream& os, const Eigen::MatrixBase<Derived>& m) {
  os << '[';
  for (int i = 0; i < m.rows(); ++i) {
    os << (i ? ",[" : "[");
    for (int j = 0; j < m.cols(); ++j) os << (j ? "," : "") << static_cast<double>(m(i, j));
    os << ']';
  }
  os << ']';
}

template <class Derived>
void writeVector(std::ostream& os, const Eigen::MatrixBase<Derived>& v) {
  os << '[';
  for (int i = 0; i < v.size(); ++i) os << (i ? "," : "") << static_cast<double>(v(i));
  os << ']';
}

template <class Mpc>
void dumpMpcQp(std::ostream& os, int step, const Mpc& mpc, const MpcStepResult& r) {
  const auto& p = mpc.problem();
  const auto& s = mpc.solver();
  os << std::setprecision(17) << "{\"step\":" << step << ",\"H\":";
  writeMatrix(os, p.H);
  os << ",\"f\":";
  writeVector(os, p.f);
  os << ",\"A\":";
  writeMatrix(os, p.A);
  os << ",\"lbA\":";
  writeVector(os, p.lbA);
  os << ",\"ubA\":";
  writeVector(os, p.ubA);
  os << ",\"lb\":";
  writeVector(os, p.lb);
  os << ",\"ub\":";
  writeVector(os, p.ub);
  os << ",\"x\":";
  writeVector(os, s.x());
  os << ",\"y_bounds\":";
  writeVector(os, s.yBounds());
  os << ",\"y_rows\":";
  writeVector(os, s.yRows());
  os << ",\"status\":\"" << toString(r.status) << "\",\"iterations\":" << r.iterations << "}\n";
}

}  // namespace lmpc::sim
