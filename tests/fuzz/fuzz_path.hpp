// Fixed reference path of the loop and MPC fuzz targets: 600 m of gentle S-curve, 1 m spacing,
// starting at the origin along +x (the seed generator drives the same path).
#pragma once

#include <cmath>

#include "control/mpc_config.hpp"
#include "control/reference_path.hpp"
#include "control/route_conditioning.hpp"

namespace lmpc::fuzz {

inline constexpr int kFuzzPathPoints = 601;
using FuzzPath = ReferencePath<1024>;

inline double fuzzPathY(double x_m) { return 4.0 * std::sin(x_m / 40.0) + 2.0 * std::sin(x_m / 13.0); }

inline const FuzzPath& fuzzPath() {
  static FuzzPath path;  // host-side harness only: built once per process
  if (!path.loaded()) {
    Scalar x[kFuzzPathPoints], y[kFuzzPathPoints];
    for (int i = 0; i < kFuzzPathPoints; ++i) {
      x[i] = static_cast<Scalar>(i);
      y[i] = static_cast<Scalar>(fuzzPathY(i));
    }
    static RouteConditioner<kFuzzPathPoints> conditioner;
    loadRoute(path, conditioner, x, y, kFuzzPathPoints, MpcConfig{}.wheelbase_m);
  }
  return path;
}

}  // namespace lmpc::fuzz
