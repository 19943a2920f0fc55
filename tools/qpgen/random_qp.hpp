// Host-side generators of QP test problems shared by the QP unit tests, tools/qpgen and the
// benchmark: random SPD problems with feasible boxes, and MPC-shaped problems built from the
// linearized kinematic bicycle (Theta' Q Theta + R, cumulative-sum A), as single draws or as a
// receding-horizon sequence.
#pragma once

#include <Eigen/Core>
#include <Eigen/Eigenvalues>
#include <cmath>
#include <random>

#include "control/bicycle.hpp"
#include "control/qp_types.hpp"
#include "control/scalar.hpp"

namespace lmpc::qpgen {

constexpr int kNc = 15;  // control horizon, steps
constexpr int kNp = 20;  // prediction horizon, steps
constexpr int kVars = kNc * kNu;
constexpr int kRows = kNc * kNu;
using MpcQp = QpProblem<kVars, kRows>;

constexpr Scalar kSpeedIncrement_mps = static_cast<Scalar>(0.05);
constexpr Scalar kSteerIncrement_rad = degToRad(static_cast<Scalar>(6.47));
constexpr Scalar kSpeedMax_mps = 12;
constexpr Scalar kSteerMax_rad = degToRad(30);
constexpr Scalar kPeriod_s = static_cast<Scalar>(0.05);
constexpr Scalar kWheelbase_m = static_cast<Scalar>(2.7);

inline Scalar uniform(std::mt19937& rng, double lo, double hi) {
  return static_cast<Scalar>(std::uniform_real_distribution<double>(lo, hi)(rng));
}

// H = B B' + shift I with B random: SPD with a spread spectrum (cond ~ 1e2..1e4).
template <int N>
Eigen::Matrix<Scalar, N, N> randomSpd(std::mt19937& rng, Scalar shift) {
  Eigen::Matrix<Scalar, N, N> b;
  for (int i = 0; i < N; ++i)
    for (int j = 0; j < N; ++j) b(i, j) = uniform(rng, -1, 1);
  Eigen::Matrix<Scalar, N, N> h = b * b.transpose();
  h.diagonal().array() += shift;
  return h;
}

// SPD H = V diag(lambda) V' with log-spaced eigenvalues giving the requested condition number.
template <int N>
Eigen::Matrix<Scalar, N, N> spdWithCondition(std::mt19937& rng, double condition) {
  Eigen::Matrix<double, N, N> g;
  for (int i = 0; i < N; ++i)
    for (int j = 0; j < N; ++j) g(i, j) = std::normal_distribution<double>(0, 1)(rng);
  Eigen::HouseholderQR<Eigen::Matrix<double, N, N>> qr(g);
  const Eigen::Matrix<double, N, N> v = qr.householderQ();
  Eigen::Matrix<double, N, 1> lambda;
  for (int i = 0; i < N; ++i) lambda(i) = std::pow(condition, -static_cast<double>(i) / (N - 1));
  const Eigen::Matrix<double, N, N> h = v * lambda.asDiagonal() * v.transpose();
  return (0.5 * (h + h.transpose())).template cast<Scalar>();
}

// Random dense problem whose boxes contain a random point x0, so it is feasible; a large
// linear term pushes the unconstrained minimizer far out and makes many constraints active.
template <int N, int M>
QpProblem<N, M> randomFeasibleQp(std::mt19937& rng, Scalar pull) {
  QpProblem<N, M> p;
  p.H = randomSpd<N>(rng, static_cast<Scalar>(0.1));
  for (int i = 0; i < N; ++i) p.f(i) = pull * uniform(rng, -1, 1);
  for (int i = 0; i < M; ++i)
    for (int j = 0; j < N; ++j) p.A(i, j) = uniform(rng, -1, 1);
  Eigen::Matrix<Scalar, N, 1> x0;
  for (int i = 0; i < N; ++i) x0(i) = uniform(rng, -1, 1);
  const Eigen::Matrix<Scalar, M, 1> ax0 = p.A * x0;
  for (int i = 0; i < N; ++i) {
    p.lb(i) = x0(i) - uniform(rng, 0, 1);
    p.ub(i) = x0(i) + uniform(rng, 0, 1);
  }
  for (int i = 0; i < M; ++i) {
    p.lbA(i) = ax0(i) - uniform(rng, 0, 2);
    p.ubA(i) = ax0(i) + uniform(rng, 0, 2);
  }
  return p;
}

// Cumulative-sum map of increments to absolute inputs: kron(lower-triangular ones(Nc), I2).
inline Eigen::Matrix<Scalar, kRows, kVars> cumulativeSum() {
  Eigen::Matrix<Scalar, kRows, kVars> a = Eigen::Matrix<Scalar, kRows, kVars>::Zero();
  for (int k = 0; k < kNc; ++k)
    for (int j = 0; j <= k; ++j)
      for (int i = 0; i < kNu; ++i) a(kNu * k + i, kNu * j + i) = 1;
  return a;
}

// Receding-horizon MPC on the bicycle error model: e_{k+1} = A_k e_k + B_k (u_k - u_ref_k),
// u_k = u_prev + sum of increments. Each problem() is the QP of the current state; advance()
// applies the first increment, moves the reference on and adds a disturbance.
class MpcSequence {
 public:
  explicit MpcSequence(unsigned seed) : rng_(seed) {
    t_s_ = uniform(rng_, 0, 100);
    speed_ref_mps_ = uniform(rng_, 2, 10);
    // Start near the reference, as in tracking after the initial transient.
    error_ << uniform(rng_, -0.3, 0.3), uniform(rng_, -0.3, 0.3), uniform(rng_, -0.1, 0.1);
    u_prev_ = reference(t_s_) + Input(uniform(rng_, -0.3, 0.3), uniform(rng_, -0.05, 0.05));
  }

