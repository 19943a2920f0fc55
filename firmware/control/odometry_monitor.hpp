// Plausibility of the odometry channels that lie inside their range (docs/supervisor.md,
// "Odometry plausibility"): wheel speed, yaw rate and road-wheel angle, each judged by a vote
// of three sources over time.
//
//   wheel speed : the odometry's distance  | the fixes' displacement along the heading | the speed command through the speed loop's lag
//   yaw rate    : the odometry's turn      | the fixes' heading change                 | v tan(delta) / L of the measured (or commanded) angle
//   steer angle : the sensor               | the command through the steering lag      | atan(r L / v) of the trusted yaw rate
//
// Each pair of sources has a CUSUM of its disagreement beyond a slack; a channel is blamed when
// it disagrees with both other sources while they agree with each other (the third pair's sum is
// quiet). A GNSS drift (step, ramp, walk, outlier, heading offset) makes the fixes disagree with
// both the odometry and the command model: it is never blamed on the odometry. A blamed channel
// is latched until reset(): the caller stops using it. Pure math, nothing allocated.
#pragma once

#include <cmath>
#include <cstdint>

#include "control/bicycle.hpp"
#include "control/location_estimator.hpp"
#include "control/scalar.hpp"

namespace lmpc {

// Channels of OdometryMonitor::faults().
namespace odometry_fault {
constexpr std::uint8_t kNone = 0;
constexpr std::uint8_t kWheelSpeed = 1u << 0;
constexpr std::uint8_t kYawRate = 1u << 1;
constexpr std::uint8_t kSteerAngle = 1u << 2;
constexpr std::uint8_t kMotion = kWheelSpeed | kYawRate;  // the channels the supervisor predicts with
}  // namespace odometry_fault

// Every default is explained in docs/supervisor.md, "Odometry plausibility".
struct OdometryMonitorParams {
  bool enabled = true;
  // Sensor noise, 1 sigma (the SupervisorParams values).
  Scalar gnss_pos_sigma_m = static_cast<Scalar>(0.02);
  Scalar gnss_heading_sigma_rad = degToRad(static_cast<Scalar>(0.1));
  Scalar odo_speed_sigma_mps = static_cast<Scalar>(0.05);
  Scalar odo_yaw_rate_sigma_rps = degToRad(static_cast<Scalar>(0.2));
  Scalar n_sigma = 5;
  // Odometry against the fixes, per fix interval. Slack: n_sigma of the odometry noise plus a
  // wheel-radius and a bias allowance; threshold: twice the n_sigma noise of one fix pair
  // (sqrt(2) sigma): the sum of consecutive displacements telescopes to one pair's noise.
  Scalar speed_scale_allow = static_cast<Scalar>(0.05);
  Scalar speed_bias_allow_mps = static_cast<Scalar>(0.1);
  Scalar yaw_bias_allow_rps = degToRad(static_cast<Scalar>(1));
  Scalar max_fix_interval_s = static_cast<Scalar>(0.5);  // a longer gap restarts the comparison
  // Age a sample may have while looking fresh (SupervisorParams::odo_sample_age_s): the slack
  // grows by age x |change of the sample| per period (a period mean read as an end sample).
  Scalar odo_sample_age_s = static_cast<Scalar>(0.1);
  // Command model: first-order lags of the speed loop and the steering actuator.
  Scalar speed_lag_s = static_cast<Scalar>(0.5);
  Scalar steer_lag_s = static_cast<Scalar>(0.08);
  // The vote on speed and yaw rate: the odometry is blamed when it is farther from the command
  // model than the fixes are, by more than the margin, over time (a CUSUM in time of the excess,
  // threshold in units x s). Odometry, fixes and model are averaged over the same fix intervals
  // and smoothed alike, so the model's own error (speed loop, yaw response, understeer) is common.
  Scalar vote_speed_margin_mps = static_cast<Scalar>(0.5);
  Scalar vote_speed_threshold_m = static_cast<Scalar>(0.3);
  Scalar vote_yaw_margin_rps = static_cast<Scalar>(0.05);
  Scalar vote_yaw_threshold_rad = static_cast<Scalar>(0.02);
  Scalar rate_smoothing_s = static_cast<Scalar>(0.3);
  // A fix interval whose displacement or heading change is off both the odometry's and the
  // model's by more than a jump (the fixes are the odd one out: a GNSS step or outlier) resets
  // the vote and holds it for vote_hold_s, while the jump passes through the smoothed rates.
  Scalar gnss_jump_m = static_cast<Scalar>(0.5);
  Scalar gnss_jump_rad = static_cast<Scalar>(0.05);
  Scalar vote_hold_s = static_cast<Scalar>(1.0);
  // Road-wheel angle: the sensor against the lagged command and atan(r L / v) of the trusted yaw
  // rate; tolerance for the model (understeer, lag), threshold on the excess in rad x s.
  Scalar steer_tol_rad = static_cast<Scalar>(0.03);
  Scalar steer_tol_frac = static_cast<Scalar>(0.25);
  Scalar steer_threshold_rad_s = static_cast<Scalar>(0.01);
  Scalar steer_min_speed_mps = 3;  // below it atan(r L / v) is not informative
};

class OdometryMonitor {
 public:
  explicit OdometryMonitor(Scalar wheelbase_m, const OdometryMonitorParams& p = {}) : wheelbase_m_(wheelbase_m), p_(p) {}

