// Localization drift supervisor (paper Section 3.1, eqs. 10-21) with the Robust extensions
// described in docs/supervisor.md. Pure math: time comes in as period_s, state lives in the
// object, nothing is allocated.
#pragma once

#include <cmath>
#include <cstdint>

#include "control/bicycle.hpp"
#include "control/drift_supervisor_params.hpp"
#include "control/location_estimator.hpp"
#include "control/scalar.hpp"

namespace lmpc {

class DriftSupervisor {
 public:
  explicit DriftSupervisor(const KinematicBicycle& model, const SupervisorParams& params = {})
      : estimator_(model), params_(params) {}

  const SupervisorParams& params() const { return params_; }
  const LocationEstimator& estimator() const { return estimator_; }
  bool deadReckoning() const { return dead_reckoning_; }
  // Slip model gains now: k_lat (rad per m/s^2 of v r) and k_yaw_accel (s).
  Scalar slipLatGain() const { return slip_gain_[0]; }
  Scalar slipYawAccelGain() const { return slip_gain_[1]; }

  // Forgets all history, including a latched safe-stop request.
  void reset() { *this = DriftSupervisor(estimator_.model(), params_); }

  // meas: GNSS pose chi_meas(k); prev_estimate: the estimate this supervisor returned last step;
  // applied_u: input applied over the last period; odo: odometry of the last period.
  SupervisorVerdict update(const State& meas, const State& prev_estimate, const Input& applied_u,
                           const Odometry& odo, Scalar period_s) {
    return step(meas, prev_estimate, applied_u, odo, period_s, nullptr);
  }

  // Same, with the reference point of eq. 22 for PredictionModel::Linearized.
  SupervisorVerdict update(const State& meas, const State& prev_estimate, const Input& applied_u,
                           const Odometry& odo, Scalar period_s, const LinearizationPoint& ref) {
    return step(meas, prev_estimate, applied_u, odo, period_s, &ref);
  }

 private:
  struct Motion {  // what the prediction assumes over this period
    Scalar speed_mps, yaw_rate_rps, dist_m;
    bool odo;
    bool two_samples;  // odometry at both ends of the period: linear v, r (and slip) over it
    Scalar lat_accel_mps2;    // largest |v r| of the two samples
    Scalar yaw_accel_rps2;    // (r1 - r0) / T, 0 with one sample
    Scalar beta0_rad, beta1_rad;  // modelled rear-axle sideslip at both ends
  };
  struct Gates {
    Scalar pos_m, heading_rad, behind_m;
  };
  struct CheckResult {
    std::uint16_t reasons;
    Scalar pos_innov_m, heading_innov_rad;
  };

  State predict(const State& from, const Input& u, const Odometry& odo, const Motion& m, Scalar t_s,
                const LinearizationPoint* ref, bool with_slip = true) const {
    State p;
    if (m.odo && m.two_samples)
      p = estimator_.predictOdometry(from, last_odo_, odo, with_slip ? m.beta0_rad : Scalar(0),
                                     with_slip ? m.beta1_rad : Scalar(0), t_s);
    else if (m.odo)
      p = estimator_.predictOdometry(from, odo, t_s);
    else if (ref != nullptr && params_.prediction == PredictionModel::Linearized)
      p = estimator_.predictLinearized(from, u, *ref, t_s);
    else
      p = estimator_.predictNonlinear(from, u, t_s);
    return allFinite(p.data(), kNx) ? p : from;  // e.g. delta at +-90 deg: hold the pose
  }

