// Tests' way to put a polyline into a ReferencePath: the firmware's route conditioner with the
// default options (a scratch of the path's capacity on the test's heap).
#pragma once

#include <algorithm>
#include <memory>
#include <vector>

#include "control/route_conditioning.hpp"

namespace lmpc::test {

template <int C>
PathStatus loadPath(ReferencePath<C>& path, const Scalar* x_m, const Scalar* y_m, int n, Scalar wheelbase_m,
                    ClosedMode closed = ClosedMode::Auto) {
  auto scratch = std::make_unique<RouteConditioner<C>>();
  RouteOptions o;
  o.closed = closed;
  return loadRoute(path, *scratch, x_m, y_m, n, wheelbase_m, o).status;
}

template <int C>
PathStatus loadPath(ReferencePath<C>& path, const Scalar* x_m, const Scalar* y_m, int n, Scalar wheelbase_m,
                    const RouteOptions& options) {
  auto scratch = std::make_unique<RouteConditioner<C>>();
  return loadRoute(path, *scratch, x_m, y_m, n, wheelbase_m, options).status;
}

// An open route whose speed profile does not ramp down at its end (tests of the MPC's
// mechanics away from route ends).
inline RouteOptions noEndStop() {
  RouteOptions o;
  o.stop_at_end = false;
  return o;
}

// The reference the MPC samples (docs/routes.md): the route's speed under the cap v_cap,
// reached from the last commanded speed within the increment bounds; each sample lies the
// reference's own distance further along the route.
struct RefSequence {
  std::vector<Scalar> s_m, v_mps;
};
template <class PathT>
RefSequence referenceSequence(const PathT& path, Scalar accel_mps2, Scalar decel_mps2, Scalar period_s, Scalar s0_m,
                              Scalar u_prev_v_mps, Scalar v_cap_mps, int steps) {
  RefSequence r;
  Scalar s = s0_m, v = u_prev_v_mps;
  for (int i = 0; i <= steps; ++i) {
    const Scalar want = std::min(path.sampleAt(s).speed_mps, v_cap_mps);
    v = std::max(Scalar(0), std::min(std::max(want, v - decel_mps2 * period_s), v + accel_mps2 * period_s));
    r.s_m.push_back(s);
    r.v_mps.push_back(v);
    s += v * period_s;
  }
  return r;
}

}  // namespace lmpc::test
