#include "sim/sensors.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <vector>

namespace lmpc::sim {
namespace {

TruePose truth() {
  TruePose p;
  p.x_m = 12.0;
  p.y_m = -3.0;
  p.yaw_rad = 0.4;
  p.speed_mps = 11.0;
  p.yaw_rate_rps = 0.2;
  p.steer_rad = 0.05;
  p.steer_sensor_rad = 0.03;  // a misaligned steering: the sensor reads 0.02 rad less
  return p;
}

struct Stats {
  double mean = 0.0;
  double sigma = 0.0;
};

Stats stats(const std::vector<double>& v) {
  Stats s;
  for (double x : v) s.mean += x;
  s.mean /= static_cast<double>(v.size());
  for (double x : v) s.sigma += (x - s.mean) * (x - s.mean);
  s.sigma = std::sqrt(s.sigma / static_cast<double>(v.size() - 1));
  return s;
}

TEST(SensorModel, NoiseOffReturnsTheTruth) {
  SensorModel sensors(SensorNoise::off(), 7);
  const TruePose t = truth();
  for (int i = 0; i < 100; ++i) {
    const SensorReading m = sensors.measure(t);
    EXPECT_DOUBLE_EQ(m.gnss.x_m, t.x_m);
    EXPECT_DOUBLE_EQ(m.gnss.y_m, t.y_m);
    EXPECT_DOUBLE_EQ(m.gnss.heading_rad, t.yaw_rad);
    EXPECT_DOUBLE_EQ(m.odometry.wheel_speed_mps, t.speed_mps);
    EXPECT_DOUBLE_EQ(m.odometry.yaw_rate_rps, t.yaw_rate_rps);
    EXPECT_DOUBLE_EQ(m.odometry.steer_rad, t.steer_sensor_rad);  // the sensor's angle, not the wheels'
  }
}

TEST(SensorModel, DefaultsAreTheScenarioSigmas) {
  const SensorNoise n;
  EXPECT_DOUBLE_EQ(n.gnss_pos_sigma_m, 0.02);
  EXPECT_DOUBLE_EQ(n.gnss_heading_sigma_deg, 0.1);
  EXPECT_DOUBLE_EQ(n.wheel_speed_sigma_mps, 0.05);
  EXPECT_DOUBLE_EQ(n.yaw_rate_sigma_dps, 0.2);
}

TEST(SensorModel, SampleStatisticsMatchTheStatedSigmas) {
  // Given 40000 draws: the sample sigma has relative standard error 1/sqrt(2N) = 0.35 %,
  // the sample mean sigma/sqrt(N) = 0.5 % of sigma; tolerances are several times wider.
  constexpr int kN = 40000;
  const SensorNoise noise;
  SensorModel sensors(noise, 12345);
  const TruePose t = truth();
  std::vector<double> ex, ey, eh, ev, er;
  for (int i = 0; i < kN; ++i) {
    const SensorReading m = sensors.measure(t);
    ex.push_back(m.gnss.x_m - t.x_m);
    ey.push_back(m.gnss.y_m - t.y_m);
    eh.push_back(m.gnss.heading_rad - t.yaw_rad);
    ev.push_back(m.odometry.wheel_speed_mps - t.speed_mps);
    er.push_back(m.odometry.yaw_rate_rps - t.yaw_rate_rps);
  }
  const struct {
    const std::vector<double>& e;
    double sigma;
    const char* name;
  } channels[] = {{ex, noise.gnss_pos_sigma_m, "x"},
                  {ey, noise.gnss_pos_sigma_m, "y"},
                  {eh, noise.gnss_heading_sigma_deg * kDegToRad, "heading"},
                  {ev, noise.wheel_speed_sigma_mps, "wheel speed"},
                  {er, noise.yaw_rate_sigma_dps * kDegToRad, "yaw rate"}};
  for (const auto& c : channels) {
    const Stats s = stats(c.e);
    EXPECT_NEAR(s.sigma, c.sigma, 0.03 * c.sigma) << c.name;
    EXPECT_NEAR(s.mean, 0.0, 0.03 * c.sigma) << c.name;
  }
  // x and y noise are independent.
  double cov = 0.0;
  for (int i = 0; i < kN; ++i) cov += ex[i] * ey[i];
  EXPECT_NEAR(cov / kN / (noise.gnss_pos_sigma_m * noise.gnss_pos_sigma_m), 0.0, 0.03);
}

TEST(SensorModel, StandardNormalHasGaussianTails) {
  std::mt19937_64 rng(1);
  int beyond_2 = 0;
  constexpr int kN = 100000;
  for (int i = 0; i < kN; ++i) beyond_2 += std::fabs(standardNormal(rng)) > 2.0;
  EXPECT_NEAR(static_cast<double>(beyond_2) / kN, 0.0455, 0.004);  // P(|z| > 2)
}

TEST(SensorModel, SameSeedSameSequenceOtherSeedDiffers) {
  SensorModel a(SensorNoise{}, 99), b(SensorNoise{}, 99), c(SensorNoise{}, 100);
  bool differs = false;
  for (int i = 0; i < 50; ++i) {
    const SensorReading ma = a.measure(truth()), mb = b.measure(truth()), mc = c.measure(truth());
    EXPECT_EQ(ma.gnss.x_m, mb.gnss.x_m);
    EXPECT_EQ(ma.gnss.heading_rad, mb.gnss.heading_rad);
    EXPECT_EQ(ma.odometry.yaw_rate_rps, mb.odometry.yaw_rate_rps);
    differs |= ma.gnss.x_m != mc.gnss.x_m;
  }
  EXPECT_TRUE(differs);
}

TEST(SensorModel, ZeroSigmaChannelDoesNotShiftTheOthers) {
  SensorNoise only_pos = SensorNoise::off();
  only_pos.gnss_pos_sigma_m = 0.02;
  SensorModel full(SensorNoise{}, 5), partial(only_pos, 5);
  for (int i = 0; i < 20; ++i) EXPECT_EQ(full.measure(truth()).gnss.x_m, partial.measure(truth()).gnss.x_m);
}

TEST(SensorModel, HeadingIsWrappedAndWheelSpeedIsNeverNegative) {
  SensorModel sensors(SensorNoise{}, 3);
  TruePose t = truth();
  t.yaw_rad = 3.14159;  // noise pushes it across pi half the time
  t.speed_mps = 0.0;
  for (int i = 0; i < 1000; ++i) {
    const SensorReading m = sensors.measure(t);
    EXPECT_LE(m.gnss.heading_rad, 3.14159265358979323846);
    EXPECT_GT(m.gnss.heading_rad, -3.14159265358979323846);
    EXPECT_GE(m.odometry.wheel_speed_mps, 0.0);
  }
}

}  // namespace
}  // namespace lmpc::sim