  // eqs. 10-11, 12, 20 for the Paper mode: box region around the eq. 19 position.
  CheckResult paperChecks(const State& meas, const State& prev, const Input& u, Scalar t_s) const {
    CheckResult r{drift_reason::kNone, 0, 0};
    const Scalar c = std::cos(prev(kPhi)), s = std::sin(prev(kPhi));
    const Scalar xl = c * (meas(kX) - prev(kX)) + s * (meas(kY) - prev(kY));  // eq. 10
    if (xl < 0) r.reasons |= drift_reason::kPoseBehind;                        // eq. 11
    const Scalar w = estimator_.model().yawRate(u);                            // eq. 13
    r.heading_innov_rad = wrapAngle(meas(kPhi) - prev(kPhi));
    if (std::fabs(r.heading_innov_rad) > (1 + params_.gamma) * std::fabs(w) * t_s)  // eq. 12
      r.reasons |= drift_reason::kHeadingRate;
    const Scalar d = u(kV) * t_s;  // eq. 18
    const Scalar px = d * std::cos(prev(kPhi) + w * t_s / 2) + prev(kX);  // eq. 19
    const Scalar py = d * std::sin(prev(kPhi) + w * t_s / 2) + prev(kY);
    const Scalar ex = meas(kX) - px, ey = meas(kY) - py;
    r.pos_innov_m = std::sqrt(ex * ex + ey * ey);
    if (std::fabs(ex) > params_.eps_xy_m || std::fabs(ey) > params_.eps_xy_m)  // eq. 20
      r.reasons |= drift_reason::kPositionRegion;
    return r;
  }

  // Robust checks of meas against pred (predicted from base) with the given gates.
  static CheckResult robustChecks(const State& meas, const State& base, const State& pred,
                                  Scalar speed_mps, const Gates& g) {
    CheckResult r{drift_reason::kNone, 0, 0};
    const Scalar c = std::cos(base(kPhi)), s = std::sin(base(kPhi));
    const Scalar xl = c * (meas(kX) - base(kX)) + s * (meas(kY) - base(kY));  // eq. 10
    if (speed_mps >= 0 ? xl < -g.behind_m : xl > g.behind_m) r.reasons |= drift_reason::kPoseBehind;
    r.heading_innov_rad = wrapAngle(meas(kPhi) - pred(kPhi));
    if (std::fabs(r.heading_innov_rad) > g.heading_rad) r.reasons |= drift_reason::kHeadingRate;
    const Scalar ex = meas(kX) - pred(kX), ey = meas(kY) - pred(kY);
    r.pos_innov_m = std::sqrt(ex * ex + ey * ey);
    if (r.pos_innov_m > g.pos_m) r.reasons |= drift_reason::kPositionRegion;
    return r;
  }

  // Gates for a prediction whose start carries pos_unc/heading_unc of dead-reckoning error.
  Gates robustGates(const Motion& m, Scalar t_s, Scalar pos_unc_next, Scalar heading_unc_next) const {
    const SupervisorParams& p = params_;
    const Scalar sig_pos = std::sqrt(2 * p.gnss_pos_sigma_m * p.gnss_pos_sigma_m +
                                     (p.odo_speed_sigma_mps * t_s) * (p.odo_speed_sigma_mps * t_s));
    const Scalar sig_head =
        std::sqrt(2 * p.gnss_heading_sigma_rad * p.gnss_heading_sigma_rad +
                  (p.odo_yaw_rate_sigma_rps * t_s) * (p.odo_yaw_rate_sigma_rps * t_s));
    const Scalar allow = m.odo ? p.heading_rate_allow_rps : p.heading_rate_allow_no_odo_rps;
    Gates g;
    g.pos_m = std::fmax(p.eps_xy_m, p.n_sigma * sig_pos + pos_unc_next);
    g.heading_rad = p.gamma * std::fabs(m.yaw_rate_rps * t_s) + p.n_sigma * sig_head +
                    allow * t_s + heading_unc_next;  // eq. 12 with a noise floor
    g.behind_m = p.n_sigma * static_cast<Scalar>(std::sqrt(2.0)) * p.gnss_pos_sigma_m + pos_unc_next;
    return g;
  }

  // Bound on the sideslip the prediction does not model: the slip model's residual with two
  // odometry samples, the whole linear slip otherwise.
  Scalar slipAllow(const Motion& m) const {
    const SupervisorParams& p = params_;
    if (m.odo && m.two_samples && p.slip_model)
      return p.slip_base_rad + p.slip_err_per_lat_accel_rad_per_mps2 * m.lat_accel_mps2 +
             p.slip_err_per_yaw_accel_s * std::fabs(m.yaw_accel_rps2);
    return p.slip_base_rad + p.slip_per_lat_accel_rad_per_mps2 * m.lat_accel_mps2;
  }

