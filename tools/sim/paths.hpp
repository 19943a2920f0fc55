// Reference paths of SCENARIOS.md and user CSV paths, as polylines for the controller.
#pragma once

#include <string>
#include <vector>

namespace lmpc::sim {

struct Polyline {
  std::string name;
  std::vector<double> x_m, y_m;
  std::vector<double> v_mps;  // the file's speed column (empty: none)
};

// `dlc` (double-shifting curve), `sine`, or a route file (docs/routes.md: x, y in metres,
// optional v in m/s). spacing_m is the x step of the analytic paths. Returns false with a
// message naming the problem (for a file, the route loader's one-line message).
bool makePath(const std::string& spec, double spacing_m, Polyline& out, std::string& error);

double dlcY(double x_m);
double sineY(double x_m);

}  // namespace lmpc::sim
