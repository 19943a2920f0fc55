// Parameters, reason bits and verdict of the localization drift supervisor (paper Section 3.1).
// Every default is explained in docs/supervisor.md.
#pragma once

#include <cstdint>

#include "control/bicycle.hpp"
#include "control/scalar.hpp"

namespace lmpc {

enum class SupervisorMode : std::uint8_t {
  Paper,   // eqs. 10-21 exactly, including their known false alarms and lock-out
  Robust,  // noise floors, odometry, widening gate, re-acquisition, CUSUM, budget
};

// Model the supervisor uses for the commanded-input prediction (eq. 21 replacement).
enum class PredictionModel : std::uint8_t {
  Nonlinear,   // RK4 of eq. 3
  Linearized,  // RK4 of eq. 22 about the LinearizationPoint passed to update()
};

// Reason bits of a verdict; several can be set at once.
namespace drift_reason {
constexpr std::uint16_t kNone = 0;
constexpr std::uint16_t kPoseBehind = 1u << 0;        // eqs. 10-11
constexpr std::uint16_t kHeadingRate = 1u << 1;       // eqs. 12-13
constexpr std::uint16_t kPositionRegion = 1u << 2;    // eqs. 14-20
constexpr std::uint16_t kInnovationCusum = 1u << 3;   // slow drift under the per-step gate
constexpr std::uint16_t kNonFinite = 1u << 4;         // NaN/Inf in the measurement
constexpr std::uint16_t kReacquirePending = 1u << 5;  // plausible again, not yet consistent
constexpr std::uint16_t kDeadReckonBudget = 1u << 6;  // dead-reckoned too long or too far
constexpr std::uint16_t kInnovationVariance = 1u << 7;  // step innovation too noisy (random walk)
// After a restart from the pose carried through a safe stop (RobustSupervisor::restart): no fix
// accepted against it yet. Not on CAN (ControllerStatus.DriftReasons carries bits 0..7).
constexpr std::uint16_t kRestartUnconfirmed = 1u << 8;
}  // namespace drift_reason

struct SupervisorParams {
  SupervisorMode mode = SupervisorMode::Robust;
  PredictionModel prediction = PredictionModel::Nonlinear;

  // Paper (both modes).
  Scalar eps_xy_m = static_cast<Scalar>(0.35);  // eq. 20 region; paper/SCENARIOS value
  Scalar gamma = static_cast<Scalar>(0.5);      // eq. 12 sensitivity in [0, 1]; paper gives none

  // Sensor noise, 1 sigma (SCENARIOS.md "noisy" run).
  Scalar gnss_pos_sigma_m = static_cast<Scalar>(0.02);
  Scalar gnss_heading_sigma_rad = degToRad(static_cast<Scalar>(0.1));
  Scalar odo_speed_sigma_mps = static_cast<Scalar>(0.05);
  Scalar odo_yaw_rate_sigma_rps = degToRad(static_cast<Scalar>(0.2));
  Scalar n_sigma = 5;  // width of the white-noise part of every per-step gate

  // Heading check floor (Robust): yaw-rate / sideslip-rate change not seen by the model.
  Scalar heading_rate_allow_rps = degToRad(static_cast<Scalar>(3));
  Scalar heading_rate_allow_no_odo_rps = degToRad(static_cast<Scalar>(10));

  // Model error while dead reckoning (Robust): widens the gate, so true fixes are re-acquired.
  Scalar speed_err_mps = static_cast<Scalar>(0.1);        // wheel-speed bias allowance
  Scalar speed_err_no_odo_mps = static_cast<Scalar>(1.0); // commanded vs actual (speed lag)
  Scalar speed_err_frac = static_cast<Scalar>(0.01);      // wheel radius / scale error
  Scalar yaw_rate_err_rps = degToRad(static_cast<Scalar>(0.5));         // gyro bias allowance
  Scalar yaw_rate_err_no_odo_rps = degToRad(static_cast<Scalar>(5));    // commanded yaw rate
  Scalar slip_base_rad = degToRad(static_cast<Scalar>(0.5));            // rear slip at a_y = 0
  // Age an odometry sample may have while looking fresh (a frame landing one period late): the
  // heading uncertainty grows by age |r_dot| T per period on top of the gyro bias.
  Scalar odo_sample_age_s = static_cast<Scalar>(0.1);
  Scalar slip_per_lat_accel_rad_per_mps2 = static_cast<Scalar>(0.0062); // m lf / (L C_r)