  const OdometryMonitorParams& params() const { return p_; }
  std::uint8_t faults() const { return faults_; }
  // Diagnostics (alarm above 1): odometry against the fixes, and the votes.
  Scalar speedGnssRatio() const { return pairRatio(og_speed_, ogSpeedThreshold()); }
  Scalar yawGnssRatio() const { return pairRatio(og_yaw_, ogYawThreshold()); }
  Scalar speedVoteRatio() const { return vote_speed_ / p_.vote_speed_threshold_m; }
  Scalar yawVoteRatio() const { return vote_yaw_ / p_.vote_yaw_threshold_rad; }
  Scalar steerRatio() const { return steer_sum_ / p_.steer_threshold_rad_s; }
  // Channels the fixes disagree with, not (yet) blamed: the vote is still out.
  std::uint8_t suspect() const {
    std::uint8_t s = odometry_fault::kNone;
    if (speedGnssRatio() > 1) s |= odometry_fault::kWheelSpeed;
    if (yawGnssRatio() > 1) s |= odometry_fault::kYawRate;
    return static_cast<std::uint8_t>(s & ~faults_);
  }
  // The command model's values that replace a blamed channel: the speed command through the
  // speed loop's lag, and v tan(delta) / L with the trusted speed (else that model speed) and the
  // trusted angle (else the command through the steering lag).
  Scalar modelSpeed() const { return v_cmd_mps_; }
  Scalar modelYawRate(const Odometry& odo, Scalar steer_rad) const {
    const bool speed_ok = odometryUsable(odo) && (faults_ & odometry_fault::kWheelSpeed) == 0;
    const bool steer_ok = std::isfinite(steer_rad) && (faults_ & odometry_fault::kSteerAngle) == 0;
    const Scalar v = speed_ok ? odo.wheel_speed_mps : v_cmd_mps_;
    return v * std::tan(steer_ok ? steer_rad : steer_cmd_rad_) / wheelbase_m_;
  }

  void reset() { *this = OdometryMonitor(wheelbase_m_, p_); }
  // The local frame moved by (dx_m, dy_m): the last fix with it (the intervals are differences).
  void moveFrame(Scalar dx_m, Scalar dy_m) {
    last_fix_(kX) += dx_m;
    last_fix_(kY) += dy_m;
  }

