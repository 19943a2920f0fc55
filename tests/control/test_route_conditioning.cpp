// Route conditioning against roads whose geometry is known exactly: the same road at any
// spacing (dense and rounded to cm, 1 m, 5 m, 10 m) gives the same reference; curvature from
// the smooth curve; laps detected; speed profiles within their limits; refusals located.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <memory>
#include <vector>

#include "control/route_conditioning.hpp"

using namespace lmpc;

namespace {

constexpr bool kDouble = sizeof(Scalar) == 8;
constexpr double kTolV2 = kDouble ? 1e-9 : 1e-6;  // relative, on speeds squared
using Path = ReferencePath<8192>;
using Conditioner = RouteConditioner<8192>;

struct Road {
  std::vector<double> x, y, kappa;  // dense truth, 0.01 m
  double ds = 0.01;
};

// Straight 40 m, clothoid 20 m into a left arc of radius 15 m for 30 m, clothoid 20 m out,
// straight 40 m, then the same to the right with radius 25 m: curvature continuous, as a road.
Road testRoad() {
  struct Piece { double len, k0, k1; };
  const Piece pieces[] = {{40, 0, 0}, {20, 0, 1.0 / 15}, {30, 1.0 / 15, 1.0 / 15}, {20, 1.0 / 15, 0},
                          {40, 0, 0},  {20, 0, -1.0 / 25}, {40, -1.0 / 25, -1.0 / 25}, {20, -1.0 / 25, 0}, {40, 0, 0}};
  Road r;
  double x = 0, y = 0, phi = 0;
  r.x.push_back(x), r.y.push_back(y), r.kappa.push_back(0);
  for (const Piece& p : pieces) {
    const int n = static_cast<int>(std::lround(p.len / r.ds));
    for (int i = 0; i < n; ++i) {
      const double k_mid = p.k0 + (p.k1 - p.k0) * (i + 0.5) / n;
      x += r.ds * std::cos(phi + 0.5 * k_mid * r.ds);
      y += r.ds * std::sin(phi + 0.5 * k_mid * r.ds);
      phi += k_mid * r.ds;
      r.x.push_back(x), r.y.push_back(y), r.kappa.push_back(p.k0 + (p.k1 - p.k0) * (i + 1.0) / n);
    }
  }
  return r;
}

// Every `step`-th dense point, rounded to `decimals` digits.
void resample(const Road& r, double spacing, int decimals, std::vector<Scalar>& x, std::vector<Scalar>& y) {
  const int step = static_cast<int>(std::lround(spacing / r.ds));
  const double q = std::pow(10.0, decimals);
  x.clear(), y.clear();
  for (std::size_t i = 0; i < r.x.size(); i += step) {
    x.push_back(static_cast<Scalar>(std::round(r.x[i] * q) / q));
    y.push_back(static_cast<Scalar>(std::round(r.y[i] * q) / q));
  }
  if ((r.x.size() - 1) % step != 0) x.push_back(static_cast<Scalar>(r.x.back())), y.push_back(static_cast<Scalar>(r.y.back()));
}

double distanceToRoad(const Road& r, double px, double py) {
  double best = 1e300;
  for (std::size_t i = 0; i < r.x.size(); ++i) best = std::min(best, std::hypot(r.x[i] - px, r.y[i] - py));
  return best;
}

struct Loaded {
  std::unique_ptr<Path> path = std::make_unique<Path>();
  RouteReport report;
};

Loaded condition(const std::vector<Scalar>& x, const std::vector<Scalar>& y, RouteOptions o = RouteOptions{},
                 const std::vector<Scalar>* v = nullptr) {
  auto cond = std::make_unique<Conditioner>();
  RouteInput in;
  in.x_m = x.data();
  in.y_m = y.data();
  in.v_mps = v != nullptr ? v->data() : nullptr;
  in.n = static_cast<int>(x.size());
  Loaded l;
  l.report = cond->condition(in, o, *l.path);
  return l;
}

}  // namespace

