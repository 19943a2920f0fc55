// Kinematic bicycle model of the paper (eqs. 2-3), its Jacobians (eqs. 6-7),
// forward-Euler discretization (eq. 9) and an RK4 integrator.
#pragma once

#include <Eigen/Core>

#include "control/scalar.hpp"

namespace lmpc {

constexpr int kNx = 3;  // chi = [x_m, y_m, phi_rad], rear-axle reference point
constexpr int kNu = 2;  // u = [v_mps, delta_rad]

using State = Eigen::Matrix<Scalar, kNx, 1>;
using Input = Eigen::Matrix<Scalar, kNu, 1>;
using MatA = Eigen::Matrix<Scalar, kNx, kNx>;
using MatB = Eigen::Matrix<Scalar, kNx, kNu>;

enum StateIndex : int { kX = 0, kY = 1, kPhi = 2 };
enum InputIndex : int { kV = 0, kDelta = 1 };

struct KinematicBicycle {
  Scalar wheelbase_m;
  // Course minus heading of the reference point (rear-axle sideslip). The paper's model has
  // beta = 0 (eq. 3); the adapted model of the product feeds an estimate here.
  Scalar slip_rad = 0;

  // eq. 3: chi_dot = [v cos(phi + beta), v sin(phi + beta), v tan(delta) / l]
  State f(const State& chi, const Input& u) const {
    State d;
    d(kX) = u(kV) * std::cos(chi(kPhi) + slip_rad);
    d(kY) = u(kV) * std::sin(chi(kPhi) + slip_rad);
    d(kPhi) = u(kV) * std::tan(u(kDelta)) / wheelbase_m;
    return d;
  }

  // eq. 13: yaw rate w = v tan(delta) / l
  Scalar yawRate(const Input& u) const { return u(kV) * std::tan(u(kDelta)) / wheelbase_m; }

  // eq. 6
  MatA jacobianState(const State& chi_r, const Input& u_r) const {
    MatA a = MatA::Zero();
    a(kX, kPhi) = -u_r(kV) * std::sin(chi_r(kPhi) + slip_rad);
    a(kY, kPhi) = u_r(kV) * std::cos(chi_r(kPhi) + slip_rad);
    return a;
  }

  // eq. 7
  MatB jacobianInput(const State& chi_r, const Input& u_r) const {
    MatB b = MatB::Zero();
    const Scalar c = std::cos(u_r(kDelta));
    b(kX, kV) = std::cos(chi_r(kPhi) + slip_rad);
    b(kY, kV) = std::sin(chi_r(kPhi) + slip_rad);
    b(kPhi, kV) = std::tan(u_r(kDelta)) / wheelbase_m;
    b(kPhi, kDelta) = u_r(kV) / (wheelbase_m * c * c);
    return b;
  }

  // eq. 9: A_k = I + T A_t, B_k = T B_t
  void discretize(const State& chi_r, const Input& u_r, Scalar period_s, MatA& a_k, MatB& b_k) const {
    a_k = MatA::Identity() + period_s * jacobianState(chi_r, u_r);
    b_k = period_s * jacobianInput(chi_r, u_r);
  }

  // eqs. 3, 6, 7 and 9 at one point, sharing the trigonometry (the condensing loop's hot path).
  // heading_advance: the positions move along the heading reached after this fraction of the
  // period's heading increment (0: eq. 9's start of the period; 0.5: its midpoint).
  void linearize(const State& chi_r, const Input& u_r, Scalar period_s, MatA& a_k, MatB& b_k,
                 State& chi_dot, Scalar heading_advance = 0) const {
    const Scalar cd = std::cos(u_r(kDelta)), td = std::tan(u_r(kDelta));
    const Scalar v = u_r(kV);
    const Scalar th = chi_r(kPhi) + slip_rad + heading_advance * period_s * (v * td / wheelbase_m);
    const Scalar c = std::cos(th), s = std::sin(th);
    chi_dot << v * c, v * s, v * td / wheelbase_m;
    a_k.setIdentity();
    a_k(kX, kPhi) = -period_s * v * s;
    a_k(kY, kPhi) = period_s * v * c;
    b_k.setZero();
    b_k(kX, kV) = period_s * c;
    b_k(kY, kV) = period_s * s;
    b_k(kPhi, kV) = period_s * td / wheelbase_m;
    b_k(kPhi, kDelta) = period_s * v / (wheelbase_m * cd * cd);
  }

  // Classic RK4 step of the nonlinear model with the input held over the step.
  State rk4Step(const State& chi, const Input& u, Scalar dt_s) const {
    const State k1 = f(chi, u);
    const State k2 = f(chi + (dt_s / 2) * k1, u);
    const State k3 = f(chi + (dt_s / 2) * k2, u);
    const State k4 = f(chi + dt_s * k3, u);
    State next = chi + (dt_s / 6) * (k1 + 2 * k2 + 2 * k3 + k4);
    next(kPhi) = wrapAngle(next(kPhi));
    return next;
  }
};

// The vehicle's reference point (the GNSS antenna, and the point kept on the path) lies
// point_m ahead of the rear axle along the body axis; the model's state is the rear axle.
// point_m = 0: the two coincide (the paper's model point). Non-finite poses stay non-finite.
inline State rearAxleFromPoint(const State& p, Scalar point_m) {
  if (point_m == 0) return p;
  return State(p(kX) - point_m * std::cos(p(kPhi)), p(kY) - point_m * std::sin(p(kPhi)), p(kPhi));
}
inline State pointFromRearAxle(const State& r, Scalar point_m) {
  if (point_m == 0) return r;
  return State(r(kX) + point_m * std::cos(r(kPhi)), r(kY) + point_m * std::sin(r(kPhi)), r(kPhi));
}

}  // namespace lmpc
