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
  // steer_meas_rad: the measured road-wheel angle (NaN: unknown, taken as u_prev's).
  template <class PathT>
  const MpcStepResult& step(const PathT& path, const State& chi_meas, const Input& u_prev, Scalar v_ref_mps,
                            const ModelCorrection& corr = ModelCorrection{},
                            Scalar steer_meas_rad = std::numeric_limits<Scalar>::quiet_NaN()) {
    MpcStepResult& r = result_;
    r = MpcStepResult{};
    setSteerLag(corr, u_prev, steer_meas_rad);
    State chi = chi_meas;
    if (cfg_.delay_compensation_s > 0) {
      if (lag_on_) chi = predictThroughLag(chi_meas, u_prev, corr, v_ref_mps, cfg_.delay_compensation_s);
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
  // The actuator state of the prediction: the measured angle relaxing towards the command with
  // tau. Over one period of a held command u the angle moves delta -> u + (delta - u) a, and its
  // mean is u + (delta - u) c, a = exp(-T / tau), c = tau (1 - a) / T.
  void setSteerLag(const ModelCorrection& corr, const Input& u_prev, Scalar steer_meas_rad) {
    const Scalar tau = corr.steer_lag_s;
    lag_on_ = cfg_.model_steer_lag && std::isfinite(tau) && tau > 0;
    if (!lag_on_) return;
    lag_tau_s_ = tau;
    lag_a_ = std::exp(-kPeriod_s / tau);
    lag_c_ = tau * (1 - lag_a_) / kPeriod_s;
    steer_state_rad_ = std::isfinite(steer_meas_rad) ? steer_meas_rad : u_prev(kDelta);
  }

  // Delay compensation through the lag: the pose dt ahead under u_prev with the road-wheel angle
  // relaxing towards it (RK4 of the model with the lag state), and the angle at that instant.
  State predictThroughLag(const State& chi, const Input& u_prev, const ModelCorrection& corr, Scalar v_ref_mps,
                          Scalar dt_s) {
    const Scalar v_nom = std::isfinite(v_ref_mps) ? v_ref_mps : Scalar(0);
    const Scalar l = corr.wheelbaseAt(cfg_.wheelbase_m, v_nom);
    const Scalar u_d = u_prev(kDelta), tau = lag_tau_s_;
    using Vec4 = Eigen::Matrix<Scalar, 4, 1>;
    auto f = [&](const Vec4& z) {
      const Scalar yaw_rate = u_prev(kV) * std::tan(z(3)) / l;
      const Scalar slip = -corr.slip_gain_s2pm * u_prev(kV) * yaw_rate;
      Vec4 d;
      d << u_prev(kV) * std::cos(z(2) + slip), u_prev(kV) * std::sin(z(2) + slip), yaw_rate, (u_d - z(3)) / tau;
      return d;
    };
    Vec4 z;
    z << chi(kX), chi(kY), chi(kPhi), steer_state_rad_;
    const Vec4 k1 = f(z);
    const Vec4 k2 = f(z + (dt_s / 2) * k1);
    const Vec4 k3 = f(z + (dt_s / 2) * k2);
    const Vec4 k4 = f(z + dt_s * k3);
    z += (dt_s / 6) * (k1 + 2 * k2 + 2 * k3 + k4);
    steer_state_rad_ = u_d + (steer_state_rad_ - u_d) * std::exp(-dt_s / tau);  // exact for the lag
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

      if (lag_on_) {
        // The heading integrates the mean road-wheel angle of the period, (1 - c) u + c delta;
        // the angle itself moves delta -> a delta + (1 - a) u. The reference holds delta_r(i).
        const Scalar g = b_k(kPhi, kDelta);
        b_k(kPhi, kDelta) = g * (1 - lag_c_);
        const Scalar gc = g * lag_c_;
        e_chi = (a_k * e_chi + b_k * e_zeta + d).eval();
        e_chi(kPhi) += gc * e_d;
        e_d = lag_a_ * e_d + (1 - lag_a_) * e_zeta(kDelta) + (ref_[i].steer_rad - ref_[i + 1].steer_rad);
        s_chi = (a_k * s_chi + b_k * s_zeta).eval();
        s_chi.row(kPhi) += gc * s_d;
        s_d = (lag_a_ * s_d + (1 - lag_a_) * s_zeta.row(kDelta)).eval();
        if (i < Nc) s_d(kNu * i + kDelta) += 1 - lag_a_;
      } else {
        e_chi = (a_k * e_chi + b_k * e_zeta + d).eval();
        s_chi = (a_k * s_chi + b_k * s_zeta).eval();
      }
      e_zeta += du_ref;
      if (i < Nc) {
        s_chi.template block<kNx, kNu>(0, kNu * i) += b_k;
        s_zeta.template block<kNu, kNu>(0, kNu * i) += Eigen::Matrix<Scalar, kNu, kNu>::Identity();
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
  // Steering lag of this step (setSteerLag).
  bool lag_on_ = false;
  Scalar lag_tau_s_ = 0, lag_a_ = 0, lag_c_ = 0;
  Scalar steer_state_rad_ = 0;
  MpcStepResult result_;
};

}  // namespace lmpc
