// Simulated vehicles for the SIL harness (docs/plant.md): the controller's own kinematic
// bicycle and a dynamic bicycle with Pacejka lateral tires, both reporting the pose of a point on
// the body axis (PlantOptions::reference_point_m: the rear-axle centre, the point of the
// controller's model, paper eqs. 2-3, or the CG, the paper's point Q).
#pragma once

#include <array>

namespace lmpc::sim {

constexpr double kGravity_mps2 = 9.80665;
constexpr double kDegToRad = 3.14159265358979323846 / 180.0;

// SCENARIOS.md "Vehicle": C-class passenger car.
struct VehicleParams {
  double lf_m = 1.015;                          // CG to front axle
  double lr_m = 1.585;                          // CG to rear axle
  double mass_kg = 1270.0;
  double yaw_inertia_kgm2 = 1537.0;
  double cornering_stiffness_front_npr = 80e3;  // N/rad, whole axle
  double cornering_stiffness_rear_npr = 80e3;   // N/rad, whole axle
  double mu = 0.9;                              // road friction coefficient
  double pacejka_c = 1.3;                       // magic-formula shape factor
  double pacejka_e = 0.0;                       // magic-formula curvature factor
  double steer_lag_s = 0.05;                    // steering actuator first-order time constant
  double speed_lag_s = 0.5;                     // speed loop first-order time constant
  double drive_limit_mps2 = 3.0;                // the powertrain's acceleration limit
  double brake_limit_mps2 = 6.0;                // the brakes' deceleration limit (the speed loop's)
  double steer_limit_rad = 25.0 * kDegToRad;    // physical road-wheel stop

  double wheelbase_m() const { return lf_m + lr_m; }
  double frontLoad_n() const { return mass_kg * kGravity_mps2 * lr_m / wheelbase_m(); }
  double rearLoad_n() const { return mass_kg * kGravity_mps2 * lf_m / wheelbase_m(); }
};

struct PlantOptions {
  double internal_step_s = 1e-3;  // fixed RK4 step; each step() is split into equal sub-steps
  bool actuator_lags = true;      // false: actuators follow the (clamped) command instantly
  double blend_low_mps = 1.0;     // at or below: pure kinematic model (tire slip is singular at 0)
  double blend_high_mps = 2.0;    // at or above: pure dynamic model
  // The reported pose's point, this far ahead of the rear axle along the body axis (m): where
  // the GNSS antenna sits and whose lateral error is measured. 0: the rear-axle centre.
  double reference_point_m = 0.0;
  // Steering misalignment: the road wheels point this much off the angle the steering actuator
  // holds and the angle sensor reads (actual = sensor + offset). The actuator and its physical
  // stop act on the sensor's angle. 0: aligned.
  double steer_offset_rad = 0.0;
};

// Setpoint held by the actuators over one control period.
struct Command {
  double speed_mps = 0.0;
  double steer_rad = 0.0;  // road-wheel angle
};

// True vehicle state at the reference point (rear-axle centre), world frame.
struct TruePose {
  double x_m = 0.0;
  double y_m = 0.0;
  double yaw_rad = 0.0;             // wrapped to (-pi, pi]
  double speed_mps = 0.0;           // longitudinal body-frame speed at the rear axle
  double yaw_rate_rps = 0.0;
  double steer_rad = 0.0;           // actual road-wheel angle
  double steer_sensor_rad = 0.0;    // what the angle sensor reads: actual - PlantOptions::steer_offset_rad
  double lateral_accel_mps2 = 0.0;  // body-frame lateral acceleration at the CG
  double sideslip_rad = 0.0;        // body sideslip at the CG, atan2(vy, vx)
};

// Simplified magic formula F = D sin(C atan(B a - E (B a - atan(B a)))), B C D = cornering stiffness.
struct PacejkaTire {
  double b_per_rad = 0.0;
  double c = 0.0;
  double d_n = 0.0;  // peak force, mu * Fz
  double e = 0.0;

  static PacejkaTire fromStiffness(double cornering_stiffness_npr, double mu, double fz_n, double c,
                                   double e);
  double lateralForce_n(double slip_rad) const;
};

// One small interface over both plants. step() and reset() are non-virtual so the command
// checks and the sub-stepping are written once.
class Plant {
 public:
  virtual ~Plant() = default;

  // Places the reference point (PlantOptions::reference_point_m) at start (x, y, yaw) with speed,
  // steer, yaw rate and CG sideslip from start (all may be zero); start.steer_rad is the actual
  // road-wheel angle, so the actuators then hold {start.speed_mps, start.steer_rad - steer offset}.
  void reset(const TruePose& start);

  // Holds cmd over duration_s. A non-finite command is rejected (the actuators keep the last
  // valid one, time still advances) and false is returned; a non-positive or non-finite duration
  // advances nothing and returns false. Steering is clamped at the physical stop, speed at 0
  // (no reverse gear); the clamp is not reported, the runner counts violations on the command.
  bool step(const Command& cmd, double duration_s);

  // The true state at the reference point (PlantOptions::reference_point_m).
  TruePose pose() const;
  // The same at the rear-axle centre.
  virtual TruePose rearAxlePose() const = 0;

  double time_s() const { return time_s_; }
  const Command& actuatorSetpoint() const { return setpoint_; }  // after clamping
  const VehicleParams& params() const { return params_; }
  const PlantOptions& options() const { return options_; }

 protected:
  Plant(const VehicleParams& params, const PlantOptions& options);

  VehicleParams params_;
  PlantOptions options_;
  Command setpoint_;

 private:
  virtual void doReset(const TruePose& start) = 0;
  virtual void advance(double h_s) = 0;  // one RK4 step of h_s with setpoint_ held

  Command clampToActuators(const Command& cmd) const;

  double time_s_ = 0.0;
};

// Kinematic bicycle at the rear axle (eqs. 2-3), states [x, y, yaw, v, delta].
class KinematicPlant final : public Plant {
 public:
  explicit KinematicPlant(const VehicleParams& params = {}, const PlantOptions& options = {});
  TruePose rearAxlePose() const override;

  using StateVec = std::array<double, 5>;

 private:
  void doReset(const TruePose& start) override;
  void advance(double h_s) override;
  StateVec derivative(const StateVec& s) const;

  StateVec s_{};
};

// Dynamic bicycle, states [X_cg, Y_cg, psi, vx, vy, r, delta]; speed loop acts on vx.
class DynamicPlant final : public Plant {
 public:
  explicit DynamicPlant(const VehicleParams& params = {}, const PlantOptions& options = {});
  TruePose rearAxlePose() const override;

  // Lateral axle forces (N) at the current state, for diagnostics and tests.
  double frontForce_n() const;
  double rearForce_n() const;
  const PacejkaTire& frontTire() const { return front_; }
  const PacejkaTire& rearTire() const { return rear_; }

  using StateVec = std::array<double, 7>;

 private:
  void doReset(const TruePose& start) override;
  void advance(double h_s) override;
  StateVec derivative(const StateVec& s) const;
  double dynamicWeight(double vx_mps) const;

  PacejkaTire front_;
  PacejkaTire rear_;
  StateVec s_{};
};

}  // namespace lmpc::sim
