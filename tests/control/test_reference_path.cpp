// Reference path: samples, interpolation, projection on open routes (ends not extended) and on
// laps (wrapping), against circles and straights whose geometry is known exactly.
#include <gtest/gtest.h>

#include <random>
#include <vector>

#include "control/reference_path.hpp"
#include "path_util.hpp"

using namespace lmpc;
using test::loadPath;

namespace {
const Scalar kTol = sizeof(Scalar) == 8 ? 1e-3 : 5e-3;

struct Poly { std::vector<Scalar> x, y; };
// Arc of the circle of `radius` around (0, radius), from the origin heading +x, counter-clockwise.
Poly circle(Scalar radius, int n, Scalar arc_rad, bool lap = false) {
  Poly p;
  for (int i = 0; i < n; ++i) {
    const Scalar th = arc_rad * i / (lap ? n : n - 1);
    p.x.push_back(radius * std::sin(th));
    p.y.push_back(radius * (1 - std::cos(th)));
  }
  return p;
}
}  // namespace

TEST(ReferencePath, CircleHasItsRadiusHeadingAndSteering) {
  const Scalar radius = 40;
  const Poly p = circle(radius, 401, kPi / 2);
  ReferencePath<512> path;
  ASSERT_EQ(loadPath(path, p.x.data(), p.y.data(), 401, 2.6), PathStatus::Ok);
  EXPECT_FALSE(path.closed());
  EXPECT_NEAR(path.length_m(), radius * kPi / 2, 1e-3 * radius);
  // The natural spline ends bend towards zero curvature over the first and last few metres.
  for (Scalar s = 5; s < path.length_m() - 5; s += 3.7) {
    const PathSample q = path.sampleAt(s);
    // A cubic spline's curvature through knots h apart is good to about (h / R)^2.
    EXPECT_NEAR(q.curvature_1pm, 1 / radius, (sizeof(Scalar) == 8 ? 3e-3 : 2e-2) / radius);
    EXPECT_NEAR(q.heading_rad, s / radius, kTol);
    EXPECT_NEAR(q.steer_rad, std::atan(2.6 / radius), kTol);
    EXPECT_NEAR(std::hypot(q.x_m, q.y_m - radius), radius, 1e-3);
  }
}

TEST(ReferencePath, ProjectionGivesSignedLateralDistance) {
  const Scalar radius = 40;
  const Poly p = circle(radius, 401, kPi / 2);
  ReferencePath<512> path;
  ASSERT_EQ(loadPath(path, p.x.data(), p.y.data(), 401, 2.6), PathStatus::Ok);
  const Scalar th = 0.5;
  // Inside the circle is to the left of a left-turning path.
  const Scalar r_in = radius - 0.3;
  PathProjection pr = path.projectGlobal(r_in * std::sin(th), radius - r_in * std::cos(th));
  EXPECT_NEAR(pr.lateral_m, 0.3, 2e-3);
  EXPECT_NEAR(pr.s_m, radius * th, 1e-2);
  const Scalar r_out = radius + 0.7;
  pr = path.project(r_out * std::sin(th), radius - r_out * std::cos(th), pr.segment, 10);
  EXPECT_NEAR(pr.lateral_m, -0.7, 2e-3);
}

// An open route ends at its end points: the projection never extends it (a car past the end is
// that far from the end point). The horizon's samples continue straight beyond it.
TEST(ReferencePath, OpenRouteEndsAreNotExtendedByTheProjection) {
  Scalar x[50], y[50];
  for (int i = 0; i < 50; ++i) { x[i] = static_cast<Scalar>(i); y[i] = 0; }
  ReferencePath<128> path;
  ASSERT_EQ(loadPath(path, x, y, 50, 2.6), PathStatus::Ok);
  EXPECT_NEAR(path.length_m(), 49, 1e-4);
  const PathProjection far = path.project(30.2, 1, 5, 3);  // a window around segment 5 cannot reach x = 30
  EXPECT_LE(far.segment, 8);
  const PathSample beyond = path.sampleAt(60);
  EXPECT_NEAR(beyond.x_m, 60, 1e-4);
  EXPECT_NEAR(beyond.y_m, 0, 1e-4);
  EXPECT_EQ(beyond.curvature_1pm, 0);
  const PathProjection past = path.projectGlobal(55, -2);
  EXPECT_NEAR(past.s_m, 49, 1e-4);
  EXPECT_NEAR(std::abs(past.lateral_m), std::hypot(Scalar(6), Scalar(2)), 1e-4);  // to the end point
  const PathSample before = path.sampleAt(-5);
  EXPECT_NEAR(before.x_m, -5, 1e-4);
}

