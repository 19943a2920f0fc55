// LTV-MPC: the condensed QP against an independent rollout of the error model, the error model
// against the nonlinear model (second-order agreement), closed loop on the controller's own
// model, and the bounds of the applied input under every status.
#include <gtest/gtest.h>

#include <algorithm>
#include <cstdio>
#include <limits>
#include <memory>
#include <random>
#include <vector>

#include "control/ltv_mpc.hpp"
#include "path_util.hpp"

using namespace lmpc;

namespace {

using Mpc = LtvMpc<PaperDims>;
using Path = ReferencePath<2048>;
constexpr Scalar kT = PaperDims::kPeriod_s;
constexpr int kN = PaperDims::kVars;

// The condensing is certified in the paper's increment form (eqs. 36-40), which problem() shows
// only with the absolute-input form off (control/qp_input_form.hpp, tested on its own in
// test_qp_input_form.cpp).
MpcConfig incrementForm(MpcConfig c) {
  c.qp_absolute_inputs = false;
  return c;
}

std::unique_ptr<Path> circlePath(Scalar radius) {
  std::vector<Scalar> x, y;
  for (Scalar th = 0; th < 1.5 * kPi; th += Scalar(0.25) / radius) {
    x.push_back(radius * std::sin(th));
    y.push_back(radius * (1 - std::cos(th)));
  }
  auto p = std::make_unique<Path>();
  EXPECT_EQ(test::loadPath(*p, x.data(), y.data(), static_cast<int>(x.size()), Scalar(2.6), test::noEndStop()),
            PathStatus::Ok);
  return p;
}

std::unique_ptr<Path> sinePath() {
  std::vector<Scalar> x, y;
  for (Scalar px = -10; px <= 400; px += Scalar(0.5)) {
    x.push_back(px);
    y.push_back(4 * std::sin(2 * kPi * px / 80));
  }
  auto p = std::make_unique<Path>();
  EXPECT_EQ(test::loadPath(*p, x.data(), y.data(), static_cast<int>(x.size()), Scalar(2.6), test::noEndStop()),
            PathStatus::Ok);
  return p;
}

// A straight open route of length_m driven at v_mps that ramps to a stop at its end.
std::unique_ptr<Path> straightPathWithStop(Scalar length_m, Scalar v_mps, Scalar decel_mps2) {
  std::vector<Scalar> x, y;
  for (Scalar px = 0; px <= length_m; px += Scalar(0.5)) {
    x.push_back(px);
    y.push_back(0);
  }
  RouteOptions o;
  o.cruise_mps = v_mps;
  o.decel_max_mps2 = decel_mps2;
  auto p = std::make_unique<Path>();
  EXPECT_EQ(test::loadPath(*p, x.data(), y.data(), static_cast<int>(x.size()), Scalar(2.6), o), PathStatus::Ok);
  return p;
}

struct Rollout {
  Scalar cost;              // 0.5 sum chi_err' Q chi_err + 0.5 sum du' R du
  std::vector<State> err;   // chi_err(1..Np)
};

// The error model written with absolute inputs, independently of the augmented-state recursion.
// The reference (arc length and speed per step) is an input: the MPC's own (referenceOf) where the
// condensing is checked, its rule is checked on its own (ReferenceSpeedFollowsTheProfile...).
Rollout rolloutLinear(const Path& path, const MpcConfig& cfg, const State& chi, const Input& u_prev,
                      const test::RefSequence& rs, const Eigen::Matrix<Scalar, kN, 1>& du) {
  const KinematicBicycle m{cfg.wheelbase_m};
  auto ref = [&](int i) { return path.sampleAt(rs.s_m[i]); };
  auto xr = [&](int i) { const PathSample s = ref(i); return State(s.x_m, s.y_m, s.heading_rad); };
  auto ur = [&](int i) { return Input(rs.v_mps[i], ref(i).steer_rad); };
  Rollout out{0, {}};
  State e = chi - xr(0);
  e(kPhi) = wrapAngle(e(kPhi));
  Input u = u_prev;
  for (int i = 0; i < PaperDims::Np; ++i) {
    if (i < PaperDims::Nc) u += du.segment<kNu>(kNu * i);
    MatA a;
    MatB b;
    m.discretize(xr(i), ur(i), kT, a, b);
    State d = xr(i) + kT * m.f(xr(i), ur(i)) - xr(i + 1);
    d(kPhi) = wrapAngle(d(kPhi));
    e = a * e + b * (u - ur(i)) + d;
    out.err.push_back(e);
    out.cost += Scalar(0.5) * (cfg.q_x * e(0) * e(0) + cfg.q_y * e(1) * e(1) + cfg.q_phi * e(2) * e(2));
  }
  for (int i = 0; i < PaperDims::Nc; ++i)
    out.cost += Scalar(0.5) * (cfg.r_dv * du(2 * i) * du(2 * i) + cfg.r_ddelta * du(2 * i + 1) * du(2 * i + 1));
  return out;
}

}  // namespace

TEST(LtvMpc, CondensedQpEqualsTheRolledOutCost) {
  auto path = sinePath();
  const MpcConfig cfg;
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> uni(-1, 1);
  for (int trial = 0; trial < 20; ++trial) {
    Mpc mpc(incrementForm(cfg));
    const Scalar px = static_cast<Scalar>(20 + 150 * (uni(rng) + 1));
    const State chi(px + Scalar(0.3 * uni(rng)), 4 * std::sin(2 * kPi * px / 80) + Scalar(0.5 * uni(rng)),
                    std::atan(4 * 2 * kPi / 80 * std::cos(2 * kPi * px / 80)) + Scalar(0.1 * uni(rng)));
    const Input u_prev(Scalar(8 + 5 * (uni(rng) + 1)), Scalar(0.1 * uni(rng)));
    const Scalar v_ref = Scalar(8.33 + 3 * (uni(rng) + 1));
    mpc.step(*path, chi, u_prev, v_ref);
    const auto& qp = mpc.problem();
    EXPECT_TRUE(qp.H.isApprox(qp.H.transpose()));
    const Eigen::Matrix<Scalar, kN, 1> zero = Eigen::Matrix<Scalar, kN, 1>::Zero();
    const test::RefSequence rs = test::referenceOf(mpc);
    EXPECT_NEAR(rs.s_m[0], path->projectGlobal(chi(kX), chi(kY)).s_m, 1e-9);  // from the car's own place
    const Scalar j0 = rolloutLinear(*path, cfg, chi, u_prev, rs, zero).cost;
    for (int k = 0; k < 5; ++k) {
      Eigen::Matrix<Scalar, kN, 1> z;
      for (int i = 0; i < kN; ++i) z(i) = Scalar(0.05 * uni(rng));
      const Scalar direct = rolloutLinear(*path, cfg, chi, u_prev, rs, z).cost - j0;
      const Scalar condensed = Scalar(0.5) * z.dot(qp.H * z) + qp.f.dot(z);
      EXPECT_NEAR(condensed, direct, (sizeof(Scalar) == 8 ? 1e-9 : 2e-3) * (1 + std::abs(direct)));
    }
  }
}

