// Tests' way to put a polyline into a ReferencePath: the firmware's route conditioner with the
// default options (a scratch of the path's capacity on the test's heap).
#pragma once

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

// A horizon's reference: arc length and speed at each of its Np + 1 steps.
struct RefSequence {
  std::vector<Scalar> s_m, v_mps;
};

// The one an LtvMpc sampled in its last step.
template <class Mpc>
RefSequence referenceOf(const Mpc& mpc) {
  RefSequence r;
  for (int i = 0; i <= Mpc::Np; ++i) {
    r.s_m.push_back(mpc.referenceArcLength_m(i));
    r.v_mps.push_back(mpc.referenceSpeed_mps(i));
  }
  return r;
}

// A constant speed from s0 on (no profile, no ramp).
inline RefSequence constantReference(Scalar s0_m, Scalar v_mps, Scalar period_s, int steps) {
  RefSequence r;
  for (int i = 0; i <= steps; ++i) {
    r.s_m.push_back(s0_m + v_mps * period_s * static_cast<Scalar>(i));
    r.v_mps.push_back(v_mps);
  }
  return r;
}

}  // namespace lmpc::test
