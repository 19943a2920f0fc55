// Online correction of the kinematic model from odometry and trusted GNSS fixes. The controller
// knows only the wheelbase; a real car's rear axle slips sideways in proportion to lateral
// acceleration, and it understeers. Two scalars, identified by exponentially weighted least
// squares, bring the kinematic model closer to the car:
//   sideslip:    beta_rear    = -k_beta * v r   ->  course = heading + beta_rear
//   understeer:  v tan(delta) = r (L + K v^2)   ->  wheelbase_eff = L + K v^2 (optional)
// docs/deviations.md has the measured effect of each.
#pragma once

#include "control/bicycle.hpp"

namespace lmpc {

struct AdaptationParams {
  bool enabled = true;
  Scalar forgetting_time_s = 20;      // memory of the least-squares sums
  Scalar min_speed_mps = 3;           // below, slip angles are not observable in a GNSS step
  Scalar min_lat_accel_mps2 = static_cast<Scalar>(0.3);  // below, both ratios are noise
  // Bounds of plausible passenger cars: they keep a bad excitation from making the model absurd.
  // Identify K of wheelbase_eff = L + K v^2. Off: it helps the 50 km/h lane change and costs
  // accuracy at 30-40 km/h (docs/deviations.md).
  bool understeer = false;
  Scalar understeer_max_s2pm = static_cast<Scalar>(0.01);  // K: 0.01 s^2/m = +2 m at 14 m/s
  Scalar slip_gain_max_s2pm = static_cast<Scalar>(0.02);    // k_beta: 5.7 deg at 5 m/s^2
  Scalar prior_weight = 5;            // pseudo-samples at 1 m/s^2 pulling the gain to 0 until excited
};

// What the MPC and the estimator use this step.
struct ModelCorrection {
  Scalar slip_gain_s2pm = 0;   // k_beta
  Scalar understeer_s2pm = 0;  // K
  Scalar wheelbaseAt(Scalar wheelbase_m, Scalar v_mps) const { return wheelbase_m + understeer_s2pm * v_mps * v_mps; }
  // Rear-axle sideslip of a car driving curvature kappa at speed v.
  Scalar slipAt(Scalar v_mps, Scalar kappa_1pm) const { return -slip_gain_s2pm * v_mps * v_mps * kappa_1pm; }
};

class ModelAdaptation {
 public:
  explicit ModelAdaptation(Scalar wheelbase_m, const AdaptationParams& p = AdaptationParams{})
      : l_(wheelbase_m), p_(p) {}

  void reset() { *this = ModelAdaptation(l_, p_); }
  const ModelCorrection& correction() const { return c_; }

  // One period: fix and previous fix must both be trusted (accepted by the supervisor);
  // odometry speed, yaw rate and road-wheel angle are of the same period.
  void update(const State& fix, bool fix_trusted, Scalar speed_mps, Scalar yaw_rate_rps, Scalar steer_rad,
              Scalar period_s) {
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
    if (excited && p_.understeer && std::isfinite(steer_rad)) {
      // K: regress y = v tan(delta) - r L on x = r v^2.
      const Scalar x = yaw_rate_rps * speed_mps * speed_mps;
      const Scalar y = speed_mps * std::tan(steer_rad) - yaw_rate_rps * l_;
      sxx_k_ = lambda * sxx_k_ + x * x;
      sxy_k_ = lambda * sxy_k_ + x * y;
    }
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
    // The priors act like prior_weight samples at 1 m/s^2 saying "no correction".
    const Scalar k = sxy_k_ / (sxx_k_ + p_.prior_weight * l_ * l_);
    c_.understeer_s2pm = clamp(k, 0, p_.understeer_max_s2pm);
    const Scalar kb = sxy_b_ / (sxx_b_ + p_.prior_weight);
    c_.slip_gain_s2pm = clamp(kb, 0, p_.slip_gain_max_s2pm);
    prev_ = fix;
    have_prev_ = fix_trusted;
  }

 private:
  Scalar l_;
  AdaptationParams p_;
  ModelCorrection c_;
  Scalar sxx_b_ = 0, sxy_b_ = 0;  // weighted sums of a_y^2 and -a_y beta
  Scalar sxx_k_ = 0, sxy_k_ = 0;  // the same for the understeer regression
  State prev_ = State::Zero();
  bool have_prev_ = false;
};

}  // namespace lmpc