  // Heading error from odometry samples that are up to tau = odo_sample_age_s old while looking
  // fresh: integrating r(t - tau) instead of r(t) from the base pose to the end t1 of a stretch
  // of late samples misses tau (r(base) - r(t1)) of heading (up to O(tau^2 r_dot)). It does not
  // accumulate with time, but t1 is unknown: the track keeps the largest value seen (grow()).
  Scalar sampleAgeHeadingUnc(bool use_odo, const Odometry& odo, bool base_valid, Scalar base_yaw_rate) const {
    if (!use_odo || !base_valid) return 0;
    return params_.odo_sample_age_s * std::fabs(odo.yaw_rate_rps - base_yaw_rate);
  }

  // Uncertainty of a dead-reckoned track: position bound, accumulated gyro-bias heading bound,
  // the sample-age heading bound of its last step, and the yaw rate at its base fix.
  struct TrackUnc {
    Scalar pos_m = 0, head_gyro_rad = 0, head_age_rad = 0, base_yaw_rate_rps = 0;
    bool base_valid = false;
    Scalar heading() const { return head_gyro_rad + head_age_rad; }
  };

  // One period more of a track: yaw_allow T of gyro bias, the sample-age bound against its base,
  // and the position growth from the speed error and the mean heading bound over the period.
  TrackUnc grow(const TrackUnc& t0, bool use_odo, const Odometry& odo, Scalar speed_allow, Scalar yaw_allow,
                Scalar slip, Scalar t_s, Scalar dist_m) const {
    TrackUnc t = t0;
    t.head_gyro_rad = t0.head_gyro_rad + yaw_allow * t_s;
    t.head_age_rad = std::fmax(t0.head_age_rad, sampleAgeHeadingUnc(use_odo, odo, t0.base_valid, t0.base_yaw_rate_rps));
    t.pos_m = t0.pos_m + speed_allow * t_s + ((t0.heading() + t.heading()) / 2 + slip) * dist_m;
    return t;
  }

  // Slip of the model at one odometry sample; yaw acceleration is the period's.
  Scalar slipAt(Scalar v_mps, Scalar r_rps, Scalar yaw_accel_rps2) const {
    if (!params_.slip_model) return 0;
    const Scalar b = -slip_gain_[0] * v_mps * r_rps + slip_gain_[1] * yaw_accel_rps2;
    return clamp(b, -params_.slip_max_rad, params_.slip_max_rad);
  }

  // One recursive-least-squares step of the slip gains from the chord of an accepted,
  // step-consistent fix: beta_meas = chord direction of the fix minus that of the slip-free
  // prediction from the previous fix, regressors [-mean(v r), r_dot]. Bounded gains, bounded
  // covariance (no wind-up on straights).
  void updateSlipModel(const State& meas, const State& pred_noslip, const Odometry& odo, const Motion& m,
                       Scalar t_s) {
    const SupervisorParams& p = params_;
    const Scalar mx = meas(kX) - last_meas_(kX), my = meas(kY) - last_meas_(kY);
    const Scalar px = pred_noslip(kX) - last_meas_(kX), py = pred_noslip(kY) - last_meas_(kY);
    const Scalar chord = std::sqrt(px * px + py * py);
    if (chord < p.slip_min_chord_m || m.speed_mps <= 0) return;
    const Scalar y = wrapAngle(std::atan2(my, mx) - std::atan2(py, px));
    const Scalar x[2] = {-(last_odo_.wheel_speed_mps * last_odo_.yaw_rate_rps +
                           odo.wheel_speed_mps * odo.yaw_rate_rps) / 2,
                         m.yaw_accel_rps2};
    const Scalar sig = static_cast<Scalar>(std::sqrt(2.0)) * p.gnss_pos_sigma_m / chord +
                       p.slip_base_rad / 4;  // chord-direction noise plus model floor
    const Scalar lambda = p.slip_adapt_time_s > t_s ? 1 - t_s / p.slip_adapt_time_s : Scalar(0.5);
    const Scalar px0 = slip_cov_[0][0] * x[0] + slip_cov_[0][1] * x[1];
    const Scalar px1 = slip_cov_[1][0] * x[0] + slip_cov_[1][1] * x[1];
    const Scalar denom = lambda * sig * sig + x[0] * px0 + x[1] * px1;
    if (!(denom > 0)) return;
    const Scalar k0 = px0 / denom, k1 = px1 / denom;
    const Scalar e = y - (slip_gain_[0] * x[0] + slip_gain_[1] * x[1]);
    slip_gain_[0] = clamp(slip_gain_[0] + k0 * e, 0, p.slip_lat_gain_max_rad_per_mps2);
    slip_gain_[1] = clamp(slip_gain_[1] + k1 * e, -p.slip_yaw_accel_gain_max_s, p.slip_yaw_accel_gain_max_s);
    const Scalar c00 = (slip_cov_[0][0] - k0 * px0) / lambda, c01 = (slip_cov_[0][1] - k0 * px1) / lambda;
    const Scalar c11 = (slip_cov_[1][1] - k1 * px1) / lambda;
    const Scalar cap0 = p.slip_gain_sigma_rad_per_mps2 * p.slip_gain_sigma_rad_per_mps2;
    const Scalar cap1 = p.slip_yaw_accel_sigma_s * p.slip_yaw_accel_sigma_s;
    const Scalar s0 = c00 > cap0 ? std::sqrt(cap0 / c00) : Scalar(1);  // rescale, keep correlation
    const Scalar s1 = c11 > cap1 ? std::sqrt(cap1 / c11) : Scalar(1);
    slip_cov_[0][0] = c00 * s0 * s0;
    slip_cov_[1][1] = c11 * s1 * s1;
    slip_cov_[0][1] = slip_cov_[1][0] = c01 * s0 * s1;
  }

