#include "sim/plant.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <vector>

namespace lmpc::sim {
namespace {

constexpr double kPi = 3.14159265358979323846;

TruePose startAt(double x_m, double y_m, double yaw_rad, double speed_mps) {
  TruePose p;
  p.x_m = x_m;
  p.y_m = y_m;
  p.yaw_rad = yaw_rad;
  p.speed_mps = speed_mps;
  return p;
}

// Holds cmd for duration_s in control periods of period_s, as the SIL runner does.
void hold(Plant& plant, const Command& cmd, double duration_s, double period_s = 0.1) {
  const int n = static_cast<int>(std::lround(duration_s / period_s));
  for (int i = 0; i < n; ++i) ASSERT_TRUE(plant.step(cmd, period_s));
}

// Linear single-track steady state: r = v delta / (L + K_us v^2), K_us = m/L (lr/Cf - lf/Cr).
double linearSteadyYawRate(const VehicleParams& p, double v_mps, double delta_rad) {
  const double l = p.wheelbase_m();
  const double k_us = p.mass_kg / l *
                      (p.lr_m / p.cornering_stiffness_front_npr - p.lf_m / p.cornering_stiffness_rear_npr);
  return v_mps * delta_rad / (l + k_us * v_mps * v_mps);
}

TEST(Plant, ResetReportsTheRearAxlePoseForBothModels) {
  KinematicPlant kin;
  DynamicPlant dyn;
  const TruePose start = startAt(3.0, -2.0, 0.7, 11.0);
  for (Plant* plant : std::vector<Plant*>{&kin, &dyn}) {
    plant->reset(start);
    const TruePose p = plant->pose();
    EXPECT_NEAR(p.x_m, 3.0, 1e-12);
    EXPECT_NEAR(p.y_m, -2.0, 1e-12);
    EXPECT_NEAR(p.yaw_rad, 0.7, 1e-12);
    EXPECT_NEAR(p.speed_mps, 11.0, 1e-12);
    EXPECT_DOUBLE_EQ(plant->time_s(), 0.0);
  }
}

// PlantOptions::reference_point_m: the pose is reported, and reset, at a point of the body axis.
TEST(Plant, ReportsAndStartsAtTheReferencePoint) {
  PlantOptions po;
  po.reference_point_m = 1.585;
  KinematicPlant kin({}, po), kin_rear;
  DynamicPlant dyn({}, po), dyn_rear;
  const TruePose start = startAt(3.0, -2.0, 0.7, 11.0);
  const Command turn{11.0, 0.1};
  for (auto [plant, rear] : std::vector<std::pair<Plant*, Plant*>>{{&kin, &kin_rear}, {&dyn, &dyn_rear}}) {
    plant->reset(start);
    EXPECT_NEAR(plant->pose().x_m, 3.0, 1e-12);
    EXPECT_NEAR(plant->pose().y_m, -2.0, 1e-12);
    EXPECT_NEAR(plant->rearAxlePose().x_m, 3.0 - 1.585 * std::cos(0.7), 1e-12);
    TruePose rear_start = start;
    rear_start.x_m = plant->rearAxlePose().x_m;
    rear_start.y_m = plant->rearAxlePose().y_m;
    rear->reset(rear_start);
    hold(*plant, turn, 2.0);
    hold(*rear, turn, 2.0);
    const TruePose p = plant->pose(), r = rear->pose();
    EXPECT_NEAR(p.x_m, r.x_m + 1.585 * std::cos(r.yaw_rad), 1e-9);
    EXPECT_NEAR(p.y_m, r.y_m + 1.585 * std::sin(r.yaw_rad), 1e-9);
    EXPECT_DOUBLE_EQ(p.yaw_rad, r.yaw_rad);
    EXPECT_DOUBLE_EQ(p.speed_mps, r.speed_mps);
  }
}

TEST(KinematicPlant, WithoutLagsTracesTheAnalyticCircle) {
  // Given a kinematic plant without lags at 5 m/s and 0.1 rad of steer
  PlantOptions opt;
  opt.actuator_lags = false;
  KinematicPlant plant({}, opt);
  plant.reset(startAt(0, 0, 0, 5.0));
  const double delta_rad = 0.1;
  // When it drives for 4 s
  hold(plant, {5.0, delta_rad}, 4.0);
  // Then the rear axle lies on the circle of radius L / tan(delta) through the origin
  const double radius_m = plant.params().wheelbase_m() / std::tan(delta_rad);
  const double yaw_rad = 5.0 * 4.0 / radius_m;
  const TruePose p = plant.pose();
  EXPECT_NEAR(p.x_m, radius_m * std::sin(yaw_rad), 1e-9);
  EXPECT_NEAR(p.y_m, radius_m * (1 - std::cos(yaw_rad)), 1e-9);
  EXPECT_NEAR(p.yaw_rate_rps, 5.0 / radius_m, 1e-12);
  EXPECT_NEAR(p.lateral_accel_mps2, 25.0 / radius_m, 1e-12);
  EXPECT_NEAR(plant.time_s(), 4.0, 1e-12);
}

TEST(DynamicPlant, StraightLineMatchesKinematic) {
  KinematicPlant kin;
  DynamicPlant dyn;
  kin.reset(startAt(1, 2, 0.3, 8.0));
  dyn.reset(startAt(1, 2, 0.3, 8.0));
  hold(kin, {12.0, 0.0}, 5.0);
  hold(dyn, {12.0, 0.0}, 5.0);
  EXPECT_NEAR(kin.pose().x_m, dyn.pose().x_m, 1e-9);
  EXPECT_NEAR(kin.pose().y_m, dyn.pose().y_m, 1e-9);
  EXPECT_NEAR(dyn.pose().sideslip_rad, 0.0, 1e-12);
}

TEST(DynamicPlant, SteadyStateYawRateFollowsLinearUndersteerFormula) {
  // Low lateral acceleration (~0.7 m/s^2), where the magic formula is linear.
  const VehicleParams p;
  for (double v_mps : {4.0, 8.0, 15.0}) {
    const double delta_rad = 0.7 * p.wheelbase_m() / (v_mps * v_mps);
    DynamicPlant dyn;
    dyn.reset(startAt(0, 0, 0, v_mps));
    hold(dyn, {v_mps, delta_rad}, 6.0);
    const double expected_rps = linearSteadyYawRate(p, v_mps, delta_rad);
    const double kinematic_rps = v_mps * std::tan(delta_rad) / p.wheelbase_m();
    EXPECT_NEAR(dyn.pose().yaw_rate_rps, expected_rps, 0.02 * expected_rps) << "v = " << v_mps;
    // Cf = Cr with lf < lr: the car understeers, more so at speed.
    EXPECT_LT(dyn.pose().yaw_rate_rps, kinematic_rps) << "v = " << v_mps;
  }
}

TEST(DynamicPlant, AtLowSpeedYawRateIsCloseToKinematic) {
  // K_us v^2 / L is about 2 % at 4 m/s.
  KinematicPlant kin;
  DynamicPlant dyn;
  kin.reset(startAt(0, 0, 0, 4.0));
  dyn.reset(startAt(0, 0, 0, 4.0));
  hold(kin, {4.0, 0.05}, 5.0);
  hold(dyn, {4.0, 0.05}, 5.0);
  EXPECT_NEAR(dyn.pose().yaw_rate_rps, kin.pose().yaw_rate_rps, 0.03 * kin.pose().yaw_rate_rps);
}

TEST(DynamicPlant, BelowTheBlendBandItIsTheKinematicBicycle) {
  // Given both plants at 0.8 m/s (under blend_low_mps) on a 20 deg turn
  KinematicPlant kin;
  DynamicPlant dyn;
  kin.reset(startAt(0, 0, 0, 0.8));
  dyn.reset(startAt(0, 0, 0, 0.8));
  const Command cmd{0.8, 20 * kDegToRad};
  hold(kin, cmd, 10.0);
  hold(dyn, cmd, 10.0);
  // Then the rear axle paths agree to the relaxation transient of the lateral states (~cm)
  EXPECT_NEAR(dyn.pose().x_m, kin.pose().x_m, 0.03);
  EXPECT_NEAR(dyn.pose().y_m, kin.pose().y_m, 0.03);
  EXPECT_NEAR(dyn.pose().yaw_rate_rps, kin.pose().yaw_rate_rps, 1e-6);
  EXPECT_NEAR(dyn.pose().sideslip_rad, kin.pose().sideslip_rad, 1e-6);
}

TEST(PacejkaTire, SlopeIsCorneringStiffnessAndForceSaturatesAtMuFz) {
  const VehicleParams p;
  const DynamicPlant dyn(p);
  const PacejkaTire& front = dyn.frontTire();
  const double fz_n = p.mass_kg * kGravity_mps2 * p.lr_m / p.wheelbase_m();
  EXPECT_NEAR(front.d_n, p.mu * fz_n, 1e-9);
  // Central difference at zero slip.
  const double h = 1e-6;
  const double slope = (front.lateralForce_n(h) - front.lateralForce_n(-h)) / (2 * h);
  EXPECT_NEAR(slope, p.cornering_stiffness_front_npr, 1e-3 * p.cornering_stiffness_front_npr);
  double peak_n = 0.0;
  for (double a = -kPi / 2; a <= kPi / 2; a += 1e-4) {
    const double f = front.lateralForce_n(a);
    EXPECT_LE(std::fabs(f), p.mu * fz_n * (1 + 1e-12));
    peak_n = std::max(peak_n, std::fabs(f));
  }
  EXPECT_NEAR(peak_n, p.mu * fz_n, 1e-6 * fz_n);
  // Past the peak the force falls (C > 1) but keeps its sign.
  EXPECT_LT(front.lateralForce_n(0.5), peak_n);
  EXPECT_GT(front.lateralForce_n(0.5), 0.0);
  EXPECT_NEAR(dyn.rearTire().d_n, p.mu * p.mass_kg * kGravity_mps2 * p.lf_m / p.wheelbase_m(), 1e-9);
}

TEST(DynamicPlant, LateralAccelerationNeverExceedsFriction) {
  // Given 20 m/s and a full 25 deg steer, far beyond the grip limit
  DynamicPlant dyn;
  dyn.reset(startAt(0, 0, 0, 20.0));
  double peak_mps2 = 0.0;
  for (int i = 0; i < 30; ++i) {
    ASSERT_TRUE(dyn.step({20.0, 25 * kDegToRad}, 0.1));
    peak_mps2 = std::max(peak_mps2, std::fabs(dyn.pose().lateral_accel_mps2));
    EXPECT_LE(std::fabs(dyn.frontForce_n()), dyn.frontTire().d_n * (1 + 1e-12));
    EXPECT_LE(std::fabs(dyn.rearForce_n()), dyn.rearTire().d_n * (1 + 1e-12));
  }
  const double limit_mps2 = dyn.params().mu * kGravity_mps2;
  EXPECT_LE(peak_mps2, limit_mps2 * 1.001);
  EXPECT_GT(peak_mps2, 0.8 * limit_mps2);  // it did reach the limit
}

TEST(Plant, SteeringLagReaches63PercentAtTau) {
  KinematicPlant kin;
  DynamicPlant dyn;
  for (Plant* plant : std::vector<Plant*>{&kin, &dyn}) {
    plant->reset(startAt(0, 0, 0, 10.0));
    const double tau_s = plant->params().steer_lag_s;
    double last_rad = 0.0;
    for (int i = 0; i < 10; ++i) {
      ASSERT_TRUE(plant->step({10.0, 0.1}, tau_s / 10));
      EXPECT_GE(plant->pose().steer_rad, last_rad);  // monotone, no overshoot
      last_rad = plant->pose().steer_rad;
    }
    EXPECT_NEAR(plant->pose().steer_rad, 0.1 * (1 - std::exp(-1.0)), 1e-9);
  }
}

// A step small enough for the powertrain (1 m/s over tau 0.5 s: 2 m/s^2 at most).
TEST(Plant, SpeedLagReaches63PercentAtTauWithoutOvershoot) {
  KinematicPlant kin;
  DynamicPlant dyn;
  for (Plant* plant : std::vector<Plant*>{&kin, &dyn}) {
    plant->reset(startAt(0, 0, 0, 10.0));
    const double tau_s = plant->params().speed_lag_s;
    hold(*plant, {11.0, 0.0}, tau_s, 0.05);
    EXPECT_NEAR(plant->pose().speed_mps, 10.0 + 1.0 * (1 - std::exp(-1.0)), 1e-9);
    double last_mps = plant->pose().speed_mps;
    for (int i = 0; i < 100; ++i) {
      ASSERT_TRUE(plant->step({11.0, 0.0}, 0.1));
      EXPECT_GE(plant->pose().speed_mps, last_mps);
      EXPECT_LE(plant->pose().speed_mps, 11.0);
      last_mps = plant->pose().speed_mps;
    }
  }
}

// A large step: the speed loop accelerates at the powertrain's limit and brakes at the brakes',
// until the lag's own rate falls below them.
TEST(Plant, SpeedLoopIsBoundedByTheDriveAndBrakeLimits) {
  KinematicPlant kin;
  DynamicPlant dyn;
  for (Plant* plant : std::vector<Plant*>{&kin, &dyn}) {
    const VehicleParams& p = plant->params();
    plant->reset(startAt(0, 0, 0, 10.0));
    hold(*plant, {20.0, 0.0}, 1.0, 0.05);  // (20 - v) / 0.5 > 3 while v < 18.5: 3 m/s^2 throughout
    EXPECT_NEAR(plant->pose().speed_mps, 10.0 + p.drive_limit_mps2 * 1.0, 1e-6);
    plant->reset(startAt(0, 0, 0, 20.0));
    hold(*plant, {0.0, 0.0}, 1.0, 0.05);  // v / 0.5 > 6 while v > 3
    EXPECT_NEAR(plant->pose().speed_mps, 20.0 - p.brake_limit_mps2 * 1.0, 1e-6);
  }
}

TEST(KinematicPlant, WithoutLagsTheActuatorsFollowTheCommandAtOnce) {
  PlantOptions opt;
  opt.actuator_lags = false;
  KinematicPlant plant({}, opt);
  plant.reset(startAt(0, 0, 0, 10.0));
  ASSERT_TRUE(plant.step({12.0, 0.2}, 0.1));
  EXPECT_DOUBLE_EQ(plant.pose().speed_mps, 12.0);
  EXPECT_DOUBLE_EQ(plant.pose().steer_rad, 0.2);
}

TEST(Plant, SteeringIsClampedAtThePhysicalStop) {
  KinematicPlant kin;
  DynamicPlant dyn;
  for (Plant* plant : std::vector<Plant*>{&kin, &dyn}) {
    plant->reset(startAt(0, 0, 0, 5.0));
    hold(*plant, {5.0, 40 * kDegToRad}, 1.0);
    EXPECT_DOUBLE_EQ(plant->actuatorSetpoint().steer_rad, 25 * kDegToRad);
    EXPECT_NEAR(plant->pose().steer_rad, 25 * kDegToRad, 1e-6);
    hold(*plant, {5.0, -40 * kDegToRad}, 1.0);
    EXPECT_NEAR(plant->pose().steer_rad, -25 * kDegToRad, 1e-6);
  }
}

// A misaligned steering: the actuator holds and the sensor reads the commanded angle, the wheels
// point steer_offset_rad off it, and the car turns with the wheels' angle.
TEST(Plant, SteeringOffsetTurnsTheCarWithTheWheelsAngleNotTheSensors) {
  PlantOptions opt;
  opt.steer_offset_rad = 0.02;
  KinematicPlant kin({}, opt);
  DynamicPlant dyn({}, opt);
  for (Plant* plant : std::vector<Plant*>{&kin, &dyn}) {
    TruePose start = startAt(0, 0, 0, 10.0);
    start.steer_rad = 0.05;  // actual angle at the start
    plant->reset(start);
    EXPECT_DOUBLE_EQ(plant->actuatorSetpoint().steer_rad, 0.03);  // the sensor's angle
    EXPECT_NEAR(plant->pose().steer_rad, 0.05, 1e-12);
    EXPECT_NEAR(plant->pose().steer_sensor_rad, 0.03, 1e-12);
    hold(*plant, {10.0, 0.0}, 5.0);  // "straight ahead" as the sensor reads it
    EXPECT_NEAR(plant->pose().steer_sensor_rad, 0.0, 1e-9);
    EXPECT_NEAR(plant->pose().steer_rad, 0.02, 1e-9);
  }
  // Kinematic: exactly the bicycle's yaw rate of the wheels' angle.
  EXPECT_NEAR(kin.pose().yaw_rate_rps, 10.0 * std::tan(0.02) / kin.params().wheelbase_m(), 1e-12);
  // Dynamic: the linear single track's steady state of the wheels' angle (within 1 %).
  const double r_ss = linearSteadyYawRate(dyn.params(), dyn.pose().speed_mps, 0.02);
  EXPECT_NEAR(dyn.pose().yaw_rate_rps, r_ss, 0.01 * r_ss);
  // The physical stop limits the actuator, i.e. the sensor's angle.
  hold(kin, {10.0, 40 * kDegToRad}, 1.0);
  EXPECT_DOUBLE_EQ(kin.actuatorSetpoint().steer_rad, 25 * kDegToRad);
  EXPECT_NEAR(kin.pose().steer_rad, 25 * kDegToRad + 0.02, 1e-6);
}

TEST(Plant, RejectsNonFiniteCommandsAndDurations) {
  DynamicPlant dyn;
  dyn.reset(startAt(0, 0, 0, 10.0));
  ASSERT_TRUE(dyn.step({10.0, 0.1}, 0.1));
  EXPECT_FALSE(dyn.step({std::nan(""), 0.0}, 0.1));
  EXPECT_DOUBLE_EQ(dyn.actuatorSetpoint().steer_rad, 0.1);  // last valid command held
  EXPECT_NEAR(dyn.time_s(), 0.2, 1e-12);                     // time still advanced
  EXPECT_FALSE(dyn.step({10.0, INFINITY}, 0.1));
  EXPECT_FALSE(dyn.step({10.0, 0.0}, 0.0));
  EXPECT_FALSE(dyn.step({10.0, 0.0}, std::nan("")));
  EXPECT_NEAR(dyn.time_s(), 0.3, 1e-12);
  EXPECT_TRUE(std::isfinite(dyn.pose().x_m));
}

// Final rear-axle pose after a steering/speed manoeuvre integrated with the given RK4 step.
TruePose manoeuvre(double internal_step_s) {
  PlantOptions opt;
  opt.internal_step_s = internal_step_s;
  DynamicPlant dyn({}, opt);
  dyn.reset(startAt(0, 0, 0, 12.0));
  for (int k = 0; k < 30; ++k) {
    const double steer_rad = 0.15 * std::sin(0.7 * k);  // new command each 0.1 s period
    EXPECT_TRUE(dyn.step({12.0 + 0.5 * std::cos(0.3 * k), steer_rad}, 0.1));
  }
  return dyn.pose();
}

TEST(DynamicPlant, Rk4ConvergesAtFourthOrder) {
  // Sub-steps align with the control period, so the held command is smooth inside each step.
  // Successive differences shrink by 2^4 = 16 per halving (17.8 measured here, 16.4 one halving
  // further: the pre-asymptotic ratio approaches 16 from above).
  const TruePose p1 = manoeuvre(0.01), p2 = manoeuvre(0.005), p4 = manoeuvre(0.0025);
  const double d12 = std::hypot(p1.x_m - p2.x_m, p1.y_m - p2.y_m);
  const double d24 = std::hypot(p2.x_m - p4.x_m, p2.y_m - p4.y_m);
  ASSERT_GT(d24, 0.0);
  const double ratio = d12 / d24;
  EXPECT_GT(ratio, 14.0);
  EXPECT_LT(ratio, 19.0);
  // At the default 1 ms step the discretisation error is far below the metrics' millimetres.
  const TruePose p_default = manoeuvre(0.001);
  EXPECT_LT(std::hypot(p_default.x_m - p4.x_m, p_default.y_m - p4.y_m), 1e-7);
}

TEST(Plant, StoppingToStandstillIsCleanAndNeverReverses) {
  KinematicPlant kin;
  DynamicPlant dyn;
  for (Plant* plant : std::vector<Plant*>{&kin, &dyn}) {
    // Given a car cornering at 10 m/s
    plant->reset(startAt(0, 0, 0, 10.0));
    hold(*plant, {10.0, 0.1}, 1.0);
    // When it is commanded to stop (once with a negative speed) while still steering
    TruePose last = plant->pose();
    for (int i = 0; i < 300; ++i) {
      ASSERT_TRUE(plant->step({i == 5 ? -3.0 : 0.0, 0.3}, 0.1));
      const TruePose p = plant->pose();
      for (double v : {p.x_m, p.y_m, p.yaw_rad, p.speed_mps, p.yaw_rate_rps, p.steer_rad,
                       p.lateral_accel_mps2, p.sideslip_rad})
        ASSERT_TRUE(std::isfinite(v)) << "step " << i;
      // Then speed decays monotonically to zero and the rear axle never moves backwards
      ASSERT_GE(p.speed_mps, 0.0);
      ASSERT_LE(p.speed_mps, last.speed_mps + 1e-12);
      const double fwd_m = (p.x_m - last.x_m) * std::cos(last.yaw_rad) + (p.y_m - last.y_m) * std::sin(last.yaw_rad);
      ASSERT_GE(fwd_m, -1e-9) << "step " << i;
      last = p;
    }
    EXPECT_LT(last.speed_mps, 1e-9);
    EXPECT_LT(std::fabs(last.yaw_rate_rps), 1e-9);
    // And a car at rest stays put whatever the steering does
    const TruePose rest = plant->pose();
    hold(*plant, {0.0, -0.4}, 5.0);
    EXPECT_NEAR(plant->pose().x_m, rest.x_m, 1e-9);
    EXPECT_NEAR(plant->pose().y_m, rest.y_m, 1e-9);
    EXPECT_NEAR(plant->pose().yaw_rad, rest.yaw_rad, 1e-9);
  }
}

TEST(DynamicPlant, StartsFromRestWithoutNaN) {
  DynamicPlant dyn;
  dyn.reset(startAt(5, 5, -1.0, 0.0));
  hold(dyn, {0.0, 0.2}, 1.0);
  EXPECT_DOUBLE_EQ(dyn.pose().x_m, 5.0);
  EXPECT_DOUBLE_EQ(dyn.pose().sideslip_rad, 0.0);
  hold(dyn, {8.0, 0.05}, 5.0);  // accelerate through the blend band
  const TruePose p = dyn.pose();
  EXPECT_TRUE(std::isfinite(p.x_m) && std::isfinite(p.sideslip_rad) && std::isfinite(p.lateral_accel_mps2));
  EXPECT_GT(p.speed_mps, 7.0);
}

}  // namespace
}  // namespace lmpc::sim