// The linear error model must agree with the nonlinear Euler rollout to second order. On a
// circle the reference input is constant, so both rollouts share the same base input.
TEST(LtvMpc, ErrorModelMatchesTheNonlinearModelToSecondOrder) {
  if (sizeof(Scalar) != 8) GTEST_SKIP() << "needs double precision to see the second-order term";
  auto path = circlePath(40);
  const MpcConfig cfg;
  const KinematicBicycle m{cfg.wheelbase_m};
  const Scalar v_ref = 11.1;
  const PathSample s0 = path->sampleAt(60);
  const Input u_ref(v_ref, s0.steer_rad);
  Eigen::Matrix<Scalar, kN, 1> dir;
  for (int i = 0; i < kN; ++i) dir(i) = (i % 2 ? 0.02 : 0.05) * std::cos(0.7 * i);
  auto mismatch = [&](Scalar eps) {
    const State chi(s0.x_m, s0.y_m + eps, s0.heading_rad + eps);
    const Scalar s_start = path->projectGlobal(chi(kX), chi(kY)).s_m;
    const Rollout lin = rolloutLinear(*path, cfg, chi, u_ref, test::constantReference(s_start, v_ref, kT, PaperDims::Np),
                                      eps * dir);
    State x = chi;
    Input u = u_ref;
    Scalar worst = 0;
    const PathProjection pr = path->projectGlobal(chi(kX), chi(kY));
    for (int i = 0; i < PaperDims::Np; ++i) {
      if (i < PaperDims::Nc) u += eps * dir.segment<kNu>(kNu * i);
      x = x + kT * m.f(x, u);  // eq. 9 applied to the nonlinear model
      const PathSample r = path->sampleAt(pr.s_m + v_ref * kT * (i + 1));
      State e = x - State(r.x_m, r.y_m, r.heading_rad);
      e(kPhi) = wrapAngle(e(kPhi));
      worst = std::max(worst, (e - lin.err[i]).norm());
    }
    return worst;
  };
  const Scalar m1 = mismatch(0.02), m2 = mismatch(0.01);
  EXPECT_LT(m1, 0.05);
  EXPECT_NEAR(m1 / m2, 4, 1.2);  // second order: halving the perturbation quarters the mismatch
}

TEST(LtvMpc, TracksTheSineOnItsOwnModel) {
  auto path = sinePath();
  for (Scalar kmh : {30, 40, 50}) {
    Mpc mpc;
    const KinematicBicycle m{2.6};
    const Scalar v = kmh / Scalar(3.6);
    const PathSample s0 = path->sampleAt(path->projectGlobal(0, 0).s_m);
    State x(s0.x_m, s0.y_m, s0.heading_rad);
    Input u(v, s0.steer_rad);
    Scalar worst = 0;
    for (int k = 0; k < 100; ++k) {
      const MpcStepResult& r = mpc.step(*path, x, u, v);
      ASSERT_EQ(r.status, QpStatus::Solved) << "step " << k;
      u = r.u;
      x = m.rk4Step(x, u, kT);
      worst = std::max(worst, std::abs(path->projectGlobal(x(kX), x(kY)).lateral_m));
    }
    EXPECT_LT(worst, 0.10) << kmh << " km/h";
  }
}

TEST(LtvMpc, AppliedInputStaysInBoundsWhateverTheStatus) {
  auto path = sinePath();
  const MpcConfig cfg;
  Mpc mpc(cfg);
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> uni(-1, 1);
  Input u(8, 0);
  const Scalar nan = std::numeric_limits<Scalar>::quiet_NaN();
  int fallbacks = 0;
  for (int k = 0; k < 400; ++k) {
    State chi(Scalar(100 + 40 * uni(rng)), Scalar(30 * uni(rng)), Scalar(3 * uni(rng)));
    if (k % 7 == 0) chi(kY) = nan;
    if (k % 11 == 0) chi(kX) = std::numeric_limits<Scalar>::infinity();
    const Scalar v_ref = k % 13 == 0 ? nan : Scalar(5 + 10 * (uni(rng) + 1));
    const MpcStepResult& r = mpc.step(*path, chi, u, v_ref);
    fallbacks += r.fallback;
    ASSERT_TRUE(std::isfinite(r.u(kV)) && std::isfinite(r.u(kDelta)));
    EXPECT_LE(std::abs(r.u(kDelta)), cfg.steer_max_rad + 1e-6);
    EXPECT_GE(r.u(kV), cfg.speed_min_mps - 1e-6);
    EXPECT_LE(r.u(kV), cfg.speed_max_mps + 1e-6);
    EXPECT_LE(std::abs(r.u(kDelta) - u(kDelta)), cfg.steer_rate_max_rps * kT * (1 + 1e-5));
    EXPECT_LE(std::abs(r.u(kV) - u(kV)), cfg.accel_max_mps2 * kT * (1 + 1e-5));
    u = r.u;
  }
  EXPECT_GT(fallbacks, 0);  // the non-finite inputs must have taken the fallback path
}

TEST(LtvMpc, PreviousInputOutsideTheRangeIsBroughtBackInside) {
  auto path = sinePath();
  const MpcConfig cfg;
  Mpc mpc(cfg);
  const PathSample s = path->sampleAt(50);
  const MpcStepResult& r = mpc.step(*path, State(s.x_m, s.y_m, s.heading_rad), Input(40, 1.0), 11);
  EXPECT_TRUE(r.projected);
  EXPECT_LE(r.u(kV), cfg.speed_max_mps);
  EXPECT_LE(std::abs(r.u(kDelta)), cfg.steer_max_rad);
}

TEST(LtvMpc, SinglePointLinearizationIsAvailableAndTracks) {
  auto path = sinePath();
  MpcConfig cfg;
  cfg.linearization = Linearization::SinglePoint;
  Mpc mpc(cfg);
  const KinematicBicycle m{2.6};
  const Scalar v = 30 / Scalar(3.6);
  const PathSample s0 = path->sampleAt(path->projectGlobal(0, 0).s_m);
  State x(s0.x_m, s0.y_m, s0.heading_rad);
  Input u(v, s0.steer_rad);
  Scalar worst = 0;
  for (int k = 0; k < 100; ++k) {
    u = mpc.step(*path, x, u, v).u;
    x = m.rk4Step(x, u, kT);
    worst = std::max(worst, std::abs(path->projectGlobal(x(kX), x(kY)).lateral_m));
  }
  EXPECT_LT(worst, 0.5);
}

// The delay compensation hands the MPC the pose predicted with the previous input.
TEST(LtvMpc, DelayCompensationPredictsThePoseAhead) {
  auto path = sinePath();
  MpcConfig cfg;
  cfg.delay_compensation_s = Scalar(0.05);
  Mpc with(cfg), without;
  const PathSample s = path->sampleAt(80);
  const State chi(s.x_m, s.y_m, s.heading_rad);
  const Input u(12, s.steer_rad);
  const Scalar s_with = with.step(*path, chi, u, 12).projection.s_m;
  const Scalar s_without = without.step(*path, chi, u, 12).projection.s_m;
  EXPECT_NEAR(s_with - s_without, 12 * 0.05, 0.01);
}