  // Rear-axle sideslip model of the odometry prediction (Robust, needs odometry):
  // course - yaw = -k_lat v r + k_yaw_accel r_dot (linear bicycle: k_lat = m lf / (L C_r),
  // k_yaw_accel = I_z / (L C_r)), both gains estimated online by recursive least squares from
  // the chord direction of accepted, step-consistent fixes.
  bool slip_model = true;
  Scalar slip_yaw_accel_gain_s = static_cast<Scalar>(0.0074);         // default I_z / (L C_r)
  Scalar slip_lat_gain_max_rad_per_mps2 = static_cast<Scalar>(0.03);  // bound: 5x the default
  Scalar slip_yaw_accel_gain_max_s = static_cast<Scalar>(0.04);       // bound: 5x the default
  Scalar slip_gain_sigma_rad_per_mps2 = static_cast<Scalar>(0.004);   // prior spread of k_lat
  Scalar slip_yaw_accel_sigma_s = static_cast<Scalar>(0.008);         // prior spread of k_yaw_accel
  Scalar slip_adapt_time_s = 3;           // RLS forgetting time: tracks tire saturation
  Scalar slip_min_chord_m = static_cast<Scalar>(0.3);  // shorter chords: direction is noise
  Scalar slip_max_rad = static_cast<Scalar>(0.35);     // bound on the modelled slip (20 deg)
  Scalar slip_adapt_max_cusum_ratio = static_cast<Scalar>(0.25);  // learn only while CUSUMs are quiet
  // Bound on the slip model's residual (Robust, with odometry): grows with |v r| and |r_dot|.
  // 0.004: at 0.002 the lateral CUSUM false-alarmed at 3-4 m/s^2 turn-ins on the generated
  // circuits (tires past their linear range, 9 of 15 two-lap runs; docs/routes.md); the paper,
  // noise and drift suites keep every bar at 0.004.
  Scalar slip_err_per_lat_accel_rad_per_mps2 = static_cast<Scalar>(0.004);
  Scalar slip_err_per_yaw_accel_s = static_cast<Scalar>(0.004);
  // Past the tyres' linear range the slip is not modelled: its allowance grows by
  // slip_sat_per_lat_accel_rad_per_mps2 per m/s^2 of |v r| above slip_linear_lat_accel_mps2
  // (docs/supervisor.md: at 8 m/s^2 in the R 11 m hairpin the rear slip left the two-gain model by
  // 0.07 rad). The slow-drift tests cannot see a ramp there; they see it on the way out.
  Scalar slip_linear_lat_accel_mps2 = 4;
  Scalar slip_sat_per_lat_accel_rad_per_mps2 = static_cast<Scalar>(0.02);

  // Online wheel-speed scale (Robust, needs odometry): recursive least squares on the chords of
  // accepted, quiet fixes, prior spread speed_err_frac, bounded to 1 +- speed_scale_max.
  Scalar speed_scale_adapt_time_s = 120;
  Scalar speed_scale_max = static_cast<Scalar>(0.1);
  // The slow-drift tests allow this many standard deviations of an identified parameter.
  Scalar cusum_identified_sigmas = 3;

  // Slow-drift CUSUM on the step-to-step innovation (Robust, needs odometry).
  // Floors across and along the track: 0.1 m/s each. At 0.02 m/s the steering oscillation of
  // the dynamic plant at 60 km/h on straights (+-0.05 rad at 10 Hz) false-alarmed on the generated
  // circuits (thousands of flags and safe stops in 60 two-lap runs), across and, alone, along the
  // track. Along it the speed-proportional part is 3 sigma of the identified scale (was 1 %).
  Scalar cusum_slack_mps = static_cast<Scalar>(0.1);
  Scalar cusum_along_slack_mps = static_cast<Scalar>(0.1);
  Scalar cusum_threshold_m = static_cast<Scalar>(0.2);
  Scalar cusum_yaw_slack_rps = degToRad(static_cast<Scalar>(1));
  Scalar cusum_yaw_threshold_rad = degToRad(static_cast<Scalar>(2));

