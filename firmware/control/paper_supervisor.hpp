// The paper's localization drift supervisor (Section 3.1, eqs. 10-21) as published, for the
// comparison method: no odometry, no dead-reckoning budget, no re-acquisition logic. Its known
// false alarms and lock-out are measured in tests/control/test_drift_supervisor.cpp.
// Pure math: time comes in as period_s, state lives in the object, nothing is allocated.
#pragma once

#include <cmath>
#include <cstdint>

#include "control/bicycle.hpp"
#include "control/drift_supervisor_params.hpp"
#include "control/location_estimator.hpp"
#include "control/scalar.hpp"

namespace lmpc {

namespace supervision {

// First call after reset(): prev_estimate may be the start pose of this very instant (e.g.
// Lmpc::reset(start) then step()) rather than of one period before. A fix that coincides with
// it (nearer than half a period's travel at v_guess, within eps_xy and the heading noise) is
// checked with a zero period instead of being compared with a pose one period ahead.
inline Scalar checkedPeriod(bool started, const State& meas, bool meas_ok, const State& prev, const Input& u_in,
                            Scalar v_guess_mps, Scalar period_s, const SupervisorParams& p) {
  const Scalar t_nominal_s = (std::isfinite(period_s) && period_s > 0) ? period_s : Scalar(0);
  if (started || !meas_ok || !allFinite(u_in.data(), kNu)) return t_nominal_s;
  const Scalar dx = meas(kX) - prev(kX), dy = meas(kY) - prev(kY);
  const Scalar d0 = std::sqrt(dx * dx + dy * dy);
  const Scalar head_tol = p.n_sigma * static_cast<Scalar>(std::sqrt(2.0)) * p.gnss_heading_sigma_rad;
  if (d0 <= p.eps_xy_m && d0 < std::fabs(v_guess_mps) * t_nominal_s / 2 &&
      std::fabs(wrapAngle(meas(kPhi) - prev(kPhi))) <= head_tol)
    return 0;
  return t_nominal_s;
}

// Commanded-input prediction of eqs. 22-23 (linearized about ref when asked and given) or of
// eq. 3; a non-finite result (e.g. delta at +-90 deg) holds the pose.
inline State predictCommanded(const LocationEstimator& est, const SupervisorParams& p, const State& from,
                              const Input& u, const LinearizationPoint* ref, Scalar t_s) {
  const State s = (ref != nullptr && p.prediction == PredictionModel::Linearized)
                      ? est.predictLinearized(from, u, *ref, t_s)
                      : est.predictNonlinear(from, u, t_s);
  return allFinite(s.data(), kNx) ? s : from;
}

// The verdict of a restart: prev_estimate was not finite, so a finite fix is taken as it is.
inline SupervisorVerdict restartVerdict(const State& meas, bool meas_ok, const State& prev, bool latched) {
  SupervisorVerdict v;
  v.drifted = !meas_ok;
  v.reasons = meas_ok ? drift_reason::kNone : drift_reason::kNonFinite;
  v.estimate = meas_ok ? meas : prev;
  v.safe_stop_requested = latched;
  return v;
}

}  // namespace supervision

class PaperSupervisor {
 public:
  explicit PaperSupervisor(const KinematicBicycle& model, const SupervisorParams& params = {})
      : estimator_(model), params_(params) {}

  const SupervisorParams& params() const { return params_; }
  const LocationEstimator& estimator() const { return estimator_; }
  bool deadReckoning() const { return dead_reckoning_; }
  void reset() { *this = PaperSupervisor(estimator_.model(), params_); }

  // meas: GNSS pose chi_meas(k); prev: the estimate returned last step; u_in: input applied
  // over the last period; ref: the reference point of eq. 22 (nullptr: the nonlinear model).
  SupervisorVerdict update(const State& meas_in, const State& prev, const Input& u_in, Scalar period_s,
                           const LinearizationPoint* ref) {
    const bool meas_ok = allFinite(meas_in.data(), kNx);
    State meas = meas_in;
    if (meas_ok) meas(kPhi) = wrapAngle(meas(kPhi));
    if (!allFinite(prev.data(), kNx)) {  // nothing to predict from: a finite fix restarts us
      reset();
      started_ = true;
      return supervision::restartVerdict(meas, meas_ok, prev, false);
    }
    const Scalar t_s = supervision::checkedPeriod(started_, meas, meas_ok, prev, u_in, u_in(kV), period_s, params_);
    started_ = true;
    const Input u = allFinite(u_in.data(), kNu) ? u_in : Input::Zero();
    SupervisorVerdict v;
    if (!meas_ok) {
      v.reasons = drift_reason::kNonFinite;
    } else {
      checks(meas, prev, u, t_s, v);
    }
    v.drifted = v.reasons != drift_reason::kNone;
    if (!v.drifted) {
      v.estimate = meas;
      dead_reckoning_ = false;
      dr_time_s_ = dr_dist_m_ = 0;
    } else {
      v.estimate = supervision::predictCommanded(estimator_, params_, prev, u, ref, t_s);  // eq. 21
      if (!dead_reckoning_) dr_time_s_ = dr_dist_m_ = 0;
      dead_reckoning_ = true;
      dr_time_s_ += t_s;
      dr_dist_m_ += std::fabs(u(kV)) * t_s;
    }
    v.dead_reckon_time_s = dr_time_s_;
    v.dead_reckon_distance_m = dr_dist_m_;
    return v;
  }

 private:
  // eqs. 10-11, 12, 20: box region around the eq. 19 position.
  void checks(const State& meas, const State& prev, const Input& u, Scalar t_s, SupervisorVerdict& v) const {
    const Scalar c = std::cos(prev(kPhi)), s = std::sin(prev(kPhi));
    const Scalar xl = c * (meas(kX) - prev(kX)) + s * (meas(kY) - prev(kY));  // eq. 10
    if (xl < 0) v.reasons |= drift_reason::kPoseBehind;                        // eq. 11
    const Scalar w = estimator_.model().yawRate(u);                            // eq. 13
    const Scalar w_used = std::isfinite(w) ? w : Scalar(0);
    v.heading_innovation_rad = wrapAngle(meas(kPhi) - prev(kPhi));
    v.heading_gate_rad = (1 + params_.gamma) * std::fabs(w_used) * t_s;
    if (std::fabs(v.heading_innovation_rad) > (1 + params_.gamma) * std::fabs(w) * t_s)  // eq. 12
      v.reasons |= drift_reason::kHeadingRate;
    const Scalar d = u(kV) * t_s;                                         // eq. 18
    const Scalar px = d * std::cos(prev(kPhi) + w * t_s / 2) + prev(kX);  // eq. 19
    const Scalar py = d * std::sin(prev(kPhi) + w * t_s / 2) + prev(kY);
    const Scalar ex = meas(kX) - px, ey = meas(kY) - py;
    v.position_innovation_m = std::sqrt(ex * ex + ey * ey);
    v.position_gate_m = params_.eps_xy_m;
    if (std::fabs(ex) > params_.eps_xy_m || std::fabs(ey) > params_.eps_xy_m)  // eq. 20
      v.reasons |= drift_reason::kPositionRegion;
  }

  LocationEstimator estimator_;
  SupervisorParams params_;
  bool started_ = false;  // false until the first call after reset()
  bool dead_reckoning_ = false;
  Scalar dr_time_s_ = 0;
  Scalar dr_dist_m_ = 0;
};

}  // namespace lmpc