namespace {

// The product's error model (midpoint positions, steering-actuator, yaw-rate and, with
// corr.speed_lag_s > 0, speed lag states) written out step by step with absolute inputs,
// independently of the condensing recursion. With the speed lag the car's speed starts at
// speed_meas and relaxes towards the command; the model is linearized at the speed the reference
// command gives the car (its period mean), and the errors move with the mean speed error.
Rollout rolloutLagged(const Path& path, const MpcConfig& cfg, const ModelCorrection& corr, const State& chi,
                      const Input& u_prev, Scalar steer_meas, Scalar yaw_meas, const test::RefSequence& rs,
                      const Eigen::Matrix<Scalar, kN, 1>& du, Scalar speed_meas = 0) {
  const Scalar l = cfg.wheelbase_m;
  const Scalar a = std::exp(-kT / corr.steer_lag_s), c = corr.steer_lag_s * (1 - a) / kT;
  const Scalar b = std::exp(-kT / corr.yaw_lag_s), cr = corr.yaw_lag_s * (1 - b) / kT;
  const bool spd = corr.speed_lag_s > 0;
  const Scalar av = spd ? std::exp(-kT / corr.speed_lag_s) : 0, cv = spd ? corr.speed_lag_s * (1 - av) / kT : 0;
  std::vector<Scalar> drive(rs.v_mps.size());  // the car's mean speed per period under the reference command
  Scalar w = speed_meas;
  for (std::size_t i = 0; i < drive.size(); ++i) {
    drive[i] = spd ? rs.v_mps[i] + (w - rs.v_mps[i]) * cv : rs.v_mps[i];
    w = rs.v_mps[i] + (w - rs.v_mps[i]) * av;
  }
  Scalar e_s = 0;  // the car's speed minus the reference's
  auto ref = [&](int i) { return path.sampleAt(rs.s_m[i]); };
  Rollout out{0, {}};
  const PathSample r0 = ref(0);
  State e = chi - State(r0.x_m, r0.y_m, r0.heading_rad);
  e(kPhi) = wrapAngle(e(kPhi));
  Scalar e_d = steer_meas - r0.steer_rad, e_r = yaw_meas - drive[0] * r0.curvature_1pm;
  Input u = u_prev;
  for (int i = 0; i < PaperDims::Np; ++i) {
    if (i < PaperDims::Nc) u += du.segment<kNu>(kNu * i);
    const PathSample ri = ref(i), rn = ref(i + 1);
    const Scalar v_ref = drive[i], v_next = drive[i + 1];
    const Scalar cd = std::cos(ri.steer_rad), g = kT * v_ref / (l * cd * cd);
    const Scalar yaw_r = v_ref * std::tan(ri.steer_rad) / l;
    const Scalar th = ri.heading_rad + kT * yaw_r / 2;  // mean heading of the period
    const Scalar ev_cmd = u(kV) - rs.v_mps[i], eu = u(kDelta) - ri.steer_rad;
    const Scalar ev = spd ? (1 - cv) * ev_cmd + cv * e_s : ev_cmd;  // the period's mean speed error
    e_s = av * e_s + (1 - av) * ev_cmd;
    const Scalar mean_angle = (1 - c) * eu + c * e_d;
    const Scalar d_phi = wrapAngle(ri.heading_rad + kT * yaw_r - rn.heading_rad);
    const Scalar e_phi = e(kPhi) + kT * std::tan(ri.steer_rad) / l * ev + (1 - cr) * g * mean_angle +
                         kT * cr * e_r + d_phi;
    const Scalar phi_mid = (e(kPhi) + e_phi) / 2;
    e(kX) += -kT * v_ref * std::sin(th) * phi_mid + kT * std::cos(th) * ev + ri.x_m + kT * v_ref * std::cos(th) - rn.x_m;
    e(kY) += kT * v_ref * std::cos(th) * phi_mid + kT * std::sin(th) * ev + ri.y_m + kT * v_ref * std::sin(th) - rn.y_m;
    e(kPhi) = e_phi;
    e_r = b * e_r + (1 - b) * g / kT * mean_angle + v_ref * ri.curvature_1pm - v_next * rn.curvature_1pm;
    e_d = a * e_d + (1 - a) * eu + ri.steer_rad - rn.steer_rad;
    out.err.push_back(e);
    out.cost += Scalar(0.5) * (cfg.q_x * e(0) * e(0) + cfg.q_y * e(1) * e(1) + cfg.q_phi * e(2) * e(2));
  }
  for (int i = 0; i < PaperDims::Nc; ++i)
    out.cost += Scalar(0.5) * (cfg.r_dv * du(2 * i) * du(2 * i) + cfg.r_ddelta * du(2 * i + 1) * du(2 * i + 1));
  return out;
}

// Exact discretization of a first-order lag: x -> target + (x - target) exp(-dt / tau).
Scalar relax(Scalar x, Scalar target, Scalar tau, Scalar dt) { return target + (x - target) * std::exp(-dt / tau); }

}  // namespace

TEST(LtvMpc, LaggedMidpointQpEqualsTheRolledOutCost) {
  auto path = sinePath();
  MpcConfig cfg = productMpcConfig();
  cfg.delay_compensation_s = 0;  // the rollout starts from the pose as given
  ModelCorrection corr;
  corr.steer_lag_s = Scalar(0.05);
  corr.yaw_lag_s = Scalar(0.08);
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> uni(-1, 1);
  for (int trial = 0; trial < 20; ++trial) {
    Mpc mpc(incrementForm(cfg));
    const Scalar px = static_cast<Scalar>(20 + 150 * (uni(rng) + 1));
    const State chi(px + Scalar(0.3 * uni(rng)), 4 * std::sin(2 * kPi * px / 80) + Scalar(0.5 * uni(rng)),
                    std::atan(4 * 2 * kPi / 80 * std::cos(2 * kPi * px / 80)) + Scalar(0.1 * uni(rng)));
    const Input u_prev(Scalar(8 + 5 * (uni(rng) + 1)), Scalar(0.1 * uni(rng)));
    const Scalar steer = u_prev(kDelta) + Scalar(0.05 * uni(rng)), yaw = Scalar(0.3 * uni(rng));
    const Scalar v_ref = Scalar(8.33 + 3 * (uni(rng) + 1));
    mpc.step(*path, chi, u_prev, v_ref, corr, steer, yaw);
    const auto& qp = mpc.problem();
    EXPECT_TRUE(qp.H.isApprox(qp.H.transpose()));
    const Eigen::Matrix<Scalar, kN, 1> zero = Eigen::Matrix<Scalar, kN, 1>::Zero();
    const test::RefSequence rs = test::referenceOf(mpc);
    const Scalar j0 = rolloutLagged(*path, cfg, corr, chi, u_prev, steer, yaw, rs, zero).cost;
    for (int k = 0; k < 5; ++k) {
      Eigen::Matrix<Scalar, kN, 1> z;
      for (int i = 0; i < kN; ++i) z(i) = Scalar(0.05 * uni(rng));
      const Scalar direct = rolloutLagged(*path, cfg, corr, chi, u_prev, steer, yaw, rs, z).cost - j0;
      const Scalar condensed = Scalar(0.5) * z.dot(qp.H * z) + qp.f.dot(z);
      EXPECT_NEAR(condensed, direct, (sizeof(Scalar) == 8 ? 1e-9 : 2e-3) * (1 + std::abs(direct)));
    }
  }
}

// The same with the speed lag: the car starts at a measured speed away from the command, and the
// reference samples lie the distance its speed drives.
TEST(LtvMpc, SpeedLaggedQpEqualsTheRolledOutCost) {
  auto path = sinePath();
  MpcConfig cfg = productMpcConfig();
  cfg.delay_compensation_s = 0;  // the rollout starts from the pose and speed as given
  ModelCorrection corr;
  corr.steer_lag_s = Scalar(0.05);
  corr.yaw_lag_s = Scalar(0.08);
  corr.speed_lag_s = Scalar(0.4);
  std::mt19937 rng(12);
  std::uniform_real_distribution<double> uni(-1, 1);
  for (int trial = 0; trial < 20; ++trial) {
    Mpc mpc(incrementForm(cfg));
    const Scalar px = static_cast<Scalar>(20 + 150 * (uni(rng) + 1));
    const State chi(px + Scalar(0.3 * uni(rng)), 4 * std::sin(2 * kPi * px / 80) + Scalar(0.5 * uni(rng)),
                    std::atan(4 * 2 * kPi / 80 * std::cos(2 * kPi * px / 80)) + Scalar(0.1 * uni(rng)));
    const Input u_prev(Scalar(8 + 5 * (uni(rng) + 1)), Scalar(0.1 * uni(rng)));
    const Scalar steer = u_prev(kDelta) + Scalar(0.05 * uni(rng)), yaw = Scalar(0.3 * uni(rng));
    const Scalar speed = u_prev(kV) + Scalar(2 * uni(rng));
    const Scalar v_ref = Scalar(8.33 + 3 * (uni(rng) + 1));
    mpc.step(*path, chi, u_prev, v_ref, corr, steer, yaw, speed);
    const auto& qp = mpc.problem();
    const test::RefSequence rs = test::referenceOf(mpc);
    // The samples: 0.4 s of lag from the measured speed towards the reference command.
    const Scalar av = std::exp(-kT / corr.speed_lag_s), cv = corr.speed_lag_s * (1 - av) / kT;
    Scalar w = speed;
    for (int i = 0; i < PaperDims::Np; ++i) {
      const Scalar mean = rs.v_mps[i] + (w - rs.v_mps[i]) * cv;
      EXPECT_NEAR(rs.s_m[i + 1] - rs.s_m[i], mean * kT, 1e-4) << "step " << i;
      w = rs.v_mps[i] + (w - rs.v_mps[i]) * av;
    }
    const Eigen::Matrix<Scalar, kN, 1> zero = Eigen::Matrix<Scalar, kN, 1>::Zero();
    const Scalar j0 = rolloutLagged(*path, cfg, corr, chi, u_prev, steer, yaw, rs, zero, speed).cost;
    for (int k = 0; k < 5; ++k) {
      Eigen::Matrix<Scalar, kN, 1> z;
      for (int i = 0; i < kN; ++i) z(i) = Scalar(0.05 * uni(rng));
      const Scalar direct = rolloutLagged(*path, cfg, corr, chi, u_prev, steer, yaw, rs, z, speed).cost - j0;
      const Scalar condensed = Scalar(0.5) * z.dot(qp.H * z) + qp.f.dot(z);
      EXPECT_NEAR(condensed, direct, (sizeof(Scalar) == 8 ? 1e-9 : 2e-3) * (1 + std::abs(direct)));
    }
  }
}