  // fix: the GNSS pose of this step (non-finite: none); a fix equal to the previous one is not
  // new. odo: odometry sample of this step; steer_rad: measured road-wheel angle (NaN: none);
  // u_prev: the command applied over the last period. Returns the channels newly blamed.
  std::uint8_t update(const State& fix, const Odometry& odo, Scalar steer_rad, const Input& u_prev, Scalar period_s) {
    if (!p_.enabled || !(period_s > 0)) return odometry_fault::kNone;
    const std::uint8_t before = faults_;
    const bool odo_ok = odometryUsable(odo);
    const bool u_ok = allFinite(u_prev.data(), kNu);
    if (u_ok) commandModel(u_prev, period_s);
    const bool steer_ok = std::isfinite(steer_rad) && (faults_ & odometry_fault::kSteerAngle) == 0;
    accumulate(odo, odo_ok, u_ok && cmd_valid_, steer_ok ? steer_rad : steer_cmd_rad_, period_s);
    const bool new_fix = allFinite(fix.data(), kNx) && (!have_fix_ || fix != last_fix_);
    if (new_fix) {
      if (have_fix_ && interval_ok_ && interval_s_ > 0 && interval_s_ <= p_.max_fix_interval_s) compareFixes(fix);
      last_fix_ = fix;
      have_fix_ = true;
      interval_s_ = interval_dist_m_ = interval_turn_rad_ = interval_v_cmd_m_ = interval_r_cmd_rad_ = 0;
      interval_age_m_ = interval_age_rad_ = 0;
      interval_ok_ = true;
    }
    if (u_ok && cmd_valid_ && steer_ok) steerVote(odo, odo_ok, steer_rad, period_s);
    last_odo_ = odo;
    last_odo_ok_ = odo_ok && odo.fresh;
    return static_cast<std::uint8_t>(faults_ & ~before);
  }

 private:
  struct Pair {  // two-sided CUSUM
    Scalar pos = 0, neg = 0;
  };
  static Scalar pairRatio(const Pair& s, Scalar h) { return std::fmax(s.pos, s.neg) / h; }
  static void cusum(Pair& s, Scalar e, Scalar k, Scalar h) {
    s.pos = clamp(s.pos + e - k, 0, 2 * h);
    s.neg = clamp(s.neg - e - k, 0, 2 * h);
  }
  // One-sided CUSUM in time of e beyond the slack k (units x s), clamped at 2h.
  static void inTime(Scalar& s, Scalar e, Scalar k, Scalar t_s, Scalar h) { s = clamp(s + (e - k) * t_s, 0, 2 * h); }
  Scalar ogSpeedThreshold() const { return 2 * p_.n_sigma * std::sqrt(Scalar(2)) * p_.gnss_pos_sigma_m; }
  Scalar ogYawThreshold() const { return 2 * p_.n_sigma * std::sqrt(Scalar(2)) * p_.gnss_heading_sigma_rad; }

  void commandModel(const Input& u, Scalar t_s) {
    if (!cmd_valid_) {
      v_cmd_mps_ = u(kV);
      steer_cmd_rad_ = u(kDelta);
      cmd_valid_ = true;
      return;
    }
    const Scalar av = p_.speed_lag_s > 0 ? 1 - std::exp(-t_s / p_.speed_lag_s) : Scalar(1);
    const Scalar ad = p_.steer_lag_s > 0 ? 1 - std::exp(-t_s / p_.steer_lag_s) : Scalar(1);
    v_cmd_mps_ += av * (u(kV) - v_cmd_mps_);
    steer_cmd_rad_ += ad * (u(kDelta) - steer_cmd_rad_);
  }

