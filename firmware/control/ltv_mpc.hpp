// Linear time-varying MPC in the paper's incremental form (eqs. 24-43), condensed without
// storing Theta: the sensitivity of the augmented state is propagated step by step and
// H = sum Theta_i' Q Theta_i + R, f = sum Theta_i' Q e_i are accumulated (eq. 35).
#pragma once

#include <limits>

#include "control/model_adaptation.hpp"
#include "control/mpc_config.hpp"
#include "control/qp_solver.hpp"
#include "control/qp_types.hpp"
#include "control/reference_path.hpp"

namespace lmpc {

struct MpcStepResult {
  Input u = Input::Zero();   // command to apply: inside every input and increment bound
  Input du = Input::Zero();  // u - u(k-1) (eq. 43)
  QpStatus status = QpStatus::Solved;
  int iterations = 0;
  bool fallback = false;   // the QP result was unusable: shifted previous plan applied
  bool projected = false;  // the first move had to be clamped into the bounds
  PathProjection projection;  // of the state the controller was given
  Scalar heading_err_rad = 0;
  PathSample ref;  // reference point of the current instant
  Scalar v_ref_mps = 0;  // reference speed of the current instant (profile, cap and ramp)
  // Along the route: arc length driven (laps included; a lap's seam does not reset it), whole
  // laps, and the end of an open route reached at a standstill (held: from then on the speed
  // command is 0 until reset(); the caller latches it too).
  Scalar progress_m = 0;
  int laps = 0;
  bool route_end = false;
};

// A first-order lag x -> u + (x - u) keep over one period of a held target u, with the period's
// mean u + (x - u) mean: keep = exp(-T / tau), mean = tau (1 - keep) / T. Off (not modelled, or
// tau not positive): keep = mean = 0, the target acts at once.
struct FirstOrderLag {
  bool on = false;
  Scalar tau_s = 0, keep = 0, mean = 0;
  static FirstOrderLag of(bool modelled, Scalar tau_s, Scalar period_s) {
    FirstOrderLag l;
    l.on = modelled && std::isfinite(tau_s) && tau_s > 0;
    l.tau_s = l.on ? tau_s : Scalar(0);
    l.keep = l.on ? std::exp(-period_s / tau_s) : Scalar(0);
    l.mean = l.on ? tau_s * (1 - l.keep) / period_s : Scalar(0);
    return l;
  }
};

// The lag states of one step's prediction (the product MPC; all off in the paper's): the
// time constants and the states at the instant the MPC plans from.
struct LagStates {
  FirstOrderLag steer;  // road-wheel angle behind its command (ModelCorrection::steer_lag_s)
  FirstOrderLag yaw;    // yaw rate behind r_ss = v tan(delta) / wheelbase_eff (yaw_lag_s)
  FirstOrderLag speed;  // the car's speed behind its command (speed_lag_s)
  Scalar steer_rad = 0;     // measured road-wheel angle (the command without a steering lag)
  Scalar yaw_rate_rps = 0;  // measured yaw rate (the angle's steady state without a measurement)
  Scalar speed_mps = 0;     // measured speed (the command without a speed lag)
  Scalar wheelbase_m = 0;   // wheelbase_eff at that speed
  bool any() const { return steer.on || yaw.on || speed.on; }
};

template <class Dims, int MaxQpIterations = 100>
class LtvMpc {
 public:
  static constexpr int Np = Dims::Np;
  static constexpr int Nc = Dims::Nc;
  static constexpr int N = Dims::kVars;
  static constexpr int M = Dims::kRows;
  static constexpr int kXi = kNx + kNu;  // xi = [chi_err; u_err(k-1)] (eq. 24)
  static constexpr Scalar kPeriod_s = Dims::kPeriod_s;
  // |reference_point_m * kappa| is capped here (a turn radius of twice the point's lever arm).
  static constexpr Scalar kMaxPointTurn = static_cast<Scalar>(0.5);
  // An open route is done when the car is this close to its last point and commanded to rest.
  static constexpr Scalar kRouteEndReach_m = 1;
  static constexpr Scalar kStandstill_mps = static_cast<Scalar>(0.05);
  using Problem = QpProblem<N, M>;
  using Solver = QpSolver<N, M, MaxQpIterations>;
  using VecN = Eigen::Matrix<Scalar, N, 1>;

