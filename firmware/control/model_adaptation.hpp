// Online correction of the kinematic model from odometry and trusted GNSS fixes. The controller
// knows only the wheelbase; a real car's rear axle slips sideways in proportion to lateral
// acceleration, and it understeers. Two scalars, identified by exponentially weighted least
// squares, bring the kinematic model closer to the car:
//   sideslip:    beta_rear    = -k_beta * v r   ->  course = heading + beta_rear
//   understeer:  v tan(delta) = r (L + K v^2)   ->  wheelbase_eff = L + K v^2
// and, jointly with K, a constant offset o of the road wheels against the angle sensor (actual
// angle = measured + o; the actuator steers the measured angle to the command):
//   v tan(delta_s + o) = r (L + K v^2),  linearized in o:
//   v tan(delta_s) - r L = K (r v^2) + o (-v / cos^2(delta_s))
// and the steering actuator's first-order lag tau from the commanded against the measured
// road-wheel angle:
//   delta(k+1) - u(k) = a (delta(k) - u(k)),  a = exp(-T / tau)
// and the car's yaw response as a first-order lag behind its steady-state yaw rate
// r_ss = v tan(delta) / wheelbase_eff, from the odometry yaw rate and the measured angle:
//   r(k+1) - r_ss(k) = b (r(k) - r_ss(k)),  b = exp(-T / tau_r)
// and the speed loop's first-order lag from the commanded against the odometry speed:
//   v(k+1) - u(k) = a_v (v(k) - u(k)),  a_v = exp(-T / tau_v)
// docs/deviations.md has the measured effect of each.
#pragma once

#include <limits>

#include "control/bicycle.hpp"

