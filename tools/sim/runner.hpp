// In-process closed loop: plant -> sensors -> drift -> controller -> plant, in lockstep.
#pragma once

#include <cmath>
#include <cstdint>
#include <map>
#include <memory>
#include <optional>
#include <ostream>
#include <string>
#include <vector>

#include "control/mpc_config.hpp"
#include "control/route_conditioning.hpp"

namespace lmpc::sim {

class FaultRun;  // sim/faults.hpp

enum class ControllerKind { Mpc, Lmpc, LmpcPaper };
enum class PlantKind { Kinematic, Dynamic };
// The vehicle point GNSS measures and the metrics are taken at: the CG (the paper's point Q,
// SCENARIOS' C-class car: 1.585 m ahead of the rear axle) or the rear-axle centre.
enum class RefPoint { Cg, RearAxle };

const char* toString(ControllerKind k);
const char* toString(PlantKind k);
const char* toString(RefPoint p);

struct RunSpec {
  std::string path = "dlc";
  double speed_kmh = 30;
  ControllerKind controller = ControllerKind::Mpc;
  PlantKind plant = PlantKind::Dynamic;
  RefPoint ref_point = RefPoint::Cg;
  double duration_s = 10;
  std::string drift = "none";
  std::string odo_lie = "none";  // odometry that lies in range (sim/sensors.hpp parseOdometryLie)
  bool noise = false;
  std::uint64_t seed = 1;
  double window_t0_s = 5, window_t1_s = 6;
  int period_ms = 100;  // 100 or 20: the compiled controller variants
  Linearization linearization = Linearization::AlongHorizon;
  std::vector<std::pair<std::string, double>> tune;
  std::optional<bool> adapt;  // online model correction; default: on for lmpc only
  // The route (docs/routes.md): lap detection, speed profile and its limits; speed_kmh is the
  // cruise speed. Every controller gets the same conditioned route and speed increment bounds.
  ClosedMode closed = ClosedMode::Auto;
  SpeedProfile speed_profile = SpeedProfile::Constant;
  double lat_accel_max_mps2 = 4, accel_max_mps2 = 0.5, decel_max_mps2 = 0.5;
  double laps = 0;  // > 0: the run ends when the car has driven this many laps (road progress)
  // The car's speed at the start (km/h; < 0: the route's speed there) and the plant's speed-loop
  // time constant (s; < 0: VehicleParams' default).
  double start_speed_kmh = -1;
  double plant_speed_lag_s = -1;
  // Suites: the group a run belongs to (checks compare within it), the noise seeds per case
  // (0: the suite's default) and where generated route files go (empty: a new temp directory).
  std::string group;
  int seeds = 0;
  // The road the metrics measure against (empty: the route file's own polyline). A sparse file's
  // chords cut inside its curves (5 m at R 12 m: 0.26 m); the true road given densely is the
  // ground truth then.
  std::string road_path;
  std::string route_dir;
  // The firmware loop (sim/bus_link.hpp): bus = a SocketCAN interface for lmpc-ecu as a process,
  // or "loopback" / empty for ControlLoop in this process (the default); candump = can-utils log
  // appended per run.
  std::string bus, candump;
  // --direct: the controller alone (Lmpc, or LtvMpc for mpc), without the loop's codec, input
  // stage and safety layer; quantize_can (--quantize can) adds the codec's rounding to it.
  bool direct = false;
  bool quantize_can = false;
  // The car's steering misalignment (PlantOptions::steer_offset_rad): wheels' angle = sensor's + this.
  double steer_offset_rad = 0;
  // --suite faults (sim/faults.hpp): the case's name, and its injector and record on the
  // loopback bus's send path (shared with the suite, which reads the record after the run).
  std::string fault_case;
  std::shared_ptr<FaultRun> fault;
};

// One control instant, everything the CSV and the metrics need.
struct StepLog {
  double t_s = 0;
  double x_true_m = 0, y_true_m = 0, yaw_true_rad = 0, speed_true_mps = 0, steer_true_rad = 0;
  double x_meas_m = 0, y_meas_m = 0, heading_meas_rad = 0;
  double x_est_m = 0, y_est_m = 0, phi_est_rad = 0;
  double x_ref_m = 0, y_ref_m = 0;
  double v_ref_mps = 0;        // the controller's reference speed of this step
  double road_err_m = 0;       // distance from the file's polyline (e_lat_m signed)
  double progress_m = 0;       // along the road, measured by the harness
  bool route_end = false;      // the controller reported the end of an open route
  double cmd_speed_mps = 0, cmd_steer_rad = 0;
  double e_lat_m = 0, e_heading_rad = 0;
  bool drift_active = false;  // the injector offset the measurement this step
  double drift_offset_m = 0, drift_heading_offset_rad = 0;
  bool drift_flag = false;    // the controller's supervisor flagged this step
  unsigned odo_faults = 0;    // odometry_fault bits the controller reports (latched)
  bool odo_lie_visible = false;  // an injected odometry lie differs from the truth visibly
  unsigned reason = 0;
  double dead_reckoning_s = 0;
  bool safe_stop = false;
  std::string qp_status;
  int qp_iterations = 0;
  bool qp_fallback = false;
  double step_time_us = 0;
  double steer_offset_est_rad = NAN;  // the controller's identified steering offset (NaN: none reported)
};

struct RunMetrics {
  double mean_abs_lat_window_m = 0;
  double max_abs_lat_m = 0;
  double max_abs_heading_err_deg = 0;
  double final_abs_lat_m = 0;
  int steps = 0;
  int qp_iterations_max = 0;
  std::map<std::string, int> qp_status;
  int command_limit_violations = 0;
  int false_alarms = 0;
  int misses = 0;
  std::optional<int> detection_latency_steps;
  double dead_reckoning_max_s = 0;
  bool safe_stop_requested = false;
  std::optional<double> max_abs_lat_after_drift_m;
  // Against the road, from 1 s after the last drift window ends to the end of the run.
  std::optional<double> max_abs_road_err_after_drift_1s_m;
  double step_time_max_us = 0;
  // Odometry plausibility: steps with an odometry fault reported, the bits reported, the lie's
  // start (T0 of the first item), the first step it was visible and the first report.
  int odo_fault_steps = 0;
  unsigned odo_faults = 0;
  std::optional<double> odo_lie_t0_s, odo_lie_visible_s, odo_fault_first_s;
  // Against the road (sim/road_metric.hpp), never the controller's projection.
  double max_abs_road_err_m = 0;
  // The same while the car is more than 1 m before an open route's end (the tracking on the way;
  // end_gap_m is how it stopped). A closed route: max_abs_road_err_m.
  double max_abs_road_err_before_end_m = 0;
  double progress_m = 0;
  int laps = 0;
  bool closed_route = false;
  double route_length_m = 0;
  bool route_completed = false;     // open route: at rest within 1 m of its last point at the end
  double end_gap_m = 0;             // open route: distance from the last point at the end of the run
  bool route_end_reported = false;  // the controller reported the route's end
  bool left_road = false;           // more than kRoadLeftLimit_m from the road at some step: a failure
  double final_speed_mps = 0;
  // The identified steering offset at the end, and the time from which it stays within
  // kSteerOffsetTolerance_rad of the plant's to the end of the run (none: never, or not reported).
  std::optional<double> steer_offset_est_final_rad;
  std::optional<double> steer_offset_identified_s;
};

// The identified steering offset counts as found within this of the plant's.
constexpr double kSteerOffsetTolerance_rad = 0.002;

// A run that leaves the road by more than this has failed, whatever else it shows.
constexpr double kRoadLeftLimit_m = 1.0;

struct RunResult {
  RunSpec spec;
  RunMetrics metrics;
  std::vector<StepLog> log;
};

// Receives the QP of every step (--dump-qp), one JSON object per line.
using QpDumpStream = std::ostream;

// Distance of spec.ref_point ahead of the rear axle (m), for the plant's vehicle. Also every
// controller's MpcConfig::reference_point_m: the antenna's place is installation data, so the
// paper's methods too run their model at the rear axle.
double referencePoint_m(const RunSpec& spec);

struct TruePose;  // sim/plant.hpp
struct Polyline;  // sim/paths.hpp

// The scenario's initial condition: on an analytic path at x = 0 (from the formula), on a route
// file at its first point (the route as conditioned for the run: its own copy), aligned with it,
// at the reference speed there (capped by the profile), with the steering of its curvature.
// False with a message if the route is refused.
bool scenarioStart(const RunSpec& spec, const MpcConfig& cfg, const Polyline& ctrl_poly, TruePose& out,
                   std::string& error);

// Runs one scenario. Returns false with a message for a bad spec (unknown path, bad drift).
bool runScenario(const RunSpec& spec, RunResult& out, std::string& error, QpDumpStream* dump = nullptr);

}  // namespace lmpc::sim
