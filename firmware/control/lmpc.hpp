// Location-adaptive MPC (paper Fig. 3): drift supervisor -> pose estimate (eq. 21) -> LTV-MPC.
// Same step shape as LtvMpc, plus the measurement's odometry; reports the verdict every step.
#pragma once

#include <limits>

#include "control/drift_supervisor.hpp"
#include "control/ltv_mpc.hpp"
#include "control/model_adaptation.hpp"
#include "control/odometry_monitor.hpp"

namespace lmpc {

struct LmpcStepResult {
  MpcStepResult mpc;          // the command and the QP outcome
  SupervisorVerdict verdict;  // drift flag, reasons, dead-reckoning time and distance
  State estimate = State::Zero();  // pose given to the MPC, moved to the measured reference point
  // (verdict.estimate is the same pose at the rear axle, the model's point)
  // odometry_fault bits: the channels found implausible (latched, not used), and those found this step.
  std::uint8_t odometry_faults = odometry_fault::kNone;
  std::uint8_t odometry_faults_new = odometry_fault::kNone;
};

// The fix moved from the antenna (point_m ahead of the rear axle) to the rear axle along the body
// axis. The robust supervisor judges position and heading apart (docs/supervisor.md, "Channels"),
// so with its last estimate given (robust_estimate, else nullptr: the plain move), a fix whose
// heading disagrees with that estimate carried on by the yaw rate by more than
// lever_arm_heading_tol_rad is moved along the predicted heading instead: its wrong heading must
// not move its position (15 deg over a 1.3 m lever arm: 0.34 m). It keeps its own heading.
inline State fixAtRearAxle(const State& meas_point, Scalar point_m, const State* robust_estimate, const Odometry& odo,
                           const Input& u_prev, const KinematicBicycle& model, const SupervisorParams& p,
                           Scalar period_s) {
  const State moved = rearAxleFromPoint(meas_point, point_m);
  if (robust_estimate == nullptr || point_m == 0 || !allFinite(meas_point.data(), kNx)) return moved;
  const Scalar r = odometryUsable(odo) ? odo.yaw_rate_rps : model.yawRate(u_prev);
  const Scalar phi_pred = (*robust_estimate)(kPhi) + (std::isfinite(r) ? r : Scalar(0)) * period_s;
  if (!(std::fabs(wrapAngle(meas_point(kPhi) - phi_pred)) > p.lever_arm_heading_tol_rad)) return moved;
  State q = meas_point;
  q(kPhi) = phi_pred;
  State out = rearAxleFromPoint(q, point_m);
  out(kPhi) = meas_point(kPhi);
  return out;
}

template <class Dims, int MaxQpIterations = 100>
class Lmpc {
 public:
  using Mpc = LtvMpc<Dims, MaxQpIterations>;
  static constexpr Scalar kPeriod_s = Dims::kPeriod_s;

  explicit Lmpc(const MpcConfig& mpc_cfg = MpcConfig{}, const SupervisorParams& sup = SupervisorParams{},
                AdaptationParams adapt = AdaptationParams{}, const OdometryMonitorParams& odo_mon = {})
      : mpc_(mpc_cfg),
        supervisor_(KinematicBicycle{mpc_cfg.wheelbase_m}, sup),
        adaptation_(mpc_cfg.wheelbase_m, adapt),
        odometry_monitor_(mpc_cfg.wheelbase_m, odo_mon) {}

  // Starts from a known pose (e.g. the first accepted fix); without it the first
  // measurement is taken as it is. The identified model starts afresh, except the steering
  // offset: a property of the car, identified before (observe(), a stored value, an earlier
  // engagement) and kept (ModelAdaptation::newEngagement).
  void reset(const State& start) {
    mpc_.reset();
    supervisor_.reset();
    adaptation_.newEngagement();
    odometry_monitor_.reset();
    estimate_ = rearAxleFromPoint(start, referencePoint_m());
    have_estimate_ = allFinite(start.data(), kNx);
  }

