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
  // laps, and the end of an open route reached at a standstill (the caller latches it).
  Scalar progress_m = 0;
  int laps = 0;
  bool route_end = false;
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
  }
  // The next step searches the whole path (heading-aware) instead of around the last point.
  void forgetRouteProgress() { hint_segment_ = -1; }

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
  // yaw_rate_meas_rps: the odometry yaw rate (NaN: unknown, taken as the angle's steady state).
  // u_sent and steer_meas_rad are the sensor's angles; with a steering offset o in corr the MPC
  // predicts and plans with the wheels' angles (measured + o, sent + o as the angle applied) and
  // returns the angle to send, its plan's minus o, inside +-steer_max_rad (the bounds of the plan
  // are shifted by o so that it is; the increments are the same in both).
  template <class PathT>
  const MpcStepResult& step(const PathT& path, const State& chi_meas, const Input& u_sent, Scalar v_cap_mps,
                            const ModelCorrection& corr = ModelCorrection{},
                            Scalar steer_meas_rad = std::numeric_limits<Scalar>::quiet_NaN(),
                            Scalar yaw_rate_meas_rps = std::numeric_limits<Scalar>::quiet_NaN()) {
    MpcStepResult& r = result_;
    r = MpcStepResult{};
    steer_offset_rad_ = std::isfinite(corr.steer_offset_rad) ? corr.steer_offset_rad : Scalar(0);
    Input u_prev = u_sent;
    u_prev(kDelta) += steer_offset_rad_;
    steer_meas_rad += steer_offset_rad_;
    setLags(corr, u_prev, steer_meas_rad, yaw_rate_meas_rps);
    State chi = chi_meas;
    if (cfg_.delay_compensation_s > 0) {
      if (lag_on_ || yaw_on_) chi = predictThroughLags(chi_meas, u_prev, corr, cfg_.delay_compensation_s);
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
    sampleReference(path, r.projection.s_m, finite_in ? v_cap_mps : Scalar(0), u_prev, corr);
    r.ref = ref_[0];
    r.v_ref_mps = vref_[0];
    r.heading_err_rad = wrapAngle(chi(kPhi) - refState(0)(kPhi));
    condense(chi, u_prev);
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
    r.u(kDelta) = clamp(r.u(kDelta) - steer_offset_rad_, -cfg_.steer_max_rad, cfg_.steer_max_rad);  // to send
    return r;
  }

 private:
  // The lag states of the prediction. Steering (lag_on_): the measured angle relaxes towards the
  // command with tau; over one period of a held command u it moves delta -> u + (delta - u) a, and
  // its mean is u + (delta - u) c, a = exp(-T / tau), c = tau (1 - a) / T. Yaw (yaw_on_): the yaw
  // rate relaxes towards r_ss = v tan(delta) / wheelbase_eff with tau_r in the same way (b, c_r).
  void setLags(const ModelCorrection& corr, const Input& u_prev, Scalar steer_meas_rad, Scalar yaw_rate_meas_rps) {
    const Scalar tau = corr.steer_lag_s, tau_r = corr.yaw_lag_s;
    lag_on_ = cfg_.model_steer_lag && std::isfinite(tau) && tau > 0;
    yaw_on_ = cfg_.model_yaw_lag && std::isfinite(tau_r) && tau_r > 0;
    lag_tau_s_ = lag_on_ ? tau : Scalar(0);
    lag_a_ = lag_on_ ? std::exp(-kPeriod_s / tau) : Scalar(0);
    lag_c_ = lag_on_ ? tau * (1 - lag_a_) / kPeriod_s : Scalar(0);
    yaw_tau_s_ = yaw_on_ ? tau_r : Scalar(0);
    yaw_b_ = yaw_on_ ? std::exp(-kPeriod_s / tau_r) : Scalar(0);
    yaw_c_ = yaw_on_ ? tau_r * (1 - yaw_b_) / kPeriod_s : Scalar(0);
    steer_state_rad_ = lag_on_ && std::isfinite(steer_meas_rad) ? steer_meas_rad : u_prev(kDelta);
    const Scalar v = std::isfinite(u_prev(kV)) ? u_prev(kV) : Scalar(0);  // the speed commanded
    lag_wheelbase_m_ = corr.wheelbaseAt(cfg_.wheelbase_m, v);
    yaw_state_rps_ = std::isfinite(yaw_rate_meas_rps)
                         ? yaw_rate_meas_rps
                         : u_prev(kV) * std::tan(steer_state_rad_) / lag_wheelbase_m_;
  }

  // Delay compensation through the lags: the pose dt ahead under u_prev with the road-wheel
  // angle and the yaw rate relaxing as the model says (RK4), and the lag states at that instant.
  State predictThroughLags(const State& chi, const Input& u_prev, const ModelCorrection& corr, Scalar dt_s) {
    const Scalar l = lag_wheelbase_m_, u_d = u_prev(kDelta), v = u_prev(kV);
    using Vec5 = Eigen::Matrix<Scalar, 5, 1>;
    auto f = [&](const Vec5& z) {
      const Scalar delta = lag_on_ ? z(3) : u_d;
      const Scalar r_ss = v * std::tan(delta) / l;
      const Scalar yaw_rate = yaw_on_ ? z(4) : r_ss;
      const Scalar slip = -corr.slip_gain_s2pm * v * yaw_rate;
      Vec5 d;
      d << v * std::cos(z(2) + slip), v * std::sin(z(2) + slip), yaw_rate,
          lag_on_ ? (u_d - z(3)) / lag_tau_s_ : Scalar(0), yaw_on_ ? (r_ss - z(4)) / yaw_tau_s_ : Scalar(0);
      return d;
    };
    Vec5 z;
    z << chi(kX), chi(kY), chi(kPhi), steer_state_rad_, yaw_state_rps_;
    const Vec5 k1 = f(z);
    const Vec5 k2 = f(z + (dt_s / 2) * k1);
    const Vec5 k3 = f(z + (dt_s / 2) * k2);
    const Vec5 k4 = f(z + dt_s * k3);
    z += (dt_s / 6) * (k1 + 2 * k2 + 2 * k3 + k4);
    if (lag_on_) steer_state_rad_ = u_d + (steer_state_rad_ - u_d) * std::exp(-dt_s / lag_tau_s_);
    yaw_state_rps_ = z(4);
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
    r.route_end = !path.closed() && len - s <= kRouteEndReach_m && std::abs(u_prev(kV)) <= kStandstill_mps;
  }

  // The reference of each horizon step: the route's speed profile under v_cap, reached from the
  // speed commanded last (u_prev) within the speed increment bounds, so the reference is one the
  // car can follow; each sample lies the reference's own distance further along the route.
  template <class PathT>
  void sampleReference(const PathT& path, Scalar s0_m, Scalar v_cap_mps, const Input& u_prev,
                       const ModelCorrection& corr) {
    const Scalar up = cfg_.accel_max_mps2 * kPeriod_s, down = cfg_.decel_max_mps2 * kPeriod_s;
    Scalar v_prev = std::isfinite(u_prev(kV)) ? u_prev(kV) : Scalar(0);
    Scalar s = s0_m;
    const Scalar a = cfg_.reference_point_m;
    for (int i = 0; i <= Np; ++i) {
      ref_[i] = path.sampleAt(s);
      const Scalar want = std::min(ref_[i].speed_mps, v_cap_mps);
      vref_[i] = clamp(want, v_prev - down, v_prev + up);
      if (vref_[i] < 0) vref_[i] = 0;
      v_prev = vref_[i];
      s += vref_[i] * kPeriod_s;
      if (i == 0) wheelbase_eff_m_ = corr.wheelbaseAt(cfg_.wheelbase_m, vref_[0]);
      // The path is the reference point's. On an arc of radius R the rear axle runs on radius
      // sqrt(R^2 - a^2), and the body axis points beta = asin(a kappa) inside the point's course.
      Scalar beta = 0;
      if (a != 0) {
        beta = std::asin(clamp(a * ref_[i].curvature_1pm, -kMaxPointTurn, kMaxPointTurn));
        ref_[i].curvature_1pm /= std::cos(beta);
      }
      // A slipping car keeps its course, not its heading, on the path; an understeering one
      // needs more steering than atan(L kappa).
      slip_[i] = corr.slipAt(vref_[i], ref_[i].curvature_1pm);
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
  KinematicBicycle modelAt(int i) const { return KinematicBicycle{wheelbase_eff_m_, slip_[i]}; }

  // eqs. 25-35 with the affine terms of a time-varying reference:
  //   chi_err(i+1) = A_i chi_err(i) + B_i (zeta_i + du_i) + d_i
  //   zeta(i+1)    = zeta_i + du_i + u_r(i) - u_r(i+1),   zeta_i = u(i-1) - u_r(i)
  void condense(const State& chi, const Input& u_prev) {
    Eigen::Matrix<Scalar, kNx, 1> e_chi = chi - refState(0);
    e_chi(kPhi) = wrapAngle(e_chi(kPhi));
    Eigen::Matrix<Scalar, kNu, 1> e_zeta = u_prev - refInput(0);
    // Sensitivities d(.)/d DeltaU, one row each: positions and heading error (s_x, s_y, s_p),
    // road-wheel angle (s_d) and yaw rate (s_r) states. d zeta / d DeltaU is the cumulative sum
    // itself (1 in every speed column / steering column of the steps so far), so it is not stored,
    // and at step i only the first kNu * min(i + 1, Nc) columns can be nonzero.
    static_assert(kNx == 3 && kNu == 2 && kV == 0 && kDelta == 1, "written out for chi = [x, y, phi], u = [v, delta]");
    Scalar s_x[N] = {}, s_y[N] = {}, s_p[N] = {}, s_d[N] = {}, s_r[N] = {};
    qp_.H.setZero();
    qp_.f.setZero();
    const Scalar q[kNx] = {cfg_.q_x, cfg_.q_y, cfg_.q_phi};
    MatA a_k;
    MatB b_k;
    // Steering actuator state (lag_on_): error of the road-wheel angle against the reference angle.
    Scalar e_d = lag_on_ ? steer_state_rad_ - ref_[0].steer_rad : Scalar(0);
    // Yaw state (yaw_on_): error of the yaw rate against the reference's v_ref kappa.
    Scalar e_r = yaw_on_ ? yaw_state_rps_ - vref_[0] * ref_[0].curvature_1pm : Scalar(0);
    const bool midpoint = cfg_.discretization == Discretization::Midpoint;
    for (int i = 0; i < Np; ++i) {
      const int lin = cfg_.linearization == Linearization::SinglePoint ? 0 : i;
      // Residual of the reference under the model: zero on a straight at constant speed.
      const State xr = refState(i);
      const Input ur = refInput(i);
      State xr_dot;
      // Midpoint: positions advance along the period's mean heading, phi + beta + dphi / 2 (exact
      // on an arc), instead of the heading at its start: Euler's error ((v T)^2 / 2R per step,
      // outwards) would otherwise sit in d and be "corrected" by steering inside the path.
      modelAt(i).linearize(xr, ur, kPeriod_s, a_k, b_k, xr_dot, midpoint ? Scalar(0.5) : Scalar(0));  // eqs. 6-9
      if (lin != i) modelAt(lin).discretize(refState(lin), refInput(lin), kPeriod_s, a_k, b_k);
      State d = xr + kPeriod_s * xr_dot - refState(i + 1);
      d(kPhi) = wrapAngle(d(kPhi));
      const Input du_ref = ur - refInput(i + 1);

      // Lag states (zero coefficients without them). Mean road-wheel angle of the period:
      // (1 - c) u + c delta; the angle moves delta -> a delta + (1 - a) u. Heading increment:
      // T [(1 - c_r) r_ss + c_r r], the yaw rate moves r -> b r + (1 - b) r_ss, r_ss linear in
      // the mean angle with gain g / T. The reference holds delta_r(i) and r_r(i) = v_ref kappa(i).
      const bool lags = lag_on_ || yaw_on_;
      const Scalar g = b_k(kPhi, kDelta);
      const Scalar gh = lags ? g * (1 - yaw_c_) : g;      // heading per mean angle
      const Scalar gr = (1 - yaw_b_) * g / kPeriod_s;      // yaw rate per mean angle
      const Scalar cu = 1 - lag_c_;                        // mean angle per command (per delta: lag_c_)
      if (lags) b_k(kPhi, kDelta) = gh * cu;
      const Scalar k_pd = gh * lag_c_, k_pr = kPeriod_s * yaw_c_;  // heading per angle / yaw-rate state
      const Scalar e_phi_old = e_chi(kPhi);
      e_chi = (a_k * e_chi + b_k * e_zeta + d).eval();
      if (lags) {
        e_chi(kPhi) += k_pd * e_d + k_pr * e_r;
        if (yaw_on_) {
          const Scalar dr_ref = vref_[i] * ref_[i].curvature_1pm - vref_[i + 1] * ref_[i + 1].curvature_1pm;
          e_r = yaw_b_ * e_r + gr * (cu * e_zeta(kDelta) + lag_c_ * e_d) + dr_ref;
        }
        if (lag_on_)
          e_d = lag_a_ * e_d + (1 - lag_a_) * e_zeta(kDelta) + (ref_[i].steer_rad - ref_[i + 1].steer_rad);
      }
      e_zeta += du_ref;
      // The half heading increment of the period moves the positions too (midpoint).
      const Scalar hx = midpoint ? a_k(kX, kPhi) / 2 : Scalar(0), hy = midpoint ? a_k(kY, kPhi) / 2 : Scalar(0);
      e_chi(kX) += hx * (e_chi(kPhi) - e_phi_old);
      e_chi(kY) += hy * (e_chi(kPhi) - e_phi_old);

      // The same recursion for each column of the sensitivities. The kinematic model's A_k is
      // I plus (x, phi) and (y, phi); B_k has (x, v), (y, v), (phi, v), (phi, delta).
      const Scalar a_xp = a_k(kX, kPhi), a_yp = a_k(kY, kPhi);
      const Scalar b_xv = b_k(kX, kV), b_yv = b_k(kY, kV), b_pv = b_k(kPhi, kV), b_pd = b_k(kPhi, kDelta);
      const Scalar r_keep = yaw_on_ ? yaw_b_ : Scalar(0), d_keep = lag_on_ ? lag_a_ : Scalar(0);
      const Scalar r_in = yaw_on_ ? gr * cu : Scalar(0), r_from_d = yaw_on_ ? gr * lag_c_ : Scalar(0);
      const Scalar d_in = lag_on_ ? 1 - lag_a_ : Scalar(0);
      const int cols = kNu * (i + 1 < Nc ? i + 1 : Nc);
      for (int c = 0; c < cols; c += kNu) {
        // speed column: d zeta_v = 1, d zeta_delta = 0
        const Scalar p0 = s_p[c];
        const Scalar p1 = p0 + b_pv + k_pd * s_d[c] + k_pr * s_r[c];
        s_x[c] += a_xp * p0 + b_xv + hx * (p1 - p0);
        s_y[c] += a_yp * p0 + b_yv + hy * (p1 - p0);
        s_p[c] = p1;
        s_r[c] = r_keep * s_r[c] + r_from_d * s_d[c];
        s_d[c] = d_keep * s_d[c];
        // steering column: d zeta_v = 0, d zeta_delta = 1
        const int c1 = c + 1;
        const Scalar q0 = s_p[c1];
        const Scalar q1 = q0 + b_pd + k_pd * s_d[c1] + k_pr * s_r[c1];
        s_x[c1] += a_xp * q0 + hx * (q1 - q0);
        s_y[c1] += a_yp * q0 + hy * (q1 - q0);
        s_p[c1] = q1;
        s_r[c1] = r_keep * s_r[c1] + r_in + r_from_d * s_d[c1];
        s_d[c1] = d_keep * s_d[c1] + d_in;
      }
      // Output eta(i+1) = chi_err(i+1); only the first `cols` columns of Theta_i are nonzero.
      // The inner loop runs down two columns of H at once (contiguous in memory, the
      // sensitivities loaded once for both); each entry is the same expression as one at a time.
      for (int c2 = 0; c2 < cols; c2 += 2) {
        const Scalar w0 = q[0] * s_x[c2], w1 = q[1] * s_y[c2], w2 = q[2] * s_p[c2];
        qp_.f(c2) += w0 * e_chi(0) + w1 * e_chi(1) + w2 * e_chi(2);
        Scalar* h_col = &qp_.H(0, c2);
        h_col[c2] += w0 * s_x[c2] + w1 * s_y[c2] + w2 * s_p[c2];
        const int c3 = c2 + 1;  // cols is even: kNu columns per input step
        const Scalar v0 = q[0] * s_x[c3], v1 = q[1] * s_y[c3], v2 = q[2] * s_p[c3];
        qp_.f(c3) += v0 * e_chi(0) + v1 * e_chi(1) + v2 * e_chi(2);
        Scalar* h_next = &qp_.H(0, c3);
        for (int c1 = c3; c1 < cols; ++c1) {
          const Scalar sx = s_x[c1], sy = s_y[c1], sp = s_p[c1];
          h_col[c1] += w0 * sx + w1 * sy + w2 * sp;
          h_next[c1] += v0 * sx + v1 * sy + v2 * sp;
        }
      }
    }
    for (int i = 0; i < Nc; ++i) {
      qp_.H(kNu * i + kV, kNu * i + kV) += cfg_.r_dv;
      qp_.H(kNu * i + kDelta, kNu * i + kDelta) += cfg_.r_ddelta;
    }
    for (int c1 = 0; c1 < N; ++c1)
      for (int c2 = c1 + 1; c2 < N; ++c2) qp_.H(c1, c2) = qp_.H(c2, c1);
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
  Scalar vref_[Np + 1] = {};  // reference speed per horizon step
  Scalar slip_[Np + 1] = {};
  int laps_ = 0;
  Scalar last_s_ = 0;
  bool have_s_ = false;
  Scalar wheelbase_eff_m_;
  // Lag states of this step (setLags).
  bool lag_on_ = false, yaw_on_ = false;
  Scalar lag_tau_s_ = 0, lag_a_ = 0, lag_c_ = 0;
  Scalar yaw_tau_s_ = 0, yaw_b_ = 0, yaw_c_ = 0;
  Scalar steer_state_rad_ = 0, yaw_state_rps_ = 0;
  Scalar lag_wheelbase_m_ = 0;
  Scalar steer_offset_rad_ = 0;  // o of this step: wheels' angle = sensor's + o
  MpcStepResult result_;
};

}  // namespace lmpc
