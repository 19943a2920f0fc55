// A route as a plan of curvature segments along arc length (straight, clothoid, arc) and its
// integration into dense samples. Internal to routes_gen.cpp and its tests.
#pragma once

#include <cstddef>
#include <string>
#include <vector>

#include "sim/routes_gen.hpp"

namespace lmpc::sim {

// kappa varies linearly from kappa_start_1pm to kappa_end_1pm over length_m: equal ends make
// a straight (0) or an arc, different ends a clothoid.
struct CurvatureSegment {
  double length_m = 0;
  double kappa_start_1pm = 0;
  double kappa_end_1pm = 0;
  bool closure = false;  // a straight whose length closes the lap
};

struct Pose {
  double x_m = 0, y_m = 0, heading_rad = 0;
};

// Appends segments with continuous curvature: every corner enters and leaves through clothoids.
struct RoutePlan {
  std::vector<CurvatureSegment> segments;

  RoutePlan& straight(double length_m, bool closure = false);
  // A corner of turn_deg (> 0 left, < 0 right): clothoid 0 -> 1/R, arc, clothoid 1/R -> 0.
  RoutePlan& corner(double turn_deg, double radius_m, double clothoid_m);
  // Left-right (or right-left) S with peak heading deviation turn_deg and no net heading
  // change: clothoid, arc, one clothoid through kappa = 0 to the opposite arc, clothoid.
  RoutePlan& chicane(double turn_deg, double radius_m, double clothoid_m, bool left_first = true);
};

double planLength_m(const std::vector<CurvatureSegment>& plan);
double planTurn_rad(const std::vector<CurvatureSegment>& plan);

// Integrates the plan from `start`. With `out`, fills out->{s,x,y,heading,kappa} at
// s = i * ds_m for i < samples (s measured from the plan's start). Returns the pose at the
// plan's end. Every integration step is <= kMaxStep_m.
constexpr double kMaxStep_m = 0.05;
Pose integratePlan(const std::vector<CurvatureSegment>& plan, const Pose& start, double ds_m,
                   std::size_t samples, RouteGeometry* out);

// Changes the lengths of the two `closure` straights so that the plan ends where it starts
// (a 2x2 linear system: a straight's length only translates what follows it). False with a
// message if there are not exactly two, they are parallel, or a length would be <= min_m.
bool closePlan(std::vector<CurvatureSegment>& plan, double min_straight_m, std::string& error);

// The part [s0_m, s1_m] of a plan; on a closed lap s1_m may exceed the length (wraps once).
std::vector<CurvatureSegment> cutPlan(const std::vector<CurvatureSegment>& plan, double s0_m,
                                      double s1_m, bool closed);

// Dense geometry of a plan: uniform ds <= kMaxStep_m; closed laps without the duplicate end.
RouteGeometry densify(const std::string& name, const std::vector<CurvatureSegment>& plan,
                      const Pose& start, bool closed);

}  // namespace lmpc::sim
