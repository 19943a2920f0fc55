// Randomized properties of the MPC's applied input (LtvMpc's projection, eq. 43) and of the
// Lmpc step from random states.
// Given random limits, random previous inputs (inside, outside the actuator range so that the
// increment boxes and the absolute bounds cannot both hold, or non-finite) and random states
// near and far from the path, When one step runs, Then the applied input is finite and inside
// the absolute bounds; from a valid previous input also inside the increment bounds; and a QP
// outcome that is not usable is always a reported fallback.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <memory>
#include <random>

#include "control/lmpc.hpp"
#include "control/ltv_mpc.hpp"
#include "path_util.hpp"

namespace lmpc {
namespace {

using Path = ReferencePath<1024>;
constexpr Scalar kT = PaperDims::kPeriod_s;
// Rounding allowance of a limit check: u - u_prev of up to 30 m/s loses a few float ulps.
constexpr Scalar kTol = static_cast<Scalar>(sizeof(Scalar) == 8 ? 1e-9 : 1e-5);

double uni(std::mt19937_64& rng, double lo, double hi) { return std::uniform_real_distribution<double>(lo, hi)(rng); }

std::unique_ptr<Path> randomPath(std::mt19937_64& rng) {
  auto path = std::make_unique<Path>();
  const double a1 = uni(rng, 0, 8), w1 = uni(rng, 20, 80), a2 = uni(rng, 0, 3), w2 = uni(rng, 8, 30);
  Scalar x[800], y[800];
  for (int i = 0; i < 800; ++i) {
    x[i] = static_cast<Scalar>(i * 0.5);
    y[i] = static_cast<Scalar>(a1 * std::sin(i * 0.5 / w1) + a2 * std::sin(i * 0.5 / w2));
  }
  EXPECT_EQ(test::loadPath(*path, x, y, 800, MpcConfig{}.wheelbase_m), PathStatus::Ok);
  return path;
}

MpcConfig randomConfig(std::mt19937_64& rng) {
  MpcConfig c = rng() % 2 ? productMpcConfig() : MpcConfig{};
  c.steer_max_rad = degToRad(static_cast<Scalar>(uni(rng, 5, 35)));
  c.speed_max_mps = static_cast<Scalar>(uni(rng, 3, 30));
  c.accel_max_mps2 = static_cast<Scalar>(uni(rng, 0.1, 3));
  c.decel_max_mps2 = static_cast<Scalar>(uni(rng, 0.1, 3));
  c.steer_rate_max_rps = degToRad(static_cast<Scalar>(uni(rng, 5, 120)));
  if (rng() % 3 == 0) c.linearization = Linearization::SinglePoint;
  return c;
}

enum class Prev { Inside, Outside, NonFinite };

Input randomPrev(std::mt19937_64& rng, const MpcConfig& c, Prev kind) {
  if (kind == Prev::Inside)
    return Input(static_cast<Scalar>(uni(rng, c.speed_min_mps, c.speed_max_mps)),
                 static_cast<Scalar>(uni(rng, -c.steer_max_rad, c.steer_max_rad)));
  if (kind == Prev::Outside) {  // beyond the range by up to 10x the range
    const double s = rng() % 2 ? 1 : -1;
    return Input(static_cast<Scalar>(s > 0 ? c.speed_max_mps * uni(rng, 1.01, 10) : -uni(rng, 0.1, 50)),
                 static_cast<Scalar>(s * c.steer_max_rad * uni(rng, 1.01, 10)));
  }
  const Scalar bad[] = {std::numeric_limits<Scalar>::quiet_NaN(), std::numeric_limits<Scalar>::infinity(),
                        -std::numeric_limits<Scalar>::infinity()};
  Input u = randomPrev(rng, c, Prev::Inside);
  u(static_cast<int>(rng() % 2)) = bad[rng() % 3];
  return u;
}

State randomState(std::mt19937_64& rng, const Path& path) {
  const int kind = static_cast<int>(rng() % 4);
  const PathSample s = path.sampleAt(static_cast<Scalar>(uni(rng, -20, path.length_m() + 20)));
  if (kind == 0) return State(s.x_m, s.y_m, s.heading_rad);                        // on the path
  if (kind == 1)                                                                     // near it
    return State(s.x_m + static_cast<Scalar>(uni(rng, -3, 3)), s.y_m + static_cast<Scalar>(uni(rng, -3, 3)),
                 s.heading_rad + static_cast<Scalar>(uni(rng, -0.5, 0.5)));
  if (kind == 2)                                                                     // lost
    return State(static_cast<Scalar>(uni(rng, -1e4, 1e4)), static_cast<Scalar>(uni(rng, -1e4, 1e4)),
                 static_cast<Scalar>(uni(rng, -100, 100)));
  return State(s.x_m, s.y_m, static_cast<Scalar>(uni(rng, -kPi, kPi)));            // any heading
}

bool insideRange(const MpcConfig& c, const Input& u) {
  return std::isfinite(u(kV)) && std::isfinite(u(kDelta)) && u(kV) >= c.speed_min_mps && u(kV) <= c.speed_max_mps &&
         std::abs(u(kDelta)) <= c.steer_max_rad;
}

TEST(MpcProperties, GivenRandomLimitsPreviousInputsAndStatesThenAppliedInputIsInsideTheHardBounds) {
  std::mt19937_64 rng(20240601);
  int outside_cases = 0, projected_outside = 0;
  for (int trial = 0; trial < 40; ++trial) {
    const auto path = randomPath(rng);
    const MpcConfig cfg = randomConfig(rng);
    auto mpc = std::make_unique<LtvMpc<PaperDims>>(cfg);
    for (int k = 0; k < 50; ++k) {
      const Prev kind = static_cast<Prev>(rng() % 3);
      const Input u_prev = randomPrev(rng, cfg, kind);
      const State chi = randomState(rng, *path);
      const Scalar v_ref = static_cast<Scalar>(rng() % 5 == 0 ? uni(rng, -10, 60) : uni(rng, 0, cfg.speed_max_mps));
      const MpcStepResult& r = mpc->step(*path, chi, u_prev, v_ref);
      SCOPED_TRACE(::testing::Message() << "trial " << trial << " step " << k << " status " << toString(r.status));
      ASSERT_TRUE(insideRange(cfg, r.u)) << r.u.transpose();
      if (kind == Prev::Inside) {
        EXPECT_LE(r.u(kV) - u_prev(kV), cfg.accel_max_mps2 * kT + kTol);
        EXPECT_GE(r.u(kV) - u_prev(kV), -cfg.decel_max_mps2 * kT - kTol);
        EXPECT_LE(std::abs(r.u(kDelta) - u_prev(kDelta)), cfg.steer_rate_max_rps * kT + kTol);
      }
      if (kind == Prev::Outside) {
        ++outside_cases;
        projected_outside += r.projected;
      }
      const bool usable = r.status == QpStatus::Solved || r.status == QpStatus::MaxIterations;
      if (!usable) {
        EXPECT_TRUE(r.fallback);
      }
      if (kind == Prev::NonFinite) {
        EXPECT_TRUE(r.fallback);  // the QP data is non-finite: InvalidProblem
      }
    }
  }
  EXPECT_GT(outside_cases, 0);
  EXPECT_EQ(projected_outside, outside_cases);  // an out-of-range previous input is always a projection
}

// Closed loop on the controller's own kinematic model, with random kicks of the state and
// random non-finite measurements and odometry: the Lmpc command is never NaN and never leaves
// the bounds, and every step from a valid previous input respects the increments.
TEST(MpcProperties, GivenRandomStatesAndKicksWhenLmpcStepsThenCommandsStayFiniteAndBounded) {
  std::mt19937_64 rng(77);
  const auto path = randomPath(rng);
  for (int trial = 0; trial < 10; ++trial) {
    const MpcConfig cfg = productMpcConfig();
    SupervisorParams sup;
    if (trial % 2 == 1) sup.mode = SupervisorMode::Paper;
    auto ctrl = std::make_unique<Lmpc<PaperDims>>(cfg, sup, AdaptationParams{});
    State truth = randomState(rng, *path);
    ctrl->reset(truth);
    Input u(static_cast<Scalar>(uni(rng, 0, 15)), 0);
    const KinematicBicycle model{cfg.wheelbase_m};
    for (int k = 0; k < 200; ++k) {
      State meas = truth;
      const int ev = static_cast<int>(rng() % 20);
      if (ev == 0) meas(kX) = std::numeric_limits<Scalar>::quiet_NaN();
      if (ev == 1) meas += State(static_cast<Scalar>(uni(rng, -20, 20)), static_cast<Scalar>(uni(rng, -20, 20)), 0);
      if (ev == 2) truth = randomState(rng, *path);  // teleported: a huge innovation
      Odometry odo{u(kV), model.yawRate(u), ev != 3};
      if (ev == 4) odo.wheel_speed_mps = std::numeric_limits<Scalar>::infinity();
      const LmpcStepResult& r = ctrl->step(*path, meas, odo, u, static_cast<Scalar>(30 / 3.6));
      SCOPED_TRACE(::testing::Message() << "trial " << trial << " step " << k);
      ASSERT_TRUE(insideRange(cfg, r.mpc.u)) << r.mpc.u.transpose();
      EXPECT_LE(r.mpc.u(kV) - u(kV), cfg.accel_max_mps2 * kT + kTol);
      EXPECT_GE(r.mpc.u(kV) - u(kV), -cfg.decel_max_mps2 * kT - kTol);
      EXPECT_LE(std::abs(r.mpc.u(kDelta) - u(kDelta)), cfg.steer_rate_max_rps * kT + kTol);
      u = r.mpc.u;
      truth += kT * model.f(truth, u);
      truth(kPhi) = wrapAngle(truth(kPhi));
    }
  }
}

}  // namespace
}  // namespace lmpc
