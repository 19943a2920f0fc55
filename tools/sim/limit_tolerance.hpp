// How far beyond an actuator bound, recomputed here in double, a command may read and still be
// inside it: the controller computes in Scalar (double, or float in the single-precision
// build), and a bound u_prev + rate * T it meets exactly in Scalar can read a few units of the
// Scalar's last place beyond the same bound in double. Tolerance: 1e-9 plus 4 ulp of the
// operands' magnitude.
#pragma once

#include <algorithm>
#include <cmath>
#include <limits>

#include "control/scalar.hpp"

namespace lmpc::sim {

inline double limitTolerance(double a, double b) {
  return 1e-9 + 4.0 * std::numeric_limits<Scalar>::epsilon() * std::max({1.0, std::abs(a), std::abs(b)});
}

}  // namespace lmpc::sim