namespace lmpc {

struct AdaptationParams {
  bool enabled = true;
  Scalar forgetting_time_s = 20;      // memory of the least-squares sums
  Scalar min_speed_mps = 3;           // below, slip angles are not observable in a GNSS step
  Scalar min_lat_accel_mps2 = static_cast<Scalar>(0.3);  // below, both ratios are noise
  // Bounds of plausible passenger cars: they keep a bad excitation from making the model absurd.
  // Identify K of wheelbase_eff = L + K v^2 (needs the measured road-wheel angle). It pays off
  // with the midpoint discretization and the lag states of the product MPC; with the Euler model
  // it made the tracking worse (docs/deviations.md).
  bool understeer = true;
  Scalar understeer_max_s2pm = static_cast<Scalar>(0.01);  // K: 0.01 s^2/m = +2 m at 14 m/s
  Scalar slip_gain_max_s2pm = static_cast<Scalar>(0.02);    // k_beta: 5.7 deg at 5 m/s^2
  Scalar prior_weight = 5;            // pseudo-samples at 1 m/s^2 pulling the gain to 0 until excited
  // Steering offset o (docs/deviations.md, "Steering offset"): identified with K by one two-parameter
  // least squares. Its samples need no lateral excitation (on a straight r = 0 against the
  // measured angle gives o alone), only speed, a lateral acceleration inside the range where
  // the linear understeer model holds, and a plausible measured angle.
  bool steer_offset = true;
  Scalar steer_offset_max_rad = static_cast<Scalar>(0.05);  // 2.9 deg: beyond, the car needs a workshop
  Scalar steer_offset_prior_weight = static_cast<Scalar>(0.1);  // pseudo-samples at 10 m/s saying "no offset"
  Scalar steer_offset_max_lat_accel_mps2 = 4;  // above, the tires leave the linear range K stands for
  Scalar steer_offset_max_steer_rad = static_cast<Scalar>(0.5);  // a measured angle beyond: not a sample
  Scalar steady_state_filter_s = static_cast<Scalar>(0.5);  // low-pass of the regression's signals (0: none)
  // A stored offset (identified in an earlier drive and kept by the integrator, lmpc-ecu
  // --steer-offset-rad): the regression starts from it with the weight of
  // steer_offset_stored_weight pseudo-samples at 10 m/s, which the forgetting time fades as new
  // samples come in (the stored value matters for the first seconds, then the car's own samples).
  // Without one (steer_offset_stored false) the regression starts from its prior alone.
  bool steer_offset_stored = false;
  Scalar steer_offset_stored_rad = 0;
  Scalar steer_offset_stored_weight = 20;
  // Identified: the regression holds at least this many pseudo-samples at 10 m/s (samples and
  // a stored value; the prior does not count). 10: one second of straight driving at 10 m/s and
  // 10 Hz, which moves the estimate 99 % of the way from the prior.
  Scalar steer_offset_identified_weight = 10;
  // Steering actuator lag: identified from the command and the measured road-wheel angle.
  bool steer_lag = true;
  Scalar steer_lag_max_s = static_cast<Scalar>(0.3);  // slower than any power steering in service
  Scalar steer_lag_min_error_rad = static_cast<Scalar>(0.001);  // below, the lag is not observable
  // Pseudo-samples at 0.01 rad of command-minus-angle saying "no lag" until the steering has moved.
  Scalar steer_lag_prior_weight = 1;
  // Yaw response lag: identified from the odometry yaw rate against the measured angle.
  bool yaw_lag = true;
  Scalar yaw_lag_max_s = static_cast<Scalar>(0.5);
  Scalar yaw_lag_min_error_rps = static_cast<Scalar>(0.01);  // 3 sigma of a MEMS yaw-rate sensor
  // Pseudo-samples at 0.01 rad/s of yaw rate minus its steady state saying "no lag".
  Scalar yaw_lag_prior_weight = 1;
  // Speed loop lag: identified from the speed command and the odometry speed. Samples closer to
  // the command than 3 sigma of the wheel speed (0.05 m/s) are noise, not lag, and are skipped.
  bool speed_lag = true;
  Scalar speed_lag_max_s = 2;
  Scalar speed_lag_min_error_mps = static_cast<Scalar>(0.15);
  Scalar speed_lag_prior_weight = 1;  // pseudo-samples at 0.01 m/s saying "no lag"
};

// What the MPC and the estimator use this step.
struct ModelCorrection {
  Scalar slip_gain_s2pm = 0;   // k_beta
  Scalar understeer_s2pm = 0;  // K
  Scalar steer_lag_s = 0;      // tau of the steering actuator (0: follows the command at once)
  Scalar yaw_lag_s = 0;        // tau_r of the yaw rate behind v tan(delta) / wheelbase_eff (0: at once)
  Scalar speed_lag_s = 0;      // tau_v of the car's speed behind the speed command (0: at once)
  Scalar steer_offset_rad = 0;  // o: actual road-wheel angle = measured angle + o
  bool steer_offset_at_bound = false;  // o sits at +-steer_offset_max_rad (a sensor or the car is wrong)
  bool steer_offset_identified = false;  // enough samples (or a stored value) behind o
  Scalar wheelbaseAt(Scalar wheelbase_m, Scalar v_mps) const { return wheelbase_m + understeer_s2pm * v_mps * v_mps; }
  // Rear-axle sideslip of a car driving curvature kappa at speed v.
  Scalar slipAt(Scalar v_mps, Scalar kappa_1pm) const { return -slip_gain_s2pm * v_mps * v_mps * kappa_1pm; }
};

// Samples the steady-state regression (K, o) could not use, and steps it spent at a bound.
struct AdaptationCounters {
  unsigned long steer_samples_rejected = 0;  // speed and yaw rate usable, the measured angle not (NaN, implausible)
  unsigned long steer_offset_bounded_steps = 0;  // steps with o clamped to +-steer_offset_max_rad
};

class ModelAdaptation {
 public:
  explicit ModelAdaptation(Scalar wheelbase_m, const AdaptationParams& p = AdaptationParams{})
      : l_(wheelbase_m), p_(p) {
    seedStoredOffset();
  }

  void reset() { *this = ModelAdaptation(l_, p_); }

  // A new engagement of the same car: everything starts afresh but the steering offset's
  // regression (its sums, the estimate and whether it is identified), which belongs to the car
  // and was fed while the driver drove (observe()) or in the previous engagement.
  void newEngagement() {
    ModelAdaptation fresh(l_, p_);
    fresh.s11_ = s11_;
    fresh.s12_ = s12_;
    fresh.s22_ = s22_;
    fresh.s1y_ = s1y_;
    fresh.s2y_ = s2y_;
    fresh.c_.steer_offset_rad = c_.steer_offset_rad;
    fresh.c_.steer_offset_at_bound = c_.steer_offset_at_bound;
    fresh.c_.steer_offset_identified = c_.steer_offset_identified;
    fresh.n_ = n_;
    *this = fresh;
  }