 private:
  // The free response of the error model at one horizon step (all du zero).
  struct ErrorState {
    Eigen::Matrix<Scalar, kNx, 1> chi;   // chi_err = chi - chi_r (eq. 24)
    Eigen::Matrix<Scalar, kNu, 1> zeta;  // u(i-1) - u_r(i)
    Scalar angle = 0;  // road-wheel angle minus the reference's (steering lag)
    Scalar yaw = 0;    // yaw rate minus the reference's (yaw lag)
    Scalar speed = 0;  // the car's speed minus the speed the reference drives (speed lag)
  };
  // d(entry) / d(du column), one row per error-state entry (zeta's is the cumulative sum itself).
  struct Sensitivities {
    Scalar x[N] = {}, y[N] = {}, phi[N] = {}, angle[N] = {}, yaw[N] = {}, speed[N] = {};
  };
  // One horizon step's model and how the lag states enter it (stepCoefficients()).
  struct StepCoefficients {
    MatA a;
    MatB b;   // B_k, its (phi, delta) entry through the steering and yaw lags, its speed column
              // scaled to the command's share of the period's mean speed
    State d;  // the reference's residual under the model
    Input du_ref;  // u_r(i) - u_r(i + 1)
    bool steer_or_yaw = false;
    Scalar yaw_per_mean_angle = 0;       // (1 - b) g / T
    Scalar mean_angle_per_cmd = 0;       // 1 - c
    Scalar heading_per_angle_state = 0;  // g (1 - c_r) c
    Scalar heading_per_yaw_state = 0;    // T c_r
    Scalar speed_x = 0, speed_y = 0, speed_phi = 0;  // x, y, phi per mean-speed error (B's speed column)
    Scalar half_x = 0, half_y = 0;       // midpoint: A_k's (x, phi), (y, phi) / 2
  };

 public:

  explicit LtvMpc(const MpcConfig& cfg = MpcConfig{}) : cfg_(cfg), wheelbase_eff_m_(cfg.wheelbase_m) {
    buildCumulativeSum();
    reset();
  }

  // Forgets the warm start and the previous plan. The progress along the path (the search
  // hint) is kept: a car restarted where it stopped resumes its route there, also where the
  // route passes the same place twice (a global nearest-point search could pick the other pass;
  // the 1-hour run did, docs/faults.md). forgetRouteProgress() for a new path or a moved car.
  void reset() {
    solver_.resetWarmStart();
    plan_.setZero();
    have_plan_ = false;
    at_route_end_ = false;
    speed_pred_mps_ = std::numeric_limits<Scalar>::quiet_NaN();
  }
  // The next step searches the whole path (heading-aware) instead of around the last point.
  void forgetRouteProgress() {
    hint_segment_ = -1;
    at_route_end_ = false;
    have_s_ = false;  // laps count on the new path
  }

  const MpcConfig& config() const { return cfg_; }
  const Problem& problem() const { return qp_; }
  const Solver& solver() const { return solver_; }
  // The last step's reference at horizon step i in [0, Np]: arc length and speed.
  Scalar referenceArcLength_m(int i) const { return ref_[i].s_m; }
  Scalar referenceSpeed_mps(int i) const { return vref_[i]; }

