// Linear time-varying MPC in the paper's incremental form (eqs. 24-43), condensed without
// storing Theta (eq. 35): H = sum Theta_i' Q Theta_i + R and f = sum Theta_i' Q e_i from a
// forward pass of the free response and one backward pass of the cost-to-go P_i, lambda_i.
#pragma once

#include <limits>

#include "control/model_adaptation.hpp"
#include "control/mpc_config.hpp"
#include "control/qp_input_form.hpp"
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
    Scalar heading_per_angle = 0;        // g: the kinematic model's (phi, delta) entry of B_k
  };
  // The augmented error xi = [chi_err, angle, yaw, speed, zeta_v, zeta_delta] of the condensing.
  static constexpr int kAug = kNx + 3 + kNu;
  enum AugIndex : int { kAugX = 0, kAugY, kAugPhi, kAugAngle, kAugYaw, kAugSpeed, kAugZv, kAugZd };
  using Mat8 = Eigen::Matrix<Scalar, kAug, kAug>;
  using Row8 = Eigen::Matrix<Scalar, 1, kAug>;
  // F_i's nonzero entries: xi(i+1) = F_i xi(i) (all du zero, without the reference's terms).
  // The heading increment is dphi = g_angle angle + g_yaw yaw + g_speed speed + g_v zeta_v +
  // g_d zeta_d; x' = x + a_xp phi + x_speed speed + x_v zeta_v + hx dphi (y alike), phi' = phi +
  // dphi; the lag states relax; zeta' = zeta.
  struct StepMap {
    Scalar a_xp = 0, a_yp = 0, hx = 0, hy = 0;  // hx, hy: midpoint
    Scalar g_angle = 0, g_yaw = 0, g_speed = 0, g_v = 0, g_d = 0;
    Scalar x_speed = 0, y_speed = 0, x_v = 0, y_v = 0;
    Scalar angle_keep = 0, angle_d = 0;              // angle' = angle_keep angle + angle_d zeta_d
    Scalar yaw_keep = 0, yaw_angle = 0, yaw_d = 0;   // yaw' = yaw_keep yaw + yaw_angle angle + yaw_d zeta_d
    Scalar speed_keep = 0, speed_v = 0;              // speed' = speed_keep speed + speed_v zeta_v
  };
  // What of F_i varies along the horizon (mapAt() makes F_i from it, the lags' constants and the
  // speed linearized at), and the free response after the step.
  struct HorizonStep {
    Scalar x_per_v = 0, y_per_v = 0, phi_per_v = 0;  // B's speed column: T cos, T sin of the course, T tan(delta) / l
    Scalar phi_per_delta = 0;                        // g = T v / (l cos(delta)^2)
    Scalar chi_err[kNx] = {};                        // chi_err(i + 1) with all du zero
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
  // What the last step's condensing started from and linearized at (checked against an
  // independent rollout in tests/control/test_ltv_mpc.cpp): the pose and lag states after the
  // delay compensation (plannedStart()), and per horizon step i in [0, Np] the reference (the
  // rear axle's pose with the heading of its body, its course = body heading + slip, curvature,
  // steering, the speed command and the speed the car drives over period i), with the model's
  // wheelbase.
  struct HorizonPoint {
    State pose;
    Scalar course_rad, curvature_1pm, steer_rad, v_cmd_mps, v_drive_mps;
  };
  struct PlannedStart {
    State pose = State::Zero();
    Scalar steer_rad = 0, yaw_rate_rps = 0, speed_mps = 0;  // the lag states (LagStates')
  };
  const PlannedStart& plannedStart() const { return planned_; }
  HorizonPoint horizonPoint(int i) const {
    return HorizonPoint{refState(i), ref_[i].heading_rad, ref_[i].curvature_1pm, ref_[i].steer_rad, vref_[i],
                        vdrive_[i]};
  }
  Scalar modelWheelbase_m() const { return wheelbase_eff_m_; }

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
    const Scalar s_start_m = finite_in ? rearAxleStart_m(path, r.projection.s_m, chi(kPhi)) : r.projection.s_m;
    sampleReference(path, s_start_m, finite_in && !r.route_end ? v_cap_mps : Scalar(0), u_prev, corr, lags);
    r.ref = ref_[0];
    r.v_ref_mps = vref_[0];
    r.heading_err_rad = wrapAngle(chi(kPhi) - refState(0)(kPhi));
    planned_ = PlannedStart{chi, lags.steer_rad, lags.yaw_rate_rps, lags.speed_mps};
    condense(chi, u_prev, lags);
    setBounds(u_prev);

    if (cfg_.qp_absolute_inputs) input_form_.fromIncrements(qp_);  // qp_input_form.hpp

    if (have_plan_) solver_.shiftWarmStart(kNu);
    r.status = solver_.solve(qp_);
    r.iterations = solver_.iterations();
    const VecN x = cfg_.qp_absolute_inputs ? input_form_.incrementsOf(solver_.x()) : solver_.x();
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

  // Where the horizon's reference starts (docs/routes.md "Start from rest"). The projection puts
  // the reference point (the antenna, a ahead of the rear axle) at its along-track place, but the
  // model's state is the rear axle: the reference's lies a behind that place along the route's
  // course, the car's a behind the antenna along the car's heading, so a car at a heading error
  // psi has its rear axle a (1 - cos psi) ahead of the reference's (0.46 m at 45 deg, a = 1.585 m).
  // An MPC told it is ahead waits for the reference; at rest the reference restarts from the
  // standing car every step (its speed is reached from u_prev = 0), so it waited for ever, 3.4 m
  // off the road. The reference starts that much further on instead: the along-track error of
  // the rear axle is zero at step 0, as the projection makes it for the antenna (6e-5 m at the
  // 0.5 deg of ordinary driving).
  template <class PathT>
  Scalar rearAxleStart_m(const PathT& path, Scalar s0_m, Scalar heading_rad) const {
    const Scalar a = cfg_.reference_point_m;
    if (a == 0) return s0_m;
    const PathSample p = path.sampleAt(s0_m);
    if (!std::isfinite(p.heading_rad) || !std::isfinite(p.curvature_1pm)) return s0_m;
    const Scalar beta = std::asin(clamp(a * p.curvature_1pm, -kMaxPointTurn, kMaxPointTurn));
    const Scalar psi = wrapAngle(heading_rad - (p.heading_rad - beta));  // against the rear axle's course
    // Beyond 90 deg the car faces away from the route: no along-track meaning, keep the projection.
    if (!(std::fabs(psi) < kPi / 2)) return s0_m;
    return s0_m + a * (1 - std::cos(psi));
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
  // plus the lag states' errors: the augmented error xi = [chi_err, angle, yaw, speed, zeta] moves
  // as xi(i+1) = F_i xi(i) + G_i du_i + (reference terms), G_i = F_i's zeta columns (du_i enters as
  // zeta does). With Qb = Q on chi_err, Phi(i, m) = F_{i-1} ... F_m and e the free response:
  //   H_jk = sum_{i>j} (Phi(i, j+1) G_j)' Qb Phi(i, k+1) G_k = W_j' Phi(j+1, k+1) G_k  (k <= j),
  //   W_j = P_{j+1} G_j,  f_j = G_j' lambda_{j+1},
  //   P_i = Qb + F_i' P_{i+1} F_i,  lambda_i = Qb e_i + F_i' lambda_{i+1}  (P_Np = Qb, lambda_Np = Qb e_Np).
  // A forward pass stores each step's slopes and free response (HorizonStep); one backward pass of
  // products with the sparse F_i (timesMap) then yields f and each column pair of H once, written
  // down its contiguous column, instead of a rank-3 update of H's triangle at each of the Np
  // steps. Theta is never stored. tests/control/test_ltv_mpc.cpp checks H and f entry by entry
  // against an independent rollout (CondensedQpOfEveryConfigEqualsTheRolledOutQp).
  void condense(const State& chi, const Input& u_prev, const LagStates& lags) {
    ErrorState e;
    e.chi = chi - refState(0);
    e.chi(kPhi) = wrapAngle(e.chi(kPhi));
    e.zeta = u_prev - refInput(0);
    e.angle = lags.steer.on ? lags.steer_rad - ref_[0].steer_rad : Scalar(0);
    e.yaw = lags.yaw.on ? lags.yaw_rate_rps - vdrive_[0] * ref_[0].curvature_1pm : Scalar(0);
    e.speed = 0;  // the reference starts from the car's speed
    // Forward: each step's slopes and the free response (all du zero) after it. On the stack (1.7
    // kB in double), not in the object: the bare-metal image's RAM is the tighter budget.
    HorizonStep steps[Np];
    for (int i = 0; i < Np; ++i) {
      const StepCoefficients k = stepCoefficients(i, lags);
      advanceFreeResponse(i, k, lags, e);
      HorizonStep& h = steps[i];
      h.x_per_v = k.speed_x;
      h.y_per_v = k.speed_y;
      h.phi_per_v = k.speed_phi;
      h.phi_per_delta = k.heading_per_angle;
      for (int r = 0; r < kNx; ++r) h.chi_err[r] = e.chi(r);
    }
    condenseBackward(steps, lags);
    for (int c = 0; c < N; ++c) {  // the lower triangle (the one the solver reads) is the mirror
      Scalar* h = &qp_.H(0, c);
      for (int r = c + 1; r < N; ++r) h[r] = qp_.H(c, r);
    }
    for (int i = 0; i < Nc; ++i) {
      qp_.H(kNu * i + kV, kNu * i + kV) += cfg_.r_dv;
      qp_.H(kNu * i + kDelta, kNu * i + kDelta) += cfg_.r_ddelta;
    }
  }

  // P and lambda from the horizon's end back to step 1; on the way, at each step j of the control
  // horizon, f_j = G_j' lambda_{j+1} (the zeta entries of lambda_{j+1}' F_j) and H's column pair j
  // from W_j' = the zeta columns of P_{j+1} F_j, transposed (hessianColumns()).
  void condenseBackward(const HorizonStep (&steps)[Np], const LagStates& lags) {
    const Scalar q[kNx] = {cfg_.q_x, cfg_.q_y, cfg_.q_phi};
    StepMap maps[Nc];  // the control horizon's, read again by every column pair of H
    for (int i = 0; i < Nc; ++i) maps[i] = mapAt(steps, i, lags);
    Mat8 p = Mat8::Zero();
    Row8 lambda = Row8::Zero();
    for (int r = 0; r < kNx; ++r) {
      p(r, r) = q[r];
      lambda(r) = q[r] * steps[Np - 1].chi_err[r];
    }
    for (int i = Np - 1; i >= 0; --i) {
      const StepMap m = i < Nc ? maps[i] : mapAt(steps, i, lags);
      const Mat8 t = timesMap(p, m);        // P_{i+1} F_i
      const Row8 lf = timesMap(lambda, m);  // lambda_{i+1}' F_i
      if (i < Nc) {
        qp_.f(kNu * i + kV) = lf(kAugZv);
        qp_.f(kNu * i + kDelta) = lf(kAugZd);
        hessianColumns(i, t.template rightCols<kNu>().transpose(), maps);
      }
      if (i == 0) break;
      p = timesMap(Mat8(t.transpose()), m);  // F_i' P_{i+1} F_i
      lambda = lf;
      for (int r = 0; r < kNx; ++r) {
        p(r, r) += q[r];
        lambda(r) += q[r] * steps[i - 1].chi_err[r];
      }
    }
  }

  // H's column pair j, rows 0 .. 2j + 1 (contiguous; the upper triangle and the diagonal block):
  // H(2k + b, 2j + a) = (Z_{k+1}' G_k)(a, b) for k <= j, with Z_{j+1} = W_j, Z_k = F_k' Z_{k+1}.
  // y = Z_{k+1}' walks back to step 0: y F_k is Z_k' and, in its zeta columns, H's 2x2 block.
  void hessianColumns(int j, Eigen::Matrix<Scalar, kNu, kAug> y, const StepMap (&maps)[Nc]) {
    Scalar* h_v = &qp_.H(0, kNu * j + kV);
    Scalar* h_d = &qp_.H(0, kNu * j + kDelta);
    for (int k = j; k >= 0; --k) {
      y = timesMap(y, maps[k]);
      h_v[kNu * k + kV] = y(kV, kAugZv);
      h_v[kNu * k + kDelta] = y(kV, kAugZd);
      h_d[kNu * k + kV] = y(kDelta, kAugZv);
      h_d[kNu * k + kDelta] = y(kDelta, kAugZd);
    }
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
    k.heading_per_angle = heading_per_angle;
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

  // F_i's nonzero entries from the step's slopes (steps[i]), the speed the model is linearized at
  // and the lags, as stepCoefficients() combines them.
  StepMap mapAt(const HorizonStep (&steps)[Np], int i, const LagStates& lags) const {
    const FirstOrderLag &st = lags.steer, &yw = lags.yaw, &sp = lags.speed;
    const HorizonStep& h = steps[i];
    const Scalar v = vdrive_[cfg_.linearization == Linearization::SinglePoint ? 0 : i];
    const bool midpoint = cfg_.discretization == Discretization::Midpoint;
    const bool steer_or_yaw = st.on || yw.on;
    StepMap m;
    m.a_xp = -v * h.y_per_v;
    m.a_yp = v * h.x_per_v;
    m.hx = midpoint ? m.a_xp / 2 : Scalar(0);
    m.hy = midpoint ? m.a_yp / 2 : Scalar(0);
    const Scalar per_mean_angle = steer_or_yaw ? h.phi_per_delta * (1 - yw.mean) : h.phi_per_delta;
    m.g_angle = per_mean_angle * st.mean;
    m.g_yaw = kPeriod_s * yw.mean;
    m.g_speed = h.phi_per_v * sp.mean;
    const Scalar cmd_share = 1 - sp.mean;  // the command's share of the period's mean speed
    m.g_v = h.phi_per_v * cmd_share;
    m.g_d = steer_or_yaw ? per_mean_angle * (1 - st.mean) : h.phi_per_delta;
    m.x_speed = h.x_per_v * sp.mean;
    m.y_speed = h.y_per_v * sp.mean;
    m.x_v = h.x_per_v * cmd_share;
    m.y_v = h.y_per_v * cmd_share;
    m.angle_keep = st.keep;
    m.angle_d = st.on ? 1 - st.keep : Scalar(0);
    const Scalar yaw_per_mean_angle = (1 - yw.keep) * h.phi_per_delta / kPeriod_s;
    m.yaw_keep = yw.keep;
    m.yaw_angle = yw.on ? yaw_per_mean_angle * st.mean : Scalar(0);
    m.yaw_d = yw.on ? yaw_per_mean_angle * (1 - st.mean) : Scalar(0);
    m.speed_keep = sp.keep;
    m.speed_v = sp.on ? 1 - sp.keep : Scalar(0);
    return m;
  }

  // M F_i for any number of rows (F_i' M' for M' = P, lambda' F_i for a row): each column of the
  // result is a combination of M's columns (contiguous), the heading increment's combination
  // shared.
  template <int Rows>
  static Eigen::Matrix<Scalar, Rows, kAug> timesMap(const Eigen::Matrix<Scalar, Rows, kAug>& p, const StepMap& m) {
    Eigen::Matrix<Scalar, Rows, kAug> t;
    const auto px = p.col(kAugX), py = p.col(kAugY), pp = p.col(kAugPhi);
    const auto pa = p.col(kAugAngle), pr = p.col(kAugYaw), ps = p.col(kAugSpeed);
    const Eigen::Matrix<Scalar, Rows, 1> ph = pp + m.hx * px + m.hy * py;  // per heading increment
    t.col(kAugX) = px;
    t.col(kAugY) = py;
    t.col(kAugPhi) = pp + m.a_xp * px + m.a_yp * py;
    t.col(kAugAngle) = m.g_angle * ph + m.angle_keep * pa + m.yaw_angle * pr;
    t.col(kAugYaw) = m.g_yaw * ph + m.yaw_keep * pr;
    t.col(kAugSpeed) = m.g_speed * ph + m.x_speed * px + m.y_speed * py + m.speed_keep * ps;
    t.col(kAugZv) = p.col(kAugZv) + m.g_v * ph + m.x_v * px + m.y_v * py + m.speed_v * ps;
    t.col(kAugZd) = p.col(kAugZd) + m.g_d * ph + m.angle_d * pa + m.yaw_d * pr;
    return t;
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
      // A previous input above the range makes that floor exceed u_max: the absolute limit wins.
      u(kV) = clamp(u(kV), u_min(kV), u_max(kV));
      du(kV) = u(kV) - (std::isfinite(u_prev(kV)) ? u_prev(kV) : Scalar(0));
    }
    r.u = u;
    r.du = du;
  }

  MpcConfig cfg_;
  Problem qp_;
  AbsoluteInputForm<N, M, kNu> input_form_;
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
  PlannedStart planned_;
};

}  // namespace lmpc
