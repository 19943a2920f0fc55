#include "sim/routes_gen.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <fstream>
#include <iterator>
#include <sstream>
#include <string>
#include <tuple>
#include <unordered_map>
#include <utility>
#include <vector>

namespace lmpc::sim {
namespace {

constexpr double kDeg_rad = M_PI / 180.0;
// The steepest clothoid in the catalogue is envelope-hairpin's 1/11 m^-1 over 20 m.
constexpr double kMaxSharpness_1pm2 = 0.005;

RouteGeometry route(const std::string& name) {
  RouteGeometry g;
  std::string error;
  EXPECT_TRUE(makeGeneratedRoute(name, g, error)) << error;
  return g;
}

double ds_m(const RouteGeometry& g) {
  return g.length_m / static_cast<double>(g.closed ? g.s_m.size() : g.s_m.size() - 1);
}

const std::vector<std::string> kCircuits = {"circuit-a", "circuit-b", "circuit-c"};

// Maximal runs of samples whose curvature has one sign (0: exactly straight).
struct CurvatureRun {
  int sign;
  double s0_m, s1_m, min_radius_m, turn_rad;
};

std::vector<CurvatureRun> runs(const RouteGeometry& g) {
  std::vector<CurvatureRun> out;
  auto sign = [&](std::size_t i) { return (g.kappa_1pm[i] > 0) - (g.kappa_1pm[i] < 0); };
  std::size_t first = 0;
  for (std::size_t i = 1; i <= g.s_m.size(); ++i) {
    if (i < g.s_m.size() && sign(i) == sign(first)) continue;
    CurvatureRun r{sign(first), g.s_m[first], g.s_m[i - 1], INFINITY,
                   g.heading_rad[i - 1] - g.heading_rad[first]};
    for (std::size_t j = first; j < i; ++j) {
      if (g.kappa_1pm[j] != 0)
        r.min_radius_m = std::min(r.min_radius_m, 1.0 / std::fabs(g.kappa_1pm[j]));
    }
    out.push_back(r);
    first = i;
  }
  return out;
}

std::string readBytes(const std::string& file) {
  std::ifstream in(file, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
}

std::vector<std::string> split(const std::string& s, char c) {
  std::vector<std::string> out;
  std::string item;
  std::istringstream ss(s);
  while (std::getline(ss, item, c)) out.push_back(item);
  return out;
}

// Lines of a file written with LF ends (no BOM, no header unless asked).
std::vector<std::string> lines(const std::string& bytes) { return split(bytes, '\n'); }

TEST(RoutesGen, CatalogueNamesAndUnknownName) {
  const std::vector<std::string> expected = {"circuit-a", "circuit-b", "circuit-c", "section-a",
                                             "section-b", "envelope-hairpin", "envelope-chicane",
                                             "envelope-sweeper"};
  EXPECT_EQ(generatedRouteNames(), expected);
  RouteGeometry g;
  std::string error;
  EXPECT_FALSE(makeGeneratedRoute("circuit-z", g, error));
  EXPECT_NE(error.find("circuit-z"), std::string::npos);
}

TEST(RoutesGen, DenseSamplesAreUniformAndAtMostFiveCentimetresApart) {
  for (const std::string& name : generatedRouteNames()) {
    SCOPED_TRACE(name);
    const RouteGeometry g = route(name);
    const std::size_t n = g.s_m.size();
    ASSERT_GT(n, 1000u);
    for (auto* v : {&g.x_m, &g.y_m, &g.heading_rad, &g.kappa_1pm}) ASSERT_EQ(v->size(), n);
    const double ds = ds_m(g);
    EXPECT_LE(ds, 0.05);
    for (std::size_t i = 0; i < n; ++i) ASSERT_NEAR(g.s_m[i], static_cast<double>(i) * ds, 1e-9);
    if (!g.closed) {
      EXPECT_NEAR(g.s_m.back(), g.length_m, 1e-9);
    }
  }
}

TEST(RoutesGen, CircuitsCloseToAMillimetreAndTurnOnceAround) {
  for (const std::string& name : kCircuits) {
    SCOPED_TRACE(name);
    const RouteGeometry g = route(name);
    ASSERT_TRUE(g.closed);
    const std::size_t last = g.s_m.size() - 1;
    // Start and end on the main straight, so one step along the last heading is exact.
    ASSERT_EQ(g.kappa_1pm[last], 0.0);
    ASSERT_EQ(g.kappa_1pm[0], 0.0);
    const double ds = ds_m(g);
    const double ex = g.x_m[last] + ds * std::cos(g.heading_rad[last]) - g.x_m[0];
    const double ey = g.y_m[last] + ds * std::sin(g.heading_rad[last]) - g.y_m[0];
    EXPECT_LT(std::hypot(ex, ey), 1e-3);
    const double lap_rad = name == "circuit-b" ? -2 * M_PI : 2 * M_PI;  // b is the clockwise one
    EXPECT_NEAR(g.heading_rad[last] - g.heading_rad[0], lap_rad, 1e-9);
    // Independently of the stored headings: the integral of kappa (trapezoids; the kinks of a
    // piecewise-linear kappa cost ~1e-6 rad each).
    double turn_rad = 0;
    for (std::size_t i = 0; i < last; ++i)
      turn_rad += 0.5 * (g.kappa_1pm[i] + g.kappa_1pm[i + 1]) * ds;
    EXPECT_NEAR(turn_rad, lap_rad, 1e-4);
  }
}

TEST(RoutesGen, LengthsAreInTheirRanges) {
  std::vector<double> lap_m;
  for (const std::string& name : kCircuits) {
    const double l = route(name).length_m;
    EXPECT_GE(l, 4000.0) << name;
    EXPECT_LE(l, 7000.0) << name;
    for (double other : lap_m) EXPECT_GT(std::fabs(l - other), 500.0) << name;
    lap_m.push_back(l);
  }
  for (const char* name : {"section-a", "section-b"}) {
    const RouteGeometry g = route(name);
    EXPECT_FALSE(g.closed);
    EXPECT_GE(g.length_m, 600.0) << name;
    EXPECT_LE(g.length_m, 1000.0) << name;
  }
  for (const char* name : {"envelope-hairpin", "envelope-chicane"})
    EXPECT_NEAR(route(name).length_m, 800.0, 50.0) << name;
}

TEST(RoutesGen, CircuitsHaveHairpinChicaneSweepersStraightsAndMediumCorners) {
  for (const std::string& name : kCircuits) {
    SCOPED_TRACE(name);
    const RouteGeometry g = route(name);
    const std::vector<CurvatureRun> rs = runs(g);
    bool hairpin = false, chicane = false, sweeper = false, medium = false;
    double longest_straight_m = 0;
    for (std::size_t i = 0; i < rs.size(); ++i) {
      const CurvatureRun& r = rs[i];
      const double turn_deg = std::fabs(r.turn_rad) / kDeg_rad;
      if (r.sign == 0) {
        longest_straight_m = std::max(longest_straight_m, r.s1_m - r.s0_m);
        EXPECT_LE(r.s1_m - r.s0_m, 1000.0) << "straight at s = " << r.s0_m;
        continue;
      }
      hairpin |= r.min_radius_m >= 11 && r.min_radius_m <= 15 && turn_deg >= 160 && turn_deg <= 190;
      sweeper |= r.min_radius_m >= 150 && r.min_radius_m <= 400;
      medium |= r.min_radius_m >= 30 && r.min_radius_m <= 80;
      // Left then right with at most a sample at kappa = 0 between them.
      for (std::size_t j = i + 1; j < rs.size() && rs[j].s0_m - r.s1_m < 1.0; ++j) {
        if (r.sign > 0 && rs[j].sign < 0 && r.min_radius_m >= 25 && r.min_radius_m <= 60 &&
            rs[j].min_radius_m >= 25 && rs[j].min_radius_m <= 60)
          chicane = true;
      }
    }
    EXPECT_TRUE(hairpin);
    EXPECT_TRUE(chicane);
    EXPECT_TRUE(sweeper);
    EXPECT_TRUE(medium);
    EXPECT_GE(longest_straight_m, 500.0);
    EXPECT_GE(g.min_radius_m, 11.0);
    EXPECT_LE(g.min_radius_m, 15.0);
  }
}

TEST(RoutesGen, MinRadiusIsTheInverseOfTheLargestCurvatureAtTheTightestPoint) {
  for (const std::string& name : generatedRouteNames()) {
    SCOPED_TRACE(name);
    const RouteGeometry g = route(name);
    double kmax_1pm = 0;
    for (double k : g.kappa_1pm) kmax_1pm = std::max(kmax_1pm, std::fabs(k));
    EXPECT_NEAR(kmax_1pm * g.min_radius_m, 1.0, 1e-12);
    EXPECT_NEAR(std::fabs(sampleRoute(g, g.s_tightest_m).kappa_1pm) * g.min_radius_m, 1.0, 1e-9);
  }
  EXPECT_NEAR(route("envelope-hairpin").min_radius_m, 11.0, 1e-9);
  EXPECT_NEAR(route("envelope-chicane").min_radius_m, 20.0, 1e-9);
  EXPECT_NEAR(route("envelope-sweeper").min_radius_m, 60.0, 1e-9);
}

TEST(RoutesGen, CurvatureIsContinuousAndHeadingsAndPositionsIntegrateIt) {
  for (const std::string& name : generatedRouteNames()) {
    SCOPED_TRACE(name);
    const RouteGeometry g = route(name);
    const double ds = ds_m(g);
    const std::size_t n = g.s_m.size();
    double max_dk = 0, max_dh = 0, max_dp = 0;
    for (std::size_t i = 0; i + 1 < n; ++i) {
      max_dk = std::max(max_dk, std::fabs(g.kappa_1pm[i + 1] - g.kappa_1pm[i]));
      const double mean_k = 0.5 * (g.kappa_1pm[i] + g.kappa_1pm[i + 1]);
      max_dh = std::max(max_dh, std::fabs(g.heading_rad[i + 1] - g.heading_rad[i] - mean_k * ds));
      // The chord of a step points along the mean heading and is ds long, to O(kappa^2 ds^3).
      const double h = 0.5 * (g.heading_rad[i] + g.heading_rad[i + 1]);
      max_dp = std::max(max_dp, std::hypot(g.x_m[i + 1] - g.x_m[i] - ds * std::cos(h),
                                           g.y_m[i + 1] - g.y_m[i] - ds * std::sin(h)));
    }
    if (g.closed) max_dk = std::max(max_dk, std::fabs(g.kappa_1pm[0] - g.kappa_1pm[n - 1]));
    EXPECT_LE(max_dk, kMaxSharpness_1pm2 * ds + 1e-12);
    // Exact inside a segment; where kappa has a kink the trapezoid is off by ds^2 / 8 times the
    // jump of dkappa/ds, at most twice the steepest sharpness.
    EXPECT_LT(max_dh, ds * ds * 2 * kMaxSharpness_1pm2 / 8 + 1e-12);
    EXPECT_LT(max_dp, 1e-6);
  }
}

TEST(RoutesGen, NoTwoNonAdjacentPartsComeCloserThanFifteenMetres) {
  constexpr double kMinGap_m = 15.0, kAdjacent_m = 60.0, kCell_m = 16.0;
  for (const std::string& name : generatedRouteNames()) {
    SCOPED_TRACE(name);
    const RouteGeometry g = route(name);
    const std::size_t stride = 5;  // 0.25 m: a gap between samples hides at most 0.125 m
    const double margin_m = 0.5 * stride * ds_m(g);
    std::unordered_map<std::int64_t, std::vector<std::size_t>> cells;
    auto key = [](long cx, long cy) {
      // Unsigned: shifting a negative cell index is undefined.
      return static_cast<std::int64_t>((static_cast<std::uint64_t>(cx) << 32) ^ (static_cast<std::uint64_t>(cy) & 0xffffffffu));
    };
    auto cellOf = [&](double v) { return static_cast<long>(std::floor(v / kCell_m)); };
    for (std::size_t i = 0; i < g.s_m.size(); i += stride)
      cells[key(cellOf(g.x_m[i]), cellOf(g.y_m[i]))].push_back(i);
    double closest_m = INFINITY, s_a = 0, s_b = 0;
    for (std::size_t i = 0; i < g.s_m.size(); i += stride) {
      const long cx = cellOf(g.x_m[i]), cy = cellOf(g.y_m[i]);
      for (long dx = -1; dx <= 1; ++dx)
        for (long dy = -1; dy <= 1; ++dy) {
          const auto it = cells.find(key(cx + dx, cy + dy));
          if (it == cells.end()) continue;
          for (std::size_t j : it->second) {
            double along_m = std::fabs(g.s_m[j] - g.s_m[i]);
            if (g.closed) along_m = std::min(along_m, g.length_m - along_m);
            if (along_m <= kAdjacent_m) continue;
            const double d = std::hypot(g.x_m[j] - g.x_m[i], g.y_m[j] - g.y_m[i]);
            if (d < closest_m)
              std::tie(closest_m, s_a, s_b) = std::make_tuple(d, g.s_m[i], g.s_m[j]);
          }
        }
    }
    EXPECT_GE(closest_m, kMinGap_m + margin_m) << "s = " << s_a << " and " << s_b;
  }
}

TEST(RoutesGen, SectionsAreCutFromTheirCircuitAroundItsTightestCorner) {
  for (const auto& [section, circuit] : {std::make_pair("section-a", "circuit-a"),
                                         std::make_pair("section-b", "circuit-b")}) {
    SCOPED_TRACE(section);
    const RouteGeometry g = route(section), lap = route(circuit);
    const double frac = g.s_tightest_m / g.length_m;
    EXPECT_GE(frac, 0.2);
    EXPECT_LE(frac, 0.8);
    EXPECT_DOUBLE_EQ(g.min_radius_m, lap.min_radius_m);
    EXPECT_EQ(g.kappa_1pm.front(), 0.0);  // both ends on a straight
    EXPECT_EQ(g.kappa_1pm.back(), 0.0);
    // Where the section starts on the lap: the nearest dense sample, then along its tangent.
    std::size_t k = 0;
    double best = INFINITY;
    for (std::size_t i = 0; i < lap.s_m.size(); ++i) {
      const double d = std::hypot(lap.x_m[i] - g.x_m[0], lap.y_m[i] - g.y_m[0]);
      if (d < best) std::tie(best, k) = std::make_pair(d, i);
    }
    const double s0_m = lap.s_m[k] + (g.x_m[0] - lap.x_m[k]) * std::cos(lap.heading_rad[k]) +
                        (g.y_m[0] - lap.y_m[k]) * std::sin(lap.heading_rad[k]);
    for (double s = 0; s <= g.length_m; s += 1.0) {
      const RoutePoint a = sampleRoute(g, s), b = sampleRoute(lap, s0_m + s);
      ASSERT_LT(std::hypot(a.x_m - b.x_m, a.y_m - b.y_m), 1e-6) << "s = " << s;
      ASSERT_NEAR(a.kappa_1pm, b.kappa_1pm, 1e-9) << "s = " << s;
    }
  }
}

TEST(RoutesGen, SampleRouteMatchesTheSamplesAndTheExactArc) {
  const RouteGeometry g = route("envelope-hairpin");
  for (std::size_t i = 0; i < g.s_m.size(); i += 97) {
    const RoutePoint p = sampleRoute(g, g.s_m[i]);
    ASSERT_NEAR(p.x_m, g.x_m[i], 1e-9);
    ASSERT_NEAR(p.y_m, g.y_m[i], 1e-9);
    ASSERT_NEAR(p.heading_rad, g.heading_rad[i], 1e-12);
    ASSERT_NEAR(p.kappa_1pm, g.kappa_1pm[i], 1e-12);
  }
  // On the R = 11 m arc every sample and every interpolated point lies on one circle, and the
  // heading grows by s / R.
  std::size_t a = 0;
  while (std::fabs(g.kappa_1pm[a]) < 1.0 / 11.0 - 1e-12) ++a;
  const double cx = g.x_m[a] - 11.0 * std::sin(g.heading_rad[a]);
  const double cy = g.y_m[a] + 11.0 * std::cos(g.heading_rad[a]);
  int checked = 0;
  for (std::size_t i = a; std::fabs(g.kappa_1pm[i + 1]) >= 1.0 / 11.0 - 1e-12; ++i, ++checked) {
    EXPECT_NEAR(std::hypot(g.x_m[i] - cx, g.y_m[i] - cy), 11.0, 1e-9);
    const double s = g.s_m[i] + 0.37 * ds_m(g);
    const RoutePoint p = sampleRoute(g, s);
    EXPECT_NEAR(std::hypot(p.x_m - cx, p.y_m - cy), 11.0, 1e-9);
    EXPECT_NEAR(p.heading_rad, g.heading_rad[a] + (s - g.s_m[a]) / 11.0, 1e-9);
  }
  EXPECT_GT(checked, 100);
  EXPECT_NEAR(sampleRoute(g, -5.0).x_m, g.x_m.front(), 1e-9);  // open routes clamp
  EXPECT_NEAR(sampleRoute(g, g.length_m + 5.0).x_m, g.x_m.back(), 1e-9);
}

TEST(RoutesGen, SampleRouteWrapsOnALap) {
  const RouteGeometry g = route("circuit-a");
  const double ds = ds_m(g);
  for (double s : {0.0, 123.456, 3871.0}) {
    const RoutePoint p = sampleRoute(g, s);
    const RoutePoint later = sampleRoute(g, s + g.length_m), earlier = sampleRoute(g, s - g.length_m);
    EXPECT_NEAR(p.x_m, later.x_m, 1e-9);
    EXPECT_NEAR(p.y_m, later.y_m, 1e-9);
    EXPECT_NEAR(p.x_m, earlier.x_m, 1e-9);
    EXPECT_NEAR(p.y_m, earlier.y_m, 1e-9);
  }
  // Between the last sample and the first: on the straight, half a step from each, with the
  // heading one turn on from the first sample's.
  const RoutePoint m = sampleRoute(g, g.length_m - 0.5 * ds);
  EXPECT_NEAR(std::hypot(m.x_m - g.x_m[0], m.y_m - g.y_m[0]), 0.5 * ds, 1e-9);
  EXPECT_NEAR(m.heading_rad, g.heading_rad[0] + 2 * M_PI, 1e-9);
}

class RouteCsv : public ::testing::Test {
 protected:
  // One file per test: ctest -j runs them side by side.
  std::string file_ = ::testing::TempDir() + "route_csv_" +
                      ::testing::UnitTest::GetInstance()->current_test_info()->name() + ".csv";
  void TearDown() override { std::remove(file_.c_str()); }
  std::string write(const RouteGeometry& g, const RouteExport& e) {
    std::string error;
    EXPECT_TRUE(writeRouteCsv(g, e, file_, error)) << error;
    return readBytes(file_);
  }
};

TEST_F(RouteCsv, ClosedLapEndsOneSpacingBeforeItsFirstPoint) {
  const RouteGeometry g = route("circuit-a");
  RouteExport e;
  e.spacing_m = 5;
  const std::vector<std::string> ls = lines(write(g, e));
  ASSERT_EQ(ls.front(), "x_m,y_m");
  const long n = std::lround(g.length_m / 5.0);
  ASSERT_EQ(static_cast<long>(ls.size()), n + 1);
  const double spacing_m = g.length_m / static_cast<double>(n);
  std::vector<double> x, y;
  for (std::size_t i = 1; i < ls.size(); ++i) {
    const std::vector<std::string> f = split(ls[i], ',');
    ASSERT_EQ(f.size(), 2u) << ls[i];
    x.push_back(std::stod(f[0]));
    y.push_back(std::stod(f[1]));
  }
  const double closing_m = std::hypot(x.front() - x.back(), y.front() - y.back());
  EXPECT_NEAR(closing_m, spacing_m, 0.01 * spacing_m);
  for (std::size_t i = 0; i + 1 < x.size(); ++i) {
    const double d = std::hypot(x[i + 1] - x[i], y[i + 1] - y[i]);
    ASSERT_LE(d, spacing_m + 1e-3);        // a chord is never longer than its arc
    ASSERT_GE(d, 0.99 * spacing_m);        // nor much shorter for R >= 12 m at 5 m
  }
}

TEST_F(RouteCsv, OpenRouteIncludesBothEnds) {
  const RouteGeometry g = route("envelope-chicane");
  RouteExport e;
  e.spacing_m = 7;
  e.header.clear();
  const std::vector<std::string> ls = lines(write(g, e));
  ASSERT_EQ(static_cast<long>(ls.size()), std::lround(g.length_m / 7.0) + 1);
  const std::vector<std::string> first = split(ls.front(), ','), last = split(ls.back(), ',');
  EXPECT_NEAR(std::stod(first[0]), g.x_m.front(), 5e-4);
  EXPECT_NEAR(std::stod(first[1]), g.y_m.front(), 5e-4);
  EXPECT_NEAR(std::stod(last[0]), g.x_m.back(), 5e-4);
  EXPECT_NEAR(std::stod(last[1]), g.y_m.back(), 5e-4);
}

TEST_F(RouteCsv, DecimalsAreWrittenAsAskedAndNeverAsMinusZero) {
  const RouteGeometry g = route("section-a");
  for (int decimals : {0, 2, 3, 6}) {
    SCOPED_TRACE(decimals);
    RouteExport e;
    e.spacing_m = 0.1;
    e.decimals = decimals;
    e.header.clear();
    const std::vector<std::string> ls = lines(write(g, e));
    ASSERT_GT(ls.size(), 5000u);
    for (const std::string& l : ls) {
      for (const std::string& f : split(l, ',')) {
        const std::size_t dot = f.find('.');
        if (decimals == 0) {
          ASSERT_EQ(dot, std::string::npos) << f;
        } else {
          ASSERT_NE(dot, std::string::npos) << f;
          ASSERT_EQ(f.size() - dot - 1, static_cast<std::size_t>(decimals)) << f;
        }
        ASSERT_FALSE(f[0] == '-' && std::stod(f) == 0.0) << f;
      }
    }
  }
}

TEST_F(RouteCsv, BomCrlfHeaderSeparatorAndColumnsAreWrittenAsAsked) {
  const RouteGeometry g = route("envelope-hairpin");
  RouteExport e;
  e.spacing_m = 10;
  e.bom = true;
  e.crlf = true;
  e.header = "# x_m;y_m;v_mps;z_m";
  e.separator = ';';
  e.speed_column = true;
  e.speed_mps = 12.5;
  e.extra_column = true;
  e.offset_x_m = 1000;
  e.offset_y_m = -2000;
  const std::string bytes = write(g, e);
  ASSERT_EQ(bytes.substr(0, 3), "\xEF\xBB\xBF");
  const std::string body = bytes.substr(3);
  ASSERT_EQ(body.rfind("# x_m;y_m;v_mps;z_m\r\n", 0), 0u);
  std::size_t lf = 0;
  for (std::size_t i = 0; i < body.size(); ++i) {
    if (body[i] != '\n') continue;
    ++lf;
    ASSERT_TRUE(i > 0 && body[i - 1] == '\r') << "bare LF at byte " << i;
  }
  EXPECT_EQ(lf, static_cast<std::size_t>(std::lround(g.length_m / 10.0) + 2));
  EXPECT_EQ(body.find(','), std::string::npos);
  std::vector<std::string> ls = lines(body);
  const std::vector<std::string> f = split(ls[1].substr(0, ls[1].size() - 1), ';');
  ASSERT_EQ(f.size(), 4u) << ls[1];
  EXPECT_EQ(f[0], "1000.000");
  EXPECT_EQ(f[1], "-2000.000");
  EXPECT_EQ(f[2], "12.500");
  EXPECT_EQ(f[3], "0.000");

  RouteExport plain;
  plain.spacing_m = 10;
  const std::string p = write(g, plain);
  EXPECT_EQ(p.rfind("x_m,y_m\n0.000,0.000\n", 0), 0u);
  EXPECT_EQ(p.find('\r'), std::string::npos);
}

TEST_F(RouteCsv, ColumnNamesFollowTheSeparatorAndColumns) {
  RouteExport e;
  EXPECT_EQ(routeCsvColumns(e), "x_m,y_m");
  e.separator = '\t';
  e.speed_column = true;
  e.extra_column = true;
  EXPECT_EQ(routeCsvColumns(e), "x_m\ty_m\tv_mps\tz_m");
  const RouteGeometry g = route("envelope-sweeper");
  e.spacing_m = 50;
  e.header = routeCsvColumns(e);
  const std::vector<std::string> ls = lines(write(g, e));
  EXPECT_EQ(split(ls[1], '\t').size(), 4u);
}

TEST_F(RouteCsv, BadOptionsAndUnwritableFilesFailWithAMessage) {
  const RouteGeometry g = route("envelope-hairpin");
  std::string error;
  auto fails = [&](RouteExport e, const std::string& file, const std::string& word) {
    error.clear();
    EXPECT_FALSE(writeRouteCsv(g, e, file, error));
    EXPECT_NE(error.find(word), std::string::npos) << error;
  };
  RouteExport e;
  e.spacing_m = 0;
  fails(e, file_, "spacing");
  e.spacing_m = NAN;
  fails(e, file_, "spacing");
  e = RouteExport{};
  e.decimals = 10;
  fails(e, file_, "decimals");
  e = RouteExport{};
  e.separator = 'x';
  fails(e, file_, "separator");
  e = RouteExport{};
  e.header = "two\nlines";
  fails(e, file_, "header");
  fails(RouteExport{}, "/nonexistent-dir/route.csv", "cannot write");
}

}  // namespace
}  // namespace lmpc::sim