  // One control step: chi is the pose the controller believes, u_prev the input applied
  // over the last period, v_cap the speed limit of this step (the reference speed is the route's
  // profile under it, reached from u_prev within the acceleration bounds); corr adapts the model
  // to the car (zero: the paper's kinematic model).
  // steer_meas_rad: the measured road-wheel angle (NaN: unknown, taken as u_prev's);
  // yaw_rate_meas_rps: the odometry yaw rate (NaN: unknown, taken as the angle's steady state);
  // speed_meas_mps: the odometry speed (NaN: unknown, the last step's prediction of it).
  // u_sent and steer_meas_rad are the sensor's angles; with a steering offset o in corr the MPC
  // predicts and plans with the wheels' angles (measured + o, sent + o as the angle applied) and
  // returns the angle to send, its plan's minus o, inside +-steer_max_rad (the bounds of the plan
  // are shifted by o so that it is; the increments are the same in both).
  template <class PathT>
  const MpcStepResult& step(const PathT& path, const State& chi_meas, const Input& u_sent, Scalar v_cap_mps,
                            const ModelCorrection& corr = ModelCorrection{},
                            Scalar steer_meas_rad = std::numeric_limits<Scalar>::quiet_NaN(),
                            Scalar yaw_rate_meas_rps = std::numeric_limits<Scalar>::quiet_NaN(),
                            Scalar speed_meas_mps = std::numeric_limits<Scalar>::quiet_NaN()) {
    MpcStepResult& r = result_;
    r = MpcStepResult{};
    r.route_end = at_route_end_;
    steer_offset_rad_ = std::isfinite(corr.steer_offset_rad) ? corr.steer_offset_rad : Scalar(0);
    Input u_prev = u_sent;
    u_prev(kDelta) += steer_offset_rad_;
    steer_meas_rad += steer_offset_rad_;
    LagStates lags = makeLags(corr, u_prev, steer_meas_rad, yaw_rate_meas_rps, speed_meas_mps);
    const Scalar speed_now_mps = lags.speed_mps;
    State chi = chi_meas;
    if (cfg_.delay_compensation_s > 0) {
      if (lags.any()) chi = predictThroughLags(lags, chi_meas, u_prev, corr, cfg_.delay_compensation_s);
      else chi = KinematicBicycle{cfg_.wheelbase_m}.rk4Step(chi_meas, u_prev, cfg_.delay_compensation_s);
    }
    const bool finite_in = allFinite(chi.data(), kNx) && allFinite(u_prev.data(), kNu) && std::isfinite(v_cap_mps);
    if (finite_in) {
      const State pt = pointFromRearAxle(chi, cfg_.reference_point_m);  // the point the path is for
      r.projection = hint_segment_ < 0 ? path.projectGlobal(pt(kX), pt(kY), chi(kPhi))
                                       : path.project(pt(kX), pt(kY), hint_segment_, cfg_.search_window_segments);
      hint_segment_ = r.projection.segment;
      trackProgress(path, u_prev, r);
    }
    sampleReference(path, r.projection.s_m, finite_in && !r.route_end ? v_cap_mps : Scalar(0), u_prev, corr, lags);
    r.ref = ref_[0];
    r.v_ref_mps = vref_[0];
    r.heading_err_rad = wrapAngle(chi(kPhi) - refState(0)(kPhi));
    condense(chi, u_prev, lags);
    setBounds(u_prev);

    if (have_plan_) solver_.shiftWarmStart(kNu);
    r.status = solver_.solve(qp_);
    r.iterations = solver_.iterations();
    const VecN& x = solver_.x();
    const bool usable = (r.status == QpStatus::Solved || r.status == QpStatus::MaxIterations) &&
                        allFinite(x.data(), N);
    if (usable) {
      plan_ = x;
    } else {  // shifted previous plan (zeros once it runs out)
      r.fallback = true;
      for (int i = 0; i < N - kNu; ++i) plan_(i) = have_plan_ ? plan_(i + kNu) : Scalar(0);
      plan_.template tail<kNu>().setZero();
      if (!allFinite(plan_.data(), N)) plan_.setZero();
    }
    have_plan_ = true;
    applyFirstMove(u_prev, r);
    predictNextSpeed(lags, speed_now_mps, u_prev, r.u);
    r.u(kDelta) = clamp(r.u(kDelta) - steer_offset_rad_, -cfg_.steer_max_rad, cfg_.steer_max_rad);  // to send
    return r;
  }

  // The speed the car is predicted to drive at the next step (the speed state's start when the
  // next step has no measured speed).
  Scalar predictedSpeed_mps() const { return speed_pred_mps_; }


 private:
  // ---- Lag states (docs/paper-map.md "Beyond the paper: lag states") ----------------------------
  // Made once per step by makeLags() from the measurements and the identified time constants,
  // moved over the delay compensation by predictThroughLags(), read by sampleReference(),
  // condense() and predictNextSpeed(): every stage gets them as an argument.
  LagStates makeLags(const ModelCorrection& corr, const Input& u_prev, Scalar steer_meas_rad, Scalar yaw_rate_meas_rps,
                     Scalar speed_meas_mps) const {
    LagStates l;
    l.speed = FirstOrderLag::of(cfg_.model_speed_lag, corr.speed_lag_s, kPeriod_s);
    const Scalar v_cmd = std::isfinite(u_prev(kV)) ? u_prev(kV) : Scalar(0);
    if (!l.speed.on) l.speed_mps = v_cmd;
    else if (std::isfinite(speed_meas_mps)) l.speed_mps = speed_meas_mps;
    else l.speed_mps = std::isfinite(speed_pred_mps_) ? speed_pred_mps_ : v_cmd;
    l.steer = FirstOrderLag::of(cfg_.model_steer_lag, corr.steer_lag_s, kPeriod_s);
    l.yaw = FirstOrderLag::of(cfg_.model_yaw_lag, corr.yaw_lag_s, kPeriod_s);
    l.steer_rad = l.steer.on && std::isfinite(steer_meas_rad) ? steer_meas_rad : u_prev(kDelta);
    const Scalar v = l.speed_mps;  // the speed commanded, or the car's with the speed lag
    l.wheelbase_m = corr.wheelbaseAt(cfg_.wheelbase_m, v);
    l.yaw_rate_rps = std::isfinite(yaw_rate_meas_rps) ? yaw_rate_meas_rps : v * std::tan(l.steer_rad) / l.wheelbase_m;
    return l;
  }