TEST(RouteConditioning, TheSameRoadAtAnySpacingGivesTheSameReference) {
  const Road road = testRoad();
  struct Case { double spacing; int decimals; double max_err_m; };
  const Case cases[] = {{0.1, 2, 0.02}, {1, 3, 0.02}, {5, 3, 0.03}, {10, 3, 0.15}};
  for (const Case& c : cases) {
    std::vector<Scalar> x, y;
    resample(road, c.spacing, c.decimals, x, y);
    const Loaded l = condition(x, y);
    ASSERT_EQ(l.report.status, PathStatus::Ok) << c.spacing;
    EXPECT_FALSE(l.path->closed());
    double worst = 0, kmax = 0, k_straight = 0;
    for (int j = 0; j < l.path->size(); ++j) {
      worst = std::max(worst, distanceToRoad(road, l.path->x(j), l.path->y(j)));
      kmax = std::max(kmax, static_cast<double>(l.path->curvature(j)));
      const double s = j * static_cast<double>(l.path->spacing_m());
      if (s > 5 && s < 35) k_straight = std::max(k_straight, std::abs(static_cast<double>(l.path->curvature(j))));
    }
    EXPECT_LT(worst, c.max_err_m) << "spacing " << c.spacing;
    EXPECT_NEAR(kmax, 1.0 / 15, (c.spacing < 6 ? 0.06 : 0.15) / 15) << "spacing " << c.spacing;
    EXPECT_LT(k_straight, 0.004) << "spacing " << c.spacing;  // rounding noise does not make curvature
    EXPECT_NEAR(l.report.length_m, 270, 0.5) << "spacing " << c.spacing;
  }
}

TEST(RouteConditioning, CurvatureOfALapFromTheSplineNotThreePoints) {
  const double radius = 30;
  std::vector<Scalar> x, y;
  const int n = 38;  // ~5 m
  for (int i = 0; i < n; ++i) {
    const double th = 2 * M_PI * i / n;
    x.push_back(static_cast<Scalar>(radius * std::cos(th))), y.push_back(static_cast<Scalar>(radius * std::sin(th)));
  }
  const Loaded l = condition(x, y);
  ASSERT_EQ(l.report.status, PathStatus::Ok);
  EXPECT_TRUE(l.report.closed);
  EXPECT_NEAR(l.report.length_m, 2 * M_PI * radius, 0.05);
  for (int j = 0; j < l.path->size(); ++j) {
    EXPECT_NEAR(l.path->curvature(j), 1 / radius, 5e-3 / radius);  // spline curvature: ~(h / R)^2
    EXPECT_NEAR(std::hypot(l.path->x(j), l.path->y(j)), radius, 3e-3);
  }
}

TEST(RouteConditioning, LapDetectedAtOneSpacingAndForcedByTheMode) {
  std::vector<Scalar> x, y;
  const int n = 40;
  for (int i = 0; i < n; ++i) {
    const double th = 2 * M_PI * i / n;
    x.push_back(static_cast<Scalar>(40 * std::cos(th))), y.push_back(static_cast<Scalar>(40 * std::sin(th)));
  }
  EXPECT_TRUE(condition(x, y).report.closed);
  // Three spacings short of closing: an open route that ends near its start.
  std::vector<Scalar> xo(x.begin(), x.end() - 2), yo(y.begin(), y.end() - 2);
  EXPECT_FALSE(condition(xo, yo).report.closed);
  RouteOptions o;
  o.closed = ClosedMode::Closed;
  EXPECT_TRUE(condition(xo, yo, o).report.closed);
  o.closed = ClosedMode::Open;
  const Loaded open = condition(x, y, o);
  EXPECT_FALSE(open.report.closed);
  EXPECT_EQ(open.path->speed(open.path->size() - 1), 0);
  // A file that repeats its first point at the end is a lap too, the repeat dropped.
  x.push_back(x.front()), y.push_back(y.front());
  const Loaded rep = condition(x, y);
  EXPECT_TRUE(rep.report.closed);
  EXPECT_EQ(rep.report.duplicates_dropped, 1);
}

