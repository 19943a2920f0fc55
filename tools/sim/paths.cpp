#include "paths.hpp"

#include <cmath>

#include "app/route_file.hpp"

namespace lmpc::sim {

double dlcY(double x_m) {
  const double z1 = 2.4 / 25.0 * (x_m - 27.19) - 1.2;
  const double z2 = 2.4 / 21.95 * (x_m - 56.46) - 1.2;
  return 4.05 / 2.0 * (1.0 + std::tanh(z1)) - 5.7 / 2.0 * (1.0 + std::tanh(z2));
}

double sineY(double x_m) { return 4.0 * std::sin(2.0 * M_PI * x_m / 80.0); }

namespace {
// The analytic paths start a little behind x = 0 so the start pose projects inside the path,
// and run far beyond what 10 s at 50 km/h plus the prediction horizon need.
constexpr double kStartX_m = -10.0;
constexpr double kEndX_m = 450.0;

// The firmware's route file loader (docs/routes.md), so that the SIL reads a file as lmpc-ecu does.
bool loadCsv(const std::string& file, Polyline& out, std::string& error) {
  std::vector<Scalar> x(app::kRouteCapacity), y(app::kRouteCapacity), v(app::kRouteCapacity);
  const app::RouteFileResult r =
      app::readRouteFile(file.c_str(), {x.data(), y.data(), v.data(), app::kRouteCapacity});
  if (r.status != app::RouteFileStatus::Ok) {
    char msg[512];
    app::formatRouteError(r, file.c_str(), msg, sizeof msg);
    error = msg;
    return false;
  }
  out.x_m.assign(x.begin(), x.begin() + r.points);
  out.y_m.assign(y.begin(), y.begin() + r.points);
  if (r.has_speed) out.v_mps.assign(v.begin(), v.begin() + r.points);
  out.name = file;
  return true;
}
}  // namespace

bool makePath(const std::string& spec, double spacing_m, Polyline& out, std::string& error) {
  out = Polyline{};
  if (spec == "dlc" || spec == "sine") {
    out.name = spec;
    for (double x = kStartX_m; x <= kEndX_m + 1e-9; x += spacing_m) {
      out.x_m.push_back(x);
      out.y_m.push_back(spec == "dlc" ? dlcY(x) : sineY(x));
    }
    return true;
  }
  return loadCsv(spec, out, error);
}

}  // namespace lmpc::sim