  // A restart after a safe stop at a standstill, the car where it stopped (app::ControlLoop
  // decides that; docs/supervisor.md "Restart"): unlike reset() the fix at the restart is not
  // taken as the start. The estimate carried through the stop is kept and the robust supervisor
  // judges the next fixes against it (RobustSupervisor::restart), so a drifted fix at that moment
  // is rejected as any other; the identified model is kept (the same car, moments later). The
  // MPC's warm start and the odometry monitor's blames (latched per engagement) start afresh.
  // The carried pose gets one chance: when no fix was accepted since the previous restart (the
  // fixes disagreed with it through a whole dead-reckoning budget and a stop), it is the pose
  // that is in doubt, and this restart is reset(start); so it is when the pose's dead-reckoned
  // error bound exceeds SupervisorParams::restart_carry_max_bound_m. Without a robust
  // supervisor, or without an estimate, it is reset(start) too. Returns whether the pose was carried.
  bool restart(const State& start) {
    const RobustSupervisor& rs = supervisor_.robust();
    const bool carry = have_estimate_ && supervised_ && supervisor_.robustMode() && allFinite(estimate_.data(), kNx) &&
                       !rs.restartUnconfirmed() && rs.positionBound_m() <= rs.params().restart_carry_max_bound_m;
    if (!carry) {
      reset(start);
      return false;
    }
    mpc_.reset();
    supervisor_.restart();
    odometry_monitor_.reset();
    return true;
  }

  // A new path (a route received at run time, or the next window of a long one): the MPC forgets
  // its warm start, plan and progress along the old path; the estimator and the identified
  // model are kept (the car did not move).
  void newRoute() {
    mpc_.reset();
    mpc_.forgetRouteProgress();
  }

  // Odometry while not engaged (the driver drives): identifies the steering offset and
  // understeer from it (ModelAdaptation::observe), so that the first engagement starts with
  // the offset known. period_s: the time since the previous call with a sample.
  void observe(const Odometry& odo, Scalar steer_meas_rad, Scalar period_s) {
    if (!odometryUsable(odo)) return;
    adaptation_.observe(odo.wheel_speed_mps, odo.yaw_rate_rps, steer_meas_rad, period_s);
  }

  // The local frame moved: a position p of the old frame is p + (dx_m, dy_m) in the new one (a
  // re-anchored GNSS frame paired with its route, app::ControlLoop, docs/can.md "Frame epochs").
  // The estimate and every stored position of the supervisor, the odometry monitor and the
  // identification move with it; the MPC forgets its plan (as for a new route). The car did not
  // move: nothing is judged, the identified model and the supervisor's state are kept.
  void moveFrame(Scalar dx_m, Scalar dy_m) {
    estimate_(kX) += dx_m;
    estimate_(kY) += dy_m;
    for (State* s : {&result_.estimate, &result_.verdict.estimate, &pending_.pose}) {
      (*s)(kX) += dx_m;
      (*s)(kY) += dy_m;
    }
    supervisor_.moveFrame(dx_m, dy_m);
    odometry_monitor_.moveFrame(dx_m, dy_m);
    adaptation_.moveFrame(dx_m, dy_m);
    newRoute();
  }

  // Off: the paper's plain MPC behind the same interface (the comparison method of Tables 3
  // and 4): every finite measurement is used as it is; a non-finite one keeps the last pose.
  void setSupervision(bool on) { supervised_ = on; }
  bool supervised() const { return supervised_; }

  const Mpc& mpc() const { return mpc_; }
  const DriftSupervisor& supervisor() const { return supervisor_; }
  const ModelAdaptation& adaptation() const { return adaptation_; }
  const OdometryMonitor& odometryMonitor() const { return odometry_monitor_; }

  // meas: GNSS pose of this instant; odo: odometry of the last period; u_prev: the input
  // applied over the last period (what was really sent, after the safety layer);
  // steer_in_rad: measured road-wheel angle, the angle sensor's (NaN when unknown: no
  // understeer, steering-offset or steering-lag identification, and the prediction starts from
  // the commanded angle). The identified steering offset o is added to the angle sent where a
  // model predicts with it (supervisor, lever arm: the wheels' angle) and removed from the command
  // by the MPC (LtvMpc::step). fix: NoNewFix on a step between two fixes of a GNSS slower than the
  // control rate (meas_point is then ignored). elapsed_s: the time since the previous step, over
  // which u_prev acted (default the period; a loop that woke late or skipped a period passes the
  // real interval, so that the pose is predicted to where the car is, not one period short).
  template <class PathT>
  const LmpcStepResult& step(const PathT& path, const State& meas_point, const Odometry& odo_in, const Input& u_prev,
                             Scalar v_ref_mps, Scalar steer_in_rad = std::numeric_limits<Scalar>::quiet_NaN(),
                             FixInput fix = FixInput::Measured, Scalar elapsed_s = kPeriod_s) {
    prepare(meas_point, odo_in, u_prev, steer_in_rad, fix, elapsed_s);
    return plan(path, u_prev, v_ref_mps);
  }

