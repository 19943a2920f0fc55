// Reference path: load checks, arc length, heading and curvature against a circle, projection.
#include <gtest/gtest.h>

#include <vector>

#include "control/reference_path.hpp"

using namespace lmpc;

namespace {
const Scalar kTol = sizeof(Scalar) == 8 ? 1e-3 : 5e-3;

struct Poly { std::vector<Scalar> x, y; };
Poly circle(Scalar radius, int n, Scalar arc_rad) {
  Poly p;
  for (int i = 0; i < n; ++i) {
    const Scalar th = arc_rad * i / (n - 1);
    p.x.push_back(radius * std::sin(th));
    p.y.push_back(radius * (1 - std::cos(th)));
  }
  return p;
}
}  // namespace

TEST(ReferencePath, RejectsBadInputWithAStatus) {
  ReferencePath<8> path;
  Scalar x[9] = {0, 1, 2, 3, 4, 5, 6, 7, 8}, y[9] = {};
  EXPECT_EQ(path.load(x, y, 9, 2.6), PathStatus::OverCapacity);
  EXPECT_EQ(path.load(x, y, 2, 2.6), PathStatus::TooFewPoints);
  y[3] = std::numeric_limits<Scalar>::quiet_NaN();
  EXPECT_EQ(path.load(x, y, 5, 2.6), PathStatus::NonFinite);
  y[3] = std::numeric_limits<Scalar>::infinity();
  EXPECT_EQ(path.load(x, y, 5, 2.6), PathStatus::NonFinite);
  y[3] = 0;
  x[2] = x[1];
  EXPECT_EQ(path.load(x, y, 5, 2.6), PathStatus::DuplicatePoint);
  EXPECT_FALSE(path.loaded());
  x[2] = 2;
  EXPECT_EQ(path.load(x, y, 5, 2.6), PathStatus::Ok);
  EXPECT_EQ(path.size(), 5);
}

TEST(ReferencePath, CircleHasItsRadiusHeadingAndSteering) {
  const Scalar radius = 40;
  const Poly p = circle(radius, 401, kPi / 2);
  ReferencePath<512> path;
  ASSERT_EQ(path.load(p.x.data(), p.y.data(), 401, 2.6), PathStatus::Ok);
  EXPECT_NEAR(path.length_m(), radius * kPi / 2, 1e-3 * radius);
  for (Scalar s = 1; s < path.length_m() - 1; s += 3.7) {
    const PathSample q = path.sampleAt(s);
    // Three-point curvature cancels digits: in float it is good to about 2 %.
    EXPECT_NEAR(q.curvature_1pm, 1 / radius, (sizeof(Scalar) == 8 ? 1e-3 : 2e-2) / radius);
    EXPECT_NEAR(q.heading_rad, s / radius, kTol);
    EXPECT_NEAR(q.steer_rad, std::atan(2.6 / radius), kTol);
    EXPECT_NEAR(std::hypot(q.x_m, q.y_m - radius), radius, 1e-3);
  }
}

TEST(ReferencePath, ProjectionGivesSignedLateralDistance) {
  const Scalar radius = 40;
  const Poly p = circle(radius, 401, kPi / 2);
  ReferencePath<512> path;
  ASSERT_EQ(path.load(p.x.data(), p.y.data(), 401, 2.6), PathStatus::Ok);
  const Scalar th = 0.5;
  // Inside the circle is to the left of a left-turning path.
  const Scalar r_in = radius - 0.3;
  PathProjection pr = path.projectGlobal(r_in * std::sin(th), radius - r_in * std::cos(th));
  EXPECT_NEAR(pr.lateral_m, 0.3, 1e-3);
  EXPECT_NEAR(pr.s_m, radius * th, 1e-2);
  const Scalar r_out = radius + 0.7;
  pr = path.project(r_out * std::sin(th), radius - r_out * std::cos(th), pr.segment, 10);
  EXPECT_NEAR(pr.lateral_m, -0.7, 1e-3);
}

TEST(ReferencePath, WindowedSearchStaysLocalAndEndsExtendStraight) {
  Scalar x[50], y[50];
  for (int i = 0; i < 50; ++i) { x[i] = static_cast<Scalar>(i); y[i] = 0; }
  ReferencePath<64> path;
  ASSERT_EQ(path.load(x, y, 50, 2.6), PathStatus::Ok);
  const PathProjection far = path.project(30.2, 1, 5, 3);  // window [2, 8] cannot reach x = 30
  EXPECT_LE(far.segment, 8);
  const PathSample beyond = path.sampleAt(60);
  EXPECT_NEAR(beyond.x_m, 60, 1e-4);
  EXPECT_NEAR(beyond.y_m, 0, 1e-4);
  const PathProjection past = path.projectGlobal(55, -2);
  EXPECT_NEAR(past.s_m, 55, 1e-4);
  EXPECT_NEAR(past.lateral_m, -2, 1e-4);
}

// Out along y = 0 and back along y = 1 (a hairpin): between the legs the heading-aware global
// search takes the leg the car drives along, not the nearer one against it.
TEST(ReferencePath, GlobalSearchAlongTheHeadingTakesTheLegDrivenAlong) {
  std::vector<Scalar> x, y;
  for (int i = 0; i <= 100; ++i) x.push_back(Scalar(i)), y.push_back(0);
  x.push_back(Scalar(100.5)), y.push_back(Scalar(0.5));
  for (int i = 100; i >= 0; --i) x.push_back(Scalar(i)), y.push_back(1);
  ReferencePath<512> path;
  ASSERT_EQ(path.load(x.data(), y.data(), static_cast<int>(x.size()), Scalar(2.6)), PathStatus::Ok);
  const PathProjection nearest = path.projectGlobal(50, Scalar(0.4));
  EXPECT_NEAR(nearest.lateral_m, Scalar(0.4), 1e-4);  // the outbound leg, 0.4 m to its left
  const PathProjection back = path.projectGlobal(50, Scalar(0.4), kPi);
  EXPECT_GT(back.s_m, path.length_m() / 2);  // the return leg
  EXPECT_NEAR(std::abs(back.lateral_m), Scalar(0.6), 1e-4);
  const PathProjection out = path.projectGlobal(50, Scalar(0.4), 0);
  EXPECT_EQ(out.segment, nearest.segment);
}
