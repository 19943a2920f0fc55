// The SIL's road metric: distance from the file's own polyline, segments only, wrapping on a
// lap. The case it exists for: a controller that locks onto the wrong end of a lap and drives
// the straight extension of its last segment reads centimetres against a projection that
// extends the ends, and metres against the road.
#include "sim/road_metric.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <vector>

namespace lmpc::sim {
namespace {

// A 50 m radius lap at ~5 m spacing, counter-clockwise around (0, 50) from the origin, the last
// point one spacing before the first (as circuit files are).
void lap(std::vector<double>& x, std::vector<double>& y) {
  const int n = 63;
  for (int i = 0; i < n; ++i) {
    const double th = 2 * M_PI * i / n;
    x.push_back(50 * std::sin(th));
    y.push_back(50 - 50 * std::cos(th));
  }
}

TEST(RoadMetric, WrongEndOfALapIsMetresOffTheRoad) {
  std::vector<double> x, y;
  lap(x, y);
  ASSERT_TRUE(RoadMetric::looksClosed(x, y));
  const RoadMetric road(x, y, true);
  // The old failure: the car takes the last segment and drives its straight extension.
  const std::size_t n = x.size();
  const double dx = x[n - 1] - x[n - 2], dy = y[n - 1] - y[n - 2], len = std::hypot(dx, dy);
  for (double t = 0; t <= 60; t += 5) {
    const double px = x[n - 1] + dx / len * t, py = y[n - 1] + dy / len * t;
    // What a projection onto the extended last segment reads: the distance to its line.
    const double extended = std::abs((px - x[n - 2]) * dy - (py - y[n - 2]) * dx) / len;
    EXPECT_LT(extended, 1e-9);
    const RoadMetric::Nearest near = road.nearest(px, py);
    if (t >= 40) {
      EXPECT_GT(near.dist_m, 10.0) << t;  // leaving the circle: the road says so
    }
  }
  // On the road itself the metric reads zero, across the seam too.
  EXPECT_LT(road.nearest(x[0], y[0]).dist_m, 1e-9);
  EXPECT_LT(road.nearest((x[0] + x[n - 1]) / 2, (y[0] + y[n - 1]) / 2).dist_m, 1e-9);
  EXPECT_NEAR(road.length_m(), 63 * std::hypot(x[1] - x[0], y[1] - y[0]), 1e-6);
}

TEST(RoadMetric, OpenRoadIsNotExtendedPastItsEnds) {
  const std::vector<double> x = {0, 10, 20, 30}, y = {0, 0, 0, 0};
  EXPECT_FALSE(RoadMetric::looksClosed(x, y));
  const RoadMetric road(x, y, false);
  const RoadMetric::Nearest past = road.nearest(40, 0);  // 10 m beyond the end, on the line
  EXPECT_NEAR(past.dist_m, 10, 1e-12);
  EXPECT_NEAR(past.s_m, 30, 1e-12);
  const RoadMetric::Nearest left = road.nearest(15, 2);
  EXPECT_NEAR(left.lat_m, 2, 1e-12);
  EXPECT_NEAR(road.nearest(15, -2).lat_m, -2, 1e-12);
  EXPECT_NEAR(left.heading_rad, 0, 1e-12);
}

TEST(RoadMetric, ProgressCountsLapsAcrossTheSeamAndBackwards) {
  std::vector<double> x, y;
  lap(x, y);
  const RoadMetric road(x, y, true);
  RoadProgress p(road);
  const double len = road.length_m();
  for (double s = 0; s < 2.5 * len; s += 3) p.update(std::fmod(s, len));
  EXPECT_EQ(p.laps(), 2);
  EXPECT_NEAR(p.progress_m(), std::floor(2.5 * len / 3) * 3, 1e-6);
  for (double s = 2.5 * len; s > 1.5 * len; s -= 3) p.update(std::fmod(s, len));  // reversing
  EXPECT_EQ(p.laps(), 1);
}

}  // namespace
}  // namespace lmpc::sim
