#include "sim/route_plan.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

namespace lmpc::sim {

namespace {
constexpr double kDeg_rad = M_PI / 180.0;

double sharpness_1pm2(const CurvatureSegment& g) {
  return g.length_m > 0 ? (g.kappa_end_1pm - g.kappa_start_1pm) / g.length_m : 0.0;
}
double kappaAt(const CurvatureSegment& g, double u_m) {
  return g.kappa_start_1pm + sharpness_1pm2(g) * u_m;
}
double headingAt(const CurvatureSegment& g, double heading0_rad, double u_m) {
  return heading0_rad + g.kappa_start_1pm * u_m + 0.5 * sharpness_1pm2(g) * u_m * u_m;
}

// x, y from u0 to u1 inside one segment: 3-point Gauss-Legendre on steps <= kMaxStep_m, whose
// error (h^7 terms of a heading polynomial of degree 2) is far below a micrometre per lap.
void advance(const CurvatureSegment& g, double heading0_rad, double u0_m, double u1_m,
             double& x_m, double& y_m) {
  if (u1_m <= u0_m) return;
  const int n = std::max(1, static_cast<int>(std::ceil((u1_m - u0_m) / kMaxStep_m - 1e-9)));
  const double h = (u1_m - u0_m) / n;
  const double node = std::sqrt(0.6);
  const double nodes[3] = {-node, 0.0, node};
  const double weights[3] = {5.0 / 9.0, 8.0 / 9.0, 5.0 / 9.0};
  for (int i = 0; i < n; ++i) {
    const double mid = u0_m + (i + 0.5) * h;
    for (int q = 0; q < 3; ++q) {
      const double a = headingAt(g, heading0_rad, mid + nodes[q] * 0.5 * h);
      x_m += 0.5 * h * weights[q] * std::cos(a);
      y_m += 0.5 * h * weights[q] * std::sin(a);
    }
  }
}
}  // namespace

RoutePlan& RoutePlan::straight(double length_m, bool closure) {
  segments.push_back({length_m, 0.0, 0.0, closure});
  return *this;
}

RoutePlan& RoutePlan::corner(double turn_deg, double radius_m, double clothoid_m) {
  const double k = std::copysign(1.0 / radius_m, turn_deg);
  // The two clothoids turn clothoid_m / R together; a negative arc is caught by the checks.
  const double arc_m = (std::fabs(turn_deg) * kDeg_rad - clothoid_m / radius_m) * radius_m;
  segments.push_back({clothoid_m, 0.0, k, false});
  segments.push_back({arc_m, k, k, false});
  segments.push_back({clothoid_m, k, 0.0, false});
  return *this;
}

RoutePlan& RoutePlan::chicane(double turn_deg, double radius_m, double clothoid_m,
                              bool left_first) {
  const double k = (left_first ? 1.0 : -1.0) / radius_m;
  const double arc_m = (turn_deg * kDeg_rad - clothoid_m / radius_m) * radius_m;
  segments.push_back({clothoid_m, 0.0, k, false});
  segments.push_back({arc_m, k, k, false});
  segments.push_back({2.0 * clothoid_m, k, -k, false});
  segments.push_back({arc_m, -k, -k, false});
  segments.push_back({clothoid_m, -k, 0.0, false});
  return *this;
}

double planLength_m(const std::vector<CurvatureSegment>& plan) {
  double length_m = 0.0;
  for (const CurvatureSegment& g : plan) length_m += g.length_m;
  return length_m;
}

double planTurn_rad(const std::vector<CurvatureSegment>& plan) {
  double turn_rad = 0.0;
  for (const CurvatureSegment& g : plan)
    turn_rad += 0.5 * (g.kappa_start_1pm + g.kappa_end_1pm) * g.length_m;
  return turn_rad;
}

Pose integratePlan(const std::vector<CurvatureSegment>& plan, const Pose& start, double ds_m,
                   std::size_t samples, RouteGeometry* out) {
  if (out == nullptr) samples = 0;
  if (out != nullptr) {
    for (auto* v : {&out->s_m, &out->x_m, &out->y_m, &out->heading_rad, &out->kappa_1pm})
      v->assign(samples, 0.0);
  }
  double x_m = start.x_m, y_m = start.y_m, heading0_rad = start.heading_rad;
  double seg_s0_m = 0.0;
  std::size_t i = 0;
  for (std::size_t j = 0; j < plan.size(); ++j) {
    const CurvatureSegment& g = plan[j];
    const bool last = j + 1 == plan.size();
    double u_m = 0.0;  // where (x_m, y_m) is inside this segment
    for (; i < samples; ++i) {
      const double s_m = static_cast<double>(i) * ds_m;
      if (s_m > seg_s0_m + g.length_m && !last) break;
      const double u_next_m = std::clamp(s_m - seg_s0_m, u_m, g.length_m);
      advance(g, heading0_rad, u_m, u_next_m, x_m, y_m);
      u_m = u_next_m;
      out->s_m[i] = s_m;
      out->x_m[i] = x_m;
      out->y_m[i] = y_m;
      out->heading_rad[i] = headingAt(g, heading0_rad, u_m);
      out->kappa_1pm[i] = kappaAt(g, u_m);
    }
    advance(g, heading0_rad, u_m, g.length_m, x_m, y_m);
    heading0_rad += 0.5 * (g.kappa_start_1pm + g.kappa_end_1pm) * g.length_m;
    seg_s0_m += g.length_m;
  }
  return {x_m, y_m, heading0_rad};
}

bool closePlan(std::vector<CurvatureSegment>& plan, double min_straight_m, std::string& error) {
  std::vector<std::size_t> idx;
  std::vector<double> heading_rad;
  double h_rad = 0.0;
  for (std::size_t j = 0; j < plan.size(); ++j) {
    if (plan[j].closure) {
      idx.push_back(j);
      heading_rad.push_back(h_rad);
    }
    h_rad += 0.5 * (plan[j].kappa_start_1pm + plan[j].kappa_end_1pm) * plan[j].length_m;
  }
  if (idx.size() != 2) {
    error = "a closed plan needs exactly two closure straights, has " + std::to_string(idx.size());
    return false;
  }
  const double ax = std::cos(heading_rad[0]), ay = std::sin(heading_rad[0]);
  const double bx = std::cos(heading_rad[1]), by = std::sin(heading_rad[1]);
  const double det = ax * by - ay * bx;
  if (std::fabs(det) < std::sin(10.0 * kDeg_rad)) {
    error = "the closure straights are (nearly) parallel";
    return false;
  }
  // Twice: the second pass removes what the changed step count of the integration moved.
  for (int pass = 0; pass < 2; ++pass) {
    const Pose end = integratePlan(plan, Pose{}, kMaxStep_m, 0, nullptr);
    const double rx = -end.x_m, ry = -end.y_m;
    plan[idx[0]].length_m += (rx * by - ry * bx) / det;
    plan[idx[1]].length_m += (ax * ry - ay * rx) / det;
  }
  for (std::size_t j : idx) {
    if (!(plan[j].length_m > min_straight_m)) {
      error = "closure straight " + std::to_string(j) + " would be " +
              std::to_string(plan[j].length_m) + " m (minimum " + std::to_string(min_straight_m) +
              " m)";
      return false;
    }
  }
  return true;
}

std::vector<CurvatureSegment> cutPlan(const std::vector<CurvatureSegment>& plan, double s0_m,
                                      double s1_m, bool closed) {
  std::vector<CurvatureSegment> out;
  double c_m = 0.0;
  for (int lap = 0; lap < (closed ? 2 : 1); ++lap) {
    for (const CurvatureSegment& g : plan) {
      const double a_m = std::max(s0_m, c_m), b_m = std::min(s1_m, c_m + g.length_m);
      if (b_m > a_m)
        out.push_back({b_m - a_m, kappaAt(g, a_m - c_m), kappaAt(g, b_m - c_m), false});
      c_m += g.length_m;
    }
  }
  return out;
}

RouteGeometry densify(const std::string& name, const std::vector<CurvatureSegment>& plan,
                      const Pose& start, bool closed) {
  RouteGeometry g;
  g.name = name;
  g.closed = closed;
  g.length_m = planLength_m(plan);
  const auto intervals = static_cast<std::size_t>(std::ceil(g.length_m / kMaxStep_m - 1e-9));
  const double ds_m = g.length_m / static_cast<double>(intervals);
  integratePlan(plan, start, ds_m, closed ? intervals : intervals + 1, &g);

  double kmax_1pm = 0.0;
  for (double k : g.kappa_1pm) kmax_1pm = std::max(kmax_1pm, std::fabs(k));
  g.min_radius_m = kmax_1pm > 0 ? 1.0 / kmax_1pm : std::numeric_limits<double>::infinity();
  // The middle of the first run of samples at the maximum (the apex of the tightest arc); the
  // tolerance covers the last bit of a clothoid's end that meets the arc.
  const double plateau_1pm = kmax_1pm * (1.0 - 1e-9);
  std::size_t first = 0;
  while (first < g.kappa_1pm.size() && std::fabs(g.kappa_1pm[first]) < plateau_1pm) ++first;
  std::size_t last = first;
  while (last + 1 < g.kappa_1pm.size() && std::fabs(g.kappa_1pm[last + 1]) >= plateau_1pm) ++last;
  if (first < g.s_m.size()) g.s_tightest_m = 0.5 * (g.s_m[first] + g.s_m[last]);
  return g;
}

}  // namespace lmpc::sim
