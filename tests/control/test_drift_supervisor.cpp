// Drift supervisor: each check alone on constructed poses, the clean and drifted scenarios of
// SCENARIOS.md on a kinematic truth with sideslip, the Paper mode's documented failures.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <random>
#include <vector>

#include "control/drift_supervisor.hpp"

namespace lmpc {
namespace {

namespace dr = drift_reason;
const KinematicBicycle kCar{static_cast<Scalar>(2.6)};
constexpr Scalar kT = static_cast<Scalar>(0.1);

Scalar kmh(Scalar v) { return v / static_cast<Scalar>(3.6); }

SupervisorParams paperParams() {
  SupervisorParams p;
  p.mode = SupervisorMode::Paper;
  return p;
}

Odometry odoOf(Scalar v, Scalar r) {
  Odometry o;
  o.wheel_speed_mps = v;
  o.yaw_rate_rps = r;
  o.valid = true;
  return o;
}

// ---- each check alone on constructed poses ------------------------------------------------

struct OneStep {
  State prev = State(0, 0, 0);
  Input u = Input(1, 0);  // 1 m/s straight: d = 0.1 m
  Odometry odo = odoOf(1, 0);
};

TEST(DriftSupervisorChecks, CleanStepPassesInBothModes) {
  OneStep s;
  for (SupervisorMode mode : {SupervisorMode::Paper, SupervisorMode::Robust}) {
    SupervisorParams p;
    p.mode = mode;
    DriftSupervisor sup(kCar, p);
    const SupervisorVerdict v = sup.update(State(kT, 0, 0), s.prev, s.u, s.odo, kT);
    EXPECT_FALSE(v.drifted);
    EXPECT_EQ(v.reasons, dr::kNone);
    EXPECT_NEAR(v.estimate(kX), kT, 1e-6);
  }
}

TEST(DriftSupervisorChecks, PoseBehindFiresAlone) {
  OneStep s;
  // 0.2 m behind: eq. 11 fires (Robust tolerance 5 sqrt(2) 0.02 = 0.14 m), and the 0.3 m
  // offset from the predicted position stays inside eps_xy = 0.35 m.
  for (SupervisorMode mode : {SupervisorMode::Paper, SupervisorMode::Robust}) {
    SupervisorParams p;
    p.mode = mode;
    DriftSupervisor sup(kCar, p);
    const SupervisorVerdict v =
        sup.update(State(static_cast<Scalar>(-0.2), 0, 0), s.prev, s.u, s.odo, kT);
    EXPECT_TRUE(v.drifted);
    EXPECT_EQ(v.reasons, dr::kPoseBehind) << static_cast<int>(mode);
    EXPECT_NEAR(v.estimate(kX), kT, 1e-5);  // eq. 21: the prediction replaces it
  }
}

TEST(DriftSupervisorChecks, HeadingJumpFiresAlone) {
  OneStep s;
  for (SupervisorMode mode : {SupervisorMode::Paper, SupervisorMode::Robust}) {
    SupervisorParams p;
    p.mode = mode;
    DriftSupervisor sup(kCar, p);
    const SupervisorVerdict v = sup.update(State(kT, 0, degToRad(5)), s.prev, s.u, s.odo, kT);
    EXPECT_EQ(v.reasons, dr::kHeadingRate) << static_cast<int>(mode);
    EXPECT_TRUE(v.drifted);
  }
}

TEST(DriftSupervisorChecks, PositionJumpFiresAlone) {
  OneStep s;
  for (SupervisorMode mode : {SupervisorMode::Paper, SupervisorMode::Robust}) {
    SupervisorParams p;
    p.mode = mode;
    DriftSupervisor sup(kCar, p);
    const SupervisorVerdict v = sup.update(State(kT, 1, 0), s.prev, s.u, s.odo, kT);  // 1 m lateral
    EXPECT_EQ(v.reasons, dr::kPositionRegion) << static_cast<int>(mode);
  }
}

TEST(DriftSupervisorChecks, NonFiniteMeasurementFlaggedAndNeverPropagated) {
  OneStep s;
  for (SupervisorMode mode : {SupervisorMode::Paper, SupervisorMode::Robust}) {
    SupervisorParams p;
    p.mode = mode;
    DriftSupervisor sup(kCar, p);
    State est = s.prev;
    for (int k = 0; k < 5; ++k) {
      const State bad(std::nan(""), 0, static_cast<Scalar>(INFINITY));
      const SupervisorVerdict v = sup.update(bad, est, s.u, s.odo, kT);
      EXPECT_EQ(v.reasons & ~dr::kDeadReckonBudget, dr::kNonFinite);
      ASSERT_TRUE(v.estimate.allFinite());
      est = v.estimate;
    }
    EXPECT_NEAR(est(kX), 5 * kT, 1e-4);
  }
}

TEST(DriftSupervisorChecks, NonFiniteInputsAndOdometryKeepTheEstimateFinite) {
  DriftSupervisor sup(kCar);
  const State prev(0, 0, 0);
  Odometry odo = odoOf(std::nan(""), 0);
  const Input u_bad(std::nan(""), static_cast<Scalar>(INFINITY));
  SupervisorVerdict v = sup.update(State(std::nan(""), 0, 0), prev, u_bad, odo, kT);
  EXPECT_TRUE(v.estimate.allFinite());
  v = sup.update(State(std::nan(""), 0, 0), v.estimate, u_bad, odo, std::nan(""));
  EXPECT_TRUE(v.estimate.allFinite());
  v = sup.update(State(std::nan(""), 0, 0), v.estimate, Input(10, kPi / 2), Odometry{}, kT);
  EXPECT_TRUE(v.estimate.allFinite());
}

// ---- closed scenarios on a kinematic truth ------------------------------------------------

struct Scenario {
  Scalar speed_mps = kmh(50);
  Scalar radius_m = 0;  // 0: straight along +x
  Scalar slip_rad = 0;  // constant rear-axle sideslip of the truth (misalignment)
  // Rear-axle sideslip proportional to lateral acceleration, course - yaw = -k v w (a real car's;
  // the supervisor's default is 0.0062, the truth differs so that the online estimate must work).
  Scalar slip_per_lat_accel = 0;
  Scalar period_s = kT;
  Scalar duration_s = 60;
  bool noise = true;
  bool odometry = true;
  Scalar actual_speed_ratio = 1;  // truth speed / commanded speed (speed-loop lag)
  unsigned seed = 1;
  // Measured minus true position as a function of time.
  Scalar jump_m = 0, jump_start_s = 5, jump_end_s = 6;  // SCENARIOS.md: [5.0, 6.0)
  Scalar ramp_x_mps = 0, ramp_y_mps = 0, ramp_start_s = 5;
  Scalar walk_sigma_m = 0;  // random walk per step, from t = 5 s
};

struct Outcome {
  int steps = 0, flags = 0, false_alarms = 0, misses = 0;
  int first_flag_step = -1;     // first flagged step index (time = (index+1) T)
  int first_flag_reasons = 0;
  int last_flag_step = -1;
  int flags_after = 0;          // flags after (jump_end + reacquire window)
  bool safe_stop = false;
  Scalar max_est_err_m = 0;
  Scalar final_est_err_m = 0;
  Scalar max_cusum_ratio = 0, max_variance_ratio = 0;  // margins of the slow-drift tests
};

Outcome run(const Scenario& sc, const SupervisorParams& params) {
  std::mt19937 rng(sc.seed);
  std::normal_distribution<double> n01(0.0, 1.0);
  auto gauss = [&](double s) { return static_cast<Scalar>(s * n01(rng)); };
  const Scalar v_cmd = sc.speed_mps;
  const Scalar v = v_cmd * sc.actual_speed_ratio;
  const Scalar w = sc.radius_m > 0 ? v / sc.radius_m : 0;
  const Input u(v_cmd, sc.radius_m > 0 ? std::atan(kCar.wheelbase_m / sc.radius_m) : 0);
  const Scalar t_s = sc.period_s;
  const int n = static_cast<int>(std::lround(sc.duration_s / t_s));

  DriftSupervisor sup(kCar, params);
  State truth(0, 0, 0);
  State est = truth;
  Scalar walk_x = 0, walk_y = 0;
  Outcome o;
  for (int k = 0; k < n; ++k) {
    // Exact motion of the rear axle moving along phi + slip at constant yaw rate w.
    const Scalar c0 = truth(kPhi) + sc.slip_rad - sc.slip_per_lat_accel * v * w;
    if (w != 0) {
      truth(kX) += v / w * (std::sin(c0 + w * t_s) - std::sin(c0));
      truth(kY) -= v / w * (std::cos(c0 + w * t_s) - std::cos(c0));
    } else {
      truth(kX) += v * t_s * std::cos(c0);
      truth(kY) += v * t_s * std::sin(c0);
    }
    truth(kPhi) = wrapAngle(truth(kPhi) + w * t_s);
    const Scalar t = static_cast<Scalar>(k + 1) * t_s;

    State meas = truth;
    if (sc.noise) {
      meas(kX) += gauss(0.02);
      meas(kY) += gauss(0.02);
      meas(kPhi) = wrapAngle(meas(kPhi) + gauss(0.1 * kPi / 180));
    }
    const bool in_jump = sc.jump_m != 0 && t >= sc.jump_start_s - t_s / 4 && t < sc.jump_end_s - t_s / 4;
    if (in_jump) {
      meas(kX) += sc.jump_m;
      meas(kY) += sc.jump_m;
    }
    if (t > sc.ramp_start_s) {
      meas(kX) += sc.ramp_x_mps * (t - sc.ramp_start_s);
      meas(kY) += sc.ramp_y_mps * (t - sc.ramp_start_s);
      if (sc.walk_sigma_m > 0) {
        walk_x += gauss(sc.walk_sigma_m);
        walk_y += gauss(sc.walk_sigma_m);
        meas(kX) += walk_x;
        meas(kY) += walk_y;
      }
    }
    Odometry odo;
    if (sc.odometry) {
      odo = odoOf(v + (sc.noise ? gauss(0.05) : 0),
                  w + (sc.noise ? gauss(0.2 * kPi / 180) : 0));
    }

    const SupervisorVerdict verdict = sup.update(meas, est, u, odo, t_s);
    est = verdict.estimate;
    EXPECT_TRUE(est.allFinite());
    o.max_cusum_ratio = std::fmax(o.max_cusum_ratio, verdict.cusum_ratio);
    o.max_variance_ratio = std::fmax(o.max_variance_ratio, verdict.variance_ratio);

    const Scalar mex = meas(kX) - truth(kX), mey = meas(kY) - truth(kY);
    const Scalar meas_err = std::sqrt(mex * mex + mey * mey);
    const Scalar meas_herr = std::fabs(wrapAngle(meas(kPhi) - truth(kPhi)));
    const Scalar eex = est(kX) - truth(kX), eey = est(kY) - truth(kY);
    const Scalar est_err = std::sqrt(eex * eex + eey * eey);
    o.max_est_err_m = std::fmax(o.max_est_err_m, est_err);
    o.final_est_err_m = est_err;
    ++o.steps;
    if (verdict.drifted) {
      ++o.flags;
      if (o.first_flag_step < 0) {
        o.first_flag_step = k;
        o.first_flag_reasons = verdict.reasons;
      }
      o.last_flag_step = k;
      if (meas_err <= static_cast<Scalar>(0.5) && meas_herr <= degToRad(2)) ++o.false_alarms;
    } else if (meas_err > 1 || meas_herr > degToRad(5)) {
      ++o.misses;
    }
    if (verdict.safe_stop_requested) o.safe_stop = true;
  }
  return o;
}

int stepOf(Scalar t_s, Scalar period_s) { return static_cast<int>(std::lround(t_s / period_s)) - 1; }

TEST(DriftSupervisorScenarios, RobustHasNoFalseAlarmOnCleanStraightAndCircle) {
  Scalar worst_cusum = 0, worst_variance = 0;
  for (Scalar period : {kT, static_cast<Scalar>(0.02)}) {
    for (Scalar kmh_v : {30, 40, 50}) {
      for (Scalar radius : {Scalar(0), Scalar(50)}) {
        for (unsigned seed = 1; seed <= 5; ++seed) {
          Scenario sc;
          sc.speed_mps = kmh(kmh_v);
          sc.radius_m = radius;
          sc.slip_rad = radius > 0 ? degToRad(static_cast<Scalar>(0.3)) : 0;
          sc.slip_per_lat_accel = radius > 0 ? static_cast<Scalar>(0.009) : 0;
          sc.period_s = period;
          sc.seed = seed;
          const Outcome o = run(sc, SupervisorParams{});
          EXPECT_EQ(o.flags, 0) << "T=" << period << " v=" << kmh_v << " R=" << radius
                                << " seed=" << seed << " first at step " << o.first_flag_step
                                << " reasons " << o.first_flag_reasons;
          EXPECT_FALSE(o.safe_stop);
          worst_cusum = std::fmax(worst_cusum, o.max_cusum_ratio);
          worst_variance = std::fmax(worst_variance, o.max_variance_ratio);
        }
      }
    }
  }
  // Margins of the slow-drift tests on clean runs (alarm at 1 and at the variance threshold).
  std::printf("clean runs: max CUSUM ratio %.3f, max variance ratio %.3f\n",
              static_cast<double>(worst_cusum), static_cast<double>(worst_variance));
  EXPECT_LT(worst_cusum, 1);
}

TEST(DriftSupervisorScenarios, RobustWithoutOdometryHasNoFalseAlarmOnCleanRuns) {
  for (Scalar kmh_v : {30, 50}) {
    for (Scalar radius : {Scalar(0), Scalar(50)}) {
      Scenario sc;
      sc.speed_mps = kmh(kmh_v);
      sc.radius_m = radius;
      sc.slip_rad = radius > 0 ? degToRad(static_cast<Scalar>(0.3)) : 0;
          sc.slip_per_lat_accel = radius > 0 ? static_cast<Scalar>(0.009) : 0;
      sc.odometry = false;
      const Outcome o = run(sc, SupervisorParams{});
      EXPECT_EQ(o.flags, 0) << kmh_v << " " << radius;
    }
  }
}

TEST(DriftSupervisorScenarios, PaperModeFalseAlarmsOnTheNoisyStraight) {
  // Known failure (DESIGN.md): the eq. 12 bound (1+gamma)|w|T is zero on a straight, so GNSS
  // heading noise alone trips it.
  Scenario sc;
  sc.duration_s = 10;
  const Outcome o = run(sc, paperParams());
  EXPECT_GT(o.false_alarms, o.steps / 2);
  std::printf("Paper, noisy straight: %d false alarms in %d steps\n", o.false_alarms, o.steps);
  EXPECT_LE(o.first_flag_step, 1);
  EXPECT_EQ(o.first_flag_reasons & dr::kHeadingRate, dr::kHeadingRate);
  // Without noise the same straight is clean: the alarms are the noise, not the check logic.
  sc.noise = false;
  EXPECT_EQ(run(sc, paperParams()).flags, 0);
}

TEST(DriftSupervisorScenarios, RobustFlagsTheTenMetreJumpFromItsFirstStepAndReleasesIt) {
  for (Scalar period : {kT, static_cast<Scalar>(0.02)}) {
    for (Scalar kmh_v : {30, 40, 50}) {
      for (Scalar radius : {Scalar(0), Scalar(50)}) {
        for (unsigned seed = 1; seed <= 3; ++seed) {
          Scenario sc;
          sc.speed_mps = kmh(kmh_v);
          sc.radius_m = radius;
          sc.slip_rad = radius > 0 ? degToRad(static_cast<Scalar>(0.3)) : 0;
          sc.slip_per_lat_accel = radius > 0 ? static_cast<Scalar>(0.009) : 0;
          sc.period_s = period;
          sc.duration_s = 10;
          sc.jump_m = 10;
          sc.seed = seed;
          const Outcome o = run(sc, SupervisorParams{});
          const int start = stepOf(5, period), end = stepOf(6, period);
          EXPECT_EQ(o.first_flag_step, start);
          EXPECT_EQ(o.first_flag_reasons & dr::kPositionRegion, dr::kPositionRegion);
          EXPECT_EQ(o.misses, 0);
          // One second of odometry dead reckoning stays inside the un-widened gate, so the
          // first true fix (6.0 s) is accepted: only the jumped fixes are flagged.
          EXPECT_EQ(o.last_flag_step, end - 1) << period << " " << kmh_v << " " << radius;
          EXPECT_EQ(o.flags, end - start);
          EXPECT_LT(o.max_est_err_m, 0.5);
          EXPECT_FALSE(o.safe_stop);
        }
      }
    }
  }
}

// Noise-free straight at 50 km/h, the car doing 3.6 % less than commanded (speed-loop lag):
// dead reckoning with the commanded speed runs 0.05 m per step ahead of the truth.
Scenario lockOutScenario() {
  Scenario sc;
  sc.noise = false;
  sc.actual_speed_ratio = static_cast<Scalar>(1 - 0.5 / kmh(50));
  sc.duration_s = 10;
  sc.jump_m = 10;
  return sc;
}

TEST(DriftSupervisorScenarios, PaperModeLocksOutWhenDeadReckoningDriftsPastEpsXy) {
  const Outcome o = run(lockOutScenario(), paperParams());
  EXPECT_EQ(o.first_flag_step, stepOf(5, kT));
  // Every step from the jump to the end is rejected, though the last 4 s of fixes are true.
  EXPECT_EQ(o.last_flag_step, o.steps - 1);
  EXPECT_EQ(o.flags, o.steps - stepOf(5, kT));
  EXPECT_GT(o.false_alarms, 35);
  EXPECT_GT(o.final_est_err_m, 2.0);
  std::printf("Paper lock-out: %d of %d steps flagged, final estimate error %.2f m\n", o.flags,
              o.steps, static_cast<double>(o.final_est_err_m));
}

TEST(DriftSupervisorScenarios, RobustReacquiresInTheLockOutScenarioWithAndWithoutOdometry) {
  for (bool odometry : {true, false}) {
    Scenario sc = lockOutScenario();
    sc.odometry = odometry;
    const Outcome o = run(sc, SupervisorParams{});
    EXPECT_EQ(o.first_flag_step, stepOf(5, kT));
    // With odometry the dead-reckoned pose is within the un-widened gate when the jump ends:
    // the first true fix is taken. Without it (commanded speed 3.6 % high) it is not, and the
    // third consistent true fix ends dead reckoning (6.0 s + 2 T).
    EXPECT_EQ(o.last_flag_step, odometry ? stepOf(6, kT) - 1 : stepOf(6, kT) + 1) << odometry;
    EXPECT_LT(o.final_est_err_m, 1e-3);
    EXPECT_FALSE(o.safe_stop);
  }
}

TEST(DriftSupervisorScenarios, SlowRampIsFlaggedByCusumWithinOneSecond) {
  int worst = 0;
  for (Scalar kmh_v : {30, 50}) {
    for (int dir = 0; dir < 2; ++dir) {  // along the motion and across it
      for (unsigned seed = 1; seed <= 3; ++seed) {
        Scenario sc;
        sc.speed_mps = kmh(kmh_v);
        sc.duration_s = 10;
        sc.seed = seed;
        (dir == 0 ? sc.ramp_x_mps : sc.ramp_y_mps) = static_cast<Scalar>(0.5);
        const Outcome o = run(sc, SupervisorParams{});
        const int start = stepOf(5, kT);
        ASSERT_GE(o.first_flag_step, start) << kmh_v << " " << dir << " " << seed;
        EXPECT_LE(o.first_flag_step - start, 10) << kmh_v << " " << dir << " " << seed;
        worst = std::max(worst, o.first_flag_step - start);
        EXPECT_EQ(o.first_flag_reasons, dr::kInnovationCusum);  // under the per-step gate
        // A ramp that never stops is never re-acquired: the budget ends it in a safe stop.
        EXPECT_TRUE(o.safe_stop);
      }
    }
  }
  std::printf("0.5 m/s ramp: worst detection latency %d steps of 0.1 s\n", worst);
}

TEST(DriftSupervisorScenarios, RandomWalkIsFlagged) {
  int worst = 0;
  for (unsigned seed = 1; seed <= 5; ++seed) {
    Scenario sc;
    sc.duration_s = 15;
    sc.walk_sigma_m = static_cast<Scalar>(0.05);
    sc.seed = seed;
    const Outcome o = run(sc, SupervisorParams{});
    EXPECT_GE(o.first_flag_step, stepOf(5, kT));
    EXPECT_LE(o.first_flag_step, stepOf(10, kT)) << seed;
    EXPECT_NE(o.first_flag_reasons & (dr::kInnovationVariance | dr::kInnovationCusum), 0);
    EXPECT_EQ(o.first_flag_reasons & dr::kPositionRegion, 0);  // under the per-step gate
    worst = std::max(worst, o.first_flag_step - stepOf(5, kT));
  }
  std::printf("0.05 m/step random walk: worst detection latency %d steps of 0.1 s\n", worst);
}

TEST(DriftSupervisorScenarios, DeadReckoningBudgetRequestsSafeStop) {
  // A jump that never ends: time budget (3 s at 0.1 s = 30 dead-reckoned steps).
  DriftSupervisor sup(kCar);
  State est(0, 0, 0);
  const Input u(10, 0);
  const Odometry odo = odoOf(10, 0);
  int first_stop = -1;
  for (int k = 0; k < 40; ++k) {
    const State truth(static_cast<Scalar>(k + 1), 0, 0);
    const SupervisorVerdict v = sup.update(truth + State(10, 10, 0), est, u, odo, kT);
    est = v.estimate;
    EXPECT_TRUE(v.drifted);
    EXPECT_NEAR(v.dead_reckon_time_s, (k + 1) * kT, 1e-4);
    EXPECT_NEAR(v.dead_reckon_distance_m, (k + 1) * 1.0, 1e-3);
    if (v.safe_stop_requested && first_stop < 0) {
      first_stop = k;
      EXPECT_TRUE(v.has(dr::kDeadReckonBudget));
    }
  }
  EXPECT_EQ(first_stop, 29);
  // The request is latched, even when fixes come back, until reset().
  for (int k = 40; k < 50; ++k) {
    const SupervisorVerdict v = sup.update(State(static_cast<Scalar>(k + 1), 0, 0), est, u, odo, kT);
    est = v.estimate;
    EXPECT_TRUE(v.safe_stop_requested);
  }
  EXPECT_FALSE(sup.deadReckoning());
  sup.reset();
  EXPECT_FALSE(sup.update(State(51, 0, 0), est, u, odo, kT).safe_stop_requested);

  // Distance budget: 40 m at 25 m/s is reached after 1.6 s.
  DriftSupervisor fast(kCar);
  est = State(0, 0, 0);
  first_stop = -1;
  for (int k = 0; k < 30 && first_stop < 0; ++k) {
    const State meas(static_cast<Scalar>(2.5 * (k + 1) + 10), 10, 0);
    const SupervisorVerdict v = fast.update(meas, est, Input(25, 0), odoOf(25, 0), kT);
    est = v.estimate;
    if (v.safe_stop_requested) first_stop = k;
  }
  EXPECT_EQ(first_stop, 15);
}

TEST(DriftSupervisorScenarios, PaperModeHasNoBudget) {
  DriftSupervisor sup(kCar, paperParams());
  State est(0, 0, 0);
  for (int k = 0; k < 100; ++k) {
    const SupervisorVerdict v = sup.update(State(20, 20, 0), est, Input(10, 0), Odometry{}, kT);
    est = v.estimate;
    EXPECT_FALSE(v.safe_stop_requested);
    EXPECT_EQ(v.reasons & dr::kDeadReckonBudget, 0);
  }
}

TEST(DriftSupervisorScenarios, TwoInstancesRunSideBySideIndependently) {
  DriftSupervisor a(kCar), b(kCar);
  State ea(0, 0, 0), eb(0, 0, 0);
  const Input u(10, 0);
  const Odometry odo = odoOf(10, 0);
  for (int k = 0; k < 20; ++k) {
    const State truth(static_cast<Scalar>(k + 1), 0, 0);
    const SupervisorVerdict va = a.update(truth + State(10, 0, 0), ea, u, odo, kT);
    const SupervisorVerdict vb = b.update(truth, eb, u, odo, kT);
    ea = va.estimate;
    eb = vb.estimate;
    EXPECT_TRUE(va.drifted);
    EXPECT_FALSE(vb.drifted);
  }
  EXPECT_TRUE(a.deadReckoning());
  EXPECT_FALSE(b.deadReckoning());
}

TEST(DriftSupervisorScenarios, PaperModeCanPredictWithTheLinearizedModel) {
  SupervisorParams p = paperParams();
  p.prediction = PredictionModel::Linearized;
  DriftSupervisor sup(kCar, p);
  LinearizationPoint ref;
  ref.chi_r = State(0, 0, 0);
  ref.u_r = Input(10, 0);
  const SupervisorVerdict v =
      sup.update(State(20, 20, 0), State(0, 0, 0), Input(10, 0), Odometry{}, kT, ref);
  EXPECT_TRUE(v.drifted);
  EXPECT_NEAR(v.estimate(kX), 1.0, 1e-5);
  EXPECT_NEAR(v.estimate(kY), 0.0, 1e-5);
}


// ---- frames one period late, yaw rate changing (fault case delay-120ms) -------------------

// Noise-free car at 50 km/h whose yaw rate swings from -0.3 to +0.5 rad/s over [4.5, 5.1) s (the
// second half of a lane change). In [4, 5) every frame lands one period late: the first delayed
// period has no GNSS and the odometry sample is held, then each fix and odometry sample is one
// period old (fault case delay-120ms).
struct LateFramesOutcome {
  int flags = 0, flags_after = 0, first_fresh_accept = -1;  // steps after 5.0 s
  bool safe_stop = false;
  Scalar max_est_err_m = 0;
};

LateFramesOutcome runLateFrames(const SupervisorParams& params) {
  const Scalar v = kmh(50);
  auto yawRate = [](Scalar t) {
    if (t < Scalar(4.5)) return Scalar(-0.3);
    if (t >= Scalar(5.1)) return Scalar(0.5);
    return static_cast<Scalar>(-0.3 + 0.8 * (1 - std::cos(kPi * (t - 4.5) / 0.6)) / 2);
  };
  const int n = 100, sub = 100;  // 10 s; exact truth integrated in 1 ms steps
  std::vector<State> truth(n + 1);
  std::vector<Scalar> rate(n + 1);
  State x(0, 0, 0);
  for (int k = 0; k <= n; ++k) {
    truth[k] = x;
    rate[k] = yawRate(k * kT);
    for (int i = 0; i < sub; ++i) {
      const Scalar t = k * kT + (i + Scalar(0.5)) * kT / sub;
      x(kX) += v * std::cos(x(kPhi)) * kT / sub;
      x(kY) += v * std::sin(x(kPhi)) * kT / sub;
      x(kPhi) = wrapAngle(x(kPhi) + yawRate(t) * kT / sub);
    }
  }
  SupervisorParams p = params;
  p.slip_model = false;  // the truth has no sideslip
  DriftSupervisor sup(kCar, p);
  State est = truth[0];
  LateFramesOutcome o;
  const int d0 = 40, d1 = 50;  // delayed steps [4.0, 5.0) s
  for (int k = 1; k <= n; ++k) {
    State meas = truth[k];
    Odometry odo = odoOf(v, rate[k]);
    if (k == d0) {
      meas.setConstant(std::numeric_limits<Scalar>::quiet_NaN());
      odo = odoOf(v, rate[k - 1]);  // held
    } else if (k > d0 && k < d1) {
      meas = truth[k - 1];
      odo = odoOf(v, rate[k - 1]);
    }
    const SupervisorVerdict vd = sup.update(meas, est, Input(v, 0), odo, kT);
    est = vd.estimate;
    const Scalar ex = est(kX) - truth[k](kX), ey = est(kY) - truth[k](kY);
    o.max_est_err_m = std::fmax(o.max_est_err_m, std::sqrt(ex * ex + ey * ey));
    if (vd.drifted) ++o.flags;
    if (vd.drifted && k >= d1) ++o.flags_after;
    if (!vd.drifted && k >= d1 && o.first_fresh_accept < 0) o.first_fresh_accept = k - d1;
    if (vd.safe_stop_requested) o.safe_stop = true;
  }
  return o;
}

TEST(DriftSupervisorScenarios, LateFramesInALaneChangeAreReacquiredWithTheSampleAgeBound) {
  const LateFramesOutcome o = runLateFrames(SupervisorParams{});
  EXPECT_GE(o.flags, 10);  // the stale fixes are one period (1.39 m) behind: all flagged
  EXPECT_GE(o.first_fresh_accept, 0);
  EXPECT_LT(o.first_fresh_accept, SupervisorParams{}.reacquire_count);
  EXPECT_FALSE(o.safe_stop);
  EXPECT_LT(o.max_est_err_m, 0.3);
  // Without the bound the heading the late yaw-rate samples missed (0.1 s x 0.7 rad/s) stays
  // outside the heading gate, which grows by the gyro bias only: the fixes' heading is refused
  // for 5+ steps. Their positions agree, so the heading channel alone is predicted and the
  // estimate stays on the truth (before the channels were split, the whole fix was refused and
  // the dead-reckoned pose ran 0.5+ m off).
  SupervisorParams no_age;
  no_age.odo_sample_age_s = 0;
  const LateFramesOutcome old = runLateFrames(no_age);
  EXPECT_TRUE(old.first_fresh_accept < 0 || old.first_fresh_accept >= 5) << old.first_fresh_accept;
  EXPECT_LT(old.max_est_err_m, 0.3);
  std::printf("late frames: re-acquired %d steps after they end, max estimate error %.3f m "
              "(without the sample-age bound: %d steps, %.2f m, safe stop %d)\n",
              o.first_fresh_accept, static_cast<double>(o.max_est_err_m), old.first_fresh_accept,
              static_cast<double>(old.max_est_err_m), old.safe_stop);
}

TEST(DriftSupervisorChecks, SampleAgeBoundFollowsTheYawRateChangeSinceTheBaseFix) {
  // One step from a fix: the heading gate with the yaw rate rising 0.5 rad/s over the period is
  // wider than with a constant yaw rate by odo_sample_age_s x 0.5 rad/s.
  const SupervisorParams p;
  const State prev(0, 0, 0);
  const Scalar v = 10;
  Scalar gate[2];
  for (int i = 0; i < 2; ++i) {
    DriftSupervisor sup(kCar, p);
    sup.update(prev, prev, Input(v, 0), odoOf(v, 0), 0);  // start-up: same instant
    const Scalar r1 = i == 0 ? Scalar(0) : Scalar(0.5);
    const State next = sup.estimator().predictOdometry(prev, odoOf(v, 0), odoOf(v, r1), 0, 0, kT);
    const SupervisorVerdict vd = sup.update(next, prev, Input(v, 0), odoOf(v, r1), kT);
    EXPECT_FALSE(vd.drifted);
    gate[i] = vd.heading_gate_rad - p.gamma * std::fabs(r1 / 2 * kT);  // eq. 12 part removed
  }
  EXPECT_NEAR(gate[1] - gate[0], p.odo_sample_age_s * 0.5, 1e-5);
}

// ---- roll-back on a CUSUM alarm --------------------------------------------------------------

// Noise-free straight at 50 km/h, a 0.5 m/s ramp across the motion from 5 s. The CUSUM flags it
// only once the fixes are 0.2+ m off; the estimate then continues the odometry track from the
// last fix accepted while the sums were quiet (roll-back), not from the last drifted fix.
struct RampFlag {
  Scalar meas_err_m = -1, est_err_m = -1, est_heading_err_rad = -1;
  bool rolled_back = false;
  std::uint16_t reasons = 0;
  int accepted_after_flag = 0;
};

// heading_offset_rad: from 2 s on the fixes' headings are that far off as well (the heading
// channel Predicted while the positions are kept).
RampFlag runRampToFirstFlag(const SupervisorParams& p, Scalar heading_offset_rad = 0) {
  const Scalar v = kmh(50);
  DriftSupervisor sup(kCar, p);
  State truth(0, 0, 0), est = truth;
  RampFlag f;
  bool flagged = false;
  for (int k = 1; k <= 80; ++k) {
    truth(kX) += v * kT;
    const Scalar t = k * kT;
    State meas = truth;
    if (t > 2) meas(kPhi) += heading_offset_rad;
    if (t > 5) meas(kY) += static_cast<Scalar>(0.5) * (t - 5);
    const SupervisorVerdict vd = sup.update(meas, est, Input(v, 0), odoOf(v, 0), kT);
    est = vd.estimate;
    if (flagged && !vd.drifted) ++f.accepted_after_flag;
    if (vd.dead_reckon_time_s > 0 && !flagged) {  // the position rejected (not only the heading)
      flagged = true;
      f.meas_err_m = std::fabs(meas(kY) - truth(kY));
      f.est_err_m = std::hypot(est(kX) - truth(kX), est(kY) - truth(kY));
      f.est_heading_err_rad = std::fabs(wrapAngle(est(kPhi) - truth(kPhi)));
      f.rolled_back = vd.rolled_back;
      f.reasons = vd.reasons;
    }
  }
  return f;
}

// The anchor of a fix whose heading was replaced carries the estimate's heading: a roll-back
// during a heading drift starts from the true heading, not the rejected one (10 deg here: the
// anchor track up to 2 s old would lie metres off).
TEST(DriftSupervisorScenarios, RollBackDuringAHeadingDriftKeepsThePredictedHeading) {
  const RampFlag f = runRampToFirstFlag(SupervisorParams{}, degToRad(10));
  ASSERT_GE(f.meas_err_m, 0);
  EXPECT_TRUE(f.rolled_back);
  EXPECT_LT(f.est_heading_err_rad, degToRad(1));
  EXPECT_LT(f.est_err_m, 0.15);
}

TEST(DriftSupervisorScenarios, CusumAlarmRollsBackToTheLastQuietFix) {
  SupervisorParams with_rollback;  // the default: 2 s
  EXPECT_EQ(with_rollback.rollback_max_age_s, 2);
  const RampFlag f = runRampToFirstFlag(with_rollback);
  ASSERT_GE(f.meas_err_m, 0);
  EXPECT_EQ(f.reasons, dr::kInnovationCusum);
  EXPECT_TRUE(f.rolled_back);
  EXPECT_GT(f.meas_err_m, 0.2);
  EXPECT_LT(f.est_err_m, 0.1);
  EXPECT_EQ(f.accepted_after_flag, 0);  // the ramp keeps going: never re-admitted
  // Without the roll-back dead reckoning starts from the last accepted, already drifted fix.
  SupervisorParams p;
  p.rollback_max_age_s = 0;
  const RampFlag old = runRampToFirstFlag(p);
  EXPECT_FALSE(old.rolled_back);
  EXPECT_GT(old.est_err_m, 0.15);
  std::printf("ramp at its CUSUM flag: fix %.3f m off, estimate %.3f m (without roll-back %.3f m)\n",
              static_cast<double>(f.meas_err_m), static_cast<double>(f.est_err_m),
              static_cast<double>(old.est_err_m));
}

TEST(DriftSupervisorScenarios, RollBackGoesNoFurtherBackThanItsMaximumAge) {
  // The sums leave the quiet level 5 steps before the flag. An anchor older than
  // rollback_max_age_s is replaced by the fix just accepted, so with 0.15 s the roll-back only
  // reaches the fix one step before the flag (0.25 m off) instead of the quiet one (0.05 m).
  SupervisorParams p;
  p.rollback_max_age_s = static_cast<Scalar>(0.15);
  const RampFlag f = runRampToFirstFlag(p);
  EXPECT_GT(f.est_err_m, 0.15);
  EXPECT_LT(f.est_err_m, f.meas_err_m);
}


TEST(DriftSupervisorScenarios, OneOutlierCountsAtMostNSigmaSquaredInTheVariance) {
  // Noise-free straight at 50 km/h; at 4 s one fix is 0.18 m off sideways (inside the gate, under
  // the CUSUM threshold). Its two innovations (out and back, 35 and 39 times the white-noise
  // variance sig2 after the mean removal) would add alpha (35 + 39) / 2 = 1.9 to the variance
  // ratio; each sample counts at most n_sigma^2 = 25 sig2, so it rises by at most 1.25.
  const Scalar v = kmh(50);
  DriftSupervisor sup(kCar);
  State truth(0, 0, 0), est = truth;
  Scalar max_ratio = 0;
  int flags = 0;
  for (int k = 1; k <= 60; ++k) {
    truth(kX) += v * kT;
    State meas = truth;
    if (k == 40) meas(kY) += static_cast<Scalar>(0.18);
    const SupervisorVerdict vd = sup.update(meas, est, Input(v, 0), odoOf(v, 0), kT);
    est = vd.estimate;
    max_ratio = std::fmax(max_ratio, vd.variance_ratio);
    if (vd.drifted) ++flags;
  }
  EXPECT_EQ(flags, 0);
  EXPECT_GT(max_ratio, 1.0);
  EXPECT_LT(max_ratio, 1.3);
}

}  // namespace
}  // namespace lmpc