// A car whose speed lags the command by 0.4 s, braking to a stop at the end of an open route:
// told the lag, the MPC asks for the stop one lag early and the car stops at the route's end;
// without it the car overruns the end by about v tau.
TEST(LtvMpc, ModelledSpeedLagStopsALaggingCarAtTheRouteEnd) {
  const Scalar tau_v = Scalar(0.4), v0 = 10;
  auto overrun = [&](bool lag) {
    MpcConfig cfg = productMpcConfig();
    cfg.model_speed_lag = lag;
    cfg.delay_compensation_s = 0;
    auto path = straightPathWithStop(120, v0, cfg.decel_max_mps2);
    Mpc mpc(cfg);
    ModelCorrection corr;
    corr.speed_lag_s = tau_v;
    State x(0, 0, 0);
    Scalar v = v0;
    Input u(v0, 0);
    for (int k = 0; k < 400; ++k) {
      u = mpc.step(*path, x, u, v0, corr, 0, 0, v).u;
      for (int j = 0; j < 100; ++j) {
        const Scalar h = kT / 100;
        x(kX) += h * v;
        v = relax(v, u(kV), tau_v, h);
      }
    }
    return x(kX) - path->length_m();
  };
  const Scalar with = overrun(true), without = overrun(false);
  EXPECT_LT(std::abs(with), 0.3) << "with the lag modelled the car stops " << with << " m past the end";
  EXPECT_GT(without, 1.0) << "without it " << without << " m past the end";
}

// With vanishing lags the lag states follow the command at once: the QP is the lag-free one.
TEST(LtvMpc, VanishingLagsGiveTheLagFreeQp) {
  auto path = sinePath();
  MpcConfig cfg = productMpcConfig();
  cfg.delay_compensation_s = 0;
  MpcConfig no_lag = cfg;
  no_lag.model_steer_lag = no_lag.model_yaw_lag = false;
  ModelCorrection corr;
  corr.steer_lag_s = corr.yaw_lag_s = Scalar(1e-7);  // c = tau / T: 1e-6
  Mpc lagged(incrementForm(cfg)), plain(incrementForm(no_lag));
  const PathSample s = path->sampleAt(70);
  const State chi(s.x_m, s.y_m + Scalar(0.2), s.heading_rad);
  const Input u(11, s.steer_rad);
  const Scalar yaw_ss = 11 * std::tan(s.steer_rad) / cfg.wheelbase_m;
  lagged.step(*path, chi, u, 11, corr, s.steer_rad, yaw_ss);
  plain.step(*path, chi, u, 11, corr);
  const Scalar tol = sizeof(Scalar) == 8 ? Scalar(1e-5) : Scalar(1e-2);
  EXPECT_TRUE(lagged.problem().H.isApprox(plain.problem().H, tol));
  EXPECT_LT((lagged.problem().f - plain.problem().f).norm(), tol * (1 + plain.problem().f.norm()));
}

// Euler's positions cut the chord of every step's arc: on a circle the MPC then settles inside
// the path by a few centimetres ((v T)^2 / 2R per step, "corrected" by steering). The midpoint
// form holds the circle on the controller's own model.
TEST(LtvMpc, MidpointDiscretizationHoldsACircleWithoutOffset) {
  auto path = circlePath(40);
  auto settled = [&](Discretization disc) {
    MpcConfig cfg;
    cfg.discretization = disc;
    Mpc mpc(cfg);
    const KinematicBicycle m{2.6};
    const Scalar v = Scalar(40 / 3.6);
    const PathSample s0 = path->sampleAt(0);
    State x(s0.x_m, s0.y_m, s0.heading_rad);
    Input u(v, s0.steer_rad);
    Scalar last = 0;
    for (int k = 0; k < 150; ++k) {
      u = mpc.step(*path, x, u, v).u;
      for (int j = 0; j < 10; ++j) x = m.rk4Step(x, u, kT / 10);
      last = path->projectGlobal(x(kX), x(kY)).lateral_m;
    }
    return std::abs(last);
  };
  EXPECT_GT(settled(Discretization::Euler), 0.02);
  EXPECT_LT(settled(Discretization::Midpoint), 0.003);
}

// A car whose steering actuator lags by 0.15 s and whose yaw rate lags by 0.1 s behind the
// kinematic yaw rate: told both lags, the product MPC tracks the sine at 50 km/h closer.
TEST(LtvMpc, ModelledLagsTrackALaggingCarCloser) {
  auto path = sinePath();
  const Scalar tau = Scalar(0.15), tau_r = Scalar(0.1), l = Scalar(2.6);
  auto worst = [&](bool lags) {
    MpcConfig cfg = productMpcConfig();
    cfg.model_steer_lag = cfg.model_yaw_lag = lags;
    Mpc mpc(cfg);
    ModelCorrection corr;
    corr.steer_lag_s = tau;
    corr.yaw_lag_s = tau_r;
    const Scalar v = Scalar(50 / 3.6);
    const PathSample s0 = path->sampleAt(path->projectGlobal(0, 0).s_m);
    State x(s0.x_m, s0.y_m, s0.heading_rad);
    Scalar delta = s0.steer_rad, yaw = v * std::tan(delta) / l;
    Input u(v, delta);
    Scalar w = 0;
    for (int k = 0; k < 100; ++k) {
      u = mpc.step(*path, x, u, v, corr, delta, yaw).u;
      const int sub = 100;
      const Scalar h = kT / sub;
      for (int j = 0; j < sub; ++j) {  // explicit Euler at 1 ms is plenty for this check
        x(kX) += h * v * std::cos(x(kPhi));
        x(kY) += h * v * std::sin(x(kPhi));
        x(kPhi) += h * yaw;
        yaw = relax(yaw, v * std::tan(delta) / l, tau_r, h);
        delta = relax(delta, u(kDelta), tau, h);
      }
      w = std::max(w, std::abs(path->projectGlobal(x(kX), x(kY)).lateral_m));
    }
    return w;
  };
  const Scalar with = worst(true), without = worst(false);
  EXPECT_LT(with, 0.5 * without) << "with " << with << " without " << without;
  EXPECT_LT(with, 0.05);
}

