// The product's localization drift supervisor: the paper's checks (Section 3.1) made robust
// with odometry, noise floors, a widening gate, slow-drift tests, re-acquisition and a
// dead-reckoning budget, identified slacks and separate position and heading channels
// (docs/supervisor.md, deviations 1-17, "States"). The position channel's state machine:
//
//   Trusting ------ fix fails a check ------------------------> DeadReckoning
//       ^            (CUSUM alarm: start from the anchor track)      |   ^
//       |                                                            |   | implausible fix
//       +---- fix inside the un-widened gate --------------------+   v   |
//       +---- reacquire_count consistent plausible fixes ---- Reacquiring
//
// Beside it the heading channel (Measured / Predicted: a fix whose position agrees keeps it while
// its heading is replaced). transitions() is the one place that changes either. The safe-stop
// request is a latch beside both: set when dead reckoning or a predicted heading reaches its
// budget, cleared by reset() and restart() (a restart after a safe stop keeps the states).
// Pure math: time comes in as period_s, state lives in the object, nothing is allocated.
#pragma once

#include <cmath>
#include <cstdint>

#include "control/bicycle.hpp"
#include "control/drift_supervisor_params.hpp"
#include "control/location_estimator.hpp"
#include "control/paper_supervisor.hpp"
#include "control/scalar.hpp"

namespace lmpc {

// The position channel.
enum class TrustState : std::uint8_t {
  Trusting,       // the last fix's position was accepted: it is the estimate's
  DeadReckoning,  // fixes rejected: the estimate is the odometry prediction
  Reacquiring,    // dead reckoning, with plausible fixes collected towards reacquire_count
};

// The heading channel, beside it: a fix whose position agrees but whose heading does not keeps
// its position, and the heading is carried on by the yaw rate (docs/supervisor.md, "Channels").
enum class HeadingState : std::uint8_t {
  Measured,   // the estimate's heading is the fix's
  Predicted,  // the estimate's heading is the prediction's (yaw-rate integration)
};

class RobustSupervisor {
 public:
  explicit RobustSupervisor(const KinematicBicycle& model, const SupervisorParams& params = {})
      : estimator_(model), params_(params) {}

  const SupervisorParams& params() const { return params_; }
  const LocationEstimator& estimator() const { return estimator_; }
  TrustState state() const { return state_; }
  HeadingState headingState() const { return heading_state_; }
  bool deadReckoning() const { return state_ != TrustState::Trusting; }
  // Slip model gains now: k_lat (rad per m/s^2 of v r) and k_yaw_accel (s).
  Scalar slipLatGain() const { return slip_gain_[0]; }
  // Identified wheel-speed scale (ground speed over wheel speed) and its standard deviation.
  Scalar speedScale() const { return speed_scale_; }
  Scalar speedScaleSigma() const { return std::sqrt(speed_scale_var_); }
  Scalar slipYawAccelGain() const { return slip_gain_[1]; }

  // Forgets all history, including a latched safe-stop request.
  void reset() { *this = RobustSupervisor(estimator_.model(), params_); }
  // The local frame moved (a re-anchored GNSS frame paired with its route, docs/can.md "Frame
  // epochs"): every stored position is moved by (dx_m, dy_m); gates, tests and bounds are
  // differences and stay. Nothing is judged: the car did not move.
  void moveFrame(Scalar dx_m, Scalar dy_m) {
    last_meas_(kX) += dx_m;
    last_meas_(kY) += dy_m;
    anchor_(kX) += dx_m;
    anchor_(kY) += dy_m;
  }

  // A restart after a safe stop, from where the car stands (Lmpc::restart; docs/supervisor.md
  // "Restart"): the safe-stop latch and the budgets are cleared, everything known about the pose
  // is kept (states, tracks and their uncertainties, test sums, anchor, identified slacks). The
  // fixes after it are judged against the pose carried through the stop like any other: a
  // drifted first fix is rejected as it would have been before the stop, not taken as the start.
  // Until a fix is accepted every verdict carries drift_reason::kRestartUnconfirmed. The hold
  // on fixes after a slow-drift alarm is released: it keeps a ramp still running out while the
  // car drives, and the car has stood since; the ordinary re-acquisition count applies.
  void restart() {
    slow_drift_hold_ = false;
    safe_stop_latched_ = false;
    dr_time_s_ = dr_dist_m_ = 0;
    heading_time_s_ = 0;
    coast_time_s_ = coast_dist_m_ = 0;
    restart_unconfirmed_ = true;
  }
  bool restartUnconfirmed() const { return restart_unconfirmed_; }
  // Bound on the estimate's position error: 0 while Trusting, the dead-reckoned track's while not.
  Scalar positionBound_m() const { return state_ == TrustState::Trusting ? Scalar(0) : unc_.pos_m; }

  // meas: GNSS pose chi_meas(k); prev: the estimate this supervisor returned last step;
  // u_in: input applied over the last period; odo: odometry of the last period; ref: the
  // reference point of eq. 22 for PredictionModel::Linearized without odometry (or nullptr).
  // Kept out of line: the Cortex-M7 timing (tools/timing/m7_icount.py) starts at its entry.
  // fix NoNewFix (a step between two fixes of a slower GNSS, meas_in ignored): while Trusting the
  // estimate is predicted like dead reckoning but the verdict is not drifted and no budget runs;
  // the prediction's uncertainty grows until the next fix widens its gates by it, and the
  // step-to-step tests span the whole gap. Should dead reckoning follow (a missing or rejected
  // fix), its budget counts from the last fix, these steps included. While dead reckoning
  // NoNewFix is a dead-reckoned step (the budget runs) that neither confirms nor breaks the chain
  // of consistent fixes towards reacquire_count: the previous fix is carried on over the gap as
  // while Trusting, so the next fix is checked step to step against it. (Counted as an
  // inconsistent fix, it reset the chain in four of five steps of a 10 Hz GNSS at a 20 ms loop:
  // no dead reckoning there ever ended before its budget, docs/vehicle.md.)
  [[gnu::noinline]] inline SupervisorVerdict update(const State& meas_in, const State& prev, const Input& u_in,
                                                    const Odometry& odo, Scalar period_s, const LinearizationPoint* ref,
                                                    FixInput fix = FixInput::Measured);
  Scalar timeBetweenFixes_s() const { return coast_time_s_; }  // steps predicted since the last fix (Trusting)