  // The next step's speed state: the car's speed relaxing towards u_prev over the delay
  // compensation and towards the new command for the rest of the period.
  void predictNextSpeed(const LagStates& lags, Scalar speed_now_mps, const Input& u_prev, const Input& u_new) {
    if (!lags.speed.on || !std::isfinite(speed_now_mps)) {
      speed_pred_mps_ = std::numeric_limits<Scalar>::quiet_NaN();
      return;
    }
    const Scalar dc = clamp(cfg_.delay_compensation_s, 0, kPeriod_s), tau = lags.speed.tau_s;
    const Scalar v_old = std::isfinite(u_prev(kV)) ? u_prev(kV) : speed_now_mps;
    const Scalar v_mid = v_old + (speed_now_mps - v_old) * std::exp(-dc / tau);
    speed_pred_mps_ = u_new(kV) + (v_mid - u_new(kV)) * std::exp(-(kPeriod_s - dc) / tau);
  }

  // Delay compensation through the lags: the pose dt ahead under u_prev with the road-wheel
  // angle, the yaw rate and the speed relaxing as the model says (RK4), and the lag states at
  // that instant (written into lags).
  State predictThroughLags(LagStates& lags, const State& chi, const Input& u_prev, const ModelCorrection& corr,
                           Scalar dt_s) const {
    const Scalar l = lags.wheelbase_m, u_d = u_prev(kDelta), u_v = u_prev(kV);
    const FirstOrderLag &st = lags.steer, &yw = lags.yaw, &sp = lags.speed;
    using Vec6 = Eigen::Matrix<Scalar, 6, 1>;
    auto f = [&](const Vec6& z) {
      const Scalar v = sp.on ? z(5) : u_v;
      const Scalar delta = st.on ? z(3) : u_d;
      const Scalar r_ss = v * std::tan(delta) / l;
      const Scalar yaw_rate = yw.on ? z(4) : r_ss;
      const Scalar slip = -corr.slip_gain_s2pm * v * yaw_rate;
      Vec6 d;
      d << v * std::cos(z(2) + slip), v * std::sin(z(2) + slip), yaw_rate, st.on ? (u_d - z(3)) / st.tau_s : Scalar(0),
          yw.on ? (r_ss - z(4)) / yw.tau_s : Scalar(0), sp.on ? (u_v - z(5)) / sp.tau_s : Scalar(0);
      return d;
    };
    Vec6 z;
    z << chi(kX), chi(kY), chi(kPhi), lags.steer_rad, lags.yaw_rate_rps, lags.speed_mps;
    const Vec6 k1 = f(z);
    const Vec6 k2 = f(z + (dt_s / 2) * k1);
    const Vec6 k3 = f(z + (dt_s / 2) * k2);
    const Vec6 k4 = f(z + dt_s * k3);
    z += (dt_s / 6) * (k1 + 2 * k2 + 2 * k3 + k4);
    if (st.on) lags.steer_rad = u_d + (lags.steer_rad - u_d) * std::exp(-dt_s / st.tau_s);
    if (sp.on) lags.speed_mps = u_v + (lags.speed_mps - u_v) * std::exp(-dt_s / sp.tau_s);
    lags.yaw_rate_rps = z(4);
    return State(z(0), z(1), wrapAngle(z(2)));
  }

  // Arc length driven and laps: a lap's seam is a jump of about one length in the projection.
  template <class PathT>
  void trackProgress(const PathT& path, const Input& u_prev, MpcStepResult& r) {
    const Scalar len = path.length_m(), s = r.projection.s_m;
    if (path.closed() && have_s_) {
      if (s - last_s_ < -len / 2) ++laps_;
      else if (s - last_s_ > len / 2) --laps_;
    }
    last_s_ = s;
    have_s_ = true;
    r.laps = laps_;
    r.progress_m = static_cast<Scalar>(laps_) * len + s;
    r.route_end = at_route_end_ ||
                  (!path.closed() && len - s <= kRouteEndReach_m && std::abs(u_prev(kV)) <= kStandstill_mps);
    at_route_end_ = r.route_end;
  }

