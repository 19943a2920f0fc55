#include "sim/drift.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <string>

namespace lmpc::sim {
namespace {

constexpr double kPi = 3.14159265358979323846;

GnssMeasurement origin() { return GnssMeasurement{}; }

// Applies the injector to a zero measurement at t_s and returns what came out.
GnssMeasurement at(DriftInjector& d, double t_s) {
  GnssMeasurement m = origin();
  d.apply(t_s, m);
  return m;
}

TEST(DriftInjector, NoneChangesNothing) {
  DriftInjector d("none", 1);
  ASSERT_TRUE(d.ok()) << d.error();
  for (double t = 0; t < 10; t += 0.1) {
    EXPECT_FALSE(d.active(t));
    const GnssMeasurement m = at(d, t);
    EXPECT_EQ(m.x_m, 0.0);
    EXPECT_EQ(m.y_m, 0.0);
    EXPECT_EQ(m.heading_rad, 0.0);
  }
}

TEST(DriftInjector, PaperStepIsTenByTenFromFiveToBeforeSix) {
  DriftInjector d("step:5:6:10:10", 1);
  ASSERT_TRUE(d.ok()) << d.error();
  for (int k = 0; k <= 100; ++k) {
    const double t = 0.1 * k;
    const bool inside = k >= 50 && k < 60;  // integer steps avoid 0.1-multiple round-off
    const GnssMeasurement m = at(d, 0.1 * k);
    EXPECT_EQ(d.active(t), inside) << "t = " << t;
    EXPECT_DOUBLE_EQ(m.x_m, inside ? 10.0 : 0.0) << "t = " << t;
    EXPECT_DOUBLE_EQ(m.y_m, inside ? 10.0 : 0.0) << "t = " << t;
    EXPECT_DOUBLE_EQ(m.heading_rad, 0.0);
    EXPECT_DOUBLE_EQ(d.offset().position_m(), inside ? std::hypot(10.0, 10.0) : 0.0);
  }
  // Window edges: T0 included, T1 excluded.
  EXPECT_TRUE(d.active(5.0));
  EXPECT_FALSE(d.active(6.0));
  EXPECT_FALSE(d.active(4.999999));
}

TEST(DriftInjector, StepWithHeadingOffset) {
  DriftInjector d("step:1:2:0:-3:4", 1);
  ASSERT_TRUE(d.ok()) << d.error();
  const GnssMeasurement m = at(d, 1.5);
  EXPECT_DOUBLE_EQ(m.y_m, -3.0);
  EXPECT_NEAR(m.heading_rad, 4 * kDegToRad, 1e-15);
  EXPECT_NEAR(d.offset().dheading_rad, 4 * kDegToRad, 1e-15);
}

TEST(DriftInjector, RampGrowsLinearlyAndIsRemovedAtT1) {
  DriftInjector d("ramp:2:4:0.5:-1", 1);
  ASSERT_TRUE(d.ok()) << d.error();
  EXPECT_DOUBLE_EQ(at(d, 1.9).x_m, 0.0);
  EXPECT_DOUBLE_EQ(at(d, 2.0).x_m, 0.0);
  const GnssMeasurement m = at(d, 3.5);
  EXPECT_NEAR(m.x_m, 0.75, 1e-12);
  EXPECT_NEAR(m.y_m, -1.5, 1e-12);
  EXPECT_DOUBLE_EQ(at(d, 4.0).x_m, 0.0);
}

TEST(DriftInjector, WalkSpreadsWithSquareRootOfStepsAndResetsAtT1) {
  // Over many seeds, after n steps each axis has sigma * sqrt(n).
  constexpr int kSeeds = 2000, kSteps = 25;
  const double sigma_m = 0.1;
  double sum_sq = 0.0;
  for (int seed = 0; seed < kSeeds; ++seed) {
    DriftInjector d("walk:0:100:0.1", static_cast<std::uint64_t>(seed));
    ASSERT_TRUE(d.ok()) << d.error();
    GnssMeasurement m;
    for (int k = 0; k < kSteps; ++k) m = at(d, 0.1 * k);
    sum_sq += m.x_m * m.x_m + m.y_m * m.y_m;
  }
  const double rms_m = std::sqrt(sum_sq / (2.0 * kSeeds));
  EXPECT_NEAR(rms_m, sigma_m * std::sqrt(kSteps), 0.05 * sigma_m * std::sqrt(kSteps));

  DriftInjector d("walk:0:1:0.1", 3);
  for (int k = 0; k < 10; ++k) at(d, 0.1 * k);
  EXPECT_GT(d.offset().position_m(), 0.0);
  EXPECT_DOUBLE_EQ(at(d, 1.0).x_m, 0.0);
  EXPECT_FALSE(d.active(1.0));
}

TEST(DriftInjector, OutlierJumpsHaveTheMagnitudeAndTheRate) {
  DriftInjector d("outlier:0:1000:0.2:5", 11);
  ASSERT_TRUE(d.ok()) << d.error();
  constexpr int kN = 10000;
  int jumps = 0;
  double sum_x = 0.0;
  for (int k = 0; k < kN; ++k) {
    const GnssMeasurement m = at(d, 0.1 * k);
    EXPECT_TRUE(d.active(0.1 * k));
    const double r = std::hypot(m.x_m, m.y_m);
    if (r > 0.0) {
      ++jumps;
      EXPECT_NEAR(r, 5.0, 1e-12);  // one step only: no accumulation
      sum_x += m.x_m;
    }
  }
  EXPECT_NEAR(static_cast<double>(jumps) / kN, 0.2, 0.02);
  EXPECT_NEAR(sum_x / jumps, 0.0, 0.5);  // directions are uniform
  EXPECT_DOUBLE_EQ(at(d, 1000.0).x_m, 0.0);
}

TEST(DriftInjector, HeadingOnlyLeavesPositionAndWraps) {
  DriftInjector d("heading:0:1:10", 1);
  ASSERT_TRUE(d.ok()) << d.error();
  GnssMeasurement m;
  m.heading_rad = kPi - 0.01;
  d.apply(0.5, m);
  EXPECT_DOUBLE_EQ(m.x_m, 0.0);
  EXPECT_DOUBLE_EQ(m.y_m, 0.0);
  EXPECT_NEAR(m.heading_rad, kPi - 0.01 + 10 * kDegToRad - 2 * kPi, 1e-12);
}

TEST(DriftInjector, CombinedItemsAddUp) {
  DriftInjector d("step:5:6:10:10, heading:5.5:inf:3,ramp:0:10:1:0", 1);
  ASSERT_TRUE(d.ok()) << d.error();
  ASSERT_EQ(d.segments().size(), 3u);
  const GnssMeasurement m = at(d, 5.5);
  EXPECT_NEAR(m.x_m, 10.0 + 5.5, 1e-12);
  EXPECT_NEAR(m.y_m, 10.0, 1e-12);
  EXPECT_NEAR(m.heading_rad, 3 * kDegToRad, 1e-15);
  EXPECT_TRUE(d.active(1e6));  // the heading item never ends
}

TEST(DriftInjector, RandomnessIsPerSeedAndIndependentOfOtherItems) {
  DriftInjector a("walk:0:10:0.1", 4), b("walk:0:10:0.1", 4), c("walk:0:10:0.1", 5);
  DriftInjector with_step("walk:0:10:0.1,step:0:10:1:0", 4);
  for (int k = 0; k < 20; ++k) {
    const double t = 0.1 * k;
    const GnssMeasurement ma = at(a, t), mb = at(b, t), mc = at(c, t), ms = at(with_step, t);
    EXPECT_EQ(ma.x_m, mb.x_m);
    EXPECT_NE(ma.x_m, mc.x_m);
    EXPECT_NEAR(ms.x_m - 1.0, ma.x_m, 1e-12);
    EXPECT_EQ(ms.y_m, ma.y_m);
  }
}

TEST(DriftSpec, AcceptsEveryForm) {
  for (const char* spec : {"none", " none ", "step:5:6:10:10", "step:5:6:10:10:2.5", "step:-1:inf:1e-1:0",
                           "ramp:0:3:0.5:0.5", "walk:1:2:0.05", "walk:1:2:0", "outlier:0:10:0.05:3",
                           "outlier:0:10:1:0", "heading:5:6:-7", "step:5:6:10:10,heading:7:8:3"}) {
    const DriftParseResult r = parseDriftSpec(spec);
    EXPECT_TRUE(r.ok) << spec << ": " << r.error;
    EXPECT_TRUE(r.error.empty()) << spec;
  }
  const DriftParseResult r = parseDriftSpec("outlier:1:2:0.3:4");
  ASSERT_EQ(r.segments.size(), 1u);
  EXPECT_EQ(r.segments[0].shape, DriftShape::Outlier);
  EXPECT_DOUBLE_EQ(r.segments[0].t0_s, 1.0);
  EXPECT_DOUBLE_EQ(r.segments[0].t1_s, 2.0);
  EXPECT_DOUBLE_EQ(r.segments[0].probability, 0.3);
  EXPECT_DOUBLE_EQ(r.segments[0].magnitude_m, 4.0);
}

TEST(DriftSpec, RejectsMalformedSpecsNamingTheProblem) {
  const struct {
    const char* spec;
    const char* must_mention;
  } cases[] = {
      {"", "empty drift spec"},
      {"   ", "empty drift spec"},
      {"stepp:5:6:10:10", "unknown drift shape 'stepp'"},
      {"step:5:6:10", "step:T0:T1:DX_M:DY_M[:DPHI_DEG], got 3 fields"},
      {"step:5:6:10:10:1:2", "got 6 fields"},
      {"step:5:6:ten:10", "field DX_M is not a finite number: 'ten'"},
      {"step:5:6:10:10x", "field DY_M"},
      {"step:5::10:10", "field T1 is not a finite number: ''"},
      {"step:inf:6:10:10", "field T0"},
      {"step:5:6:nan:10", "field DX_M"},
      {"step:6:5:10:10", "T1 (5) must be greater than T0 (6)"},
      {"step:5:5:10:10", "must be greater than T0"},
      {"ramp:0:1:1", "ramp:T0:T1:VX_MPS:VY_MPS"},
      {"walk:0:1:-0.1", "SIGMA_M must be >= 0"},
      {"outlier:0:1:1.5:3", "PROB must be in [0, 1]"},
      {"outlier:0:1:0.5:-3", "MAG_M must be >= 0"},
      {"heading:0:1", "heading:T0:T1:DPHI_DEG, got 2 fields"},
      {"step:5:6:10:10,", "drift item 2 '': empty item"},
      {"none,step:5:6:10:10", "'none' cannot be combined"},
      {"step:5:6:10:10,walk:0:1:x", "drift item 2 'walk:0:1:x'"},
      {"step:5:6:1e999:10", "field DX_M"},
  };
  for (const auto& c : cases) {
    const DriftParseResult r = parseDriftSpec(c.spec);
    EXPECT_FALSE(r.ok) << "'" << c.spec << "'";
    EXPECT_TRUE(r.segments.empty()) << "'" << c.spec << "'";
    EXPECT_NE(r.error.find(c.must_mention), std::string::npos)
        << "'" << c.spec << "' -> '" << r.error << "' lacks '" << c.must_mention << "'";
  }
}

TEST(DriftInjector, MalformedSpecIsReportedAndAppliesNothing) {
  DriftInjector d("step:5:6", 1);
  EXPECT_FALSE(d.ok());
  EXPECT_NE(d.error().find("got 2 fields"), std::string::npos) << d.error();
  EXPECT_DOUBLE_EQ(at(d, 5.5).x_m, 0.0);
  EXPECT_FALSE(d.active(5.5));
}

TEST(MeasurementClass, FollowsTheScenarioThresholds) {
  EXPECT_EQ(classifyMeasurementError(0.0, 0.0), MeasurementClass::Clean);
  EXPECT_EQ(classifyMeasurementError(0.5, 2 * kDegToRad), MeasurementClass::Clean);
  EXPECT_EQ(classifyMeasurementError(0.7, 0.0), MeasurementClass::Ambiguous);
  EXPECT_EQ(classifyMeasurementError(0.1, 3 * kDegToRad), MeasurementClass::Ambiguous);
  EXPECT_EQ(classifyMeasurementError(1.01, 0.0), MeasurementClass::Drifted);
  EXPECT_EQ(classifyMeasurementError(0.0, -5.1 * kDegToRad), MeasurementClass::Drifted);
  EXPECT_EQ(classifyMeasurementError(std::hypot(10.0, 10.0), 0.0), MeasurementClass::Drifted);
}

}  // namespace
}  // namespace lmpc::sim