  // One step of the innovation tests on the step-to-step innovation, expressed in the frame of
  // the previous fix: two-sided CUSUMs (longitudinal, lateral, heading) for drifts under the
  // per-step gate, and an exponentially weighted variance for random walks.
  void updateInnovationTests(const State& meas, const State& pred_from_last, const Motion& m,
                             Scalar t_s) {
    const SupervisorParams& p = params_;
    const Scalar c = std::cos(last_meas_(kPhi)), s = std::sin(last_meas_(kPhi));
    const Scalar ex = meas(kX) - pred_from_last(kX), ey = meas(kY) - pred_from_last(kY);
    const Scalar e[3] = {c * ex + s * ey, -s * ex + c * ey,
                         wrapAngle(meas(kPhi) - pred_from_last(kPhi))};
    const Scalar v = std::fabs(m.speed_mps);
    const Scalar k[3] = {(p.cusum_slack_mps + p.speed_err_frac * v) * t_s,
                         (p.cusum_slack_mps + (slipAllow(m) - p.slip_base_rad) * v) * t_s,
                         p.cusum_yaw_slack_rps * t_s};
    const Scalar h[3] = {p.cusum_threshold_m, p.cusum_threshold_m, p.cusum_yaw_threshold_rad};
    for (int i = 0; i < 3; ++i) {  // clamp at 2h: recovery after a drift stops is bounded
      cusum_pos_[i] = clamp(cusum_pos_[i] + e[i] - k[i], 0, 2 * h[i]);
      cusum_neg_[i] = clamp(cusum_neg_[i] - e[i] - k[i], 0, 2 * h[i]);
    }
    // Mean removed first, so a steady sideslip does not count as noise.
    const Scalar alpha = p.variance_window_s > t_s ? t_s / p.variance_window_s : Scalar(1);
    const Scalar sig2 = 2 * p.gnss_pos_sigma_m * p.gnss_pos_sigma_m +
                        (p.odo_speed_sigma_mps * t_s) * (p.odo_speed_sigma_mps * t_s);
    for (int i = 0; i < 2; ++i) {
      innov_mean_[i] += alpha * (e[i] - innov_mean_[i]);
      const Scalar d = e[i] - innov_mean_[i];
      const Scalar cap = 100 * sig2;  // bounded memory: one outlier cannot hold the alarm
      const Scalar d2 = std::fmin(d * d, p.n_sigma * p.n_sigma * sig2);  // one sample: at most n_sigma^2
      innov_var_[i] = clamp(innov_var_[i] + alpha * (d2 - innov_var_[i]), 0, cap);
    }
    variance_time_s_ += t_s;
  }