  // One period into the fix interval: the odometry (trapezoid of the samples at both ends) and
  // the command model's speed and yaw rate (v tan(delta) / L with the trusted speed and angle).
  void accumulate(const Odometry& odo, bool odo_ok, bool cmd_ok, Scalar delta_rad, Scalar t_s) {
    interval_s_ += t_s;
    if (!odo_ok || !odo.fresh || !last_odo_ok_ || !cmd_ok) {  // this interval is not compared
      interval_ok_ = false;
      return;
    }
    interval_dist_m_ += (odo.wheel_speed_mps + last_odo_.wheel_speed_mps) / 2 * t_s;
    interval_turn_rad_ += (odo.yaw_rate_rps + last_odo_.yaw_rate_rps) / 2 * t_s;
    interval_age_m_ += p_.odo_sample_age_s * std::fabs(odo.wheel_speed_mps - last_odo_.wheel_speed_mps);
    interval_age_rad_ += p_.odo_sample_age_s * std::fabs(odo.yaw_rate_rps - last_odo_.yaw_rate_rps);
    const Scalar v = (faults_ & odometry_fault::kWheelSpeed) != 0 && rates_valid_ ? v_gnss_mps_ : odo.wheel_speed_mps;
    interval_v_cmd_m_ += v_cmd_mps_ * t_s;
    interval_r_cmd_rad_ += v * std::tan(delta_rad) / wheelbase_m_ * t_s;
  }

  // Displacement along the mean heading and heading change since the last fix.
  void fixMotion(const State& fix, Scalar& along_m, Scalar& dphi_rad) const {
    dphi_rad = wrapAngle(fix(kPhi) - last_fix_(kPhi));
    const Scalar mid = last_fix_(kPhi) + dphi_rad / 2;
    along_m = std::cos(mid) * (fix(kX) - last_fix_(kX)) + std::sin(mid) * (fix(kY) - last_fix_(kY));
  }

  // Odometry against the displacement and heading change since the last fix, then the votes.
  void compareFixes(const State& fix) {
    const Scalar t = interval_s_;
    Scalar along = 0, dphi = 0;
    fixMotion(fix, along, dphi);
    const Scalar k_s = (p_.n_sigma * p_.odo_speed_sigma_mps + p_.speed_bias_allow_mps) * t +
                       p_.speed_scale_allow * std::fabs(interval_dist_m_) + interval_age_m_;
    cusum(og_speed_, interval_dist_m_ - along, k_s, ogSpeedThreshold());
    const Scalar k_r = (p_.n_sigma * p_.odo_yaw_rate_sigma_rps + p_.yaw_bias_allow_rps) * t + interval_age_rad_;
    cusum(og_yaw_, interval_turn_rad_ - dphi, k_r, ogYawThreshold());
    // Interval means of the three sources, smoothed alike.
    const Scalar raw[6] = {interval_dist_m_ / t, along / t, interval_v_cmd_m_ / t,
                           interval_turn_rad_ / t, dphi / t, interval_r_cmd_rad_ / t};
    const Scalar a = p_.rate_smoothing_s > t ? t / p_.rate_smoothing_s : Scalar(1);
    for (int i = 0; i < 6; ++i) rates_[i] = rates_valid_ ? rates_[i] + a * (raw[i] - rates_[i]) : raw[i];
    rates_valid_ = true;
    v_gnss_mps_ = rates_[1];
    r_gnss_rps_ = rates_[4];
    // The fixes jumped against both other sources: the vote is held while the jump is smoothed out.
    const Scalar dist_m = interval_v_cmd_m_, turn_m = interval_r_cmd_rad_;
    const bool jump_s = std::fabs(along - interval_dist_m_) > p_.gnss_jump_m && std::fabs(along - dist_m) > p_.gnss_jump_m;
    const bool jump_r = std::fabs(dphi - interval_turn_rad_) > p_.gnss_jump_rad && std::fabs(dphi - turn_m) > p_.gnss_jump_rad;
    if (jump_s || jump_r) {
      vote_hold_s_ = p_.vote_hold_s;
      vote_speed_ = vote_yaw_ = 0;
    }
    if (vote_hold_s_ > 0) {
      vote_hold_s_ -= t;
      return;
    }
    // The vote: how much farther the odometry is from the model than the fixes are. A true
    // odometry has E|v_g - v_m| >= |v_o - v_m| for zero-mean fix noise: the excess drifts down.
    const Scalar dv = std::fabs(rates_[0] - rates_[2]) - std::fabs(rates_[1] - rates_[2]);
    const Scalar dr = std::fabs(rates_[3] - rates_[5]) - std::fabs(rates_[4] - rates_[5]);
    inTime(vote_speed_, dv, p_.vote_speed_margin_mps, t, p_.vote_speed_threshold_m);
    inTime(vote_yaw_, dr, p_.vote_yaw_margin_rps, t, p_.vote_yaw_threshold_rad);
    if (speedGnssRatio() > 1 && speedVoteRatio() > 1) faults_ |= odometry_fault::kWheelSpeed;
    if (yawGnssRatio() > 1 && yawVoteRatio() > 1) faults_ |= odometry_fault::kYawRate;
  }