TEST(RouteConditioning, CurvatureProfileKeepsItsLimitsAndStopsAtTheEnd) {
  std::vector<Scalar> x, y;
  resample(testRoad(), 1, 3, x, y);
  RouteOptions o;
  o.profile = SpeedProfile::Curvature;
  o.cruise_mps = 20;
  o.lat_accel_max_mps2 = 4;
  o.accel_max_mps2 = Scalar(0.5);
  o.decel_max_mps2 = 1;
  const Loaded l = condition(x, y, o);
  ASSERT_EQ(l.report.status, PathStatus::Ok);
  const Path& p = *l.path;
  const double ds = p.spacing_m();
  for (int j = 0; j < p.size(); ++j) {
    const double v = p.speed(j), k = std::abs(static_cast<double>(p.curvature(j)));
    EXPECT_LE(v, 20 + 1e-9);
    EXPECT_LE(v * v * k, 4 * (1 + 1e-6) + 1e-9) << j;
    if (j > 0) {
      const double v0 = p.speed(j - 1);
      const double tol = kTolV2 * (1 + v0 * v0);  // the passes work on v^2
      EXPECT_LE(v * v - v0 * v0, 2 * 0.5 * ds + tol) << j;
      EXPECT_LE(v0 * v0 - v * v, 2 * 1.0 * ds + tol) << j;
    }
  }
  EXPECT_EQ(p.speed(p.size() - 1), 0);
  EXPECT_NEAR(l.report.speed_min_mps, 0, 1e-12);
  // The 60 m before the first corner are too short to reach 20 m/s at 1 m/s^2 from its speed.
  EXPECT_NEAR(l.report.speed_max_mps, p.speed(0), 1e-9);
  EXPECT_NEAR(p.speed(0), std::sqrt(4.0 * 15 + 2 * 1.0 * 60), 0.5);
  // In the 15 m corner the lateral acceleration sets the speed.
  EXPECT_NEAR(p.sampleAt(75).speed_mps, std::sqrt(4.0 * 15), 0.3);
  o.stop_at_end = false;
  const Loaded free_end = condition(x, y, o);
  EXPECT_GT(free_end.path->speed(free_end.path->size() - 1), 10);
}

TEST(RouteConditioning, LapProfileCarriesTheBrakingAcrossTheSeam) {
  // A 60 m radius lap with a 20 m corner right after the seam: the braking for it starts before
  // the seam, at the end of the lap's arrays.
  std::vector<Scalar> x, y;
  for (int i = 0; i < 120; ++i) x.push_back(static_cast<Scalar>(i * 5)), y.push_back(0);  // 600 m straight
  for (int i = 0; i < 24; ++i) {
    const double th = M_PI * i / 24;
    x.push_back(static_cast<Scalar>(600 + 40 * std::sin(th))), y.push_back(static_cast<Scalar>(40 - 40 * std::cos(th)));
  }
  for (int i = 120; i > 0; --i) x.push_back(static_cast<Scalar>(i * 5)), y.push_back(80);
  for (int i = 0; i < 24; ++i) {
    const double th = M_PI * i / 24;
    x.push_back(static_cast<Scalar>(-40 * std::sin(th))), y.push_back(static_cast<Scalar>(40 + 40 * std::cos(th)));
  }
  // Rotate the start to the middle of the last corner: the corner straddles the seam.
  std::rotate(x.begin(), x.end() - 12, x.end());
  std::rotate(y.begin(), y.end() - 12, y.end());
  RouteOptions o;
  o.profile = SpeedProfile::Curvature;
  o.cruise_mps = 25;
  o.decel_max_mps2 = 1;
  const Loaded l = condition(x, y, o);
  ASSERT_EQ(l.report.status, PathStatus::Ok);
  ASSERT_TRUE(l.report.closed);
  const Path& p = *l.path;
  const double v_corner = std::sqrt(4.0 * 40);
  EXPECT_LT(p.speed(0), v_corner * 1.1);
  EXPECT_LT(p.speed(p.size() - 1), v_corner * 1.1);  // already braked before the seam
  const double ds = p.spacing_m();
  for (int j = 0; j < p.size(); ++j) {
    const double a = p.speed(j), b = p.speed((j + 1) % p.size());
    EXPECT_LE(a * a - b * b, 2 * 1.0 * ds + kTolV2 * (1 + a * a)) << j;
  }
}

TEST(RouteConditioning, TooTightACurveIsRefusedWhereItIs) {
  std::vector<Scalar> x, y;
  for (int i = 0; i < 20; ++i) x.push_back(static_cast<Scalar>(i)), y.push_back(0);
  for (int i = 1; i <= 12; ++i) {  // radius 4 m: tighter than 2.6 / tan(25 deg) = 5.58 m
    const double th = M_PI / 2 * i / 12;
    x.push_back(static_cast<Scalar>(19 + 4 * std::sin(th))), y.push_back(static_cast<Scalar>(4 - 4 * std::cos(th)));
  }
  for (int i = 1; i < 20; ++i) x.push_back(23), y.push_back(static_cast<Scalar>(4 + i));
  const Loaded l = condition(x, y);
  EXPECT_EQ(l.report.status, PathStatus::CurvatureTooTight);
  EXPECT_FALSE(l.path->loaded());
  EXPECT_GT(std::abs(l.report.max_curvature_1pm), l.report.curvature_limit_1pm);
  EXPECT_NEAR(l.report.max_curvature_x_m, 19 + 4 * std::sin(M_PI / 4), 1.5);
  EXPECT_NEAR(l.report.max_curvature_y_m, 4 - 4 * std::cos(M_PI / 4), 1.5);
}

