// Compile-time dimensions and run-time tunables of the LTV-MPC (paper Table 2, Section 4).
#pragma once

#include "control/bicycle.hpp"

namespace lmpc {

// Np, Nc and the sample time are compile-time: a wrong size is a compile error, and every
// matrix of the controller is fixed-size.
template <int Np_, int Nc_, int PeriodUs_>
struct MpcDims {
  static_assert(Nc_ >= 1 && Nc_ <= Np_, "need 1 <= Nc <= Np");
  static_assert(PeriodUs_ > 0, "period must be positive");
  static constexpr int Np = Np_;
  static constexpr int Nc = Nc_;
  static constexpr int kPeriodUs = PeriodUs_;
  static constexpr Scalar kPeriod_s = static_cast<Scalar>(PeriodUs_) / static_cast<Scalar>(1e6);
  static constexpr int kVars = kNu * Nc;  // Delta U (eq. 32)
  static constexpr int kRows = kNu * Nc;  // U_min <= A Delta U + U_k <= U_max (eq. 40)
};

using PaperDims = MpcDims<30, 15, 100000>;  // T = 0.1 s, Np = 30, Nc = 15
using FastDims = MpcDims<30, 15, 20000>;    // T = 0.02 s, same horizon lengths

enum class Linearization : std::uint8_t {
  AlongHorizon = 0,  // true LTV: A_i, B_i at every reference point of the horizon (default)
  SinglePoint = 1,   // the paper's form: A_k, B_k of the current reference point for all steps
};

enum class Discretization : std::uint8_t {
  Euler = 0,     // eq. 9: positions advance along the heading at the start of the period (paper)
  Midpoint = 1,  // positions advance along the period's mean heading (exact on an arc)
};

struct MpcConfig {
  Scalar wheelbase_m = static_cast<Scalar>(2.6);
  // Weights (Table 2): Q on [x, y, phi] errors, R on [dv, d(delta)] increments.
  Scalar q_x = 10, q_y = 10, q_phi = 10;
  Scalar r_dv = 1, r_ddelta = 1;
  // Absolute input bounds (eq. 36).
  Scalar steer_max_rad = degToRad(25);
  Scalar speed_min_mps = 0;
  Scalar speed_max_mps = 30;
  // Increment bounds as rates, so that T = 0.02 s keeps the paper's physical limits:
  // 0.05 m/s and 6.47 deg per 0.1 s step.
  Scalar accel_max_mps2 = static_cast<Scalar>(0.5);
  Scalar decel_max_mps2 = static_cast<Scalar>(0.5);  // the lower speed increment bound, as a rate
  Scalar steer_rate_max_rps = degToRad(static_cast<Scalar>(64.7));
  Linearization linearization = Linearization::AlongHorizon;
  Discretization discretization = Discretization::Euler;
  // The pose is predicted this far ahead with the previous input before the MPC sees it, to
  // cover actuator and vehicle lag (0: the paper's controller).
  Scalar delay_compensation_s = 0;
  // Predict through the steering actuator's first-order lag (time constant identified online,
  // ModelCorrection::steer_lag_s) from the measured road-wheel angle. false: the paper's model,
  // in which the commanded angle acts at once.
  bool model_steer_lag = false;
  // Predict the yaw rate as a first-order lag behind v tan(delta) / wheelbase_eff (time constant
  // identified online, ModelCorrection::yaw_lag_s) from the odometry yaw rate. false: the yaw
  // rate follows the angle at once (the kinematic model).
  bool model_yaw_lag = false;
  // Predict the car's speed as a first-order lag behind the speed command (time constant
  // identified online, ModelCorrection::speed_lag_s) from the odometry speed; the reference
  // drives that speed and its command leads the route's profile by the lag. false: the car drives
  // the commanded speed at once (the paper's model, in which the speed is an input).
  bool model_speed_lag = false;
  // Distance of the vehicle's reference point ahead of the rear axle (m, >= 0): the point whose
  // pose GNSS reports (antenna lever arm, installation data) and that is kept on the path. The
  // model's state is the rear axle; the measurement is moved there, and each reference sample
  // of the path is moved to the rear-axle pose that puts the reference point on the path
  // (docs/deviations.md, "Reference point"). 0: the measured point is the model's point, as in
  // the paper (its point Q with beta = 0, eq. 2).
  Scalar reference_point_m = 0;
  // Solve the QP in absolute inputs, scaled (control/qp_input_form.hpp): the same problem as the
  // increment form of eqs. 36-40, conditioned for single precision (cond 2e7 -> 1e5 on the
  // closed-loop dumps); in double the solutions agree with the increment form's to rounding.
  // false: the increment form as condensed (problem() then shows it as eqs. 36-40 state it).
  bool qp_absolute_inputs = true;
  // Half-width of the nearest-point search around the previous segment: 60 segments are 30 m of
  // a conditioned route (0.5 m samples), ten periods at 30 m/s; the hint moves every step, and a
  // new route or a reset searches the whole route. (200 before: every suite's figures are the
  // same with 60, bit for bit; the search was 18.6k of the step's instructions at 200.)
  int search_window_segments = 60;
};

// The product's settings: the paper's weights; positions along the period's mean heading; the
// steering actuator and the yaw response as first-order lags identified online (with a lag of
// 0 the model is the kinematic one); and the pose predicted 0.05 s ahead through those lags,
// for the vehicle lag a first-order yaw model misses. Without the delay compensation the paper's
// kinematic MPC oscillates on a car with tire and steering dynamics at 40-50 km/h.
// docs/deviations.md has the sweeps and the effect of each part.
inline MpcConfig productMpcConfig() {
  MpcConfig c;
  c.delay_compensation_s = static_cast<Scalar>(0.05);
  c.model_steer_lag = true;
  c.model_yaw_lag = true;
  c.model_speed_lag = true;
  c.discretization = Discretization::Midpoint;
  // Braking as the safety table allows (app::SafetyLimits::decel_max_mps2), above any route's
  // comfortable profile: a car that lags its speed command can still meet the profile, and stop
  // at a route's end, instead of overrunning it (docs/routes.md).
  c.decel_max_mps2 = 2;
  return c;
}

}  // namespace lmpc
