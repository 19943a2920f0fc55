// Online correction of the kinematic model from odometry and trusted GNSS fixes. The controller
// knows only the wheelbase; a real car's rear axle slips sideways in proportion to lateral
// acceleration, so its course is not its heading. One scalar, identified by exponentially
// weighted least squares, brings the kinematic model close to the car:
//   sideslip:  beta_rear = -k_beta * v r   ->  course = heading + beta_rear
// Understeer was identified the same way and made the loop oscillate (the steering lag then
// dominates): docs/deviations.md has the measurement.
#pragma once

#include "control/bicycle.hpp"

namespace lmpc {

struct AdaptationParams {
  bool enabled = true;
  Scalar forgetting_time_s = 20;      // memory of the least-squares sums
  Scalar min_speed_mps = 3;           // below, slip angles are not observable in a GNSS step
  Scalar min_lat_accel_mps2 = static_cast<Scalar>(0.3);  // below, both ratios are noise
  // Bounds of plausible passenger cars: they keep a bad excitation from making the model absurd.
  Scalar slip_gain_max_s2pm = static_cast<Scalar>(0.02);    // k_beta: 5.7 deg at 5 m/s^2
  Scalar prior_weight = 5;            // pseudo-samples at 1 m/s^2 pulling the gain to 0 until excited
};

// What the MPC and the estimator use this step.
struct ModelCorrection {
  Scalar slip_gain_s2pm = 0;  // k_beta
  // Rear-axle sideslip of a car driving curvature kappa at speed v.
  Scalar slipAt(Scalar v_mps, Scalar kappa_1pm) const { return -slip_gain_s2pm * v_mps * v_mps * kappa_1pm; }
};

class ModelAdaptation {
 public:
  explicit ModelAdaptation(const AdaptationParams& p = AdaptationParams{}) : p_(p) {}

  void reset() { *this = ModelAdaptation(p_); }
  const ModelCorrection& correction() const { return c_; }

  // One period: fix and previous fix must both be trusted (accepted by the supervisor);
  // odometry speed and yaw rate are of the same period.
  void update(const State& fix, bool fix_trusted, Scalar speed_mps, Scalar yaw_rate_rps, Scalar period_s) {
    if (!p_.enabled) return;
    const bool finite = allFinite(fix.data(), kNx) && std::isfinite(speed_mps) && std::isfinite(yaw_rate_rps) &&
                        std::isfinite(period_s) && period_s > 0;
    if (!finite) {
      have_prev_ = false;
      return;
    }
    const Scalar lambda = std::exp(-period_s / p_.forgetting_time_s);
    const Scalar a_y = speed_mps * yaw_rate_rps;
    const bool excited = speed_mps > p_.min_speed_mps && std::abs(a_y) > p_.min_lat_accel_mps2;
    if (excited && fix_trusted && have_prev_) {
      const Scalar dx = fix(kX) - prev_(kX), dy = fix(kY) - prev_(kY);
      if (std::hypot(dx, dy) > static_cast<Scalar>(0.5) * speed_mps * period_s) {
        const Scalar course = std::atan2(dy, dx);
        const Scalar heading_mid = prev_(kPhi) + wrapAngle(fix(kPhi) - prev_(kPhi)) / 2;
        const Scalar beta = wrapAngle(course - heading_mid);
        sxx_b_ = lambda * sxx_b_ + a_y * a_y;
        sxy_b_ = lambda * sxy_b_ - a_y * beta;
      }
    }
    const Scalar kb = sxy_b_ / (sxx_b_ + p_.prior_weight);
    c_.slip_gain_s2pm = clamp(kb, 0, p_.slip_gain_max_s2pm);
    prev_ = fix;
    have_prev_ = fix_trusted;
  }

 private:
  AdaptationParams p_;
  ModelCorrection c_;
  Scalar sxx_b_ = 0, sxy_b_ = 0;  // weighted sums of a_y^2 and -a_y beta
  State prev_ = State::Zero();
  bool have_prev_ = false;
};

}  // namespace lmpc
