// Single-period pose prediction for the drift supervisor (paper Section 3.1.3, eqs. 22-23):
// RK4 over one control period of the nonlinear kinematic model (default), of the paper's
// linearized form about a reference point, or of the odometry-driven model.
#pragma once

#include "control/bicycle.hpp"
#include "control/scalar.hpp"

namespace lmpc {

// Odometry for the last control period, as decoded from the vehicle bus.
struct Odometry {
  Scalar wheel_speed_mps = 0;  // ground speed of the rear-axle reference point
  Scalar yaw_rate_rps = 0;     // body yaw rate, counter-clockwise positive
  bool valid = false;          // false: frame missing, stale or failed its E2E check
  // The channel is a model's value standing in for an implausible sensor (OdometryMonitor):
  // the supervisor allows the command model's errors for it and runs no slow-drift test on it.
  bool speed_modelled = false;
  bool yaw_rate_modelled = false;
  // false: the sample is the last one held over a period without a new frame (the loop's input
  // stage); the odometry monitor does not compare a fix interval that contains one.
  bool fresh = true;
};

// True when the odometry may be used: flagged valid and both values finite.
inline bool odometryUsable(const Odometry& odo) {
  return odo.valid && std::isfinite(odo.wheel_speed_mps) && std::isfinite(odo.yaw_rate_rps);
}

// Reference point (chi_r, u_r) of the linearized model, eq. 4.
struct LinearizationPoint {
  State chi_r = State::Zero();
  Input u_r = Input::Zero();
};

class LocationEstimator {
 public:
  explicit LocationEstimator(const KinematicBicycle& model) : model_(model) {}

  const KinematicBicycle& model() const { return model_; }

  // eq. 3 integrated by RK4 with the applied input held over the period.
  State predictNonlinear(const State& chi, const Input& u, Scalar period_s) const {
    return model_.rk4Step(chi, u, period_s);
  }

  // eq. 22: chi_dot = A chi_tilde + B u_tilde + chi_dot_r, A and B from eqs. 6-7 at the reference.
  State linearizedDerivative(const State& chi, const Input& u, const LinearizationPoint& ref) const {
    State chi_tilde = chi - ref.chi_r;
    chi_tilde(kPhi) = wrapAngle(chi_tilde(kPhi));
    const Input u_tilde = u - ref.u_r;
    return model_.jacobianState(ref.chi_r, ref.u_r) * chi_tilde +
           model_.jacobianInput(ref.chi_r, ref.u_r) * u_tilde + model_.f(ref.chi_r, ref.u_r);
  }

  // eq. 23: RK4 of the linearized model over one period.
  State predictLinearized(const State& chi, const Input& u, const LinearizationPoint& ref,
                          Scalar period_s) const {
    const Scalar h = period_s;
    const State k1 = linearizedDerivative(chi, u, ref);
    const State k2 = linearizedDerivative(chi + (h / 2) * k1, u, ref);
    const State k3 = linearizedDerivative(chi + (h / 2) * k2, u, ref);
    const State k4 = linearizedDerivative(chi + h * k3, u, ref);
    State next = chi + (h / 6) * (k1 + 2 * k2 + 2 * k3 + k4);
    next(kPhi) = wrapAngle(next(kPhi));
    return next;
  }

  // Odometry model: chi_dot = [v_w cos(phi), v_w sin(phi), r]; measured speed and yaw rate
  // replace the commanded ones, so actuator lag and understeer do not enter the prediction.
  State predictOdometry(const State& chi, const Odometry& odo, Scalar period_s) const {
    const Scalar h = period_s;
    const Scalar v = odo.wheel_speed_mps;
    const Scalar r = odo.yaw_rate_rps;
    auto deriv = [v, r](Scalar phi) {
      State d;
      d << v * std::cos(phi), v * std::sin(phi), r;
      return d;
    };
    const State k1 = deriv(chi(kPhi));
    const State k2 = deriv(chi(kPhi) + (h / 2) * k1(kPhi));
    const State k3 = deriv(chi(kPhi) + (h / 2) * k2(kPhi));
    const State k4 = deriv(chi(kPhi) + h * k3(kPhi));
    State next = chi + (h / 6) * (k1 + 2 * k2 + 2 * k3 + k4);
    next(kPhi) = wrapAngle(next(kPhi));
    return next;
  }

  // Odometry model with the samples at both ends of the period and the rear-axle sideslip:
  // chi_dot = [v cos(phi + beta), v sin(phi + beta)] / cos(beta), r] (v is the wheel speed, the
  // longitudinal part of the rear-axle velocity), v, r and beta varying linearly from the
  // start sample (odo0, beta0_rad) to the end sample (odo1, beta1_rad). Odometry frames are
  // instantaneous samples: holding the end sample over the period puts half the yaw-rate
  // change times T into the heading (0.02 rad at 0.4 rad/s per step, T = 0.1 s).
  State predictOdometry(const State& chi, const Odometry& odo0, const Odometry& odo1, Scalar beta0_rad,
                        Scalar beta1_rad, Scalar period_s) const {
    const Scalar h = period_s;
    const Scalar v0 = odo0.wheel_speed_mps, dv = odo1.wheel_speed_mps - odo0.wheel_speed_mps;
    const Scalar r0 = odo0.yaw_rate_rps, dr = odo1.yaw_rate_rps - odo0.yaw_rate_rps;
    const Scalar db = beta1_rad - beta0_rad;
    auto deriv = [&](Scalar frac, Scalar phi) {  // frac: fraction of the period elapsed
      const Scalar b = beta0_rad + frac * db;
      const Scalar v = (v0 + frac * dv) / std::cos(b), course = phi + b;
      State d;
      d << v * std::cos(course), v * std::sin(course), r0 + frac * dr;
      return d;
    };
    const Scalar half = static_cast<Scalar>(0.5);
    const State k1 = deriv(0, chi(kPhi));
    const State k2 = deriv(half, chi(kPhi) + (h / 2) * k1(kPhi));
    const State k3 = deriv(half, chi(kPhi) + (h / 2) * k2(kPhi));
    const State k4 = deriv(1, chi(kPhi) + h * k3(kPhi));
    State next = chi + (h / 6) * (k1 + 2 * k2 + 2 * k3 + k4);
    next(kPhi) = wrapAngle(next(kPhi));
    return next;
  }

  // Default prediction: odometry-aided when usable, otherwise the nonlinear model with the
  // commanded input.
  State predict(const State& chi, const Input& u, const Odometry& odo, Scalar period_s) const {
    return odometryUsable(odo) ? predictOdometry(chi, odo, period_s)
                               : predictNonlinear(chi, u, period_s);
  }

  // Speed and yaw rate the prediction assumes (odometry when usable, else commanded, eq. 13).
  Scalar speedUsed(const Input& u, const Odometry& odo) const {
    return odometryUsable(odo) ? odo.wheel_speed_mps : u(kV);
  }
  Scalar yawRateUsed(const Input& u, const Odometry& odo) const {
    return odometryUsable(odo) ? odo.yaw_rate_rps : model_.yawRate(u);
  }

 private:
  KinematicBicycle model_;
};

}  // namespace lmpc