// ---- the robust supervisor's state machine: every transition ----------------------------------

namespace lmpc {
namespace {

// A straight at 10 m/s along x, T = 0.1 s; the truth after step k is x = k + 1.
struct StateMachineRun {
  RobustSupervisor sup{kCar};
  State est = State(0, 0, 0);
  int k = 0;
  SupervisorVerdict step(Scalar fix_dx, Scalar fix_dy, Scalar odo_speed_mps = 10) {
    const State fix(static_cast<Scalar>(k + 1) + fix_dx, fix_dy, 0);
    const SupervisorVerdict v = sup.update(fix, est, Input(10, 0), odoOf(odo_speed_mps, 0), kT, nullptr);
    est = v.estimate;
    ++k;
    return v;
  }
};

TEST(RobustSupervisorStates, EveryTransition) {
  StateMachineRun r;
  for (int i = 0; i < 20; ++i) EXPECT_FALSE(r.step(0, 0).drifted);  // Trusting -> Trusting
  EXPECT_EQ(r.sup.state(), TrustState::Trusting);

  // Trusting -> DeadReckoning: a 5 m jump fails the per-step gate.
  SupervisorVerdict v = r.step(0, 5, 10.25);
  EXPECT_TRUE(v.has(dr::kPositionRegion));
  EXPECT_EQ(r.sup.state(), TrustState::DeadReckoning);
  // DeadReckoning -> DeadReckoning: the jumped fixes stay implausible; the wheel speed reads
  // 2.5 % high, so the dead-reckoned pose runs 0.025 m per step ahead of the truth.
  for (int i = 0; i < 19; ++i) {
    v = r.step(0, 5, 10.25);
    EXPECT_TRUE(v.drifted);
    EXPECT_EQ(r.sup.state(), TrustState::DeadReckoning) << i;
  }
  const Scalar ahead_m = r.est(kX) - static_cast<Scalar>(r.k);
  EXPECT_GT(ahead_m, 0.45);  // outside the un-widened gate (0.35 m), inside the widened one
  // DeadReckoning -> Reacquiring: the true fix is plausible against the widened gate only.
  v = r.step(0, 0);
  EXPECT_TRUE(v.has(dr::kReacquirePending));
  EXPECT_EQ(v.reacquire_progress, 1);
  EXPECT_EQ(r.sup.state(), TrustState::Reacquiring);
  // Reacquiring -> DeadReckoning: an implausible fix ends the count.
  v = r.step(0, 5);
  EXPECT_FALSE(v.has(dr::kReacquirePending));
  EXPECT_EQ(v.reacquire_progress, 0);
  EXPECT_EQ(r.sup.state(), TrustState::DeadReckoning);
  // DeadReckoning -> Reacquiring -> Reacquiring -> Trusting on reacquire_count = 3 fixes.
  for (int n = 1; n <= 3; ++n) {
    v = r.step(0, 0);
    if (n < 3) {
      EXPECT_TRUE(v.drifted);
      EXPECT_EQ(v.reacquire_progress, n);
      EXPECT_EQ(r.sup.state(), TrustState::Reacquiring);
    }
  }
  EXPECT_FALSE(v.drifted);
  EXPECT_EQ(r.sup.state(), TrustState::Trusting);
  EXPECT_NEAR(r.est(kX), static_cast<Scalar>(r.k), 1e-6);  // the fix is the estimate again
  EXPECT_FALSE(v.safe_stop_requested);

  // DeadReckoning -> Trusting at once: with exact odometry the dead-reckoned pose stays on the
  // truth, so the first true fix after a jump lies inside the un-widened gate.
  for (int i = 0; i < 5; ++i) EXPECT_TRUE(r.step(0, 5).drifted);
  v = r.step(0, 0);
  EXPECT_FALSE(v.drifted);
  EXPECT_EQ(v.reacquire_progress, 0);
  EXPECT_EQ(r.sup.state(), TrustState::Trusting);

  // The budget latch beside the states: 30 dead-reckoned steps (3 s), kept in Trusting after
  // fixes come back and across a restart from a non-finite estimate, cleared by reset().
  for (int i = 0; i < 30; ++i) v = r.step(0, 5);
  EXPECT_TRUE(v.has(dr::kDeadReckonBudget));
  EXPECT_TRUE(v.safe_stop_requested);
  v = r.step(0, 0);
  EXPECT_FALSE(v.drifted);
  EXPECT_EQ(r.sup.state(), TrustState::Trusting);
  EXPECT_TRUE(v.safe_stop_requested);
  const Scalar nan = std::numeric_limits<Scalar>::quiet_NaN();
  v = r.sup.update(State(100, 0, 0), State(nan, 0, 0), Input(10, 0), odoOf(10, 0), kT, nullptr);
  EXPECT_FALSE(v.drifted);
  EXPECT_TRUE(v.safe_stop_requested);
  EXPECT_EQ(r.sup.state(), TrustState::Trusting);
  r.sup.reset();
  EXPECT_FALSE(r.sup.update(State(1, 0, 0), State(0, 0, 0), Input(10, 0), odoOf(10, 0), kT, nullptr).safe_stop_requested);
}

// A restart after a safe stop, at a standstill (docs/supervisor.md "Restart"): restart() clears
// the latch and the budgets and keeps the states; the fixes after it are judged against the pose
// carried through the stop. reset() instead takes the next fix as it is.
TEST(RobustSupervisorStates, RestartJudgesTheFixesAgainstTheCarriedPose) {
  const Input rest(0, 0);
  const Odometry still = odoOf(0, 0);
  const State truth(5, 2, Scalar(0.3));
  RobustSupervisor sup{kCar};
  State est = truth;
  SupervisorVerdict v;
  for (int i = 0; i < 20; ++i) v = sup.update(truth, est, rest, still, kT, nullptr), est = v.estimate;
  EXPECT_EQ(sup.state(), TrustState::Trusting);
  // A fix 4 m off that does not end: rejected, dead reckoning at rest, the budget latches (3 s).
  const State drifted = truth + State(0, 4, 0);
  for (int i = 0; i < 30; ++i) v = sup.update(drifted, est, rest, still, kT, nullptr), est = v.estimate;
  EXPECT_TRUE(v.safe_stop_requested);
  EXPECT_EQ(sup.state(), TrustState::DeadReckoning);
  EXPECT_FALSE(v.has(dr::kRestartUnconfirmed));
  EXPECT_FALSE(sup.restartUnconfirmed());

  RobustSupervisor fresh = sup;  // the same history, reset instead
  sup.restart();
  EXPECT_TRUE(sup.restartUnconfirmed());
  EXPECT_EQ(sup.state(), TrustState::DeadReckoning);  // the state is kept
  // The drifted fixes stay rejected, the reason says why, the estimate stays where the car is,
  // and a new budget runs from the restart.
  for (int i = 0; i < 29; ++i) {
    v = sup.update(drifted, est, rest, still, kT, nullptr);
    est = v.estimate;
    EXPECT_TRUE(v.drifted) << i;
    EXPECT_TRUE(v.has(dr::kRestartUnconfirmed)) << i;
    EXPECT_FALSE(v.safe_stop_requested) << i;
    EXPECT_NEAR(v.dead_reckon_time_s, (i + 1) * kT, 1e-4) << i;
  }
  EXPECT_LT((est.head<2>() - truth.head<2>()).norm(), 0.05);
  // The drift ends: the true fix agrees with the carried pose and is accepted at once.
  v = sup.update(truth, est, rest, still, kT, nullptr);
  EXPECT_FALSE(v.drifted);
  EXPECT_FALSE(v.has(dr::kRestartUnconfirmed));
  EXPECT_FALSE(sup.restartUnconfirmed());
  EXPECT_EQ(sup.state(), TrustState::Trusting);
  EXPECT_FALSE(v.safe_stop_requested);

  // The same stop ended with reset(): no reason, no latch, the budget from zero (Lmpc::reset then
  // starts the estimate from the fix: tests/control/test_lmpc_restart.cpp).
  fresh.reset();
  EXPECT_FALSE(fresh.restartUnconfirmed());
  EXPECT_EQ(fresh.state(), TrustState::Trusting);
}

// The restart's budget is a full one: a drift that outlasts it latches again after 3 s; the
// paper's supervisor has no restart rule (DriftSupervisor::restart is its reset(): no reason bit).
TEST(RobustSupervisorStates, RestartGivesOneNewBudgetAndThePaperModeStartsAfresh) {
  const Input rest(0, 0);
  const Odometry still = odoOf(0, 0);
  const State truth(0, 0, 0), drifted(0, 4, 0);
  DriftSupervisor sup(kCar);
  State est = truth;
  SupervisorVerdict v;
  for (int i = 0; i < 10; ++i) v = sup.update(truth, est, rest, still, kT), est = v.estimate;
  for (int i = 0; i < 30; ++i) v = sup.update(drifted, est, rest, still, kT), est = v.estimate;
  ASSERT_TRUE(v.safe_stop_requested);
  sup.restart();
  int latched_at = -1;
  for (int i = 0; i < 40 && latched_at < 0; ++i) {
    v = sup.update(drifted, est, rest, still, kT);
    est = v.estimate;
    if (v.safe_stop_requested) latched_at = i;
  }
  EXPECT_EQ(latched_at, 29);
  EXPECT_TRUE(v.has(dr::kDeadReckonBudget));
  EXPECT_TRUE(v.has(dr::kRestartUnconfirmed));

  DriftSupervisor paper(kCar, paperParams());
  State ep = truth;
  for (int i = 0; i < 10; ++i) ep = paper.update(truth, ep, rest, still, kT).estimate;
  paper.restart();
  const SupervisorVerdict vp = paper.update(drifted, ep, rest, still, kT);
  EXPECT_FALSE(vp.has(dr::kRestartUnconfirmed));
  EXPECT_FALSE(vp.safe_stop_requested);
}

TEST(RobustSupervisorStates, FacadeSelectsTheSupervisorByMode) {
  // The same jump: the paper's supervisor has no budget and no re-acquisition count, the
  // robust one counts to reacquire_count.
  DriftSupervisor paper(kCar, paperParams()), robust(kCar);
  State ep(0, 0, 0), er(0, 0, 0);
  for (int k = 0; k < 40; ++k) {
    const State fix(static_cast<Scalar>(k + 1), 10, 0);
    const SupervisorVerdict vp = paper.update(fix, ep, Input(10, 0), odoOf(10, 0), kT);
    const SupervisorVerdict vr = robust.update(fix, er, Input(10, 0), odoOf(10, 0), kT);
    ep = vp.estimate;
    er = vr.estimate;
    EXPECT_FALSE(vp.safe_stop_requested);
    if (k >= 29) {
      EXPECT_TRUE(vr.safe_stop_requested);
    }
  }
  EXPECT_TRUE(paper.deadReckoning());
  EXPECT_TRUE(robust.deadReckoning());
  EXPECT_EQ(robust.state(), TrustState::DeadReckoning);
}

}  // namespace
}  // namespace lmpc