  // One odometry sample while the controller is not engaged (the driver steers): the steady-state
  // regression alone (understeer and steering offset need odometry only, no fix and no command).
  // period_s: the time since the previous sample; a gap longer than the low-pass's time constant
  // restarts the filter. Non-finite samples are skipped and restart it too.
  void observe(Scalar speed_mps, Scalar yaw_rate_rps, Scalar steer_meas_rad, Scalar period_s) {
    if (!p_.enabled) return;
    if (!std::isfinite(speed_mps) || !std::isfinite(yaw_rate_rps) || !std::isfinite(period_s) || period_s <= 0) {
      have_filtered_ = false;
      return;
    }
    if (period_s > p_.steady_state_filter_s) have_filtered_ = false;
    const Scalar lambda = std::exp(-period_s / p_.forgetting_time_s);
    const bool excited = speed_mps > p_.min_speed_mps && std::abs(speed_mps * yaw_rate_rps) > p_.min_lat_accel_mps2;
    updateSteadyState(speed_mps, yaw_rate_rps, steer_meas_rad, lambda, excited, period_s);
  }

  // The local frame moved by (dx_m, dy_m): the previous fix with it.
  void moveFrame(Scalar dx_m, Scalar dy_m) {
    prev_(kX) += dx_m;
    prev_(kY) += dy_m;
  }
  const ModelCorrection& correction() const { return c_; }
  const AdaptationCounters& counters() const { return n_; }

  // One period of the steering actuator: steer_meas_rad is the road-wheel angle measured now,
  // steer_cmd_rad the command held over the period that just ended. Least squares of
  // y = delta(k+1) - u(k) on x = delta(k) - u(k) gives a = exp(-T / tau); samples where the
  // angle already sits on the command carry no information and are skipped.
  void updateSteering(Scalar steer_meas_rad, Scalar steer_cmd_rad, Scalar period_s) {
    if (!p_.enabled || !p_.steer_lag) return;
    if (!std::isfinite(steer_meas_rad) || !std::isfinite(steer_cmd_rad) || !std::isfinite(period_s) ||
        period_s <= 0) {
      have_prev_steer_ = false;
      return;
    }
    if (have_prev_steer_) {
      const Scalar x = prev_steer_ - steer_cmd_rad, y = steer_meas_rad - steer_cmd_rad;
      if (std::abs(x) > p_.steer_lag_min_error_rad) addLagSample(sxx_a_, sxy_a_, x, y, period_s);
      c_.steer_lag_s = lagOf(sxx_a_, sxy_a_, p_.steer_lag_prior_weight, p_.steer_lag_max_s, period_s);
    }
    prev_steer_ = steer_meas_rad;
    have_prev_steer_ = true;
  }

  // One period of the speed loop: speed_meas_mps is the odometry speed now, speed_cmd_mps the
  // command held over the period that just ended. As updateSteering, but the wheel speed is noisy
  // (0.05 m/s against a lag of 0.2 m/s at 0.5 m/s^2) and least squares on a noisy regressor
  // underestimates the lag: the previous period's x, whose noise is independent of this one's,
  // is the instrument (a = sum z y / sum z x).
  void updateSpeedResponse(Scalar speed_meas_mps, Scalar speed_cmd_mps, Scalar period_s) {
    if (!p_.enabled || !p_.speed_lag) return;
    if (!std::isfinite(speed_meas_mps) || !std::isfinite(speed_cmd_mps) || !std::isfinite(period_s) ||
        period_s <= 0) {
      have_prev_speed_ = have_speed_instrument_ = false;
      return;
    }
    if (have_prev_speed_) {
      const Scalar x = prev_speed_ - speed_cmd_mps, y = speed_meas_mps - speed_cmd_mps;
      if (have_speed_instrument_ && std::abs(speed_instrument_) > p_.speed_lag_min_error_mps) {
        const Scalar lambda = std::exp(-period_s / p_.forgetting_time_s);
        szx_v_ = lambda * szx_v_ + speed_instrument_ * x;
        szy_v_ = lambda * szy_v_ + speed_instrument_ * y;
      }
      c_.speed_lag_s = lagOf(szx_v_, szy_v_, p_.speed_lag_prior_weight, p_.speed_lag_max_s, period_s);
      speed_instrument_ = x;
      have_speed_instrument_ = true;
    }
    prev_speed_ = speed_meas_mps;
    have_prev_speed_ = true;
  }