  // The reference of each horizon step: the route's speed profile under v_cap, reached from the
  // speed commanded last (u_prev) within the speed increment bounds, so the reference is one the
  // car can follow; each sample lies the reference's own distance further along the route. With
  // the speed lag the car's speed follows that command from its measured speed, the samples lie
  // the distance it drives, and the command asks for the profile's speed one lag ahead (a car
  // that needs tau_v to reach a speed is asked for it tau_v early).
  template <class PathT>
  void sampleReference(const PathT& path, Scalar s0_m, Scalar v_cap_mps, const Input& u_prev,
                       const ModelCorrection& corr, const LagStates& lags) {
    const Scalar up = cfg_.accel_max_mps2 * kPeriod_s, down = cfg_.decel_max_mps2 * kPeriod_s;
    const FirstOrderLag& sp = lags.speed;
    Scalar v_prev = std::isfinite(u_prev(kV)) ? u_prev(kV) : Scalar(0);
    Scalar s = s0_m;
    Scalar w = lags.speed_mps;  // the car's speed at step i (with the speed lag)
    const Scalar a = cfg_.reference_point_m;
    for (int i = 0; i <= Np; ++i) {
      ref_[i] = path.sampleAt(s);
      const Scalar profile = sp.on ? path.sampleAt(s + std::max(w, Scalar(0)) * sp.tau_s).speed_mps
                                   : ref_[i].speed_mps;
      const Scalar want = std::min(profile, v_cap_mps);
      vref_[i] = clamp(want, v_prev - down, v_prev + up);
      if (vref_[i] < 0) vref_[i] = 0;
      v_prev = vref_[i];
      vdrive_[i] = sp.on ? vref_[i] + (w - vref_[i]) * sp.mean : vref_[i];
      w = sp.on ? vref_[i] + (w - vref_[i]) * sp.keep : vref_[i];
      s += vdrive_[i] * kPeriod_s;
      if (i == 0) wheelbase_eff_m_ = corr.wheelbaseAt(cfg_.wheelbase_m, vdrive_[0]);
      // The path is the reference point's. On an arc of radius R the rear axle runs on radius
      // sqrt(R^2 - a^2), and the body axis points beta = asin(a kappa) inside the point's course.
      Scalar beta = 0;
      if (a != 0) {
        beta = std::asin(clamp(a * ref_[i].curvature_1pm, -kMaxPointTurn, kMaxPointTurn));
        ref_[i].curvature_1pm /= std::cos(beta);
      }
      // A slipping car keeps its course, not its heading, on the path; an understeering one
      // needs more steering than atan(L kappa).
      slip_[i] = corr.slipAt(vdrive_[i], ref_[i].curvature_1pm);
      ref_[i].steer_rad = std::atan(wheelbase_eff_m_ * ref_[i].curvature_1pm);
      if (a != 0) {
        ref_[i].heading_rad = wrapAngle(ref_[i].heading_rad - beta);  // the rear axle's course
        const Scalar body = ref_[i].heading_rad - slip_[i];
        ref_[i].x_m -= a * std::cos(body);
        ref_[i].y_m -= a * std::sin(body);
      }
    }
  }

  State refState(int i) const { return State(ref_[i].x_m, ref_[i].y_m, ref_[i].heading_rad - slip_[i]); }
  Input refInput(int i) const { return Input(vref_[i], ref_[i].steer_rad); }
  // The input the model is linearized at: the speed the car drives over period i (the command
  // without the speed lag).
  Input linInput(int i) const { return Input(vdrive_[i], ref_[i].steer_rad); }
  KinematicBicycle modelAt(int i) const { return KinematicBicycle{wheelbase_eff_m_, slip_[i]}; }

  // ---- Condensing (eqs. 25-35) ---------------------------------------------------------------
  // With the affine terms of a time-varying reference:
  //   chi_err(i+1) = A_i chi_err(i) + B_i (zeta_i + du_i) + d_i
  //   zeta(i+1)    = zeta_i + du_i + u_r(i) - u_r(i+1),   zeta_i = u(i-1) - u_r(i)
  // plus the lag states' errors. The free response (all du = 0) is ErrorState; the sensitivity of
  // each of its entries to every du is Sensitivities; H and f are summed as both are propagated,
  // step by step, so Theta is never stored.
  void condense(const State& chi, const Input& u_prev, const LagStates& lags) {
    ErrorState e;
    e.chi = chi - refState(0);
    e.chi(kPhi) = wrapAngle(e.chi(kPhi));
    e.zeta = u_prev - refInput(0);
    e.angle = lags.steer.on ? lags.steer_rad - ref_[0].steer_rad : Scalar(0);
    e.yaw = lags.yaw.on ? lags.yaw_rate_rps - vdrive_[0] * ref_[0].curvature_1pm : Scalar(0);
    e.speed = 0;  // the reference starts from the car's speed
    Sensitivities sens;
    qp_.H.setZero();
    qp_.f.setZero();
    for (int i = 0; i < Np; ++i) {
      const StepCoefficients k = stepCoefficients(i, lags);
      advanceFreeResponse(i, k, lags, e);
      // At step i only the first kNu * min(i + 1, Nc) columns can be nonzero.
      const int cols = kNu * (i + 1 < Nc ? i + 1 : Nc);
      advanceSensitivities(k, lags, cols, sens);
      accumulateCost(e, sens, cols);
    }
    for (int i = 0; i < Nc; ++i) {
      qp_.H(kNu * i + kV, kNu * i + kV) += cfg_.r_dv;
      qp_.H(kNu * i + kDelta, kNu * i + kDelta) += cfg_.r_ddelta;
    }
    for (int c1 = 0; c1 < N; ++c1)
      for (int c2 = c1 + 1; c2 < N; ++c2) qp_.H(c1, c2) = qp_.H(c2, c1);
  }