// A reference point a ahead of the rear axle (the CG, the GNSS antenna) kept on a circle of
// radius R: the rear axle runs on radius sqrt(R^2 - a^2), tangent to it, and the point
// a ahead along the body axis is on the path. Checked on the reference the MPC samples and in
// closed loop on the kinematic model, measured at the point.
TEST(LtvMpc, ReferencePointIsKeptOnTheCircle) {
  const Scalar radius = 40, a = Scalar(1.585);
  auto path = circlePath(radius);
  const Scalar cx = 0, cy = radius;  // circlePath's centre
  MpcConfig cfg;  // the car is the model, without delay: no delay compensation
  cfg.discretization = Discretization::Midpoint;
  const MpcConfig rear_cfg = cfg;
  cfg.reference_point_m = a;
  Mpc mpc(cfg);
  const KinematicBicycle m{2.6};
  const Scalar v = Scalar(40 / 3.6);
  const PathSample s0 = path->sampleAt(10);
  // Start with the point on the path, heading along the rear axle's circle.
  const Scalar beta = std::asin(a / radius);
  State x = rearAxleFromPoint(State(s0.x_m, s0.y_m, s0.heading_rad - beta), a);
  Input u(v, std::atan(Scalar(2.6) / std::sqrt(radius * radius - a * a)));
  Scalar last = 0;
  for (int k = 0; k < 150; ++k) {
    const State meas = pointFromRearAxle(x, a);
    const MpcStepResult& r = mpc.step(*path, rearAxleFromPoint(meas, a), u, v);
    ASSERT_EQ(r.status, QpStatus::Solved) << k;
    // The sampled reference: the rear axle on the inner circle, its heading tangent to it, the
    // point a ahead of it on the path.
    const Scalar rr = std::hypot(r.ref.x_m - cx, r.ref.y_m - cy);
    EXPECT_NEAR(rr, std::sqrt(radius * radius - a * a), 2e-3) << k;
    const Scalar radial = std::atan2(r.ref.y_m - cy, r.ref.x_m - cx);
    EXPECT_NEAR(wrapAngle(r.ref.heading_rad - radial - kPi / 2), 0, 2e-3) << k;
    const State ref_point = pointFromRearAxle(State(r.ref.x_m, r.ref.y_m, r.ref.heading_rad), a);
    EXPECT_NEAR(std::hypot(ref_point(kX) - cx, ref_point(kY) - cy), radius, 2e-3) << k;
    // In float the path's own curvature (circle through points 0.25 m apart, 0.8 mm sagitta at
    // 40 m where float resolves 4 um) is good to about 1 %.
    EXPECT_NEAR(r.ref.curvature_1pm, 1 / rr, sizeof(Scalar) == 8 ? 2e-4 : 1e-3) << k;
    u = r.u;
    for (int j = 0; j < 10; ++j) x = m.rk4Step(x, u, kT / 10);
    const State pt = pointFromRearAxle(x, a);
    last = std::hypot(pt(kX) - cx, pt(kY) - cy) - radius;
  }
  EXPECT_LT(std::abs(last), 0.003);
  // The same car tracked without knowing where the point is: its rear axle on the path, the
  // point a^2 / 2R = 0.031 m outside it.
  Mpc rear(rear_cfg);
  x = State(s0.x_m, s0.y_m, s0.heading_rad);
  u = Input(v, s0.steer_rad);
  for (int k = 0; k < 150; ++k) {
    u = rear.step(*path, x, u, v).u;
    for (int j = 0; j < 10; ++j) x = m.rk4Step(x, u, kT / 10);
  }
  const State pt = pointFromRearAxle(x, a);
  EXPECT_NEAR(std::hypot(pt(kX) - cx, pt(kY) - cy) - radius, a * a / (2 * radius), 0.005);
}

// reference_point_m = 0 is the paper's controller, to the bit.
TEST(LtvMpc, ZeroReferencePointChangesNothing) {
  auto path = sinePath();
  MpcConfig with = productMpcConfig();
  with.reference_point_m = 0;
  Mpc a(productMpcConfig()), b(with);
  const Scalar v = Scalar(50 / 3.6);
  State x(1, Scalar(0.3), Scalar(0.2));
  const Input u(v, Scalar(0.05));
  const MpcStepResult ra = a.step(*path, x, u, v);
  const MpcStepResult& rb = b.step(*path, x, u, v);
  EXPECT_EQ(ra.u(kV), rb.u(kV));
  EXPECT_EQ(ra.u(kDelta), rb.u(kDelta));
  EXPECT_EQ(ra.ref.x_m, rb.ref.x_m);
  EXPECT_EQ(ra.ref.heading_rad, rb.ref.heading_rad);
}

// A route that passes the same place three times (laps of a circle as one open route): a restart
// (reset()) resumes the pass it was on; a global nearest-point search could take any of them,
// equally near. forgetRouteProgress() searches the whole path again.
TEST(LtvMpc, ResetKeepsTheProgressAlongARouteThatPassesTwice) {
  const Scalar radius = 40;
  std::vector<Scalar> x, y;
  for (int lap = 0; lap < 3; ++lap)
    for (Scalar th = 0; th < 2 * kPi - Scalar(0.3) / radius; th += Scalar(0.5) / radius) {
      x.push_back(radius * std::sin(th));
      y.push_back(radius * (1 - std::cos(th)));
    }
  auto path = std::make_unique<Path>();
  // An open route (three laps' worth of points, not a lap): each place is on it three times.
  ASSERT_EQ(test::loadPath(*path, x.data(), y.data(), static_cast<int>(x.size()), Scalar(2.6), ClosedMode::Open),
            PathStatus::Ok);
  const Scalar lap_m = path->length_m() / 3;
  Mpc mpc;
  const KinematicBicycle m{2.6};
  const Scalar v = Scalar(30 / 3.6);
  PathSample s0 = path->sampleAt(100);
  State chi(s0.x_m, s0.y_m, s0.heading_rad);
  Input u(v, s0.steer_rad);
  // A fresh controller searches globally and takes one of the three passes, equally near.
  const Scalar first = mpc.step(*path, chi, u, v).projection.s_m;
  EXPECT_NEAR(std::remainder(first - 100, lap_m), 0, 0.5);
  for (int k = 0; k < 30; ++k) {
    u = mpc.step(*path, chi, u, v).u;
    chi = m.rk4Step(chi, u, kT);
  }
  const Scalar before = mpc.step(*path, chi, u, v).projection.s_m;
  EXPECT_NEAR(before - first, 25, 3);  // the windowed search followed the pass it was on
  mpc.reset();                         // the driver restarts the controller where the car stands
  const Scalar after = mpc.step(*path, chi, Input(0, u(kDelta)), v).projection.s_m;
  EXPECT_NEAR(after, before, 1.0);
  mpc.forgetRouteProgress();  // a global search: any of the passes
  const Scalar global = mpc.step(*path, chi, Input(0, u(kDelta)), v).projection.s_m;
  EXPECT_NEAR(std::remainder(global - before, lap_m), 0, 1.0);
}

// A lap: the windowed search follows the car across the seam, the laps are counted and the
// progress is the distance driven; no route end is ever reported on a lap.
TEST(LtvMpc, LapsAreCountedAcrossTheSeam) {
  const Scalar radius = 40;
  std::vector<Scalar> x, y;
  const int n = 100;  // 2.5 m spacing, the last point one spacing before the first
  for (int i = 0; i < n; ++i) {
    const Scalar th = 2 * kPi * static_cast<Scalar>(i) / n;
    x.push_back(radius * std::sin(th)), y.push_back(radius * (1 - std::cos(th)));
  }
  auto path = std::make_unique<Path>();
  ASSERT_EQ(test::loadPath(*path, x.data(), y.data(), n, Scalar(2.6)), PathStatus::Ok);
  ASSERT_TRUE(path->closed());
  Mpc mpc;
  const KinematicBicycle m{2.6};
  const Scalar v = Scalar(40 / 3.6);
  const PathSample s0 = path->sampleAt(0);
  State chi(s0.x_m, s0.y_m, s0.heading_rad);
  Input u(v, s0.steer_rad);
  Scalar driven = 0, last_progress = 0;
  int laps = 0;
  for (int k = 0; k < 600; ++k) {  // 60 s: 667 m, 2.65 laps of 251 m
    const MpcStepResult& r = mpc.step(*path, chi, u, v);
    EXPECT_FALSE(r.route_end) << k;
    if (k > 0) {
      EXPECT_NEAR(r.progress_m - last_progress, v * kT, 0.05) << k;
    }
    last_progress = r.progress_m;
    laps = r.laps;
    u = r.u;
    for (int j = 0; j < 10; ++j) chi = m.rk4Step(chi, u, kT / 10);
    driven += u(kV) * kT;
  }
  EXPECT_EQ(laps, static_cast<int>((driven - v * kT) / path->length_m()));
  EXPECT_EQ(laps, 2);
  EXPECT_NEAR(last_progress, driven - v * kT, 0.002 * driven);  // the path, not the wheels: 0.1 %
}

