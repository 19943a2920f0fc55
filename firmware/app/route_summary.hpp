// One-line texts about a conditioned route, for people: the summary that `lmpc-ecu --check`
// and `tools/sil` print, and the reason of a refusal with its location.
#pragma once

#include <cstddef>

#include "control/route_conditioning.hpp"

namespace lmpc::app {

// "1402 points -> 9216 samples every 0.500 m, 4607.9 m, closed (gap 4.98 m), max curvature
//  0.0870 1/m (R 11.5 m) at s 1234.5 m (x 12.3, y 45.6), speed 6.6..16.7 m/s"
void formatRouteSummary(const RouteReport& r, char* buf, std::size_t size);

// Why conditioning refused the route, with the point or place it concerns.
void formatRouteRefusal(const RouteReport& r, char* buf, std::size_t size);

}  // namespace lmpc::app