  // The model of horizon step i (eqs. 6-9 at the reference, midpoint or Euler) and how the lag
  // states enter it. Mean road-wheel angle of the period: (1 - c) u + c delta; the angle moves
  // delta -> a delta + (1 - a) u. Heading increment: T [(1 - c_r) r_ss + c_r r], the yaw rate moves
  // r -> b r + (1 - b) r_ss, r_ss linear in the mean angle with gain g / T. Mean speed:
  // (1 - c_v) u + c_v v, the speed moves v -> a_v v + (1 - a_v) u. The reference holds delta_r(i),
  // r_r(i) = v_drive kappa(i) and the speed it drives.
  StepCoefficients stepCoefficients(int i, const LagStates& lags) const {
    static_assert(kNx == 3 && kNu == 2 && kV == 0 && kDelta == 1, "written out for chi = [x, y, phi], u = [v, delta]");
    StepCoefficients k;
    const int lin = cfg_.linearization == Linearization::SinglePoint ? 0 : i;
    const State xr = refState(i);
    State xr_dot;
    // Midpoint: positions advance along the period's mean heading, phi + beta + dphi / 2 (exact
    // on an arc), instead of the heading at its start: Euler's error ((v T)^2 / 2R per step,
    // outwards) would otherwise sit in d and be "corrected" by steering inside the path.
    const bool midpoint = cfg_.discretization == Discretization::Midpoint;
    modelAt(i).linearize(xr, linInput(i), kPeriod_s, k.a, k.b, xr_dot, midpoint ? Scalar(0.5) : Scalar(0));
    if (lin != i) modelAt(lin).discretize(refState(lin), linInput(lin), kPeriod_s, k.a, k.b);
    // Residual of the reference under the model: zero on a straight at constant speed.
    k.d = xr + kPeriod_s * xr_dot - refState(i + 1);
    k.d(kPhi) = wrapAngle(k.d(kPhi));
    k.du_ref = refInput(i) - refInput(i + 1);
    const FirstOrderLag &st = lags.steer, &yw = lags.yaw;
    k.steer_or_yaw = st.on || yw.on;
    const Scalar heading_per_angle = k.b(kPhi, kDelta);  // g: the kinematic model's
    const Scalar heading_per_mean_angle = k.steer_or_yaw ? heading_per_angle * (1 - yw.mean) : heading_per_angle;
    k.yaw_per_mean_angle = (1 - yw.keep) * heading_per_angle / kPeriod_s;
    k.mean_angle_per_cmd = 1 - st.mean;
    if (k.steer_or_yaw) k.b(kPhi, kDelta) = heading_per_mean_angle * k.mean_angle_per_cmd;
    k.heading_per_angle_state = heading_per_mean_angle * st.mean;
    k.heading_per_yaw_state = kPeriod_s * yw.mean;
    // Positions and heading per error of the period's mean speed; B's speed column keeps the
    // command's share of it.
    k.speed_x = k.b(kX, kV), k.speed_y = k.b(kY, kV), k.speed_phi = k.b(kPhi, kV);
    if (lags.speed.on) k.b.col(kV) *= 1 - lags.speed.mean;
    // The half heading increment of the period moves the positions too (midpoint).
    k.half_x = midpoint ? k.a(kX, kPhi) / 2 : Scalar(0);
    k.half_y = midpoint ? k.a(kY, kPhi) / 2 : Scalar(0);
    return k;
  }

  // The free response one step on: all du of the horizon zero.
  void advanceFreeResponse(int i, const StepCoefficients& k, const LagStates& lags, ErrorState& e) const {
    const FirstOrderLag &st = lags.steer, &yw = lags.yaw, &sp = lags.speed;
    const Scalar e_phi_old = e.chi(kPhi);
    e.chi = (k.a * e.chi + k.b * e.zeta + k.d).eval();
    if (sp.on) {
      e.chi(kX) += k.speed_x * sp.mean * e.speed;
      e.chi(kY) += k.speed_y * sp.mean * e.speed;
      e.chi(kPhi) += k.speed_phi * sp.mean * e.speed;
      e.speed = sp.keep * e.speed + (1 - sp.keep) * e.zeta(kV);
    }
    if (k.steer_or_yaw) {
      e.chi(kPhi) += k.heading_per_angle_state * e.angle + k.heading_per_yaw_state * e.yaw;
      if (yw.on) {
        const Scalar dr_ref = vdrive_[i] * ref_[i].curvature_1pm - vdrive_[i + 1] * ref_[i + 1].curvature_1pm;
        e.yaw = yw.keep * e.yaw + k.yaw_per_mean_angle * (k.mean_angle_per_cmd * e.zeta(kDelta) + st.mean * e.angle) +
                dr_ref;
      }
      if (st.on) e.angle = st.keep * e.angle + (1 - st.keep) * e.zeta(kDelta) + (ref_[i].steer_rad - ref_[i + 1].steer_rad);
    }
    e.zeta += k.du_ref;
    e.chi(kX) += k.half_x * (e.chi(kPhi) - e_phi_old);
    e.chi(kY) += k.half_y * (e.chi(kPhi) - e_phi_old);
  }