  // One period of the yaw response: odometry speed and yaw rate and the measured road-wheel
  // angle of this instant. The steady-state yaw rate of the period is that of its mean speed
  // and angle with the current understeer estimate; least squares of y = r(k+1) - r_ss on
  // x = r(k) - r_ss gives b = exp(-T / tau_r).
  void updateYawResponse(Scalar speed_mps, Scalar yaw_rate_rps, Scalar steer_meas_rad, Scalar period_s) {
    if (!p_.enabled || !p_.yaw_lag) return;
    if (!std::isfinite(speed_mps) || !std::isfinite(yaw_rate_rps) || !std::isfinite(steer_meas_rad) ||
        !std::isfinite(period_s) || period_s <= 0) {
      have_prev_yaw_ = false;
      return;
    }
    if (have_prev_yaw_) {
      const Scalar v = (speed_mps + prev_yaw_speed_) / 2;
      const Scalar delta = (steer_meas_rad + prev_yaw_steer_) / 2 + c_.steer_offset_rad;  // the wheels' angle
      const Scalar r_ss = v * std::tan(delta) / c_.wheelbaseAt(l_, v);
      const Scalar x = prev_yaw_rate_ - r_ss, y = yaw_rate_rps - r_ss;
      if (v > p_.min_speed_mps && std::abs(x) > p_.yaw_lag_min_error_rps) addLagSample(sxx_r_, sxy_r_, x, y, period_s);
      c_.yaw_lag_s = lagOf(sxx_r_, sxy_r_, p_.yaw_lag_prior_weight, p_.yaw_lag_max_s, period_s);
    }
    prev_yaw_speed_ = speed_mps;
    prev_yaw_rate_ = yaw_rate_rps;
    prev_yaw_steer_ = steer_meas_rad;
    have_prev_yaw_ = true;
  }

  // One period: fix and previous fix must both be trusted (accepted by the supervisor);
  // odometry speed, yaw rate and road-wheel angle are of the same period.
  void update(const State& fix, bool fix_trusted, Scalar speed_mps, Scalar yaw_rate_rps, Scalar steer_rad,
              Scalar period_s) {
    if (!p_.enabled) return;
    const bool finite = allFinite(fix.data(), kNx) && std::isfinite(speed_mps) && std::isfinite(yaw_rate_rps) &&
                        std::isfinite(period_s) && period_s > 0;
    if (!finite) {
      have_prev_ = false;
      have_filtered_ = false;
      return;
    }
    const Scalar lambda = std::exp(-period_s / p_.forgetting_time_s);
    const Scalar a_y = speed_mps * yaw_rate_rps;
    const bool excited = speed_mps > p_.min_speed_mps && std::abs(a_y) > p_.min_lat_accel_mps2;
    updateSteadyState(speed_mps, yaw_rate_rps, steer_rad, lambda, excited, period_s);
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
    const Scalar kb = sxy_b_ / (sxx_b_ + p_.prior_weight);
    c_.slip_gain_s2pm = clamp(kb, 0, p_.slip_gain_max_s2pm);
    prev_ = fix;
    have_prev_ = fix_trusted;
  }