  MpcQp problem() const {
    // Theta maps increments to the predicted error stack; free = response with zero increments.
    Eigen::Matrix<Scalar, kNp * kNx, kVars> theta = Eigen::Matrix<Scalar, kNp * kNx, kVars>::Zero();
    Eigen::Matrix<Scalar, kNp * kNx, 1> free;
    Eigen::Matrix<Scalar, kNx, kVars> sens = Eigen::Matrix<Scalar, kNx, kVars>::Zero();
    State e = error_;
    const KinematicBicycle model{kWheelbase_m};
    for (int k = 0; k < kNp; ++k) {
      const Input u_ref = reference(t_s_ + k * kPeriod_s);
      MatA a_k;
      MatB b_k;
      model.discretize(State(0, 0, heading(t_s_ + k * kPeriod_s)), u_ref, kPeriod_s, a_k, b_k);
      e = propagate(a_k, e, b_k, u_prev_ - u_ref);
      sens = (a_k * sens).eval();
      for (int j = 0; j <= (k < kNc ? k : kNc - 1); ++j) sens.middleCols(kNu * j, kNu) += b_k;
      for (int i = 0; i < kNx; ++i) free(kNx * k + i) = e(i);
      theta.middleRows(kNx * k, kNx) = sens;
    }
    Eigen::Matrix<Scalar, kNp * kNx, 1> q_diag;
    for (int k = 0; k < kNp; ++k) q_diag.segment(kNx * k, kNx) << 1, 1, static_cast<Scalar>(0.5);
    Eigen::Matrix<Scalar, kVars, 1> r_diag;
    for (int k = 0; k < kNc; ++k) r_diag.segment(kNu * k, kNu) << static_cast<Scalar>(1e-4), static_cast<Scalar>(1e-5);
    MpcQp p;
    p.H = 2 * (theta.transpose() * q_diag.asDiagonal() * theta);
    p.H.diagonal() += 2 * r_diag;
    p.H = (0.5 * (p.H + p.H.transpose())).eval();
    p.f = 2 * theta.transpose() * (q_diag.asDiagonal() * free);
    p.A = cumulativeSum();
    for (int k = 0; k < kNc; ++k) {
      p.lb.segment(kNu * k, kNu) << -kSpeedIncrement_mps, -kSteerIncrement_rad;
      p.ub.segment(kNu * k, kNu) << kSpeedIncrement_mps, kSteerIncrement_rad;
      p.lbA.segment(kNu * k, kNu) << 0 - u_prev_(kV), -kSteerMax_rad - u_prev_(kDelta);
      p.ubA.segment(kNu * k, kNu) << kSpeedMax_mps - u_prev_(kV), kSteerMax_rad - u_prev_(kDelta);
    }
    return p;
  }

  void advance(const Input& du) {
    const KinematicBicycle model{kWheelbase_m};
    const Input u_ref = reference(t_s_);
    MatA a_k;
    MatB b_k;
    model.discretize(State(0, 0, heading(t_s_)), u_ref, kPeriod_s, a_k, b_k);
    u_prev_ += du;
    error_ = propagate(a_k, error_, b_k, u_prev_ - u_ref);
    for (int i = 0; i < kNx; ++i) error_(i) += uniform(rng_, -0.01, 0.01);
    t_s_ += kPeriod_s;
  }

 private:
  // a e + b du, written out: GCC 12 warns falsely on packet loads of 3-float vectors.
  static State propagate(const MatA& a, const State& e, const MatB& b, const Input& du) {
    State next;
    for (int i = 0; i < kNx; ++i) {
      next(i) = 0;
      for (int j = 0; j < kNx; ++j) next(i) += a(i, j) * e(j);
      for (int j = 0; j < kNu; ++j) next(i) += b(i, j) * du(j);
    }
    return next;
  }

  // Reference speed and steering along a path of slowly varying curvature.
  Input reference(Scalar t_s) const {
    return Input(speed_ref_mps_ * (1 + static_cast<Scalar>(0.2) * std::sin(static_cast<Scalar>(0.3) * t_s)),
                 static_cast<Scalar>(0.15) * std::sin(static_cast<Scalar>(0.5) * t_s));
  }
  Scalar heading(Scalar t_s) const { return static_cast<Scalar>(0.4) * t_s; }

  std::mt19937 rng_;
  Scalar t_s_ = 0;
  Scalar speed_ref_mps_ = 5;
  State error_ = State::Zero();
  Input u_prev_ = Input::Zero();
};

// One MPC-shaped problem from a random state, a few steps into its own sequence.
inline MpcQp randomMpcQp(unsigned seed) { return MpcSequence(seed).problem(); }

// Condition number of a symmetric positive definite matrix (in double).
template <int N>
double conditionNumber(const Eigen::Matrix<Scalar, N, N>& h) {
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix<double, N, N>> eig(h.template cast<double>(), Eigen::EigenvaluesOnly);
  return eig.eigenvalues().maxCoeff() / eig.eigenvalues().minCoeff();
}

}  // namespace lmpc::qpgen