  // The same recursion for each column of the sensitivities (d zeta / d du is the cumulative
  // sum itself: 1 in every speed / steering column of the steps so far, so it is not stored).
  // The kinematic model's A_k is I plus (x, phi) and (y, phi); B_k has (x, v), (y, v), (phi, v),
  // (phi, delta).
  static void advanceSensitivities(const StepCoefficients& k, const LagStates& lags, int cols, Sensitivities& s) {
    const FirstOrderLag &st = lags.steer, &yw = lags.yaw, &sp = lags.speed;
    const Scalar a_xp = k.a(kX, kPhi), a_yp = k.a(kY, kPhi);
    const Scalar b_xv = k.b(kX, kV), b_yv = k.b(kY, kV), b_pv = k.b(kPhi, kV), b_pd = k.b(kPhi, kDelta);
    const Scalar hx = k.half_x, hy = k.half_y, k_pd = k.heading_per_angle_state, k_pr = k.heading_per_yaw_state;
    const Scalar yaw_keep = yw.keep, angle_keep = st.keep;
    const Scalar yaw_per_cmd = yw.on ? k.yaw_per_mean_angle * k.mean_angle_per_cmd : Scalar(0);
    const Scalar yaw_per_angle = yw.on ? k.yaw_per_mean_angle * st.mean : Scalar(0);
    const Scalar angle_per_cmd = st.on ? 1 - st.keep : Scalar(0);
    const Scalar speed_keep = sp.keep, speed_per_cmd = sp.on ? 1 - sp.keep : Scalar(0);
    for (int c = 0; c < cols; c += kNu) {
      // speed column: d zeta_v = 1, d zeta_delta = 0
      const Scalar p0 = s.phi[c];
      const Scalar ms = sp.mean * s.speed[c];  // the speed state's share of the period's mean speed
      const Scalar p1 = p0 + b_pv + k.speed_phi * ms + k_pd * s.angle[c] + k_pr * s.yaw[c];
      s.x[c] += a_xp * p0 + b_xv + k.speed_x * ms + hx * (p1 - p0);
      s.y[c] += a_yp * p0 + b_yv + k.speed_y * ms + hy * (p1 - p0);
      s.phi[c] = p1;
      s.yaw[c] = yaw_keep * s.yaw[c] + yaw_per_angle * s.angle[c];
      s.angle[c] = angle_keep * s.angle[c];
      s.speed[c] = speed_keep * s.speed[c] + speed_per_cmd;
      // steering column: d zeta_v = 0, d zeta_delta = 1
      const int c1 = c + 1;
      const Scalar q0 = s.phi[c1];
      const Scalar q1 = q0 + b_pd + k_pd * s.angle[c1] + k_pr * s.yaw[c1];
      s.x[c1] += a_xp * q0 + hx * (q1 - q0);
      s.y[c1] += a_yp * q0 + hy * (q1 - q0);
      s.phi[c1] = q1;
      s.yaw[c1] = yaw_keep * s.yaw[c1] + yaw_per_cmd + yaw_per_angle * s.angle[c1];
      s.angle[c1] = angle_keep * s.angle[c1] + angle_per_cmd;
    }
  }

  // Output eta(i+1) = chi_err(i+1) into H's lower triangle and f (eq. 35, diagonal Q); only the
  // first `cols` columns of Theta_i are nonzero. The inner loop runs down two columns of H at once
  // (contiguous in memory, the sensitivities loaded once for both); each entry is the same
  // expression as one at a time.
  void accumulateCost(const ErrorState& e, const Sensitivities& s, int cols) {
    const Scalar q[kNx] = {cfg_.q_x, cfg_.q_y, cfg_.q_phi};
    for (int c2 = 0; c2 < cols; c2 += 2) {
      const Scalar w0 = q[0] * s.x[c2], w1 = q[1] * s.y[c2], w2 = q[2] * s.phi[c2];
      qp_.f(c2) += w0 * e.chi(0) + w1 * e.chi(1) + w2 * e.chi(2);
      Scalar* h_col = &qp_.H(0, c2);
      h_col[c2] += w0 * s.x[c2] + w1 * s.y[c2] + w2 * s.phi[c2];
      const int c3 = c2 + 1;  // cols is even: kNu columns per input step
      const Scalar v0 = q[0] * s.x[c3], v1 = q[1] * s.y[c3], v2 = q[2] * s.phi[c3];
      qp_.f(c3) += v0 * e.chi(0) + v1 * e.chi(1) + v2 * e.chi(2);
      Scalar* h_next = &qp_.H(0, c3);
      for (int c1 = c3; c1 < cols; ++c1) {
        const Scalar sx = s.x[c1], sy = s.y[c1], sp = s.phi[c1];
        h_col[c1] += w0 * sx + w1 * sy + w2 * sp;
        h_next[c1] += v0 * sx + v1 * sy + v2 * sp;
      }
    }
  }

