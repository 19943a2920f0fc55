#include "sim/routes_gen.hpp"

#include <algorithm>
#include <cmath>

#include "sim/route_plan.hpp"

namespace lmpc::sim {

namespace {
constexpr double kMinClosureStraight_m = 100.0;
constexpr double kMaxClosureError_m = 1e-3;
constexpr double kMaxClosureHeadingError_rad = 1e-9;
// Sections: ends searched 300-500 m either side of the tightest point, preferring a straight.
constexpr double kSectionNear_m = 300.0, kSectionNominal_m = 400.0, kSectionFar_m = 500.0;
constexpr double kGentle_1pm = 1.0 / 1000.0;

// Counter-clockwise, 4.2 km: a V of the main and back straights meeting at a 170 deg hairpin
// (R 12 m), an infield with two sweepers and a chicane.
RoutePlan circuitA() {
  RoutePlan p;
  p.straight(350).corner(90, 50, 25).straight(60).corner(-90, 60, 25).straight(250)
      .corner(45, 300, 60).straight(60).corner(45, 180, 50).straight(80).chicane(35, 40, 20)
      .straight(80).corner(90, 70, 25).straight(550, true).corner(90, 60, 25)
      .straight(600, true).corner(-80, 60, 25).straight(550).corner(170, 12, 20).straight(350);
  return p;
}

// Clockwise, 5.5 km: a 180 deg hairpin (R 13 m) at the end of a 550 m straight, a chicane on
// the way down, a fast R 300 m corner onto the back straight.
RoutePlan circuitB() {
  RoutePlan p;
  p.straight(400).corner(-90, 60, 25).straight(100).chicane(40, 30, 15).straight(250)
      .corner(90, 45, 25).straight(550).corner(-180, 13, 20).straight(300).corner(90, 70, 25)
      .straight(150).corner(-90, 300, 60).straight(900, true).corner(-90, 55, 25)
      .straight(400, true).corner(-45, 180, 40).straight(200).corner(-45, 50, 25).straight(400);
  return p;
}

// Counter-clockwise, 6.8 km: a 950 m straight out to a 180 deg hairpin (R 15 m) and back,
// long flowing sweepers, a fast chicane (R 55 m) and a 950 m straight down the west side.
RoutePlan circuitC() {
  RoutePlan p;
  p.straight(500).corner(90, 45, 25).straight(200).corner(-90, 55, 25).straight(950)
      .corner(180, 15, 25).straight(750).corner(-90, 60, 25).straight(300, true)
      .corner(60, 300, 60).straight(650).chicane(35, 55, 25).straight(200).corner(75, 70, 25)
      .straight(100).corner(-30, 250, 50).straight(600, true).corner(80, 45, 25).straight(950)
      .corner(85, 200, 50).straight(500);
  return p;
}

RoutePlan envelopeHairpin() {
  RoutePlan p;
  p.straight(372.7).corner(180, 11, 20).straight(372.7);
  return p;
}

RoutePlan envelopeChicane() {
  RoutePlan p;
  p.straight(372.3).chicane(45, 20, 12).straight(372.3);
  return p;
}

RoutePlan envelopeSweeper() {
  RoutePlan p;
  p.straight(120).corner(90, 60, 20).straight(80).corner(-90, 60, 20).straight(80)
      .corner(90, 60, 20).straight(80).corner(-90, 60, 20).straight(120);
  return p;
}

bool checkPlan(const std::vector<CurvatureSegment>& plan, std::string& error) {
  for (std::size_t j = 0; j < plan.size(); ++j) {
    const CurvatureSegment& g = plan[j];
    if (!(std::isfinite(g.length_m) && g.length_m >= 0 && std::isfinite(g.kappa_start_1pm) &&
          std::isfinite(g.kappa_end_1pm))) {
      error = "segment " + std::to_string(j) + " has a negative or non-finite length or curvature";
      return false;
    }
  }
  return true;
}

bool makeCircuit(const std::string& name, std::vector<CurvatureSegment> plan, RouteGeometry& out,
                 std::vector<CurvatureSegment>* closed_plan, std::string& error) {
  if (!checkPlan(plan, error) || !closePlan(plan, kMinClosureStraight_m, error)) {
    error = name + ": " + error;
    return false;
  }
  const double turn_rad = planTurn_rad(plan);
  const double lap_rad = std::copysign(2.0 * M_PI, turn_rad);
  const Pose end = integratePlan(plan, Pose{}, kMaxStep_m, 0, nullptr);
  if (std::hypot(end.x_m, end.y_m) >= kMaxClosureError_m ||
      std::fabs(end.heading_rad - lap_rad) >= kMaxClosureHeadingError_rad) {
    error = name + ": the lap does not close";
    return false;
  }
  out = densify(name, plan, Pose{}, true);
  if (closed_plan != nullptr) *closed_plan = plan;
  return true;
}

// The end of a section near `nominal_m`, in [lo_m, hi_m]: a straight if there is one, else a
// gentle part, else the least curved point.
double quietPoint(const RouteGeometry& g, double lo_m, double hi_m, double nominal_m) {
  double best_m = nominal_m, best_score = INFINITY;
  for (double s_m = lo_m; s_m <= hi_m; s_m += 0.5) {
    const double k = std::fabs(sampleRoute(g, s_m).kappa_1pm);
    const double rank = k == 0.0 ? 0.0 : (k <= kGentle_1pm ? 1e4 : 1e6 + 1e9 * k);
    const double score = rank + std::fabs(s_m - nominal_m);
    if (score < best_score) {
      best_score = score;
      best_m = s_m;
    }
  }
  return best_m;
}

bool makeSection(const std::string& name, const std::vector<CurvatureSegment>& circuit_plan,
                 RouteGeometry& out, std::string& error) {
  RouteGeometry lap;
  std::vector<CurvatureSegment> plan;
  if (!makeCircuit(name, circuit_plan, lap, &plan, error)) return false;
  const double t_m = lap.s_tightest_m;
  double s0_m = quietPoint(lap, t_m - kSectionFar_m, t_m - kSectionNear_m, t_m - kSectionNominal_m);
  double s1_m = quietPoint(lap, t_m + kSectionNear_m, t_m + kSectionFar_m, t_m + kSectionNominal_m);
  if (s0_m < 0) {
    s0_m += lap.length_m;
    s1_m += lap.length_m;
  }
  const Pose start = integratePlan(cutPlan(plan, 0.0, s0_m, false), Pose{}, kMaxStep_m, 0, nullptr);
  out = densify(name, cutPlan(plan, s0_m, s1_m, true), start, false);
  return true;
}

bool makeOpen(const std::string& name, const RoutePlan& p, RouteGeometry& out, std::string& error) {
  if (!checkPlan(p.segments, error)) {
    error = name + ": " + error;
    return false;
  }
  out = densify(name, p.segments, Pose{}, false);
  return true;
}
}  // namespace

std::vector<std::string> generatedRouteNames() {
  return {"circuit-a",        "circuit-b",        "circuit-c",       "section-a",
          "section-b",        "envelope-hairpin", "envelope-chicane", "envelope-sweeper"};
}

bool makeGeneratedRoute(const std::string& name, RouteGeometry& out, std::string& error) {
  if (name == "circuit-a") return makeCircuit(name, circuitA().segments, out, nullptr, error);
  if (name == "circuit-b") return makeCircuit(name, circuitB().segments, out, nullptr, error);
  if (name == "circuit-c") return makeCircuit(name, circuitC().segments, out, nullptr, error);
  if (name == "section-a") return makeSection(name, circuitA().segments, out, error);
  if (name == "section-b") return makeSection(name, circuitB().segments, out, error);
  if (name == "envelope-hairpin") return makeOpen(name, envelopeHairpin(), out, error);
  if (name == "envelope-chicane") return makeOpen(name, envelopeChicane(), out, error);
  if (name == "envelope-sweeper") return makeOpen(name, envelopeSweeper(), out, error);
  error = "unknown route '" + name + "' (lmpc_route_gen --list)";
  return false;
}

RoutePoint sampleRoute(const RouteGeometry& g, double s_m) {
  const std::size_t n = g.s_m.size();
  if (n == 0) return {0, 0, 0, 0};
  if (n == 1) return {g.x_m[0], g.y_m[0], g.heading_rad[0], g.kappa_1pm[0]};
  const std::size_t intervals = g.closed ? n : n - 1;
  const double ds_m = g.length_m / static_cast<double>(intervals);
  if (g.closed) {
    s_m = std::fmod(s_m, g.length_m);
    if (s_m < 0) s_m += g.length_m;
  } else {
    s_m = std::clamp(s_m, 0.0, g.length_m);
  }
  const std::size_t i = std::min(static_cast<std::size_t>(s_m / ds_m), intervals - 1);
  const std::size_t j = (i + 1) % n;
  // Past the last sample of a lap the next one is the first, one turn further on.
  const double turns = std::round((g.heading_rad[i] - g.heading_rad[0]) / (2.0 * M_PI));
  const double lap_rad = g.closed && j == 0 ? 2.0 * M_PI * turns : 0.0;
  const double h0 = g.heading_rad[i], h1 = g.heading_rad[j] + lap_rad;
  const double t = (s_m - static_cast<double>(i) * ds_m) / ds_m;
  const double t2 = t * t, t3 = t2 * t;
  const double a0 = 2 * t3 - 3 * t2 + 1, b0 = t3 - 2 * t2 + t, a1 = -2 * t3 + 3 * t2, b1 = t3 - t2;
  RoutePoint p;
  p.x_m = a0 * g.x_m[i] + b0 * ds_m * std::cos(h0) + a1 * g.x_m[j] + b1 * ds_m * std::cos(h1);
  p.y_m = a0 * g.y_m[i] + b0 * ds_m * std::sin(h0) + a1 * g.y_m[j] + b1 * ds_m * std::sin(h1);
  // Quadratic in t through both headings with the start sample's curvature as slope.
  const double dh = h1 - h0;
  p.heading_rad = h0 + dh * t + (dh - g.kappa_1pm[i] * ds_m) * t * (t - 1.0);
  p.kappa_1pm = g.kappa_1pm[i] + (g.kappa_1pm[j] - g.kappa_1pm[i]) * t;
  return p;
}

}  // namespace lmpc::sim