 private:
  // K and o from one odometry sample (y = v tan(delta) - r L, x1 = r v^2, x2 = -v / cos^2(delta)).
  // K: as before the offset, least squares of y on x1 over excited samples, but of the wheels'
  // angle delta_s + o. o: two-parameter least squares of y on [x1, x2] of the sensor's angle,
  // with priors pulling both to 0 (K: prior_weight pseudo-samples as for K; o:
  // steer_offset_prior_weight samples at 10 m/s), solved inside the bounds; its samples need no
  // excitation, and y, x1 and x2 pass through the same first-order low-pass
  // (steady_state_filter_s) first. The relation is linear in K and o, so it holds for the
  // filtered signals too, while the steering's jitter is filtered out (the car's yaw gain falls
  // with frequency, which looks like understeer, and on a steady arc a wrong K there is a wrong o).
  // The K of this regression only separates o from understeer; the MPC's K is the first one, the
  // effective understeer at the manoeuvre's frequencies, which tracks better (docs/deviations.md).
  void updateSteadyState(Scalar v_mps, Scalar r_rps, Scalar delta_s_rad, Scalar lambda, bool excited,
                         Scalar period_s) {
    const bool plausible = std::abs(delta_s_rad) <= p_.steer_offset_max_steer_rad;  // false for NaN
    if (p_.understeer && excited && plausible) {
      const Scalar x = r_rps * v_mps * v_mps;
      const Scalar y = v_mps * std::tan(delta_s_rad + c_.steer_offset_rad) - r_rps * l_;
      sxx_k_ = lambda * sxx_k_ + x * x;
      sxy_k_ = lambda * sxy_k_ + x * y;
    }
    const Scalar k = sxy_k_ / (sxx_k_ + p_.prior_weight * l_ * l_);
    c_.understeer_s2pm = clamp(k, 0, p_.understeer ? p_.understeer_max_s2pm : Scalar(0));
    if (!p_.steer_offset) return;
    const bool take = v_mps > p_.min_speed_mps && std::abs(v_mps * r_rps) <= p_.steer_offset_max_lat_accel_mps2;
    if (take && !plausible) ++n_.steer_samples_rejected;
    if (!take || !plausible) {
      have_filtered_ = false;
    } else {
      const Scalar c = std::cos(delta_s_rad);
      const Scalar x1 = r_rps * v_mps * v_mps, x2 = -v_mps / (c * c);
      const Scalar y = v_mps * std::tan(delta_s_rad) - r_rps * l_;
      const Scalar tf = p_.steady_state_filter_s;
      const Scalar g = have_filtered_ && tf > 0 ? 1 - std::exp(-period_s / tf) : Scalar(1);
      f1_ += g * (x1 - f1_);
      f2_ += g * (x2 - f2_);
      fy_ += g * (y - fy_);
      have_filtered_ = true;
      s11_ = lambda * s11_ + f1_ * f1_;
      s12_ = lambda * s12_ + f1_ * f2_;
      s22_ = lambda * s22_ + f2_ * f2_;
      s1y_ = lambda * s1y_ + f1_ * fy_;
      s2y_ = lambda * s2y_ + f2_ * fy_;
    }
    const Scalar prior_v_mps = 10;
    const Scalar a[3] = {s11_ + p_.prior_weight * l_ * l_, s12_,
                         s22_ + p_.steer_offset_prior_weight * prior_v_mps * prior_v_mps};
    const Scalar b[2] = {s1y_, s2y_};
    const Scalar o_max = p_.steer_offset_max_rad;
    const Scalar lo[2] = {0, -o_max}, hi[2] = {p_.understeer ? p_.understeer_max_s2pm : Scalar(0), o_max};
    Scalar th[2];
    boxLeastSquares2(a, b, lo, hi, th);
    c_.steer_offset_rad = th[1];
    c_.steer_offset_at_bound = std::abs(th[1]) >= o_max;
    c_.steer_offset_identified = s22_ >= p_.steer_offset_identified_weight * prior_v_mps * prior_v_mps;
    if (c_.steer_offset_at_bound) ++n_.steer_offset_bounded_steps;
  }

  // The stored offset as steer_offset_stored_weight samples on a straight at 10 m/s that saw it
  // (x2 = -10, y = x2 o): s22 and s2y only, so that it says nothing about K.
  void seedStoredOffset() {
    if (!p_.steer_offset || !p_.steer_offset_stored || !(p_.steer_offset_stored_weight > 0) ||
        !std::isfinite(p_.steer_offset_stored_rad))
      return;
    const Scalar v2 = 100;  // (10 m/s)^2
    s22_ = p_.steer_offset_stored_weight * v2;
    s2y_ = s22_ * clamp(p_.steer_offset_stored_rad, -p_.steer_offset_max_rad, p_.steer_offset_max_rad);
    const Scalar w0 = s22_ + p_.steer_offset_prior_weight * v2;
    c_.steer_offset_rad = s2y_ / w0;
    c_.steer_offset_at_bound = std::abs(c_.steer_offset_rad) >= p_.steer_offset_max_rad;
    c_.steer_offset_identified = s22_ >= p_.steer_offset_identified_weight * v2;
  }