  // step() in its two parts, for tools/timing to time them apart: prepare() runs the odometry
  // monitor, the supervisor and the identification (the verdict and the estimate are in
  // lastResult() after it), plan() the MPC from what prepare() left. Always in this order, once each.
  void prepare(const State& meas_point, const Odometry& odo_in, const Input& u_prev, Scalar steer_in_rad,
               FixInput fix = FixInput::Measured, Scalar elapsed_s = kPeriod_s) {
    LmpcStepResult& r = result_;
    // The supervisor's prediction runs over the real interval; outside (0, 1 s] (a caller's error,
    // or non-finite: app::ControlLoop latches a gap beyond the odometry timeout) over the period.
    const Scalar dt_s = elapsed_s > 0 && elapsed_s <= 1 ? elapsed_s : kPeriod_s;
    const Scalar nan = std::numeric_limits<Scalar>::quiet_NaN();
    // Odometry channels found implausible are not used from here on (docs/supervisor.md,
    // "Odometry plausibility").
    Odometry odo = odo_in;
    Scalar steer_actual_rad = steer_in_rad;
    const std::uint8_t found = checkOdometry(meas_point, odo, steer_actual_rad, u_prev);
    r.odometry_faults = odometry_monitor_.faults();
    r.odometry_faults_new = found;
    Input u_wheels = u_prev;
    u_wheels(kDelta) += adaptation_.correction().steer_offset_rad;
    // Supervisor, estimator, adaptation and MPC work at the rear axle, the model's point.
    const State meas =
        fix == FixInput::NoNewFix ? State::Constant(nan) : measuredRearAxle(meas_point, odo, u_wheels, dt_s);
    // The estimate dead-reckoned on the lying channel since its fault began: restart from the fix,
    // which the vote found consistent with the command model.
    if ((found & odometry_fault::kMotion) != 0 && have_estimate_ && allFinite(meas.data(), kNx)) {
      supervisor_.reset();
      estimate_ = meas;
    }
    if (!have_estimate_ && allFinite(meas.data(), kNx)) {
      estimate_ = meas;
      have_estimate_ = true;
    }
    pending_ = Pending{};
    if (!have_estimate_) {  // nothing trustworthy yet: no pose to control from
      r.verdict = SupervisorVerdict{};
      r.verdict.drifted = true;
      r.verdict.reasons = drift_reason::kNonFinite;
      r.estimate = pointFromRearAxle(estimate_, referencePoint_m());
      pending_.pose = meas;
      return;
    }
    if (supervised_) {
      r.verdict = supervisor_.update(meas, estimate_, u_wheels, odo, dt_s, fix);
    } else {
      r.verdict = SupervisorVerdict{};
      const bool finite = allFinite(meas.data(), kNx);
      r.verdict.drifted = !finite;
      r.verdict.reasons = finite ? drift_reason::kNone : drift_reason::kNonFinite;
      r.verdict.estimate = finite ? meas : estimate_;
    }
    estimate_ = r.verdict.estimate;  // eq. 21: the prediction replaces a drifted measurement
    r.estimate = pointFromRearAxle(estimate_, referencePoint_m());
    // A channel replaced by the fixes' rates is not a measurement: no identification from it.
    // Nor from one the fixes disagree with while the vote is out.
    const bool odo_ok = odometryUsable(odo) &&
                        ((odometry_monitor_.faults() | odometry_monitor_.suspect()) & odometry_fault::kMotion) == 0;
    if (odo_ok) {
      adaptation_.update(meas, !r.verdict.drifted, odo.wheel_speed_mps, odo.yaw_rate_rps, steer_actual_rad,
                         kPeriod_s);
    }
    adaptation_.updateSteering(steer_actual_rad, u_prev(kDelta), kPeriod_s);
    if (odo_ok) adaptation_.updateYawResponse(odo.wheel_speed_mps, odo.yaw_rate_rps, steer_actual_rad, kPeriod_s);
    else adaptation_.updateYawResponse(nan, nan, nan, kPeriod_s);
    adaptation_.updateSpeedResponse(odo_ok ? odo.wheel_speed_mps : nan, u_prev(kV), kPeriod_s);
    pending_.controllable = true;
    pending_.pose = estimate_;
    pending_.steer_rad = steer_actual_rad;
    pending_.yaw_rate_rps = odo_ok ? odo.yaw_rate_rps : nan;
    pending_.speed_mps = odo_ok ? odo.wheel_speed_mps : nan;
  }