namespace lmpc {
namespace {

// A circle of R = 50 m at 10 m/s, exact odometry; the fixes' heading is 15 deg off from 2 s to
// 5 s (or for good, from 2 s), their positions stay true.
struct HeadingDriftRun {
  int first_measured_after = -1;  // steps after the offset ends until the heading is measured again
  bool safe_stop = false, any_dead_reckoning = false, position_kept = true;
  int latch_step = -1;
  Scalar max_heading_err_rad = 0;
};

HeadingDriftRun runHeadingDrift(int drift_end_step, int steps) {
  RobustSupervisor sup(kCar);
  const Scalar v = 10, r = v / 50;
  const Odometry odo = odoOf(v, r);
  const Input u(v, std::atan(static_cast<Scalar>(2.6) / 50));
  State truth(0, 0, 0), est = truth;
  HeadingDriftRun out;
  const Scalar off = degToRad(static_cast<Scalar>(15));
  for (int k = 0; k < steps; ++k) {
    truth = sup.estimator().predictOdometry(truth, odo, kT);
    State fix = truth;
    const bool drifted = k >= 20 && k < drift_end_step;
    if (drifted) fix(kPhi) = wrapAngle(truth(kPhi) + off);
    const SupervisorVerdict vd = sup.update(fix, est, u, odo, kT, nullptr);
    est = vd.estimate;
    out.any_dead_reckoning = out.any_dead_reckoning || sup.state() != TrustState::Trusting;
    out.position_kept = out.position_kept && std::hypot(est(kX) - truth(kX), est(kY) - truth(kY)) < 1e-9;
    out.max_heading_err_rad = std::max(out.max_heading_err_rad, std::fabs(wrapAngle(est(kPhi) - truth(kPhi))));
    if (drifted) {
      EXPECT_TRUE(vd.heading_predicted) << k;
    }
    if (vd.safe_stop_requested && out.latch_step < 0) out.latch_step = k;
    out.safe_stop = out.safe_stop || vd.safe_stop_requested;
    if (k >= drift_end_step && out.first_measured_after < 0 && sup.headingState() == HeadingState::Measured)
      out.first_measured_after = k - drift_end_step;
  }
  return out;
}

TEST(RobustSupervisorChannels, HeadingOnlyDriftKeepsThePositionsAndSpendsNoDeadReckoning) {
  const HeadingDriftRun o = runHeadingDrift(50, 80);  // 15 deg for 3 s
  EXPECT_FALSE(o.safe_stop);
  EXPECT_FALSE(o.any_dead_reckoning);
  EXPECT_TRUE(o.position_kept);                   // every estimate position is the fix's
  EXPECT_LT(o.max_heading_err_rad, degToRad(static_cast<Scalar>(0.5)));  // the yaw rate carried it
  EXPECT_EQ(o.first_measured_after, 0);           // the true heading is taken at once
}

TEST(RobustSupervisorChannels, APredictedHeadingHasItsOwnBudget) {
  const HeadingDriftRun o = runHeadingDrift(1000, 200);  // never ends
  EXPECT_TRUE(o.safe_stop);
  EXPECT_EQ(o.latch_step, 20 + 99);  // heading_budget_time_s = 10 s = 100 steps
  EXPECT_FALSE(o.any_dead_reckoning);
}

}  // namespace
}  // namespace lmpc