TEST(RouteConditioning, BadInputIsRefusedWithTheIndex) {
  std::vector<Scalar> x = {0, 1, 2, 3, 4, 5}, y = {0, 0, 0, 0, 0, 0};
  y[3] = std::numeric_limits<Scalar>::quiet_NaN();
  Loaded l = condition(x, y);
  EXPECT_EQ(l.report.status, PathStatus::NonFinite);
  EXPECT_EQ(l.report.index, 3);
  y[3] = 0;
  std::vector<Scalar> v = {5, 5, 5, 90, 5, 5};
  RouteOptions o;
  o.profile = SpeedProfile::File;
  l = condition(x, y, o, &v);
  EXPECT_EQ(l.report.status, PathStatus::BadSpeed);
  EXPECT_EQ(l.report.index, 3);
  EXPECT_EQ(condition(x, y, o).report.status, PathStatus::BadOptions);  // File needs speeds
  const std::vector<Scalar> two = {0, 1};
  EXPECT_EQ(condition(two, two).report.status, PathStatus::TooFewPoints);
  std::vector<Scalar> dup = {0, 0, 0, 0}, zero = {0, 0, 0, 0};
  EXPECT_EQ(condition(dup, zero).report.status, PathStatus::TooFewPoints);
  RouteOptions bad;
  bad.spacing_m = 0;
  EXPECT_EQ(condition(x, y, bad).report.status, PathStatus::BadOptions);
  std::vector<Scalar> big(9000, 0), bigy(9000, 0);
  for (int i = 0; i < 9000; ++i) big[i] = static_cast<Scalar>(i);
  l = condition(big, bigy);
  EXPECT_EQ(l.report.status, PathStatus::OverCapacity);
}

TEST(RouteConditioning, FileSpeedsAreFollowedAndZerosInsideRaised) {
  std::vector<Scalar> x, y, v;
  for (int i = 0; i <= 200; ++i) {
    x.push_back(static_cast<Scalar>(i)), y.push_back(0);
    v.push_back(i < 100 ? 10 : (i == 150 ? 0 : 5));
  }
  RouteOptions o;
  o.profile = SpeedProfile::File;
  o.decel_max_mps2 = 2;
  const Loaded l = condition(x, y, o, &v);
  ASSERT_EQ(l.report.status, PathStatus::Ok);
  EXPECT_NEAR(l.path->sampleAt(20).speed_mps, 10, 1e-6);
  EXPECT_NEAR(l.path->sampleAt(120).speed_mps, 5, 1e-6);
  EXPECT_GE(l.path->sampleAt(150).speed_mps, Conditioner::kMinInteriorSpeed_mps - 1e-6);
  EXPECT_NEAR(l.path->sampleAt(l.path->length_m()).speed_mps, 0, 1e-9);
}

TEST(RouteConditioning, SixteenKilometresFitTheLinuxCapacity) {
  // Float resolves 1 mm at 16 km: a spline through points 1 m apart then has curvature noise of
  // about 0.01 1/m. Single-precision targets take routes within a few km of their origin.
  if (!kDouble) GTEST_SKIP() << "16 km from the origin needs double coordinates";
  using Big = ReferencePath<16384>;
  auto path = std::make_unique<Big>();
  auto cond = std::make_unique<RouteConditioner<16384>>();
  std::vector<Scalar> x, y;
  for (int i = 0; i < 16384; ++i) {
    const double s = i;
    x.push_back(static_cast<Scalar>(s)), y.push_back(static_cast<Scalar>(30 * std::sin(s / 300)));
  }
  const RouteReport r = loadRoute(*path, *cond, x.data(), y.data(), 16384, Scalar(2.6));
  ASSERT_EQ(r.status, PathStatus::Ok);
  EXPECT_LE(r.samples, 16384);
  EXPECT_GT(r.length_m, 16383);
  if (kDouble) {
    EXPECT_NEAR(path->sampleAt(8000).y_m, 30 * std::sin(path->sampleAt(8000).x_m / 300), 0.01);
  }
}
