// Tests' way to put a polyline into a ReferencePath: the firmware's route conditioner with the
// default options (a scratch of the path's capacity on the test's heap).
#pragma once

#include <memory>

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

}  // namespace lmpc::test
