// Compiles the QP solver with the firmware flags (-fno-exceptions -fno-rtti, EIGEN_NO_MALLOC).
#include "control/qp_solver.hpp"

namespace lmpc {
template class QpSolver<30, 30, 60>;
template class QpSolver<12, 8, 0>;
}  // namespace lmpc