  // Minimizes th' A th - 2 b' th over lo <= th <= hi, A = [a0 a1; a1 a2] positive definite: the
  // unconstrained minimum if inside, else the best of the four edges, each the clamped minimum
  // along it (exact for a convex quadratic on a box).
  static void boxLeastSquares2(const Scalar a[3], const Scalar b[2], const Scalar lo[2], const Scalar hi[2],
                               Scalar th[2]) {
    auto cost = [&](Scalar t0, Scalar t1) {
      return a[0] * t0 * t0 + 2 * a[1] * t0 * t1 + a[2] * t1 * t1 - 2 * (b[0] * t0 + b[1] * t1);
    };
    const Scalar det = a[0] * a[2] - a[1] * a[1];
    if (!(det > 0) || !(a[0] > 0) || !(a[2] > 0)) {  // only with zero prior weights and no samples
      th[0] = clamp(0, lo[0], hi[0]);
      th[1] = clamp(0, lo[1], hi[1]);
      return;
    }
    th[0] = (a[2] * b[0] - a[1] * b[1]) / det;
    th[1] = (a[0] * b[1] - a[1] * b[0]) / det;
    if (th[0] >= lo[0] && th[0] <= hi[0] && th[1] >= lo[1] && th[1] <= hi[1]) return;
    Scalar best = std::numeric_limits<Scalar>::infinity();
    for (int edge = 0; edge < 4; ++edge) {
      const int i = edge / 2, j = 1 - i;  // th_i on its bound, th_j free
      const Scalar ti = edge % 2 ? hi[i] : lo[i];
      const Scalar a_jj = a[2 * j], a_ij = a[1];
      const Scalar tj = clamp((b[j] - a_ij * ti) / a_jj, lo[j], hi[j]);
      const Scalar t0 = i == 0 ? ti : tj, t1 = i == 0 ? tj : ti;
      const Scalar e = cost(t0, t1);
      if (e < best) {
        best = e;
        th[0] = t0;
        th[1] = t1;
      }
    }
  }

  // A first-order lag from exponentially weighted least squares of y = a x through the origin,
  // a = exp(-T / tau): one sample, and the estimate with a prior pulling a to 0 (no lag) with
  // the weight of pseudo-samples at 0.01 (rad or rad/s), a bounded by tau_max.
  void addLagSample(Scalar& sxx, Scalar& sxy, Scalar x, Scalar y, Scalar period_s) const {
    const Scalar lambda = std::exp(-period_s / p_.forgetting_time_s);
    sxx = lambda * sxx + x * x;
    sxy = lambda * sxy + x * y;
  }
  static Scalar lagOf(Scalar sxx, Scalar sxy, Scalar prior_weight, Scalar tau_max_s, Scalar period_s) {
    const Scalar prior = prior_weight * static_cast<Scalar>(1e-4);
    const Scalar a_max = std::exp(-period_s / tau_max_s);
    const Scalar a = clamp(sxy / (sxx + prior), 0, a_max);
    return a > static_cast<Scalar>(1e-6) ? -period_s / std::log(a) : Scalar(0);
  }

  Scalar l_;
  AdaptationParams p_;
  ModelCorrection c_;
  Scalar sxx_b_ = 0, sxy_b_ = 0;  // weighted sums of a_y^2 and -a_y beta
  Scalar sxx_k_ = 0, sxy_k_ = 0;  // the same for the understeer regression
  // Weighted sums of the offset's regression: x1^2, x1 x2, x2^2, x1 y, x2 y (low-passed).
  Scalar s11_ = 0, s12_ = 0, s22_ = 0, s1y_ = 0, s2y_ = 0;
  Scalar f1_ = 0, f2_ = 0, fy_ = 0;  // the low-passed x1, x2, y
  bool have_filtered_ = false;
  AdaptationCounters n_;
  Scalar sxx_a_ = 0, sxy_a_ = 0;  // and for the steering lag
  Scalar prev_steer_ = 0;
  bool have_prev_steer_ = false;
  Scalar sxx_r_ = 0, sxy_r_ = 0;  // and for the yaw response
  Scalar prev_yaw_speed_ = 0, prev_yaw_rate_ = 0, prev_yaw_steer_ = 0;
  bool have_prev_yaw_ = false;
  Scalar szx_v_ = 0, szy_v_ = 0;  // instrumental sums of the speed loop (z x, z y)
  Scalar prev_speed_ = 0, speed_instrument_ = 0;
  bool have_prev_speed_ = false, have_speed_instrument_ = false;
  State prev_ = State::Zero();
  bool have_prev_ = false;
};

}  // namespace lmpc