// The reference speed of every horizon step, on a route whose profile brakes into a corner
// and stops at its end, from commanded speeds above, at and below it, under caps: each step
// within the speed increment bounds of the one before (the first of the last command), never
// above the profile or the cap, on the profile or the cap whenever the bounds allow it; each
// sample the reference's own distance after the one before.
TEST(LtvMpc, ReferenceSpeedFollowsTheProfileWithinTheIncrementBounds) {
  std::vector<Scalar> x, y;
  for (int i = 0; i <= 160; ++i) {  // 80 m straight, then a 25 m radius corner, 300 m in all
    const Scalar s = Scalar(0.5) * static_cast<Scalar>(i);
    x.push_back(s), y.push_back(0);
  }
  for (int i = 1; i <= 440; ++i) {
    const Scalar th = Scalar(0.5) * static_cast<Scalar>(i) / 25;
    x.push_back(80 + 25 * std::sin(th)), y.push_back(25 - 25 * std::cos(th));
  }
  RouteOptions o;
  o.profile = SpeedProfile::Curvature;
  o.cruise_mps = 15;
  o.lat_accel_max_mps2 = 2;
  auto path = std::make_unique<Path>();
  ASSERT_EQ(test::loadPath(*path, x.data(), y.data(), static_cast<int>(x.size()), Scalar(2.6), o), PathStatus::Ok);
  const MpcConfig cfg;
  const Scalar up = cfg.accel_max_mps2 * kT, down = cfg.decel_max_mps2 * kT, tol = sizeof(Scalar) == 8 ? 1e-9 : 1e-5;
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> uni(0, 1);
  int on_profile = 0, ramping = 0;
  for (int trial = 0; trial < 60; ++trial) {
    Mpc mpc(cfg);
    const PathSample at = path->sampleAt(Scalar(uni(rng) * (path->length_m() - 1)));
    const Input u_prev(Scalar(20 * uni(rng)), at.steer_rad);
    const Scalar cap = trial % 3 == 0 ? Scalar(4 + 10 * uni(rng)) : Scalar(30);
    mpc.step(*path, State(at.x_m, at.y_m, at.heading_rad), u_prev, cap);
    const test::RefSequence rs = test::referenceOf(mpc);
    for (int i = 0; i <= PaperDims::Np; ++i) {
      const Scalar before = i == 0 ? u_prev(kV) : rs.v_mps[i - 1];
      const Scalar want = std::min(path->sampleAt(rs.s_m[i]).speed_mps, cap);
      const Scalar v = rs.v_mps[i];
      EXPECT_LE(v, before + up + tol) << trial << " " << i;
      EXPECT_GE(v, std::max(Scalar(0), before - down) - tol) << trial << " " << i;
      EXPECT_LE(v, std::max(want, before - down) + tol) << trial << " " << i;  // above it only while braking to it
      if (want >= before - down && want <= before + up) {
        EXPECT_NEAR(v, want, tol) << trial << " " << i;
        ++on_profile;
      } else {
        ++ramping;
      }
      if (i > 0 && rs.s_m[i] < path->length_m() - 1) {
        EXPECT_NEAR(rs.s_m[i] - rs.s_m[i - 1], rs.v_mps[i - 1] * kT, sizeof(Scalar) == 8 ? 1e-9 : 1e-4);  // s to 300 m
      }
    }
  }
  EXPECT_GT(on_profile, 100);  // both branches seen
  EXPECT_GT(ramping, 100);
}

// A steering offset o: the MPC plans with the wheels' angles (sensor + o) and sends its plan's
// angle minus o. The same situation told in the wheels' angles without an offset gives the same
// plan, so the command sent differs by o exactly; at full lock the command sent stays inside
// +-steer_max and the rate bound holds against the angle sent last.
TEST(LtvMpc, SteeringOffsetIsRemovedFromTheCommandAndTheLimitsHold) {
  auto path = sinePath();
  const MpcConfig cfg = productMpcConfig();
  const PathSample s = path->sampleAt(60);
  const State chi(s.x_m, s.y_m + Scalar(0.1), s.heading_rad);
  // Angles on a 2^-12 grid and o = +-2^-5: sensor + o is the wheels' angle exactly, also in float.
  const Scalar wheels = std::round(s.steer_rad * 4096) / 4096;
  for (Scalar o : {Scalar(0.03125), Scalar(-0.03125)}) {
    Mpc with(cfg), without(cfg);
    ModelCorrection c;
    c.steer_offset_rad = o;
    const Input u_sent(10, wheels - o);  // the angle sent last: the wheels were at `wheels`
    const MpcStepResult& a = with.step(*path, chi, u_sent, 10, c, wheels - o, Scalar(0.125));
    const Input u_wheels(10, wheels);
    const MpcStepResult& b = without.step(*path, chi, u_wheels, 10, ModelCorrection{}, wheels, Scalar(0.125));
    EXPECT_NEAR(a.u(kDelta), b.u(kDelta) - o, 1e-6) << o;
    EXPECT_NEAR(a.du(kDelta), b.du(kDelta), 1e-6) << o;
    EXPECT_NEAR(a.u(kV), b.u(kV), 1e-6) << o;
  }
  // Far off to one side: the MPC asks for full lock. The angle sent never leaves +-steer_max.
  for (Scalar o : {Scalar(0.05), Scalar(-0.05)}) {
    for (Scalar side : {Scalar(1), Scalar(-1)}) {
      Mpc mpc(cfg);
      ModelCorrection c;
      c.steer_offset_rad = o;
      Input u(10, side * cfg.steer_max_rad);
      bool at_lock = false;
      for (int k = 0; k < 30; ++k) {
        const MpcStepResult& r = mpc.step(*path, State(s.x_m, s.y_m - side * 15, s.heading_rad), u, 10, c);
        EXPECT_LE(std::abs(r.u(kDelta)), cfg.steer_max_rad + 1e-6) << o << " " << side;
        EXPECT_LE(std::abs(r.u(kDelta) - u(kDelta)), cfg.steer_rate_max_rps * kT * (1 + 1e-5));
        at_lock = at_lock || std::abs(r.u(kDelta)) > cfg.steer_max_rad - 1e-4;
        u = r.u;
      }
      EXPECT_TRUE(at_lock) << o << " " << side;  // the limit was really reached
    }
  }
}