  template <class PathT>
  const LmpcStepResult& plan(const PathT& path, const Input& u_prev, Scalar v_ref_mps) {
    LmpcStepResult& r = result_;
    if (!pending_.controllable) {
      r.mpc = mpc_.step(path, pending_.pose, u_prev, v_ref_mps);  // non-finite input: fallback plan
      return r;
    }
    r.mpc = mpc_.step(path, pending_.pose, u_prev, v_ref_mps, adaptation_.correction(), pending_.steer_rad,
                      pending_.yaw_rate_rps, pending_.speed_mps);
    return r;
  }

  const LmpcStepResult& lastResult() const { return result_; }

 private:
  Scalar referencePoint_m() const { return mpc_.config().reference_point_m; }  // the antenna's place

  // Runs the odometry monitor (robust supervision only: the paper's method stays the paper's) and
  // replaces what it blames: a blamed wheel speed or yaw rate by the command model's value,
  // flagged as modelled (the supervisor allows the command model's errors for it), a stuck angle
  // sensor by NaN (the MPC's command-based steering lag state).
  // Returns the channels blamed this step.
  std::uint8_t checkOdometry(const State& meas_point, Odometry& odo, Scalar& steer_rad, const Input& u_prev) {
    if (!supervised_ || supervisor_.params().mode != SupervisorMode::Robust) return odometry_fault::kNone;
    const std::uint8_t found = odometry_monitor_.update(meas_point, odo, steer_rad, u_prev, kPeriod_s);
    const std::uint8_t f = odometry_monitor_.faults();
    if (odometryUsable(odo)) {
      const Scalar r_model = odometry_monitor_.modelYawRate(odo, steer_rad);
      if ((f & odometry_fault::kWheelSpeed) != 0) {
        odo.wheel_speed_mps = odometry_monitor_.modelSpeed();
        odo.speed_modelled = true;
      }
      if ((f & odometry_fault::kYawRate) != 0) {
        odo.yaw_rate_rps = r_model;
        odo.yaw_rate_modelled = true;
      }
    }
    if ((f & odometry_fault::kSteerAngle) != 0) steer_rad = std::numeric_limits<Scalar>::quiet_NaN();
    return found;
  }

  State measuredRearAxle(const State& meas_point, const Odometry& odo, const Input& u_prev, Scalar dt_s) const {
    const bool robust = supervised_ && supervisor_.params().mode == SupervisorMode::Robust && have_estimate_;
    return fixAtRearAxle(meas_point, referencePoint_m(), robust ? &estimate_ : nullptr, odo, u_prev,
                         supervisor_.estimator().model(), supervisor_.params(), dt_s);
  }

  Mpc mpc_;
  DriftSupervisor supervisor_;
  ModelAdaptation adaptation_;
  OdometryMonitor odometry_monitor_;
  State estimate_ = State::Zero();
  bool have_estimate_ = false;
  bool supervised_ = true;
  LmpcStepResult result_;
  // What prepare() leaves for plan(): the pose to plan from and the measurements the MPC uses.
  struct Pending {
    bool controllable = false;  // an estimate exists (otherwise the MPC's fallback plan)
    State pose = State::Zero();
    Scalar steer_rad = 0, yaw_rate_rps = 0, speed_mps = 0;
  };
  Pending pending_;
};

}  // namespace lmpc