  // Road-wheel angle: sensor against the lagged command and the angle of the trusted yaw rate;
  // blamed when it is off both while they agree with each other.
  void steerVote(const Odometry& odo, bool odo_ok, Scalar steer_rad, Scalar t_s) {
    const bool speed_ok = odo_ok && (faults_ & odometry_fault::kWheelSpeed) == 0;
    const bool yaw_ok = odo_ok && (faults_ & odometry_fault::kYawRate) == 0;
    if ((!speed_ok || !yaw_ok) && !rates_valid_) return;
    const Scalar v = speed_ok ? odo.wheel_speed_mps : v_gnss_mps_;
    const Scalar r = yaw_ok ? odo.yaw_rate_rps : r_gnss_rps_;
    if (!(std::fabs(v) >= p_.steer_min_speed_mps)) return;
    const Scalar delta_yaw = std::atan(r * wheelbase_m_ / v);
    const Scalar tol = p_.steer_tol_rad + p_.steer_tol_frac * std::fabs(steer_cmd_rad_);
    if (std::fabs(steer_cmd_rad_ - delta_yaw) > tol) return;  // the other two disagree: no vote
    const Scalar e = std::fmin(std::fabs(steer_rad - steer_cmd_rad_), std::fabs(steer_rad - delta_yaw));
    inTime(steer_sum_, e, tol, t_s, p_.steer_threshold_rad_s);
    if (steer_sum_ > p_.steer_threshold_rad_s) faults_ |= odometry_fault::kSteerAngle;
  }

  Scalar wheelbase_m_;
  OdometryMonitorParams p_;
  std::uint8_t faults_ = odometry_fault::kNone;
  // Command model.
  bool cmd_valid_ = false;
  Scalar v_cmd_mps_ = 0, steer_cmd_rad_ = 0;
  // Fix interval.
  bool have_fix_ = false;
  State last_fix_ = State::Zero();
  Scalar interval_s_ = 0, interval_dist_m_ = 0, interval_turn_rad_ = 0, interval_v_cmd_m_ = 0, interval_r_cmd_rad_ = 0;
  Scalar interval_age_m_ = 0, interval_age_rad_ = 0;  // sample-age slack of the interval
  bool interval_ok_ = false;
  bool last_odo_ok_ = false;
  Odometry last_odo_{};
  // Smoothed interval means: speed (odometry, fixes, model), yaw rate (odometry, fixes, model).
  bool rates_valid_ = false;
  Scalar rates_[6] = {0, 0, 0, 0, 0, 0};
  Scalar v_gnss_mps_ = 0, r_gnss_rps_ = 0;
  // Odometry against the fixes (per fix interval), the votes and the angle sum (in time).
  Pair og_speed_, og_yaw_;
  Scalar vote_speed_ = 0, vote_yaw_ = 0, steer_sum_ = 0;
  Scalar vote_hold_s_ = 0;  // time left of a hold after a jump of the fixes
};

}  // namespace lmpc
