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
  using Problem = QpProblem<N, M>;
  using Solver = QpSolver<N, M, MaxQpIterations>;
  using VecN = Eigen::Matrix<Scalar, N, 1>;

  explicit LtvMpc(const MpcConfig& cfg = MpcConfig{}) : cfg_(cfg), wheelbase_eff_m_(cfg.wheelbase_m) {
    buildCumulativeSum();
    reset();
  }

  // Forgets the warm start, the previous plan and the path search hint.
  void reset() {
    solver_.resetWarmStart();
    plan_.setZero();
    have_plan_ = false;
    hint_segment_ = -1;
  }

  const MpcConfig& config() const { return cfg_; }
  const Problem& problem() const { return qp_; }
  const Solver& solver() const { return solver_; }

  // One control step: chi is the pose the controller believes, u_prev the input applied
  // over the last period, v_ref the reference speed; corr adapts the model to the car
  // (zero: the paper's kinematic model).
  // steer_meas_rad: the measured road-wheel angle (NaN: unknown, taken as u_prev's);
  // yaw_rate_meas_rps: the odometry yaw rate (NaN: unknown, taken as the angle's steady state).
  template <class PathT>
  const MpcStepResult& step(const PathT& path, const State& chi_meas, const Input& u_prev, Scalar v_ref_mps,
                            const ModelCorrection& corr = ModelCorrection{},
                            Scalar steer_meas_rad = std::numeric_limits<Scalar>::quiet_NaN(),
                            Scalar yaw_rate_meas_rps = std::numeric_limits<Scalar>::quiet_NaN()) {
    MpcStepResult& r = result_;
    r = MpcStepResult{};
    setLags(corr, u_prev, v_ref_mps, steer_meas_rad, yaw_rate_meas_rps);
    State chi = chi_meas;
    if (cfg_.delay_compensation_s > 0) {
      if (lag_on_ || yaw_on_) chi = predictThroughLags(chi_meas, u_prev, corr, cfg_.delay_compensation_s);
      else chi = KinematicBicycle{cfg_.wheelbase_m}.rk4Step(chi_meas, u_prev, cfg_.delay_compensation_s);
    }
    const bool finite_in = allFinite(chi.data(), kNx) && allFinite(u_prev.data(), kNu) && std::isfinite(v_ref_mps);
    if (finite_in) {
      r.projection = hint_segment_ < 0 ? path.projectGlobal(chi(kX), chi(kY))
                                       : path.project(chi(kX), chi(kY), hint_segment_, cfg_.search_window_segments);
      hint_segment_ = r.projection.segment;
    }
    sampleReference(path, r.projection.s_m, v_ref_mps, corr);
    r.ref = ref_[0];
    r.heading_err_rad = wrapAngle(chi(kPhi) - refState(0)(kPhi));
    condense(chi, u_prev, v_ref_mps);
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
    return r;
  }

 private:
  // The lag states of the prediction. Steering (lag_on_): the measured angle relaxes towards the
  // command with tau; over one period of a held command u it moves delta -> u + (delta - u) a, and
  // its mean is u + (delta - u) c, a = exp(-T / tau), c = tau (1 - a) / T. Yaw (yaw_on_): the yaw
  // rate relaxes towards r_ss = v tan(delta) / wheelbase_eff with tau_r in the same way (b, c_r).
  void setLags(const ModelCorrection& corr, const Input& u_prev, Scalar v_ref_mps, Scalar steer_meas_rad,
               Scalar yaw_rate_meas_rps) {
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
    const Scalar v = std::isfinite(v_ref_mps) ? v_ref_mps : Scalar(0);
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

  template <class PathT>
  void sampleReference(const PathT& path, Scalar s0_m, Scalar v_ref_mps, const ModelCorrection& corr) {
    const Scalar ds = v_ref_mps * kPeriod_s;  // reference advanced at the reference speed
    const Scalar v = std::isfinite(v_ref_mps) ? v_ref_mps : Scalar(0);
    wheelbase_eff_m_ = corr.wheelbaseAt(cfg_.wheelbase_m, v);
    for (int i = 0; i <= Np; ++i) {
      ref_[i] = path.sampleAt(s0_m + ds * static_cast<Scalar>(i));
      // A slipping car keeps its course, not its heading, on the path; an understeering one
      // needs more steering than atan(L kappa).
      slip_[i] = corr.slipAt(v, ref_[i].curvature_1pm);
      ref_[i].steer_rad = std::atan(wheelbase_eff_m_ * ref_[i].curvature_1pm);
    }
  }

  State refState(int i) const { return State(ref_[i].x_m, ref_[i].y_m, ref_[i].heading_rad - slip_[i]); }
  Input refInput(int i, Scalar v_ref_mps) const { return Input(v_ref_mps, ref_[i].steer_rad); }
  KinematicBicycle modelAt(int i) const { return KinematicBicycle{wheelbase_eff_m_, slip_[i]}; }

  // eqs. 25-35 with the affine terms of a time-varying reference:
  //   chi_err(i+1) = A_i chi_err(i) + B_i (zeta_i + du_i) + d_i
  //   zeta(i+1)    = zeta_i + du_i + u_r(i) - u_r(i+1),   zeta_i = u(i-1) - u_r(i)
  void condense(const State& chi, const Input& u_prev, Scalar v_ref_mps) {
    Eigen::Matrix<Scalar, kNx, 1> e_chi = chi - refState(0);
    e_chi(kPhi) = wrapAngle(e_chi(kPhi));
    Eigen::Matrix<Scalar, kNu, 1> e_zeta = u_prev - refInput(0, v_ref_mps);
    Eigen::Matrix<Scalar, kNx, N> s_chi = Eigen::Matrix<Scalar, kNx, N>::Zero();  // d chi_err / d DeltaU
    Eigen::Matrix<Scalar, kNu, N> s_zeta = Eigen::Matrix<Scalar, kNu, N>::Zero();
    qp_.H.setZero();
    qp_.f.setZero();
    const Scalar q[kNx] = {cfg_.q_x, cfg_.q_y, cfg_.q_phi};
    MatA a_k;
    MatB b_k;
    // Steering actuator state (lag_on_): error of the road-wheel angle against the reference
    // angle, and its sensitivity to Delta U.
    Scalar e_d = lag_on_ ? steer_state_rad_ - ref_[0].steer_rad : Scalar(0);
    Eigen::Matrix<Scalar, 1, N> s_d = Eigen::Matrix<Scalar, 1, N>::Zero();
    // Yaw state (yaw_on_): error of the yaw rate against the reference's v_ref kappa.
    Scalar e_r = yaw_on_ ? yaw_state_rps_ - v_ref_mps * ref_[0].curvature_1pm : Scalar(0);
    Eigen::Matrix<Scalar, 1, N> s_r = Eigen::Matrix<Scalar, 1, N>::Zero();
    for (int i = 0; i < Np; ++i) {
      const int lin = cfg_.linearization == Linearization::SinglePoint ? 0 : i;
      // Residual of the reference under the Euler model: zero on a straight at constant speed.
      const State xr = refState(i);
      const Input ur = refInput(i, v_ref_mps);
      State xr_dot;
      modelAt(i).linearize(xr, ur, kPeriod_s, a_k, b_k, xr_dot);  // eqs. 6-9
      if (lin != i) modelAt(lin).discretize(refState(lin), refInput(lin, v_ref_mps), kPeriod_s, a_k, b_k);
      State d = xr + kPeriod_s * xr_dot - refState(i + 1);
      d(kPhi) = wrapAngle(d(kPhi));
      const Input du_ref = ur - refInput(i + 1, v_ref_mps);
      const bool midpoint = cfg_.discretization == Discretization::Midpoint;
      if (midpoint) {
        // Positions advance along the period's mean heading, phi + beta + dphi / 2 (exact on an
        // arc), instead of the heading at its start: Euler's error ((v T)^2 / 2R per step,
        // outwards) would otherwise sit in d and be "corrected" by steering inside the path.
        const Scalar th = xr(kPhi) + slip_[i] + kPeriod_s * xr_dot(kPhi) / 2;
        const Scalar c = std::cos(th), sn = std::sin(th), v = ur(kV);
        a_k(kX, kPhi) = -kPeriod_s * v * sn;
        a_k(kY, kPhi) = kPeriod_s * v * c;
        b_k(kX, kV) = kPeriod_s * c;
        b_k(kY, kV) = kPeriod_s * sn;
        const State xr1 = refState(i + 1);
        d(kX) = xr(kX) + kPeriod_s * v * c - xr1(kX);
        d(kY) = xr(kY) + kPeriod_s * v * sn - xr1(kY);
      }
      const Scalar e_phi_old = e_chi(kPhi);
      const Eigen::Matrix<Scalar, 1, N> s_phi_old = midpoint ? Eigen::Matrix<Scalar, 1, N>(s_chi.row(kPhi))
                                                             : Eigen::Matrix<Scalar, 1, N>::Zero();

      if (lag_on_ || yaw_on_) {
        // Mean road-wheel angle of the period: (1 - c) u + c delta; the angle moves
        // delta -> a delta + (1 - a) u. Heading increment: T [(1 - c_r) r_ss + c_r r], the yaw
        // rate moves r -> b r + (1 - b) r_ss, r_ss linear in the mean angle with gain g / T.
        // The reference holds delta_r(i) and r_r(i) = v_ref kappa(i).
        const Scalar g = b_k(kPhi, kDelta);
        const Scalar gh = g * (1 - yaw_c_);          // heading per mean angle
        const Scalar gr = (1 - yaw_b_) * g / kPeriod_s;  // yaw rate per mean angle
        const Scalar cu = 1 - lag_c_;                // mean angle per command (per delta: lag_c_)
        b_k(kPhi, kDelta) = gh * cu;
        e_chi = (a_k * e_chi + b_k * e_zeta + d).eval();
        e_chi(kPhi) += gh * lag_c_ * e_d + kPeriod_s * yaw_c_ * e_r;
        s_chi = (a_k * s_chi + b_k * s_zeta).eval();
        s_chi.row(kPhi) += gh * lag_c_ * s_d + kPeriod_s * yaw_c_ * s_r;
        if (yaw_on_) {
          const Scalar dr_ref = v_ref_mps * (ref_[i].curvature_1pm - ref_[i + 1].curvature_1pm);
          e_r = yaw_b_ * e_r + gr * (cu * e_zeta(kDelta) + lag_c_ * e_d) + dr_ref;
          s_r = (yaw_b_ * s_r + gr * (cu * s_zeta.row(kDelta) + lag_c_ * s_d)).eval();
          if (i < Nc) s_r(kNu * i + kDelta) += gr * cu;
        }
        if (lag_on_) {
          e_d = lag_a_ * e_d + (1 - lag_a_) * e_zeta(kDelta) + (ref_[i].steer_rad - ref_[i + 1].steer_rad);
          s_d = (lag_a_ * s_d + (1 - lag_a_) * s_zeta.row(kDelta)).eval();
          if (i < Nc) s_d(kNu * i + kDelta) += 1 - lag_a_;
        }
      } else {
        e_chi = (a_k * e_chi + b_k * e_zeta + d).eval();
        s_chi = (a_k * s_chi + b_k * s_zeta).eval();
      }
      e_zeta += du_ref;
      if (i < Nc) {
        s_chi.template block<kNx, kNu>(0, kNu * i) += b_k;
        s_zeta.template block<kNu, kNu>(0, kNu * i) += Eigen::Matrix<Scalar, kNu, kNu>::Identity();
      }
      if (midpoint) {  // the half heading increment of the period moves the positions too
        const Scalar hx = a_k(kX, kPhi) / 2, hy = a_k(kY, kPhi) / 2;
        const Scalar dphi = e_chi(kPhi) - e_phi_old;
        e_chi(kX) += hx * dphi;
        e_chi(kY) += hy * dphi;
        const Eigen::Matrix<Scalar, 1, N> ds = s_chi.row(kPhi) - s_phi_old;
        s_chi.row(kX) += hx * ds;
        s_chi.row(kY) += hy * ds;
      }
      // Output eta(i+1) = chi_err(i+1); only the first `cols` columns of Theta_i are nonzero.
      // Rows copied out once so the inner loop runs down a column of H, contiguous in memory.
      static_assert(kNx == 3, "the weighted rows below are written out for chi = [x, y, phi]");
      const int cols = kNu * (i + 1 < Nc ? i + 1 : Nc);
      const Eigen::Matrix<Scalar, kNx, N, Eigen::RowMajor> th = s_chi;
      for (int c2 = 0; c2 < cols; ++c2) {
        const Scalar w0 = q[0] * th(0, c2), w1 = q[1] * th(1, c2), w2 = q[2] * th(2, c2);
        qp_.f(c2) += w0 * e_chi(0) + w1 * e_chi(1) + w2 * e_chi(2);
        Scalar* h_col = &qp_.H(0, c2);
        for (int c1 = c2; c1 < cols; ++c1) h_col[c1] += w0 * th(0, c1) + w1 * th(1, c1) + w2 * th(2, c1);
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

  Input inputMin() const { return Input(cfg_.speed_min_mps, -cfg_.steer_max_rad); }
  Input inputMax() const { return Input(cfg_.speed_max_mps, cfg_.steer_max_rad); }
  Input incrementMax() const {
    return Input(cfg_.accel_max_mps2 * kPeriod_s, cfg_.steer_rate_max_rps * kPeriod_s);
  }

  // eqs. 36-40: increment boxes and absolute input bounds via the cumulative sum.
  void setBounds(const Input& u_prev) {
    const Input du_max = incrementMax();
    const Input lo = inputMin() - u_prev, hi = inputMax() - u_prev;
    for (int i = 0; i < Nc; ++i) {
      qp_.lb.template segment<kNu>(kNu * i) = -du_max;
      qp_.ub.template segment<kNu>(kNu * i) = du_max;
      qp_.lbA.template segment<kNu>(kNu * i) = lo;
      qp_.ubA.template segment<kNu>(kNu * i) = hi;
    }
  }

  // eq. 43 with a final projection, so that no status can put a command outside its bounds.
  void applyFirstMove(const Input& u_prev, MpcStepResult& r) const {
    const Input du_max = incrementMax(), u_min = inputMin(), u_max = inputMax();
    Input du = plan_.template head<kNu>();
    Input u;
    for (int k = 0; k < kNu; ++k) {
      const Scalar base = std::isfinite(u_prev(k)) ? u_prev(k) : Scalar(0);
      const Scalar lo = std::max(-du_max(k), u_min(k) - base);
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
  Scalar slip_[Np + 1] = {};
  Scalar wheelbase_eff_m_;
  // Lag states of this step (setLags).
  bool lag_on_ = false, yaw_on_ = false;
  Scalar lag_tau_s_ = 0, lag_a_ = 0, lag_c_ = 0;
  Scalar yaw_tau_s_ = 0, yaw_b_ = 0, yaw_c_ = 0;
  Scalar steer_state_rad_ = 0, yaw_state_rps_ = 0;
  Scalar lag_wheelbase_m_ = 0;
  MpcStepResult result_;
};

}  // namespace lmpc