  // Back to the clean state (sums zero, variance at its white-noise value), keeping the warm-up.
  void restartInnovationTests(Scalar t_s) {
    const Scalar sig2 = 2 * params_.gnss_pos_sigma_m * params_.gnss_pos_sigma_m +
                        (params_.odo_speed_sigma_mps * t_s) * (params_.odo_speed_sigma_mps * t_s);
    for (int i = 0; i < 3; ++i) cusum_pos_[i] = cusum_neg_[i] = 0;
    for (int i = 0; i < 2; ++i) {
      innov_mean_[i] = 0;
      innov_var_[i] = sig2;
    }
  }

  Scalar cusumRatio() const {
    const Scalar h[3] = {params_.cusum_threshold_m, params_.cusum_threshold_m,
                         params_.cusum_yaw_threshold_rad};
    Scalar r = 0;
    for (int i = 0; i < 3; ++i) r = std::fmax(r, std::fmax(cusum_pos_[i], cusum_neg_[i]) / h[i]);
    return r;
  }

  Scalar varianceRatio(Scalar t_s) const {
    if (variance_time_s_ < params_.variance_window_s) return 0;  // still warming up
    const Scalar sig2 = 2 * params_.gnss_pos_sigma_m * params_.gnss_pos_sigma_m +
                        (params_.odo_speed_sigma_mps * t_s) * (params_.odo_speed_sigma_mps * t_s);
    return (innov_var_[0] + innov_var_[1]) / (2 * sig2);
  }

  SupervisorVerdict step(const State& meas_in, const State& prev, const Input& u_in,
                         const Odometry& odo, Scalar period_s, const LinearizationPoint* ref);