 private:
  struct Motion {  // what the prediction assumes over this period
    Scalar speed_mps, yaw_rate_rps, dist_m;
    bool odo;
    bool two_samples;  // odometry at both ends of the period: linear v, r (and slip) over it
    bool modelled;      // a channel is a model's value (Odometry::speed_modelled / yaw_rate_modelled)
    bool yaw_modelled;
    Scalar lat_accel_mps2;        // largest |v r| of the two samples
    Scalar yaw_accel_rps2;        // (r1 - r0) / T, 0 with one sample
    Scalar beta0_rad, beta1_rad;  // modelled rear-axle sideslip at both ends
  };
  struct Gates {
    Scalar pos_m, heading_rad, behind_m;
  };
  struct CheckResult {
    std::uint16_t reasons;
    Scalar pos_innov_m, heading_innov_rad;
  };
  // Uncertainty of a dead-reckoned track: position bound, accumulated gyro-bias heading bound,
  // the sample-age heading bound of its last step, and the yaw rate at its base fix.
  struct TrackUnc {
    Scalar pos_m = 0, head_gyro_rad = 0, head_age_rad = 0, base_yaw_rate_rps = 0;
    bool base_valid = false;
    Scalar heading() const { return head_gyro_rad + head_age_rad; }
  };
  // Everything one step works out before it decides: the period, the motion, the predictions
  // and their uncertainties, and what the checks found.
  struct StepContext {
    Scalar t_s = 0;
    Scalar gap_s = 0;  // since the previous fix: t_s plus the steps between fixes
    bool meas_ok = false;
    State meas = State::Zero();
    Input u = Input::Zero();
    Odometry odo{};
    bool use_odo = false;
    Motion m{};
    State pred = State::Zero();         // from prev (eqs. 22-23 with odometry)
    TrackUnc unc_next;                  // of pred
    Scalar step_pos_unc = 0, step_head_unc = 0;  // one period from a fix
    TrackUnc step_unc_next;             // the step-to-step track's, grown over this period
    bool between = false;               // NoNewFix: a step between two fixes of a slower GNSS
    State anchor_pred = State::Zero();  // the anchor track, one period on
    TrackUnc anchor_unc_next;
    bool step_ok = false;               // position step-to-step consistent with the previous fix
    bool slip_fit = false;              // this fix updates the slip model once accepted
    State slip_fit_pred = State::Zero();
    State pred_last = State::Zero();    // from the previous fix (the step-to-step prediction)
    Scalar speed_allow = 0, yaw_allow = 0, slip = 0;
  };
  // What the checks decided about this fix, before the state machine acts on it.
  struct Decision {
    std::uint16_t reasons = drift_reason::kNone;
    bool plausible = false;  // the position passes every check (against the widened gate while dead reckoning)
    bool heading_ok = false; // the heading passes its check and its slow-drift test
    bool tight = false;      // passes the un-widened gates around the prediction
    bool accept = false;     // the position is accepted
  };

  Motion motionOver(const Input& u, const Odometry& odo, bool use_odo, Scalar t_s) const;
  State predict(const State& from, const Input& u, const Odometry& odo, const Motion& m, Scalar t_s,
                const LinearizationPoint* ref, bool with_slip = true) const;
  static CheckResult robustChecks(const State& meas, const State& base, const State& pred, Scalar speed_mps,
                                  const Gates& g);
  Gates robustGates(const Motion& m, Scalar t_s, Scalar pos_unc_next, Scalar heading_unc_next) const;
  Scalar slipAllow(const Motion& m) const;
  Scalar sampleAgeHeadingUnc(bool use_odo, const Odometry& odo, bool base_valid, Scalar base_yaw_rate) const;
  TrackUnc grow(const TrackUnc& t0, const StepContext& c) const;
  Scalar slipAt(Scalar v_mps, Scalar r_rps, Scalar yaw_accel_rps2) const;
  void updateSlipModel(const State& meas, const State& pred_noslip, const Odometry& odo, const Motion& m,
                       Scalar t_s);
  void updateSpeedScale(const State& meas, const State& pred_last, Scalar t_s);
  void updateInnovationTests(const State& meas, const State& pred_from_last, const Motion& m, Scalar t_s);
  void restartInnovationTests(Scalar t_s);
  Scalar cusumRatio() const;
  Scalar cusumRatio(int first, int last) const;
  Scalar varianceRatio(Scalar t_s) const;
  Scalar whiteNoiseVariance(Scalar t_s) const;

  void predictTracks(StepContext& c, const State& prev, const LinearizationPoint* ref) const;
  void checkStepConsistency(StepContext& c, const LinearizationPoint* ref);
  void carryStepBase(const StepContext& c, const LinearizationPoint* ref);
  Decision decide(const StepContext& c, const State& prev, SupervisorVerdict& v);
  void transitions(const StepContext& c, Decision& d, SupervisorVerdict& v);
  void carryAnchor(const StepContext& c, const Decision& d, const SupervisorVerdict& v);
  SupervisorVerdict betweenFixes(StepContext& c, const State& prev, const LinearizationPoint* ref);

