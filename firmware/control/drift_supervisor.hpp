// Localization drift supervisor behind one verdict: the paper's (Section 3.1, eqs. 10-21,
// paper_supervisor.hpp) for the comparison method, or the product's robust one
// (robust_supervisor.hpp, docs/supervisor.md), chosen by SupervisorParams::mode. Both are
// held; only the selected one runs. Nothing is allocated.
#pragma once

#include <limits>

#include "control/drift_supervisor_params.hpp"
#include "control/paper_supervisor.hpp"
#include "control/robust_supervisor.hpp"

namespace lmpc {

class DriftSupervisor {
 public:
  explicit DriftSupervisor(const KinematicBicycle& model, const SupervisorParams& params = {})
      : paper_(model, params), robust_(model, params) {}

  const SupervisorParams& params() const { return robust_.params(); }
  const LocationEstimator& estimator() const { return robust_.estimator(); }
  bool robustMode() const { return params().mode == SupervisorMode::Robust; }
  bool deadReckoning() const { return robustMode() ? robust_.deadReckoning() : paper_.deadReckoning(); }
  // Robust mode only (the paper's supervisor has no states): trusting, dead reckoning, re-acquiring.
  TrustState state() const { return robust_.state(); }
  // Slip model gains now (robust mode): k_lat (rad per m/s^2 of v r) and k_yaw_accel (s).
  Scalar slipLatGain() const { return robust_.slipLatGain(); }
  Scalar slipYawAccelGain() const { return robust_.slipYawAccelGain(); }
  const RobustSupervisor& robust() const { return robust_; }

  // Forgets all history, including a latched safe-stop request.
  void reset() {
    paper_.reset();
    robust_.reset();
  }

  // The local frame moved by (dx_m, dy_m) (RobustSupervisor::moveFrame); the paper's keeps no
  // position between steps (it is given the previous estimate).
  void moveFrame(Scalar dx_m, Scalar dy_m) { robust_.moveFrame(dx_m, dy_m); }

  // A restart after a safe stop from where the car stands: the robust supervisor keeps what it
  // knows and judges the next fixes against the pose carried through the stop
  // (RobustSupervisor::restart); the paper's has no rule for it and starts afresh.
  void restart() {
    paper_.reset();
    if (robustMode()) robust_.restart();
    else robust_.reset();
  }

  // meas: GNSS pose chi_meas(k); prev_estimate: the estimate this supervisor returned last step;
  // applied_u: input applied over the last period; odo: odometry of the last period (the
  // paper's supervisor uses none).
  // fix: FixInput::NoNewFix on a step between two fixes of a slower GNSS (robust mode: predicted,
  // not drift; paper mode: a missing fix).
  SupervisorVerdict update(const State& meas, const State& prev_estimate, const Input& applied_u,
                           const Odometry& odo, Scalar period_s, FixInput fix = FixInput::Measured) {
    if (robustMode()) return robust_.update(meas, prev_estimate, applied_u, odo, period_s, nullptr, fix);
    return paper_.update(fix == FixInput::NoNewFix ? State::Constant(std::numeric_limits<Scalar>::quiet_NaN()) : meas,
                         prev_estimate, applied_u, period_s, nullptr);
  }

  // Same, with the reference point of eq. 22 for PredictionModel::Linearized.
  SupervisorVerdict update(const State& meas, const State& prev_estimate, const Input& applied_u,
                           const Odometry& odo, Scalar period_s, const LinearizationPoint& ref) {
    return robustMode() ? robust_.update(meas, prev_estimate, applied_u, odo, period_s, &ref)
                        : paper_.update(meas, prev_estimate, applied_u, period_s, &ref);
  }

 private:
  PaperSupervisor paper_;
  RobustSupervisor robust_;
};

}  // namespace lmpc