namespace lmpc {
namespace {

// A straight at 15 m/s, GNSS noise 2 cm / 0.1 deg, exact yaw rate; the wheel speed reads
// odo_scale times the ground speed. From drift_start_s a ramp of ramp_mps along (dir 0) or
// across (dir 1) the motion.
struct RampOnStraight {
  Scalar scale_after_s = -1;      // identified scale at drift_start_s
  Scalar offset_at_flag_m = -1;   // ramp offset at the first flag after drift_start_s
  int flags_before = 0;           // flags before the ramp: false alarms
};

RampOnStraight runRampOnStraight(Scalar odo_scale, Scalar drift_start_s, Scalar ramp_mps, int dir,
                                 std::uint32_t seed) {
  RobustSupervisor sup(kCar);
  std::mt19937 rng(seed);
  std::normal_distribution<double> n01(0, 1);
  const Scalar v = 15;
  State est(0, 0, 0);
  RampOnStraight out;
  const int steps = static_cast<int>((drift_start_s + 20) / kT);
  for (int k = 1; k <= steps; ++k) {
    const Scalar t = k * kT;
    const Scalar off = t > drift_start_s ? ramp_mps * (t - drift_start_s) : Scalar(0);
    State fix(v * t + (dir == 0 ? off : 0), dir == 1 ? off : 0, 0);
    fix(kX) += static_cast<Scalar>(0.02 * n01(rng));
    fix(kY) += static_cast<Scalar>(0.02 * n01(rng));
    fix(kPhi) += static_cast<Scalar>(degToRad(0.1) * n01(rng));
    const SupervisorVerdict vd = sup.update(fix, est, Input(v, 0), odoOf(v * odo_scale, 0), kT, nullptr);
    est = vd.estimate;
    if (t <= drift_start_s && vd.drifted) ++out.flags_before;
    if (std::fabs(t - drift_start_s) < kT / 2) out.scale_after_s = sup.speedScale();
    if (t > drift_start_s && vd.drifted && out.offset_at_flag_m < 0) out.offset_at_flag_m = off;
  }
  return out;
}

TEST(RobustSupervisorSlowDrift, WheelSpeedScaleIsIdentifiedAndAlongTrackRampsAreCaught) {
  // A 2 % tyre-radius error: identified to 0.3 % within 30 s, no false alarm meanwhile, and a
  // 0.2 m/s ramp along the track (1.3 % of the speed) flagged before 1.0 m: the slack is
  // cusum_along_slack_mps + 3 sigma of the identified scale times the speed, where a fixed 1 %
  // allowance (0.1 + 0.15 m/s at 15 m/s) would never see it.
  for (std::uint32_t seed = 1; seed <= 5; ++seed) {
    const RampOnStraight o = runRampOnStraight(static_cast<Scalar>(1 / 1.02), 30, static_cast<Scalar>(0.2), 0, seed);
    EXPECT_EQ(o.flags_before, 0) << seed;
    EXPECT_NEAR(o.scale_after_s, 1.02, 0.003) << seed;
    std::printf("seed %u: scale %.5f, flagged at %.3f m\n", seed, static_cast<double>(o.scale_after_s), static_cast<double>(o.offset_at_flag_m));
    EXPECT_GT(o.offset_at_flag_m, 0) << seed;
    EXPECT_LT(o.offset_at_flag_m, 1.0) << seed;
  }
}

// Across the track the floor is 0.1 m/s (cusum_slack_mps: the plant's steering oscillation at
// 60 km/h), so a lateral ramp is caught from a little above it: 0.15 m/s before 1 m.
TEST(RobustSupervisorSlowDrift, LateralRampAboveTheFloorIsCaughtOnAStraight) {
  for (std::uint32_t seed = 1; seed <= 5; ++seed) {
    const RampOnStraight o = runRampOnStraight(1, 10, static_cast<Scalar>(0.15), 1, seed);
    EXPECT_EQ(o.flags_before, 0) << seed;
    EXPECT_GT(o.offset_at_flag_m, 0) << seed;
    EXPECT_LT(o.offset_at_flag_m, 1.0) << seed;
  }
}

}  // namespace
}  // namespace lmpc