  LocationEstimator estimator_;
  SupervisorParams params_;
  bool dead_reckoning_ = false;
  Scalar dr_time_s_ = 0;
  Scalar dr_dist_m_ = 0;
  TrackUnc unc_;  // bounds on the dead-reckoned pose's error
  int consistent_count_ = 0;
  bool last_meas_valid_ = false;
  State last_meas_ = State::Zero();  // last finite raw measurement, for step consistency
  Scalar cusum_pos_[3] = {0, 0, 0};
  Scalar cusum_neg_[3] = {0, 0, 0};
  Scalar innov_mean_[2] = {0, 0};
  Scalar innov_var_[2] = {0, 0};
  Scalar variance_time_s_ = 0;  // time the variance has been fed, for its warm-up
  bool safe_stop_latched_ = false;
  bool started_ = false;         // false until the first call after reset()
  bool last_odo_valid_ = false;  // odometry sample of the previous call, for linear v, r
  Odometry last_odo_{};
  bool anchor_valid_ = false;      // anchor track for the roll-back on a CUSUM alarm
  State anchor_ = State::Zero();
  Scalar anchor_age_s_ = 0;        // time since the anchor was a fix
  TrackUnc anchor_unc_;            // bounds on the anchor track's error
  Scalar slip_gain_[2] = {params_.slip_per_lat_accel_rad_per_mps2, params_.slip_yaw_accel_gain_s};
  Scalar slip_cov_[2][2] = {
      {params_.slip_gain_sigma_rad_per_mps2 * params_.slip_gain_sigma_rad_per_mps2, 0},
      {0, params_.slip_yaw_accel_sigma_s * params_.slip_yaw_accel_sigma_s}};
};

inline SupervisorVerdict DriftSupervisor::step(const State& meas_in, const State& prev,
                                               const Input& u_in, const Odometry& odo,
                                               Scalar period_s, const LinearizationPoint* ref) {
  const SupervisorParams& p = params_;
  const bool robust = p.mode == SupervisorMode::Robust;
  const Scalar t_nominal_s = (std::isfinite(period_s) && period_s > 0) ? period_s : Scalar(0);
  const bool meas_ok = allFinite(meas_in.data(), kNx);
  State meas = meas_in;
  if (meas_ok) meas(kPhi) = wrapAngle(meas(kPhi));
  SupervisorVerdict v;

  if (!allFinite(prev.data(), kNx)) {  // nothing to predict from: a finite fix restarts us
    const bool keep_latch = safe_stop_latched_;
    reset();
    safe_stop_latched_ = keep_latch;
    v.drifted = !meas_ok;
    v.reasons = meas_ok ? drift_reason::kNone : drift_reason::kNonFinite;
    v.estimate = meas_ok ? meas : prev;
    last_meas_valid_ = meas_ok;
    last_meas_ = meas_ok ? meas : State::Zero();
    last_odo_valid_ = robust && odometryUsable(odo);
    last_odo_ = odo;
    started_ = true;
    v.safe_stop_requested = safe_stop_latched_;
    return v;
  }

  // First call after reset(): prev_estimate may be the start pose of this very instant (e.g.
  // Lmpc::reset(start) then step()) rather than of one period before. A fix that coincides with
  // it is checked with a zero period instead of being compared with a pose one period ahead.
  // Same instant: the fix is nearer to prev_estimate than half a period's travel.
  Scalar t_s = t_nominal_s;
  if (!started_ && meas_ok && allFinite(u_in.data(), kNu)) {
    const Scalar dx = meas(kX) - prev(kX), dy = meas(kY) - prev(kY);
    const Scalar d0 = std::sqrt(dx * dx + dy * dy);
    const Scalar v_guess = (robust && odometryUsable(odo)) ? odo.wheel_speed_mps : u_in(kV);
    const Scalar head_tol = p.n_sigma * static_cast<Scalar>(std::sqrt(2.0)) * p.gnss_heading_sigma_rad;
    if (d0 <= p.eps_xy_m && d0 < std::fabs(v_guess) * t_nominal_s / 2 &&
        std::fabs(wrapAngle(meas(kPhi) - prev(kPhi))) <= head_tol)
      t_s = 0;
  }
  started_ = true;

  const Input u = allFinite(u_in.data(), kNu) ? u_in : Input::Zero();
  const bool use_odo = robust && odometryUsable(odo);  // the paper has no odometry
  Motion m;
  m.odo = use_odo;
  m.speed_mps = estimator_.speedUsed(u, use_odo ? odo : Odometry{});
  m.yaw_rate_rps = estimator_.yawRateUsed(u, use_odo ? odo : Odometry{});
  if (!std::isfinite(m.yaw_rate_rps)) m.yaw_rate_rps = 0;
  m.two_samples = use_odo && last_odo_valid_ && t_s > 0;
  m.yaw_accel_rps2 = m.two_samples ? (odo.yaw_rate_rps - last_odo_.yaw_rate_rps) / t_s : Scalar(0);
  m.lat_accel_mps2 = std::fabs(m.speed_mps * m.yaw_rate_rps);
  if (m.two_samples) {
    m.speed_mps = (odo.wheel_speed_mps + last_odo_.wheel_speed_mps) / 2;
    m.yaw_rate_rps = (odo.yaw_rate_rps + last_odo_.yaw_rate_rps) / 2;
    m.lat_accel_mps2 = std::fmax(m.lat_accel_mps2, std::fabs(last_odo_.wheel_speed_mps * last_odo_.yaw_rate_rps));
  }
  m.beta0_rad = m.two_samples ? slipAt(last_odo_.wheel_speed_mps, last_odo_.yaw_rate_rps, m.yaw_accel_rps2) : Scalar(0);
  m.beta1_rad = m.two_samples ? slipAt(odo.wheel_speed_mps, odo.yaw_rate_rps, m.yaw_accel_rps2) : Scalar(0);
  m.dist_m = std::fabs(m.speed_mps) * t_s;
  const State pred = predict(prev, u, odo, m, t_s, ref);  // eqs. 22-23

  std::uint16_t reasons = drift_reason::kNone;
  bool accept = false;
  TrackUnc unc_next;  // of this step's prediction from prev
  bool slip_fit = false;  // this fix updates the slip model once accepted
  State anchor_pred = pred;
  TrackUnc anchor_unc_next;
  State slip_fit_pred = State::Zero();

  if (!robust) {
    if (!meas_ok) {
      reasons |= drift_reason::kNonFinite;
    } else {
      const CheckResult r = paperChecks(meas, prev, u, t_s);
      reasons |= r.reasons;
      v.position_innovation_m = r.pos_innov_m;
      v.heading_innovation_rad = r.heading_innov_rad;
      v.position_gate_m = p.eps_xy_m;
      v.heading_gate_rad = (1 + p.gamma) * std::fabs(m.yaw_rate_rps) * t_s;
    }
    accept = reasons == drift_reason::kNone;
  } else {
    // Error the prediction may carry: what dead reckoning accumulated plus this step's share.
    const Scalar speed_allow =
        (use_odo ? p.speed_err_mps : p.speed_err_no_odo_mps) + p.speed_err_frac * std::fabs(m.speed_mps);
    const Scalar yaw_allow = use_odo ? p.yaw_rate_err_rps : p.yaw_rate_err_no_odo_rps;
    const Scalar slip = slipAllow(m);
    // The prediction from prev: a fix (zero uncertainty, base yaw rate = its sample) or the
    // dead-reckoned pose with what the track accumulated since its base fix.
    TrackUnc unc0 = dead_reckoning_ ? unc_ : TrackUnc{};
    if (!dead_reckoning_) {
      unc0.base_valid = last_odo_valid_ && use_odo;
      unc0.base_yaw_rate_rps = last_odo_.yaw_rate_rps;
    }
    unc_next = grow(unc0, use_odo, odo, speed_allow, yaw_allow, slip, t_s, m.dist_m);
    // One period from a fix: the per-step gates (tight re-acquisition, step consistency).
    TrackUnc step0;
    step0.base_valid = m.two_samples;
    step0.base_yaw_rate_rps = last_odo_.yaw_rate_rps;
    const TrackUnc step_unc = grow(step0, use_odo, odo, speed_allow, yaw_allow, slip, t_s, m.dist_m);
    const Scalar step_pos_unc = step_unc.pos_m, step_head_unc = step_unc.heading();
    // The anchor track: the last fix taken while the CUSUM sums were quiet, carried on by
    // the same prediction, with its own uncertainty.
    if (anchor_valid_) {
      anchor_pred = predict(anchor_, u, odo, m, t_s, ref);
      anchor_unc_next = grow(anchor_unc_, use_odo, odo, speed_allow, yaw_allow, slip, t_s, m.dist_m);
    }

    // Step-to-step consistency with the previous raw fix; feeds the CUSUM when it passes.
    bool step_ok = false;
    if (meas_ok && last_meas_valid_) {
      const State pred_last = predict(last_meas_, u, odo, m, t_s, ref);
      const CheckResult sc = robustChecks(meas, last_meas_, pred_last, m.speed_mps,
                                          robustGates(m, t_s, step_pos_unc, step_head_unc));
      step_ok = sc.reasons == drift_reason::kNone;
      if (step_ok && use_odo) updateInnovationTests(meas, pred_last, m, t_s);
      // A fix that breaks the chain while dead reckoning starts a new one: the sums measured
      // the old chain (e.g. a ramp that has just stopped), not this one.
      if (!step_ok && dead_reckoning_) restartInnovationTests(t_s);
      // The slip model learns only from fixes the slow-drift tests find quiet, so a ramp that
      // correlates with v r for a while is not absorbed into the gains.
      if (step_ok && m.two_samples && p.slip_model && !dead_reckoning_ &&
          cusumRatio() < p.slip_adapt_max_cusum_ratio) {
        slip_fit = true;
        slip_fit_pred = predict(last_meas_, u, odo, m, t_s, ref, false);
      }
    }
    v.cusum_ratio = cusumRatio();
    v.variance_ratio = varianceRatio(t_s);

    if (!meas_ok) {
      reasons |= drift_reason::kNonFinite;
    } else {
      const Gates g = robustGates(m, t_s, unc_next.pos_m, unc_next.heading());
      const CheckResult r = robustChecks(meas, prev, pred, m.speed_mps, g);
      v.position_innovation_m = r.pos_innov_m;
      v.heading_innovation_rad = r.heading_innov_rad;
      v.position_gate_m = g.pos_m;
      v.heading_gate_rad = g.heading_rad;
      reasons |= r.reasons;
      if (v.cusum_ratio > 1) reasons |= drift_reason::kInnovationCusum;
      if (v.variance_ratio > p.variance_ratio_threshold) reasons |= drift_reason::kInnovationVariance;
      if (!dead_reckoning_) {
        accept = reasons == drift_reason::kNone;
      } else if (reasons != drift_reason::kNone) {
        consistent_count_ = 0;
      } else {  // plausible against the dead-reckoned pose: count consistent fixes
        consistent_count_ = (consistent_count_ > 0 && step_ok) ? consistent_count_ + 1 : 1;
        // Inside the un-widened gate the fix agrees with the dead-reckoned pose as closely as
        // with a fresh fix: nothing to confirm.
        const CheckResult tight = robustChecks(meas, prev, pred, m.speed_mps,
                                               robustGates(m, t_s, step_pos_unc, step_head_unc));
        accept = consistent_count_ >= p.reacquire_count || tight.reasons == drift_reason::kNone;
        if (!accept) reasons |= drift_reason::kReacquirePending;
      }
    }
  }

  if (accept && slip_fit) updateSlipModel(meas, slip_fit_pred, odo, m, t_s);
  // A slow drift is flagged only once its sums have built up: the fixes accepted since the
  // sums were last quiet are already drifted. Dead reckoning then starts from the anchor track.
  const bool cusum_alarm = (reasons & drift_reason::kInnovationCusum) != 0;
  const bool rollback = robust && !accept && !dead_reckoning_ && cusum_alarm && anchor_valid_ &&
                        anchor_age_s_ + t_s <= p.rollback_max_age_s && allFinite(anchor_pred.data(), kNx);
  if (accept) {
    // No restart of the innovation tests here: a chain that broke while dead reckoning was
    // restarted above; one that did not is the same chain (e.g. a ramp still running).
    v.estimate = meas;
    dead_reckoning_ = false;
    dr_time_s_ = dr_dist_m_ = 0;
    unc_ = TrackUnc{};
    consistent_count_ = 0;
  } else {
    v.estimate = rollback ? anchor_pred : pred;  // eq. 21
    if (rollback) {
      unc_next = anchor_unc_next;
      v.rolled_back = true;
    }
    if (!dead_reckoning_) {
      dead_reckoning_ = true;
      dr_time_s_ = dr_dist_m_ = 0;
      consistent_count_ = 0;
    }
    dr_time_s_ += t_s;
    dr_dist_m_ += m.dist_m;
    unc_ = unc_next;
    const Scalar tol = static_cast<Scalar>(1e-4);  // sums of periods must reach the budget
    if (robust && (dr_time_s_ >= p.dr_budget_time_s * (1 - tol) ||
                   dr_dist_m_ >= p.dr_budget_distance_m * (1 - tol))) {
      reasons |= drift_reason::kDeadReckonBudget;
      safe_stop_latched_ = true;
    }
  }
  if (robust) {  // the anchor: a quiet accepted fix restarts it, otherwise it is carried on
    const bool quiet = v.cusum_ratio <= p.rollback_quiet_cusum_ratio;
    if (accept && (quiet || !anchor_valid_ || anchor_age_s_ + t_s > p.rollback_max_age_s)) {
      anchor_ = meas;
      anchor_valid_ = true;
      anchor_age_s_ = 0;
      anchor_unc_ = TrackUnc{};
      anchor_unc_.base_valid = use_odo;
      anchor_unc_.base_yaw_rate_rps = odo.yaw_rate_rps;
    } else if (!accept) {  // dead reckoning: the estimate is the anchor's continuation
      anchor_ = v.estimate;
      anchor_valid_ = allFinite(v.estimate.data(), kNx);
      anchor_age_s_ += t_s;
      anchor_unc_ = unc_;
    } else if (anchor_valid_) {
      anchor_ = anchor_pred;
      anchor_valid_ = allFinite(anchor_pred.data(), kNx);
      anchor_age_s_ += t_s;
      anchor_unc_ = anchor_unc_next;
    }
  }
  last_meas_valid_ = meas_ok;
  if (meas_ok) last_meas_ = meas;
  last_odo_valid_ = use_odo;
  if (use_odo) last_odo_ = odo;

  v.drifted = !accept;
  v.reasons = reasons;
  v.dead_reckon_time_s = dr_time_s_;
  v.dead_reckon_distance_m = dr_dist_m_;
  v.safe_stop_requested = safe_stop_latched_;
  v.reacquire_progress = consistent_count_;
  return v;
}

}  // namespace lmpc