  // Innovation variance test (Robust, needs odometry): exponentially weighted variance of the
  // step-to-step position innovation over its white-noise value.
  Scalar variance_window_s = 2;
  Scalar variance_ratio_threshold = 3;

  // Roll-back on a CUSUM alarm (Robust): dead reckoning starts from the anchor, the last fix
  // accepted while the CUSUM sums were quiet, carried on by odometry, if it is not too old.
  // 0 turns it off. (It was off for a while: the 1-hour run lost the path with it on; the cause
  // was a restart that took the other pass of a route crossing itself, fixed in LtvMpc::reset,
  // docs/supervisor.md.)
  Scalar rollback_quiet_cusum_ratio = static_cast<Scalar>(0.25);
  Scalar rollback_max_age_s = 2;

  int reacquire_count = 3;  // consecutive plausible, step-consistent fixes to end dead reckoning
  // Restart after a safe stop (Robust, Lmpc::restart): the pose carried through the stop is kept
  // only while its dead-reckoned error bound is at most this; a pose less certain than the
  // drifts a fix can carry (the 1-hour run's steps are 2-10 m) is no better than the fix.
  // Measured: 1.75 m where a restart met a fix 3.8 m off (seed 2 at 611 s), 20.7 m where the
  // pose had been dead-reckoned 11 s through a stop from 60 km/h (circuit-a at 2741 s).
  Scalar restart_carry_max_bound_m = 5;

  // Dead-reckoning budget (Robust): beyond it safe_stop_requested latches.
  Scalar dr_budget_time_s = 3;
  Scalar dr_budget_distance_m = 40;
  // Heading channel budget (Robust): the position fixes are accepted while the heading is the
  // prediction's; beyond this time safe_stop_requested latches. The heading bound grows by
  // yaw_rate_err_rps per second (0.5 deg/s: 5 deg after 10 s).
  Scalar heading_budget_time_s = 10;
  // Lmpc moves a fix from the antenna to the rear axle along the predicted heading when its own
  // heading disagrees by more than this (2 deg over a 1.3 m lever arm: 4.5 cm).
  Scalar lever_arm_heading_tol_rad = degToRad(static_cast<Scalar>(2));
};

// What the measurement given to update() is. A GNSS slower than the control rate has steps with
// no fix due: the robust supervisor then predicts without counting drift (docs/supervisor.md,
// "Steps between fixes"); the paper's supervisor treats them as a missing fix.
enum class FixInput : std::uint8_t {
  Measured,  // this step's fix; non-finite: lost, rejected or timed out (drift, dead reckoning)
  NoNewFix,  // no fix is due this step and the last is younger than its timeout (meas ignored)
};

struct SupervisorVerdict {
  bool drifted = false;               // true: estimate is the prediction, not the measurement
  bool no_new_fix = false;            // a step between fixes: estimate predicted, not drift
  std::uint16_t reasons = drift_reason::kNone;
  State estimate = State::Zero();     // pose to give the MPC (eq. 21)
  Scalar dead_reckon_time_s = 0;      // since the last accepted measurement
  Scalar dead_reckon_distance_m = 0;  // path length since the last accepted measurement
  bool safe_stop_requested = false;   // latched until DriftSupervisor::reset()
  // Diagnostics of this step's checks against the prediction.
  Scalar position_innovation_m = 0;
  Scalar position_gate_m = 0;
  Scalar heading_innovation_rad = 0;
  Scalar heading_gate_rad = 0;
  int reacquire_progress = 0;  // consistent fixes collected while dead reckoning
  bool rolled_back = false;    // dead reckoning started from the anchor track, not the last estimate
  Scalar cusum_ratio = 0;      // largest CUSUM sum over its threshold (alarm above 1)
  Scalar variance_ratio = 0;   // innovation variance over its white-noise value
  bool heading_predicted = false;        // the position is the fix's, the heading the prediction's
  Scalar heading_predicted_time_s = 0;   // since the heading was last measured

  bool has(std::uint16_t reason) const { return (reasons & reason) != 0; }
};

}  // namespace lmpc