  LocationEstimator estimator_;
  SupervisorParams params_;
  TrustState state_ = TrustState::Trusting;
  HeadingState heading_state_ = HeadingState::Measured;
  Scalar heading_time_s_ = 0;   // since the heading was last measured
  TrackUnc heading_unc_;        // bounds on the predicted heading's error while Predicted (pos_m unused)
  Scalar dr_time_s_ = 0;
  Scalar dr_dist_m_ = 0;
  TrackUnc unc_;  // bounds on the dead-reckoned pose's error
  int consistent_count_ = 0;
  // Dead reckoning that a slow-drift alarm started: its fixes are re-taken only inside the
  // un-widened gate until their chain breaks (the drift ended with a jump back).
  bool slow_drift_hold_ = false;
  // Heading channel: the last fix's own heading, and whether the fixes' headings broke their
  // step-to-step chain since the heading became Predicted.
  Scalar last_raw_heading_rad_ = 0;
  bool heading_chain_broken_ = false;
  bool last_meas_valid_ = false;
  State last_meas_ = State::Zero();  // last finite raw measurement, for step consistency
  Scalar cusum_pos_[3] = {0, 0, 0};
  Scalar cusum_neg_[3] = {0, 0, 0};
  Scalar innov_mean_[2] = {0, 0};
  Scalar innov_var_[2] = {0, 0};
  Scalar variance_time_s_ = 0;  // time the variance has been fed, for its warm-up
  Scalar coast_time_s_ = 0;  // steps between fixes since the last fix (Trusting)
  Scalar coast_dist_m_ = 0;
  TrackUnc coast_unc_;       // bounds on the predicted pose's error over them
  bool safe_stop_latched_ = false;
  bool restart_unconfirmed_ = false;  // restart() and no fix accepted since
  bool started_ = false;         // false until the first call after reset()
  bool last_odo_valid_ = false;  // odometry sample of the previous call, for linear v, r
  Odometry last_odo_{};
  bool anchor_valid_ = false;  // anchor track for the roll-back on a CUSUM alarm
  State anchor_ = State::Zero();
  Scalar anchor_age_s_ = 0;  // time since the anchor was a fix
  TrackUnc anchor_unc_;      // bounds on the anchor track's error
  Scalar speed_scale_ = 1;
  Scalar speed_scale_var_ = params_.speed_err_frac * params_.speed_err_frac;
  Scalar slip_gain_[2] = {params_.slip_per_lat_accel_rad_per_mps2, params_.slip_yaw_accel_gain_s};
  Scalar slip_cov_[2][2] = {
      {params_.slip_gain_sigma_rad_per_mps2 * params_.slip_gain_sigma_rad_per_mps2, 0},
      {0, params_.slip_yaw_accel_sigma_s * params_.slip_yaw_accel_sigma_s}};
};

// ---- prediction ---------------------------------------------------------------------------

inline RobustSupervisor::Motion RobustSupervisor::motionOver(const Input& u, const Odometry& odo, bool use_odo,
                                                            Scalar t_s) const {
  Motion m;
  m.odo = use_odo;
  m.yaw_modelled = use_odo && odo.yaw_rate_modelled;
  m.modelled = m.yaw_modelled || (use_odo && odo.speed_modelled);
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
  return m;
}

inline State RobustSupervisor::predict(const State& from, const Input& u, const Odometry& odo, const Motion& m,
                                       Scalar t_s, const LinearizationPoint* ref, bool with_slip) const {
  State p;
  if (m.odo && m.two_samples)
    p = estimator_.predictOdometry(from, last_odo_, odo, with_slip ? m.beta0_rad : Scalar(0),
                                   with_slip ? m.beta1_rad : Scalar(0), t_s);
  else if (m.odo)
    p = estimator_.predictOdometry(from, odo, t_s);
  else
    return supervision::predictCommanded(estimator_, params_, from, u, ref, t_s);
  return allFinite(p.data(), kNx) ? p : from;
}

// Slip of the model at one odometry sample; yaw acceleration is the period's.
inline Scalar RobustSupervisor::slipAt(Scalar v_mps, Scalar r_rps, Scalar yaw_accel_rps2) const {
  if (!params_.slip_model) return 0;
  const Scalar b = -slip_gain_[0] * v_mps * r_rps + slip_gain_[1] * yaw_accel_rps2;
  return clamp(b, -params_.slip_max_rad, params_.slip_max_rad);
}

// ---- checks and gates -----------------------------------------------------------------------

// Robust checks of meas against pred (predicted from base) with the given gates.
inline RobustSupervisor::CheckResult RobustSupervisor::robustChecks(const State& meas, const State& base,
                                                                    const State& pred, Scalar speed_mps,
                                                                    const Gates& g) {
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
inline RobustSupervisor::Gates RobustSupervisor::robustGates(const Motion& m, Scalar t_s, Scalar pos_unc_next,
                                                             Scalar heading_unc_next) const {
  const SupervisorParams& p = params_;
  const Scalar sig_pos = std::sqrt(2 * p.gnss_pos_sigma_m * p.gnss_pos_sigma_m +
                                   (p.odo_speed_sigma_mps * t_s) * (p.odo_speed_sigma_mps * t_s));
  const Scalar sig_head = std::sqrt(2 * p.gnss_heading_sigma_rad * p.gnss_heading_sigma_rad +
                                    (p.odo_yaw_rate_sigma_rps * t_s) * (p.odo_yaw_rate_sigma_rps * t_s));
  const Scalar allow = m.odo && !m.yaw_modelled ? p.heading_rate_allow_rps : p.heading_rate_allow_no_odo_rps;
  Gates g;
  g.pos_m = std::fmax(p.eps_xy_m, p.n_sigma * sig_pos + pos_unc_next);
  g.heading_rad = p.gamma * std::fabs(m.yaw_rate_rps * t_s) + p.n_sigma * sig_head + allow * t_s +
                  heading_unc_next;  // eq. 12 with a noise floor
  g.behind_m = p.n_sigma * static_cast<Scalar>(std::sqrt(2.0)) * p.gnss_pos_sigma_m + pos_unc_next;
  return g;
}

// Bound on the sideslip the prediction does not model: the slip model's residual with two
// odometry samples, the whole linear slip otherwise.
// Beyond slip_linear_lat_accel_mps2 the tyres leave their linear range and the slip grows faster
// than any linear model: slip_sat_per_lat_accel_rad_per_mps2 per m/s^2 above it, in both cases.
inline Scalar RobustSupervisor::slipAllow(const Motion& m) const {
  const SupervisorParams& p = params_;
  const Scalar sat = p.slip_sat_per_lat_accel_rad_per_mps2 * std::fmax(0, m.lat_accel_mps2 - p.slip_linear_lat_accel_mps2);
  if (m.odo && m.two_samples && p.slip_model)
    return p.slip_base_rad + p.slip_err_per_lat_accel_rad_per_mps2 * m.lat_accel_mps2 +
           p.slip_err_per_yaw_accel_s * std::fabs(m.yaw_accel_rps2) + sat;
  return p.slip_base_rad + p.slip_per_lat_accel_rad_per_mps2 * m.lat_accel_mps2 + sat;
}

// Heading error from odometry samples that are up to tau = odo_sample_age_s old while looking
// fresh: integrating r(t - tau) instead of r(t) from the base pose to the end t1 of a stretch
// of late samples misses tau (r(base) - r(t1)) of heading (up to O(tau^2 r_dot)). It does not
// accumulate with time, but t1 is unknown: the track keeps the largest value seen (grow()).
inline Scalar RobustSupervisor::sampleAgeHeadingUnc(bool use_odo, const Odometry& odo, bool base_valid,
                                                    Scalar base_yaw_rate) const {
  if (!use_odo || !base_valid) return 0;
  return params_.odo_sample_age_s * std::fabs(odo.yaw_rate_rps - base_yaw_rate);
}

// One period more of a track: yaw_allow T of gyro bias, the sample-age bound against its base,
// and the position growth from the speed error and the mean heading bound over the period.
inline RobustSupervisor::TrackUnc RobustSupervisor::grow(const TrackUnc& t0, const StepContext& c) const {
  TrackUnc t = t0;
  t.head_gyro_rad = t0.head_gyro_rad + c.yaw_allow * c.t_s;
  t.head_age_rad =
      std::fmax(t0.head_age_rad, sampleAgeHeadingUnc(c.use_odo, c.odo, t0.base_valid, t0.base_yaw_rate_rps));
  t.pos_m = t0.pos_m + c.speed_allow * c.t_s + ((t0.heading() + t.heading()) / 2 + c.slip) * c.m.dist_m;
  return t;
}

// ---- slip model and slow-drift tests ---------------------------------------------------------

// One recursive-least-squares step of the slip gains from the chord of an accepted,
// step-consistent fix: beta_meas = chord direction of the fix minus that of the slip-free
// prediction from the previous fix, regressors [-mean(v r), r_dot]. Bounded gains, bounded
// covariance (no wind-up on straights).
inline void RobustSupervisor::updateSlipModel(const State& meas, const State& pred_noslip, const Odometry& odo,
                                              const Motion& m, Scalar t_s) {
  const SupervisorParams& p = params_;
  const Scalar mx = meas(kX) - last_meas_(kX), my = meas(kY) - last_meas_(kY);
  const Scalar px = pred_noslip(kX) - last_meas_(kX), py = pred_noslip(kY) - last_meas_(kY);
  const Scalar chord = std::sqrt(px * px + py * py);
  if (chord < p.slip_min_chord_m || m.speed_mps <= 0) return;
  const Scalar y = wrapAngle(std::atan2(my, mx) - std::atan2(py, px));
  const Scalar x[2] = {-(last_odo_.wheel_speed_mps * last_odo_.yaw_rate_rps + odo.wheel_speed_mps * odo.yaw_rate_rps) / 2,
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

// One recursive-least-squares step of the wheel-speed scale from the chord of an accepted,
// step-consistent fix: the measured chord projected on the predicted one over the predicted
// length is 1 + (scale error). Forgetting time speed_scale_adapt_time_s, bounded scale and
// variance (the prior speed_err_frac^2 at most).
inline void RobustSupervisor::updateSpeedScale(const State& meas, const State& pred_last, Scalar t_s) {
  const SupervisorParams& p = params_;
  const Scalar px = pred_last(kX) - last_meas_(kX), py = pred_last(kY) - last_meas_(kY);
  const Scalar chord = std::sqrt(px * px + py * py);
  if (chord < p.slip_min_chord_m) return;
  const Scalar along = ((meas(kX) - last_meas_(kX)) * px + (meas(kY) - last_meas_(kY)) * py) / chord;
  const Scalar e = along / chord - 1;
  const Scalar sig = static_cast<Scalar>(std::sqrt(2.0)) * p.gnss_pos_sigma_m / chord;
  const Scalar lambda = p.speed_scale_adapt_time_s > t_s ? 1 - t_s / p.speed_scale_adapt_time_s : Scalar(0.5);
  const Scalar denom = lambda * sig * sig + speed_scale_var_;
  if (!(denom > 0) || !std::isfinite(e)) return;
  const Scalar k = speed_scale_var_ / denom;
  speed_scale_ = clamp(speed_scale_ * (1 + k * e), 1 - p.speed_scale_max, 1 + p.speed_scale_max);
  speed_scale_var_ = std::fmin((1 - k) * speed_scale_var_ / lambda, p.speed_err_frac * p.speed_err_frac);
}

inline Scalar RobustSupervisor::whiteNoiseVariance(Scalar t_s) const {
  return 2 * params_.gnss_pos_sigma_m * params_.gnss_pos_sigma_m +
         (params_.odo_speed_sigma_mps * t_s) * (params_.odo_speed_sigma_mps * t_s);
}

// One step of the innovation tests on the step-to-step innovation, expressed in the frame of
// the previous fix: two-sided CUSUMs (longitudinal, lateral, heading) for drifts under the
// per-step gate, and an exponentially weighted variance for random walks.
inline void RobustSupervisor::updateInnovationTests(const State& meas, const State& pred_from_last, const Motion& m,
                                                    Scalar t_s) {
  const SupervisorParams& p = params_;
  const Scalar c = std::cos(last_meas_(kPhi)), s = std::sin(last_meas_(kPhi));
  const Scalar ex = meas(kX) - pred_from_last(kX), ey = meas(kY) - pred_from_last(kY);
  const Scalar e[3] = {c * ex + s * ey, -s * ex + c * ey, wrapAngle(meas(kPhi) - pred_from_last(kPhi))};
  const Scalar v = std::fabs(m.speed_mps);
  const Scalar k[3] = {(p.cusum_along_slack_mps + p.cusum_identified_sigmas * speedScaleSigma() * v) * t_s,
                       (p.cusum_slack_mps + (slipAllow(m) - p.slip_base_rad) * v) * t_s, p.cusum_yaw_slack_rps * t_s};
  const Scalar h[3] = {p.cusum_threshold_m, p.cusum_threshold_m, p.cusum_yaw_threshold_rad};
  for (int i = 0; i < 3; ++i) {  // clamp at 2h: recovery after a drift stops is bounded
    cusum_pos_[i] = clamp(cusum_pos_[i] + e[i] - k[i], 0, 2 * h[i]);
    cusum_neg_[i] = clamp(cusum_neg_[i] - e[i] - k[i], 0, 2 * h[i]);
  }
  // Mean removed first, so a steady sideslip does not count as noise.
  const Scalar alpha = p.variance_window_s > t_s ? t_s / p.variance_window_s : Scalar(1);
  const Scalar sig2 = whiteNoiseVariance(t_s);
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
inline void RobustSupervisor::restartInnovationTests(Scalar t_s) {
  const Scalar sig2 = whiteNoiseVariance(t_s);
  for (int i = 0; i < 3; ++i) cusum_pos_[i] = cusum_neg_[i] = 0;
  for (int i = 0; i < 2; ++i) {
    innov_mean_[i] = 0;
    innov_var_[i] = sig2;
  }
}

// Largest CUSUM sum over its threshold among axes first..last (0, 1 position; 2 heading).
inline Scalar RobustSupervisor::cusumRatio(int first, int last) const {
  const Scalar h[3] = {params_.cusum_threshold_m, params_.cusum_threshold_m, params_.cusum_yaw_threshold_rad};
  Scalar r = 0;
  for (int i = first; i <= last; ++i) r = std::fmax(r, std::fmax(cusum_pos_[i], cusum_neg_[i]) / h[i]);
  return r;
}

inline Scalar RobustSupervisor::cusumRatio() const { return cusumRatio(0, 2); }

inline Scalar RobustSupervisor::varianceRatio(Scalar t_s) const {
  if (variance_time_s_ < params_.variance_window_s) return 0;  // still warming up
  return (innov_var_[0] + innov_var_[1]) / (2 * whiteNoiseVariance(t_s));
}

// ---- one step ---------------------------------------------------------------------------------

// The prediction from prev (a fix: zero uncertainty, base yaw rate = its sample; or the
// dead-reckoned pose with what the track accumulated since its base fix), the one-period
// uncertainty from a fix, and the anchor track carried on by the same prediction.
inline void RobustSupervisor::predictTracks(StepContext& c, const State& prev, const LinearizationPoint* ref) const {
  const SupervisorParams& p = params_;
  c.pred = predict(prev, c.u, c.odo, c.m, c.t_s, ref);  // eqs. 22-23
  c.speed_allow = (c.use_odo && !c.odo.speed_modelled ? p.speed_err_mps : p.speed_err_no_odo_mps) +
                  p.speed_err_frac * std::fabs(c.m.speed_mps);
  c.yaw_allow = c.use_odo && !c.odo.yaw_rate_modelled ? p.yaw_rate_err_rps : p.yaw_rate_err_no_odo_rps;
  c.slip = slipAllow(c.m);
  TrackUnc unc0 = deadReckoning() ? unc_ : TrackUnc{};
  if (!deadReckoning()) {
    unc0.base_valid = last_odo_valid_ && c.use_odo;
    unc0.base_yaw_rate_rps = last_odo_.yaw_rate_rps;
    if (heading_state_ == HeadingState::Predicted) {  // a position fix, a predicted heading
      unc0.head_gyro_rad = heading_unc_.head_gyro_rad;
      unc0.head_age_rad = heading_unc_.head_age_rad;
      unc0.base_valid = heading_unc_.base_valid;
      unc0.base_yaw_rate_rps = heading_unc_.base_yaw_rate_rps;
    }
  }
  if (!deadReckoning() && coast_time_s_ > 0) unc0 = coast_unc_;  // the track since the last fix
  c.unc_next = grow(unc0, c);
  TrackUnc step0;
  step0.base_valid = c.m.two_samples;
  step0.base_yaw_rate_rps = last_odo_.yaw_rate_rps;
  if (coast_time_s_ > 0) step0 = coast_unc_;  // the previous fix was carried on over the gap
  const TrackUnc step_unc = grow(step0, c);
  c.step_unc_next = step_unc;
  c.step_pos_unc = step_unc.pos_m;
  c.step_head_unc = step_unc.heading();
  c.anchor_pred = c.pred;
  if (anchor_valid_) {
    c.anchor_pred = predict(anchor_, c.u, c.odo, c.m, c.t_s, ref);
    c.anchor_unc_next = grow(anchor_unc_, c);
  }
}

// Step-to-step consistency with the previous raw fix; feeds the slow-drift tests when it passes.
inline void RobustSupervisor::checkStepConsistency(StepContext& c, const LinearizationPoint* ref) {
  if (!c.meas_ok || !last_meas_valid_) return;
  const State pred_last = predict(last_meas_, c.u, c.odo, c.m, c.t_s, ref);
  c.pred_last = pred_last;
  if (heading_state_ == HeadingState::Predicted) {  // the fixes' own heading change against the yaw rate
    const Scalar turn = wrapAngle(pred_last(kPhi) - last_meas_(kPhi));
    const Scalar step_head = wrapAngle(c.meas(kPhi) - last_raw_heading_rad_ - turn);
    if (std::fabs(step_head) > robustGates(c.m, c.t_s, c.step_pos_unc, c.step_head_unc).heading_rad)
      heading_chain_broken_ = true;
  }
  const CheckResult sc = robustChecks(c.meas, last_meas_, pred_last, c.m.speed_mps,
                                      robustGates(c.m, c.t_s, c.step_pos_unc, c.step_head_unc));
  c.step_ok = (sc.reasons & ~drift_reason::kHeadingRate) == drift_reason::kNone;
  if (c.step_ok && c.use_odo && !c.m.modelled) updateInnovationTests(c.meas, pred_last, c.m, c.gap_s);
  // A fix that breaks the chain while dead reckoning starts a new one: the sums measured the
  // old chain (e.g. a ramp that has just stopped), not this one.
  if (!c.step_ok && deadReckoning()) {
    restartInnovationTests(c.t_s);
    slow_drift_hold_ = false;
  }
  // The slip model learns only from fixes the slow-drift tests find quiet, so a ramp that
  // correlates with v r for a while is not absorbed into the gains.
  if (c.step_ok && (sc.reasons & drift_reason::kHeadingRate) == 0 && c.m.two_samples && !c.m.modelled &&
      params_.slip_model && coast_time_s_ == 0 && !deadReckoning() && heading_state_ == HeadingState::Measured &&
      cusumRatio() < params_.slip_adapt_max_cusum_ratio) {
    c.slip_fit = true;
    c.slip_fit_pred = predict(last_meas_, c.u, c.odo, c.m, c.t_s, ref, false);
  }
}

// The checks of this fix against the prediction from prev (widened by the track's
// uncertainty) and the slow-drift tests; the diagnostics go into v.
inline RobustSupervisor::Decision RobustSupervisor::decide(const StepContext& c, const State& prev,
                                                           SupervisorVerdict& v) {
  Decision d;
  v.cusum_ratio = cusumRatio();
  v.variance_ratio = varianceRatio(c.t_s);
  if (!c.meas_ok) {
    d.reasons = drift_reason::kNonFinite;
    return d;
  }
  const Gates g = robustGates(c.m, c.t_s, c.unc_next.pos_m, c.unc_next.heading());
  const CheckResult r = robustChecks(c.meas, prev, c.pred, c.m.speed_mps, g);
  v.position_innovation_m = r.pos_innov_m;
  v.heading_innovation_rad = r.heading_innov_rad;
  v.position_gate_m = g.pos_m;
  v.heading_gate_rad = g.heading_rad;
  d.reasons = r.reasons;
  // A predicted heading is re-taken from a fix whose heading agrees with it as closely as a fresh
  // fix's would (the un-widened gate), or, once the fixes' headings broke their chain (the offset
  // ended with a jump back), inside the widened gate; the heading sums then restart. A heading
  // offset smaller than the widened gate is held out while its chain holds.
  if (heading_state_ == HeadingState::Predicted && (r.reasons & drift_reason::kHeadingRate) == 0) {
    const Gates tight = robustGates(c.m, c.t_s, c.step_pos_unc, c.step_head_unc);
    if (std::fabs(r.heading_innov_rad) <= tight.heading_rad || heading_chain_broken_) {
      cusum_pos_[2] = cusum_neg_[2] = 0;
    } else {
      d.reasons |= drift_reason::kHeadingRate;
    }
  }
  const bool cusum_position = cusumRatio(0, 1) > 1, cusum_heading = cusumRatio(2, 2) > 1;
  if (cusum_position || cusum_heading) d.reasons |= drift_reason::kInnovationCusum;
  if (v.variance_ratio > params_.variance_ratio_threshold) d.reasons |= drift_reason::kInnovationVariance;
  // Channels: the heading check and the heading CUSUM judge the heading alone; everything else
  // judges the position.
  d.heading_ok = (r.reasons & drift_reason::kHeadingRate) == 0 && !cusum_heading;
  const std::uint16_t position_reasons =
      d.reasons & static_cast<std::uint16_t>(~(drift_reason::kHeadingRate | drift_reason::kInnovationCusum));
  d.plausible = position_reasons == drift_reason::kNone && !cusum_position;
  if (d.plausible && deadReckoning()) {
    // Inside the un-widened gate the fix agrees with the dead-reckoned pose as closely as with
    // a fresh fix: nothing to confirm.
    const CheckResult tight = robustChecks(c.meas, prev, c.pred, c.m.speed_mps,
                                           robustGates(c.m, c.t_s, c.step_pos_unc, c.step_head_unc));
    d.tight = (tight.reasons & ~drift_reason::kHeadingRate) == drift_reason::kNone;
  }
  return d;
}

// The state machine: the only place state_ changes (docs/supervisor.md, "States").
inline void RobustSupervisor::transitions(const StepContext& c, Decision& d, SupervisorVerdict& v) {
  if (state_ == TrustState::Trusting) {
    d.accept = d.plausible;
  } else if (c.between) {
    // no fix this step: the chain towards reacquire_count is kept as it is
  } else if (!d.plausible) {
    consistent_count_ = 0;
  } else {  // plausible against the dead-reckoned pose: count consistent fixes
    consistent_count_ = (consistent_count_ > 0 && c.step_ok) ? consistent_count_ + 1 : 1;
    // A slow drift still running is step-consistent and, in a curve, inside the widened gate:
    // while its chain holds only the un-widened gate re-admits it.
    d.accept = (consistent_count_ >= params_.reacquire_count && !slow_drift_hold_) || d.tight;
    if (!d.accept) d.reasons |= drift_reason::kReacquirePending;
  }
  if (d.accept && c.slip_fit) {
    updateSlipModel(c.meas, c.slip_fit_pred, c.odo, c.m, c.t_s);
    updateSpeedScale(c.meas, c.pred_last, c.t_s);
  }
  // A slow drift is flagged only once its sums have built up: the fixes accepted since the
  // sums were last quiet are already drifted. Dead reckoning then starts from the anchor track.
  const bool cusum_alarm = (d.reasons & drift_reason::kInnovationCusum) != 0;
  const bool rollback = !d.accept && state_ == TrustState::Trusting && cusum_alarm && anchor_valid_ &&
                        anchor_age_s_ + c.t_s <= params_.rollback_max_age_s && allFinite(c.anchor_pred.data(), kNx);
  if (!d.accept && state_ == TrustState::Trusting && cusum_alarm) slow_drift_hold_ = true;
  if (d.accept) {
    slow_drift_hold_ = false;
    // No restart of the innovation tests here: a chain that broke while dead reckoning was
    // restarted above; one that did not is the same chain (e.g. a ramp still running).
    v.estimate = c.meas;
    state_ = TrustState::Trusting;
    dr_time_s_ = dr_dist_m_ = 0;
    consistent_count_ = 0;
    if (d.heading_ok) {
      heading_state_ = HeadingState::Measured;
      heading_time_s_ = 0;
      heading_unc_ = TrackUnc{};
      heading_chain_broken_ = false;
    } else {  // the position is the fix's, the heading the prediction's
      v.estimate(kPhi) = c.pred(kPhi);
      heading_state_ = HeadingState::Predicted;
      heading_time_s_ += c.t_s;
      heading_unc_ = c.unc_next;  // its heading parts, with the base of the last measured heading
      heading_unc_.pos_m = 0;
    }
    unc_ = TrackUnc{};
  } else {
    v.estimate = rollback ? c.anchor_pred : c.pred;  // eq. 21
    unc_ = rollback ? c.anchor_unc_next : c.unc_next;
    v.rolled_back = rollback;
    if (state_ == TrustState::Trusting) {  // from the last fix: steps between fixes before it count
      dr_time_s_ = coast_time_s_;
      dr_dist_m_ = coast_dist_m_;
      consistent_count_ = 0;
    }
    state_ = consistent_count_ > 0 ? TrustState::Reacquiring : TrustState::DeadReckoning;
    dr_time_s_ += c.t_s;
    dr_dist_m_ += c.m.dist_m;
    // A heading already predicted stays so (its time runs on): dead reckoning cannot reset it.
    if (heading_state_ == HeadingState::Predicted) heading_time_s_ += c.t_s;
  }
  const Scalar tol = static_cast<Scalar>(1e-4);  // sums of periods must reach the budget
  if (dr_time_s_ >= params_.dr_budget_time_s * (1 - tol) || dr_dist_m_ >= params_.dr_budget_distance_m * (1 - tol) ||
      heading_time_s_ >= params_.heading_budget_time_s * (1 - tol)) {
    d.reasons |= drift_reason::kDeadReckonBudget;
    safe_stop_latched_ = true;
  }
  if (d.accept) restart_unconfirmed_ = false;
  if (restart_unconfirmed_) d.reasons |= drift_reason::kRestartUnconfirmed;
  v.drifted = !d.accept || heading_state_ == HeadingState::Predicted;
  v.heading_predicted = heading_state_ == HeadingState::Predicted;
  v.heading_predicted_time_s = heading_time_s_;
  v.reasons = d.reasons;
}

// The anchor: a quiet accepted fix restarts it, otherwise it is carried on. A fix whose position
// was accepted with its heading replaced (Predicted) anchors with the estimate's heading: the
// anchor track is carried on from it, and a roll-back must not bring the rejected heading back
// (the 1-hour run, seed 2 at 3185 s: a 10 deg heading drift ended with a jump back, the position
// CUSUM fired, and the roll-back put the estimate on a track 10 deg off, 2.3 m from the road).
inline void RobustSupervisor::carryAnchor(const StepContext& c, const Decision& d, const SupervisorVerdict& v) {
  const bool quiet = v.cusum_ratio <= params_.rollback_quiet_cusum_ratio;
  if (d.accept && (quiet || !anchor_valid_ || anchor_age_s_ + c.t_s > params_.rollback_max_age_s)) {
    anchor_ = c.meas;
    if (heading_state_ == HeadingState::Predicted) anchor_(kPhi) = v.estimate(kPhi);
    anchor_valid_ = true;
    anchor_age_s_ = 0;
    anchor_unc_ = TrackUnc{};
    anchor_unc_.base_valid = c.use_odo;
    anchor_unc_.base_yaw_rate_rps = c.odo.yaw_rate_rps;
  } else if (!d.accept) {  // dead reckoning: the estimate is the anchor's continuation
    anchor_ = v.estimate;
    anchor_valid_ = allFinite(v.estimate.data(), kNx);
    anchor_age_s_ += c.t_s;
    anchor_unc_ = unc_;
  } else if (anchor_valid_) {
    anchor_ = c.anchor_pred;
    anchor_valid_ = allFinite(c.anchor_pred.data(), kNx);
    anchor_age_s_ += c.t_s;
    anchor_unc_ = c.anchor_unc_next;
  }
}

// A step between two fixes while dead reckoning: the previous fix, the base of the next fix's
// step-to-step check, is carried on by the prediction with the step track's uncertainty grown
// over the gap, as betweenFixes does while Trusting; the odometry is this step's.
inline void RobustSupervisor::carryStepBase(const StepContext& c, const LinearizationPoint* ref) {
  const State carried = predict(last_meas_, c.u, c.odo, c.m, c.t_s, ref);
  last_raw_heading_rad_ = wrapAngle(last_raw_heading_rad_ + wrapAngle(carried(kPhi) - last_meas_(kPhi)));
  last_meas_ = carried;
  last_meas_valid_ = allFinite(carried.data(), kNx);
  coast_unc_ = c.step_unc_next;
  coast_time_s_ += c.t_s;
  coast_dist_m_ += c.m.dist_m;
  last_odo_valid_ = c.use_odo;
  if (c.use_odo) last_odo_ = c.odo;
}

// A step between two fixes while Trusting: the estimate, the previous fix (the base of the
// step-to-step tests) and the anchor are carried on by the prediction, the uncertainty grows;
// no state changes, no budget runs (a predicted heading keeps its own time running).
inline SupervisorVerdict RobustSupervisor::betweenFixes(StepContext& c, const State& prev,
                                                        const LinearizationPoint* ref) {
  predictTracks(c, prev, ref);
  SupervisorVerdict v;
  v.estimate = c.pred;
  v.no_new_fix = true;
  if (last_meas_valid_) {
    const State carried = predict(last_meas_, c.u, c.odo, c.m, c.t_s, ref);
    last_raw_heading_rad_ = wrapAngle(last_raw_heading_rad_ + wrapAngle(carried(kPhi) - last_meas_(kPhi)));
    last_meas_ = carried;
  }
  if (anchor_valid_) {
    anchor_ = c.anchor_pred;
    anchor_valid_ = allFinite(c.anchor_pred.data(), kNx);
    anchor_age_s_ += c.t_s;
    anchor_unc_ = c.anchor_unc_next;
  }
  coast_unc_ = c.unc_next;
  coast_time_s_ += c.t_s;
  coast_dist_m_ += c.m.dist_m;
  if (heading_state_ == HeadingState::Predicted) heading_time_s_ += c.t_s;
  const Scalar tol = static_cast<Scalar>(1e-4);
  if (heading_time_s_ >= params_.heading_budget_time_s * (1 - tol)) {
    v.reasons |= drift_reason::kDeadReckonBudget;
    safe_stop_latched_ = true;
  }
  last_odo_valid_ = c.use_odo;
  if (c.use_odo) last_odo_ = c.odo;
  if (restart_unconfirmed_) v.reasons |= drift_reason::kRestartUnconfirmed;
  v.drifted = heading_state_ == HeadingState::Predicted;
  v.heading_predicted = v.drifted;
  v.heading_predicted_time_s = heading_time_s_;
  v.cusum_ratio = cusumRatio();
  v.variance_ratio = varianceRatio(c.t_s);
  v.dead_reckon_time_s = dr_time_s_;
  v.dead_reckon_distance_m = dr_dist_m_;
  v.safe_stop_requested = safe_stop_latched_;
  v.reacquire_progress = consistent_count_;
  return v;
}

SupervisorVerdict RobustSupervisor::update(const State& meas_in, const State& prev, const Input& u_in,
                                                  const Odometry& odo, Scalar period_s, const LinearizationPoint* ref,
                                                  FixInput fix) {
  StepContext c;
  const bool between = fix == FixInput::NoNewFix;
  c.meas_ok = !between && allFinite(meas_in.data(), kNx);
  c.meas = meas_in;
  if (c.meas_ok) c.meas(kPhi) = wrapAngle(c.meas(kPhi));
  c.use_odo = odometryUsable(odo);
  Odometry odo_scaled = odo;  // the wheel speed as ground speed: the identified scale applied
  odo_scaled.wheel_speed_mps = odo.wheel_speed_mps * speed_scale_;
  if (!allFinite(prev.data(), kNx)) {  // nothing to predict from: a finite fix restarts us
    const bool keep_latch = safe_stop_latched_;
    reset();
    safe_stop_latched_ = keep_latch;
    last_meas_valid_ = c.meas_ok;
    last_meas_ = c.meas_ok ? c.meas : State::Zero();
    last_odo_valid_ = c.use_odo;
    last_odo_ = odo;
    started_ = true;
    return supervision::restartVerdict(c.meas, c.meas_ok, prev, safe_stop_latched_);
  }
  c.t_s = supervision::checkedPeriod(started_, c.meas, c.meas_ok, prev, u_in,
                                     c.use_odo ? odo.wheel_speed_mps : u_in(kV), period_s, params_);
  started_ = true;
  c.u = allFinite(u_in.data(), kNu) ? u_in : Input::Zero();
  c.odo = odo_scaled;
  c.m = motionOver(c.u, odo_scaled, c.use_odo, c.t_s);
  c.gap_s = c.t_s + coast_time_s_;
  if (between && state_ == TrustState::Trusting && coast_time_s_ + c.t_s <= params_.dr_budget_time_s) {
    return betweenFixes(c, prev, ref);
  }
  c.between = between && state_ != TrustState::Trusting;
  predictTracks(c, prev, ref);
  checkStepConsistency(c, ref);
  SupervisorVerdict v;
  Decision d = decide(c, prev, v);
  transitions(c, d, v);
  carryAnchor(c, d, v);
  if (c.between && last_meas_valid_) {
    carryStepBase(c, ref);  // dead reckoning between two fixes: the step-to-step base goes on
    v.dead_reckon_time_s = dr_time_s_;
    v.dead_reckon_distance_m = dr_dist_m_;
    v.safe_stop_requested = safe_stop_latched_;
    v.reacquire_progress = consistent_count_;
    return v;
  }
  last_meas_valid_ = c.meas_ok;
  if (c.meas_ok) last_meas_ = c.meas;
  if (c.meas_ok) last_raw_heading_rad_ = c.meas(kPhi);
  if (c.meas_ok && heading_state_ == HeadingState::Predicted) last_meas_(kPhi) = v.estimate(kPhi);
  last_odo_valid_ = c.use_odo;
  if (c.use_odo) last_odo_ = odo_scaled;
  coast_time_s_ = coast_dist_m_ = 0;
  coast_unc_ = TrackUnc{};
  v.dead_reckon_time_s = dr_time_s_;
  v.dead_reckon_distance_m = dr_dist_m_;
  v.safe_stop_requested = safe_stop_latched_;
  v.reacquire_progress = consistent_count_;
  return v;
}

}  // namespace lmpc