  // eq. 39: A = kron(lower-triangular ones(Nc), I_m).
  void buildCumulativeSum() {
    qp_.A.setZero();
    for (int i = 0; i < Nc; ++i)
      for (int j = 0; j <= i; ++j)
        for (int k = 0; k < kNu; ++k) qp_.A(kNu * i + k, kNu * j + k) = 1;
  }

  // In the wheels' angles: the command sent, plan minus the offset, stays inside +-steer_max_rad.
  Input inputMin() const { return Input(cfg_.speed_min_mps, -cfg_.steer_max_rad + steer_offset_rad_); }
  Input inputMax() const { return Input(cfg_.speed_max_mps, cfg_.steer_max_rad + steer_offset_rad_); }
  Input incrementMax() const {
    return Input(cfg_.accel_max_mps2 * kPeriod_s, cfg_.steer_rate_max_rps * kPeriod_s);
  }
  Input incrementMin() const {
    return Input(-cfg_.decel_max_mps2 * kPeriod_s, -cfg_.steer_rate_max_rps * kPeriod_s);
  }

  // eqs. 36-40: increment boxes and absolute input bounds via the cumulative sum.
  void setBounds(const Input& u_prev) {
    const Input du_max = incrementMax(), du_min = incrementMin();
    const Input lo = inputMin() - u_prev, hi = inputMax() - u_prev;
    for (int i = 0; i < Nc; ++i) {
      qp_.lb.template segment<kNu>(kNu * i) = du_min;
      qp_.ub.template segment<kNu>(kNu * i) = du_max;
      qp_.lbA.template segment<kNu>(kNu * i) = lo;
      qp_.ubA.template segment<kNu>(kNu * i) = hi;
    }
  }

  // eq. 43 with a final projection, so that no status can put a command outside its bounds.
  void applyFirstMove(const Input& u_prev, MpcStepResult& r) const {
    const Input du_max = incrementMax(), du_min = incrementMin(), u_min = inputMin(), u_max = inputMax();
    Input du = plan_.template head<kNu>();
    Input u;
    for (int k = 0; k < kNu; ++k) {
      const Scalar base = std::isfinite(u_prev(k)) ? u_prev(k) : Scalar(0);
      const Scalar lo = std::max(du_min(k), u_min(k) - base);
      const Scalar hi = std::min(du_max(k), u_max(k) - base);
      Scalar d = std::isfinite(du(k)) ? du(k) : Scalar(0);
      if (lo <= hi) {
        const Scalar dc = clamp(d, lo, hi);
        // Tolerance: the solver meets its bounds to rounding, which is not a projection.
        if (std::abs(dc - d) > static_cast<Scalar>(1e-6) * (1 + std::abs(du_max(k)))) r.projected = true;
        d = dc;
        u(k) = base + d;
      } else {  // previous input outside the actuator range: the absolute limit wins
        r.projected = true;
        u(k) = clamp(base, u_min(k), u_max(k));
        d = u(k) - base;
      }
      u(k) = clamp(u(k), u_min(k), u_max(k));
      du(k) = d;
    }
    if (r.route_end) {  // at rest at the route's end: hold (0 is reachable, |u_prev| <= kStandstill_mps)
      u(kV) = clamp(0, std::max(u_min(kV), std::isfinite(u_prev(kV)) ? u_prev(kV) + du_min(kV) : u_min(kV)), u_max(kV));
      du(kV) = u(kV) - (std::isfinite(u_prev(kV)) ? u_prev(kV) : Scalar(0));
    }
    r.u = u;
    r.du = du;
  }

  MpcConfig cfg_;
  Problem qp_;
  Solver solver_;
  VecN plan_;
  bool have_plan_ = false;
  int hint_segment_ = -1;
  PathSample ref_[Np + 1];
  Scalar vref_[Np + 1] = {};  // reference speed command per horizon step
  Scalar vdrive_[Np + 1] = {};  // the speed the reference drives over each period (vref_ without the speed lag)
  Scalar slip_[Np + 1] = {};
  int laps_ = 0;
  bool at_route_end_ = false;  // an open route's end reached at rest (trackProgress)
  Scalar last_s_ = 0;
  bool have_s_ = false;
  Scalar wheelbase_eff_m_;
  Scalar speed_pred_mps_ = std::numeric_limits<Scalar>::quiet_NaN();  // predictNextSpeed()
  Scalar steer_offset_rad_ = 0;  // o of this step: wheels' angle = sensor's + o
  MpcStepResult result_;
};

}  // namespace lmpc