// ---- Start from rest off the path (docs/routes.md "Start from rest") ---------------------------
namespace {

struct RestStart {
  Scalar moved_after_3s_m = 0;    // distance the rear axle drove in the first 3 s
  Scalar worst_late_lat_m = 0;    // the antenna's distance from the road over the last 5 s of 30 s
  Scalar end_speed_mps = 0;
};

// The product MPC with the antenna 1.585 m ahead of the rear axle, on a car that lags its speed
// command by 0.4 s and its steering by 0.08 s (the lags given as identified), starting at rest
// with its antenna lateral_m beside the road and its heading heading_deg away from it. The road's
// distance is the harness's: road_dist(x, y) of the antenna, nothing of the controller.
template <class RoadDist>
RestStart startFromRest(const Path& path, const RoadDist& road_dist, Scalar s0_m, Scalar lateral_m,
                        Scalar heading_deg) {
  MpcConfig cfg = productMpcConfig();
  cfg.reference_point_m = Scalar(1.585);
  Mpc mpc(cfg);
  ModelCorrection corr;
  corr.speed_lag_s = Scalar(0.4);
  corr.steer_lag_s = Scalar(0.08);
  const KinematicBicycle car{cfg.wheelbase_m};
  const PathSample p = path.sampleAt(s0_m);
  const Scalar side = lateral_m >= 0 ? 1 : -1;  // left of the road: heading away is to the left
  const Scalar phi = p.heading_rad + side * degToRad(heading_deg);
  const Scalar a = cfg.reference_point_m;
  // The antenna lateral_m off the road along its normal, the rear axle a behind it.
  const Scalar ax = p.x_m - lateral_m * std::sin(p.heading_rad), ay = p.y_m + lateral_m * std::cos(p.heading_rad);
  State x(ax - a * std::cos(phi), ay - a * std::sin(phi), phi);
  const State x0 = x;
  Scalar v = 0, delta = 0;
  Input u(0, 0);
  RestStart out;
  for (int k = 0; k < 300; ++k) {
    const Scalar r = v * std::tan(delta) / cfg.wheelbase_m;
    u = mpc.step(path, x, u, Scalar(30 / 3.6), corr, delta, r, v).u;
    for (int j = 0; j < 10; ++j) {
      const Scalar h = kT / 10;
      v = relax(v, u(kV), corr.speed_lag_s, h);
      delta = relax(delta, u(kDelta), corr.steer_lag_s, h);
      x = car.rk4Step(x, Input(v, delta), h);
    }
    if (k == 29) out.moved_after_3s_m = std::hypot(x(kX) - x0(kX), x(kY) - x0(kY));
    if (k >= 250) {
      const Scalar lat = road_dist(x(kX) + a * std::cos(x(kPhi)), x(kY) + a * std::sin(x(kPhi)));
      out.worst_late_lat_m = std::max(out.worst_late_lat_m, lat);
    }
  }
  out.end_speed_mps = v;
  return out;
}

}  // namespace

// A car restarted at rest beside the road, pointing away from it: it drives off and converges.
// Before the reference started at the rear axle's along-track place, a heading error of 30 deg
// or more left it standing for ever (the MPC, told its rear axle was a (1 - cos psi) ahead of the
// reference, waited one step, and the reference restarted from the standing car every step).
TEST(LtvMpc, StartsFromRestBesideTheRoadWhateverItsHeading) {
  auto straight = straightPathWithStop(400, Scalar(30 / 3.6), 2);
  const auto straight_dist = [](Scalar, Scalar y) { return std::abs(y); };
  const Scalar radius = 60;
  auto arc = circlePath(radius);  // centre (0, R), counter-clockwise
  const auto arc_dist = [radius](Scalar x, Scalar y) { return std::abs(std::hypot(x, y - radius) - radius); };
  for (const Scalar lateral : {Scalar(2), Scalar(-3)}) {
    for (const Scalar heading : {Scalar(5), Scalar(10), Scalar(20), Scalar(30), Scalar(45)}) {
      const RestStart s = startFromRest(*straight, straight_dist, 20, lateral, heading);
      EXPECT_GT(s.moved_after_3s_m, 0.5) << "straight, " << lateral << " m, " << heading << " deg";
      EXPECT_LT(s.worst_late_lat_m, 0.05) << "straight, " << lateral << " m, " << heading << " deg";
      EXPECT_GT(s.end_speed_mps, 8) << "straight, " << lateral << " m, " << heading << " deg";
      const RestStart c = startFromRest(*arc, arc_dist, 20, lateral, heading);
      EXPECT_GT(c.moved_after_3s_m, 0.5) << "arc, " << lateral << " m, " << heading << " deg";
      EXPECT_LT(c.worst_late_lat_m, 0.05) << "arc, " << lateral << " m, " << heading << " deg";
    }
  }
}

namespace {

// The error model of any MpcConfig written out step by step with absolute inputs, from the
// reference and the start the MPC's last step linearized at (horizonPoint, plannedStart) and
// independently of the condensing's recursion: chi_err(1..Np) under the increments du. Euler or
// midpoint positions, the model along the horizon or at its first point (SinglePoint: the
// slopes of step 0's reference, Euler's heading, each step's own residual), each lag state on or
// off, the adapted wheelbase and slip, the steering offset.
std::vector<State> rolloutOfConfig(const Mpc& mpc, const ModelCorrection& corr, const Input& u_sent,
                                   const Eigen::Matrix<Scalar, kN, 1>& du) {
  const MpcConfig& cfg = mpc.config();
  const Mpc::PlannedStart& start = mpc.plannedStart();
  const Scalar l = mpc.modelWheelbase_m();
  const bool mid = cfg.discretization == Discretization::Midpoint;
  const bool single = cfg.linearization == Linearization::SinglePoint;
  auto lag = [](bool modelled, Scalar tau, Scalar& keep, Scalar& mean) {
    const bool on = modelled && tau > 0;
    keep = on ? std::exp(-kT / tau) : Scalar(0);
    mean = on ? tau * (1 - keep) / kT : Scalar(0);
    return on;
  };
  Scalar a, c, b, cr, av, cv;
  const bool st = lag(cfg.model_steer_lag, corr.steer_lag_s, a, c);
  const bool yw = lag(cfg.model_yaw_lag, corr.yaw_lag_s, b, cr);
  const bool sp = lag(cfg.model_speed_lag, corr.speed_lag_s, av, cv);
  std::vector<Mpc::HorizonPoint> h;
  for (int i = 0; i <= PaperDims::Np; ++i) h.push_back(mpc.horizonPoint(i));
  State e = start.pose - h[0].pose;
  e(kPhi) = wrapAngle(e(kPhi));
  Scalar e_d = st ? start.steer_rad - h[0].steer_rad : Scalar(0);
  Scalar e_r = yw ? start.yaw_rate_rps - h[0].v_drive_mps * h[0].curvature_1pm : Scalar(0);
  Scalar e_s = 0;  // the reference drives from the car's speed
  Input u = u_sent;
  u(kDelta) += corr.steer_offset_rad;  // the wheels' angle
  std::vector<State> out;
  for (int i = 0; i < PaperDims::Np; ++i) {
    if (i < PaperDims::Nc) u += du.segment<kNu>(kNu * i);
    const Mpc::HorizonPoint &ri = h[i], &rn = h[i + 1];
    const Scalar yaw_i = ri.v_drive_mps * std::tan(ri.steer_rad) / l;
    const Scalar th_i = ri.course_rad + (mid ? kT * yaw_i / 2 : Scalar(0));  // the course the reference moves along
    const int p = single ? 0 : i;  // the linearization point
    const Mpc::HorizonPoint& rp = h[p];
    const Scalar th_p = p == i ? th_i : rp.course_rad;
    const Scalar v_p = rp.v_drive_mps, cd = std::cos(rp.steer_rad);
    const Scalar g = kT * v_p / (l * cd * cd), heading_per_speed = kT * std::tan(rp.steer_rad) / l;
    const Scalar ev_cmd = u(kV) - ri.v_cmd_mps, eu = u(kDelta) - ri.steer_rad;
    const Scalar ev = sp ? (1 - cv) * ev_cmd + cv * e_s : ev_cmd;  // the period's mean speed error
    const Scalar mean_angle = (1 - c) * eu + c * e_d;             // c = 0 without the steering lag
    const Scalar d_phi = wrapAngle(ri.pose(kPhi) + kT * yaw_i - rn.pose(kPhi));
    const Scalar e_phi = e(kPhi) + heading_per_speed * ev + (1 - cr) * g * mean_angle + kT * cr * e_r + d_phi;
    const Scalar turn = mid ? (e(kPhi) + e_phi) / 2 : e(kPhi);  // the heading error the positions move along
    e(kX) += -kT * v_p * std::sin(th_p) * turn + kT * std::cos(th_p) * ev + ri.pose(kX) +
             kT * ri.v_drive_mps * std::cos(th_i) - rn.pose(kX);
    e(kY) += kT * v_p * std::cos(th_p) * turn + kT * std::sin(th_p) * ev + ri.pose(kY) +
             kT * ri.v_drive_mps * std::sin(th_i) - rn.pose(kY);
    e(kPhi) = e_phi;
    if (yw) {
      e_r = b * e_r + (1 - b) * g / kT * mean_angle + ri.v_drive_mps * ri.curvature_1pm -
            rn.v_drive_mps * rn.curvature_1pm;
    }
    if (st) e_d = a * e_d + (1 - a) * eu + ri.steer_rad - rn.steer_rad;
    if (sp) e_s = av * e_s + (1 - av) * ev_cmd;
    out.push_back(e);
  }
  return out;
}

// H and f of the last step against the ones built from that rollout: Theta column by column
// (the rollout is affine in du: Theta e_c = err(e_c) - err(0)), H = Theta' Q Theta + R,
// f = Theta' Q err(0). Entry by entry, relative to the Cauchy-Schwarz scales sqrt(H_jj H_kk)
// and sqrt(H_jj err(0)' Q err(0)). Returns the largest relative difference seen.
Scalar condensedAgainstRollout(const Mpc& mpc, const ModelCorrection& corr, const Input& u_sent) {
  const MpcConfig& cfg = mpc.config();
  constexpr int Np = PaperDims::Np;
  const Scalar q[kNx] = {cfg.q_x, cfg.q_y, cfg.q_phi};
  Eigen::Matrix<Scalar, kN, 1> du = Eigen::Matrix<Scalar, kN, 1>::Zero();
  const std::vector<State> e0 = rolloutOfConfig(mpc, corr, u_sent, du);
  std::vector<std::vector<State>> theta(kN);
  for (int col = 0; col < kN; ++col) {
    du.setZero();
    du(col) = 1;
    const std::vector<State> e1 = rolloutOfConfig(mpc, corr, u_sent, du);
    for (int i = 0; i < Np; ++i) theta[col].push_back(e1[i] - e0[i]);
  }
  Eigen::Matrix<Scalar, kN, kN> h_ref = Eigen::Matrix<Scalar, kN, kN>::Zero();
  Eigen::Matrix<Scalar, kN, 1> f_ref = Eigen::Matrix<Scalar, kN, 1>::Zero();
  Scalar e0_q = 0;
  for (int i = 0; i < Np; ++i)
    for (int r = 0; r < kNx; ++r) {
      e0_q += q[r] * e0[i](r) * e0[i](r);
      for (int j = 0; j < kN; ++j) {
        f_ref(j) += q[r] * theta[j][i](r) * e0[i](r);
        for (int k = 0; k < kN; ++k) h_ref(j, k) += q[r] * theta[j][i](r) * theta[k][i](r);
      }
    }
  for (int j = 0; j < PaperDims::Nc; ++j) {
    h_ref(kNu * j + kV, kNu * j + kV) += cfg.r_dv;
    h_ref(kNu * j + kDelta, kNu * j + kDelta) += cfg.r_ddelta;
  }
  const auto& qp = mpc.problem();
  Scalar worst = 0;
  for (int j = 0; j < kN; ++j) {
    for (int k = 0; k < kN; ++k) {
      const Scalar scale = std::sqrt(h_ref(j, j) * h_ref(k, k));
      worst = std::max(worst, std::abs(qp.H(j, k) - h_ref(j, k)) / scale);
    }
    const Scalar scale = std::sqrt(h_ref(j, j) * e0_q) + std::numeric_limits<Scalar>::min();
    worst = std::max(worst, std::abs(qp.f(j) - f_ref(j)) / scale);
  }
  return worst;
}

}  // namespace