// Out along y = 0, a semicircle of radius 15 m, back along y = 30: between the legs the
// heading-aware global search takes the leg the car drives along, not the nearer one against it.
TEST(ReferencePath, GlobalSearchAlongTheHeadingTakesTheLegDrivenAlong) {
  std::vector<Scalar> x, y;
  for (int i = 0; i <= 100; ++i) x.push_back(Scalar(i)), y.push_back(0);
  for (int i = 1; i < 47; ++i) {
    const Scalar th = kPi * i / 47;
    x.push_back(100 + 15 * std::sin(th)), y.push_back(15 - 15 * std::cos(th));
  }
  for (int i = 100; i >= 0; --i) x.push_back(Scalar(i)), y.push_back(30);
  ReferencePath<1024> path;
  ASSERT_EQ(loadPath(path, x.data(), y.data(), static_cast<int>(x.size()), Scalar(2.6)), PathStatus::Ok);
  const PathProjection nearest = path.projectGlobal(50, Scalar(12));
  EXPECT_NEAR(nearest.lateral_m, Scalar(12), 2e-3);  // the outbound leg, 12 m to its left
  const PathProjection back = path.projectGlobal(50, Scalar(12), kPi);
  EXPECT_GT(back.s_m, path.length_m() / 2);  // the return leg
  EXPECT_NEAR(std::abs(back.lateral_m), Scalar(18), 2e-3);
  const PathProjection out = path.projectGlobal(50, Scalar(12), 0);
  EXPECT_EQ(out.segment, nearest.segment);
}

// A lap (last point one spacing before the first): length once around, sampling and
// projection continue across the seam, the windowed search wraps.
TEST(ReferencePath, LapWrapsArcLengthSamplingAndProjection) {
  const Scalar radius = 50;
  const int n = 63;  // ~5 m spacing, the closing gap one spacing
  const Poly p = circle(radius, n, 2 * kPi, true);
  ReferencePath<1024> path;
  ASSERT_EQ(loadPath(path, p.x.data(), p.y.data(), n, 2.6), PathStatus::Ok);
  ASSERT_TRUE(path.closed());
  EXPECT_NEAR(path.length_m(), 2 * kPi * radius, 0.05);
  const Scalar len = path.length_m();
  const PathSample a = path.sampleAt(3), b = path.sampleAt(len + 3), c = path.sampleAt(3 - len);
  EXPECT_NEAR(a.x_m, b.x_m, 1e-6);
  EXPECT_NEAR(a.y_m, c.y_m, 1e-6);
  EXPECT_NEAR(a.s_m, 3, 1e-6);
  for (Scalar s = 0; s < len; s += 7.3) {
    const PathSample q = path.sampleAt(s);
    EXPECT_NEAR(std::hypot(q.x_m, q.y_m - radius), radius, 2e-3);
    EXPECT_NEAR(q.curvature_1pm, 1 / radius, 2e-4);
  }
  // 1 m before and after the seam, each found from a hint on the other side of it.
  const int last = path.size() - 1;
  const PathProjection after = path.project(1, Scalar(0.2), last, 3);
  EXPECT_NEAR(after.s_m, radius * std::atan2(Scalar(1), radius - Scalar(0.2)), 0.01);
  EXPECT_NEAR(after.lateral_m, radius - std::hypot(Scalar(1), radius - Scalar(0.2)), 2e-3);
  const PathSample pre = path.sampleAt(len - 1);
  const PathProjection before = path.project(pre.x_m, pre.y_m, 0, 3);
  EXPECT_NEAR(before.s_m, len - 1, 0.01);
}

// The start of a lap with GNSS noise: the global search finds the start, never the other end
// of the route (an open route's last segment, extended, used to win half the time).
TEST(ReferencePath, StartOfALapIsFoundWhateverTheNoise) {
  std::vector<Scalar> x, y;
  // A rounded rectangle lap at 5 m spacing that starts in the middle of a straight.
  auto add = [&](Scalar px, Scalar py) { x.push_back(px), y.push_back(py); };
  for (Scalar px = 0; px < 200; px += 5) add(px, 0);
  for (int i = 0; i < 19; ++i) add(200 + 30 * std::sin(kPi * i / 19), 30 - 30 * std::cos(kPi * i / 19));
  for (Scalar px = 200; px > -200; px -= 5) add(px, 60);
  for (int i = 0; i < 19; ++i) add(-200 - 30 * std::sin(kPi * i / 19), 30 + 30 * std::cos(kPi * i / 19));
  for (Scalar px = -200; px < -2.5; px += 5) add(px, 0);
  ReferencePath<4096> path;
  ASSERT_EQ(loadPath(path, x.data(), y.data(), static_cast<int>(x.size()), 2.6), PathStatus::Ok);
  ASSERT_TRUE(path.closed());
  std::mt19937_64 rng(7);
  std::normal_distribution<double> noise(0, 0.02);
  for (int k = 0; k < 200; ++k) {
    const Scalar px = static_cast<Scalar>(noise(rng)), py = static_cast<Scalar>(noise(rng));
    const PathProjection pr = path.projectGlobal(px, py, static_cast<Scalar>(noise(rng)));
    const Scalar from_start = std::min(pr.s_m, path.length_m() - pr.s_m);
    EXPECT_LT(from_start, 0.2);
    EXPECT_LT(std::abs(pr.lateral_m), 0.1);
  }
}