// The condensed QP of every configuration the product and its modes use, and of each option
// alone, equals the one built from the independent rollout to 1e-10 (double), entry by entry:
// the paper's MPC (Euler, no lags), its single-point linearization, the product (midpoint, the
// three lag states, the delay compensation), the product without the speed lag, without the
// delay compensation, at a single point, each lag alone, Euler with the lags; each with random
// poses, inputs, speed caps, lags, slip, understeer, steering offsets, reference points and
// measured lag states (some missing), over two steps (the second from the first's hint and
// predicted speed).
TEST(LtvMpc, CondensedQpOfEveryConfigEqualsTheRolledOutQp) {
  auto path = sinePath();
  struct Variant {
    const char* name;
    MpcConfig cfg;
  };
  std::vector<Variant> variants;
  MpcConfig c = MpcConfig{};
  variants.push_back({"paper", c});
  c.linearization = Linearization::SinglePoint;
  variants.push_back({"paper single point", c});
  c = productMpcConfig();
  variants.push_back({"product", c});
  c.model_speed_lag = false;
  variants.push_back({"product without speed lag", c});
  c = productMpcConfig();
  c.delay_compensation_s = 0;
  variants.push_back({"product without delay compensation", c});
  c = productMpcConfig();
  c.linearization = Linearization::SinglePoint;
  variants.push_back({"product single point", c});
  c = productMpcConfig();
  c.discretization = Discretization::Euler;
  variants.push_back({"product with Euler positions", c});
  for (int only = 0; only < 4; ++only) {
    c = productMpcConfig();
    c.model_steer_lag = only == 1;
    c.model_yaw_lag = only == 2;
    c.model_speed_lag = only == 3;
    variants.push_back({only == 0 ? "midpoint, no lags" : only == 1 ? "steering lag alone"
                        : only == 2 ? "yaw lag alone" : "speed lag alone", c});
  }
  std::mt19937 rng(16);
  std::uniform_real_distribution<double> uni(-1, 1);
  auto in = [&](double lo, double hi) { return static_cast<Scalar>(lo + (hi - lo) * (uni(rng) + 1) / 2); };
  const Scalar nan = std::numeric_limits<Scalar>::quiet_NaN();
  const Scalar tol = sizeof(Scalar) == 8 ? Scalar(1e-10) : Scalar(1e-3);
  int checked = 0;
  for (const Variant& v : variants) {
    Scalar worst = 0;
    for (int trial = 0; trial < 8; ++trial) {
      MpcConfig cfg = v.cfg;
      cfg.reference_point_m = trial % 2 ? in(0.2, 2) : Scalar(0);
      Mpc mpc(incrementForm(cfg));
      ModelCorrection corr;
      corr.steer_lag_s = trial == 3 ? Scalar(0) : in(0.03, 0.2);  // 0: the lag state off
      corr.yaw_lag_s = in(0.03, 0.2);
      corr.speed_lag_s = in(0.2, 0.8);
      corr.slip_gain_s2pm = in(-2e-3, 2e-3);
      corr.understeer_s2pm = in(-1e-3, 3e-3);
      corr.steer_offset_rad = trial % 3 == 0 ? in(-0.02, 0.02) : Scalar(0);
      for (int k = 0; k < 2; ++k) {
        const Scalar px = in(20, 320);
        const State chi(px + in(-0.3, 0.3), 4 * std::sin(2 * kPi * px / 80) + in(-0.5, 0.5),
                        std::atan(4 * 2 * kPi / 80 * std::cos(2 * kPi * px / 80)) + in(-0.1, 0.1));
        const Input u_sent(in(3, 18), in(-0.1, 0.1));
        const Scalar steer = trial == 5 ? nan : u_sent(kDelta) + in(-0.05, 0.05);
        const Scalar yaw = trial == 6 ? nan : in(-0.3, 0.3);
        const Scalar speed = trial == 7 && k == 1 ? nan : u_sent(kV) + in(-2, 2);
        mpc.step(*path, chi, u_sent, in(5, 20), corr, steer, yaw, speed);
        worst = std::max(worst, condensedAgainstRollout(mpc, corr, u_sent));
        ++checked;
      }
    }
    EXPECT_LT(worst, tol) << v.name;
    std::printf("%-36s largest relative difference %.2e\n", v.name, static_cast<double>(worst));
  }
  EXPECT_EQ(checked, 11 * 8 * 2);
}
