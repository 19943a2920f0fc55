#include "sim/runner.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>

#include "control/ltv_mpc.hpp"
#include "control/reference_path.hpp"
#include "protocol/frames.hpp"
#include "sim/controllers.hpp"
#include "sim/drift.hpp"
#include "sim/limit_tolerance.hpp"
#include "sim/paths.hpp"
#include "sim/plant.hpp"
#include "sim/road_metric.hpp"
#include "sim/sensors.hpp"

namespace lmpc::sim {

const char* toString(ControllerKind k) {
  switch (k) {
    case ControllerKind::Mpc: return "mpc";
    case ControllerKind::Lmpc: return "lmpc";
    case ControllerKind::LmpcPaper: return "lmpc-paper";
  }
  return "?";
}

const char* toString(PlantKind k) { return k == PlantKind::Kinematic ? "kinematic" : "dynamic"; }
const char* toString(RefPoint p) { return p == RefPoint::Cg ? "cg" : "rear-axle"; }

double referencePoint_m(const RunSpec& spec) { return spec.ref_point == RefPoint::Cg ? VehicleParams{}.lr_m : 0.0; }

namespace {

constexpr double kControllerPathSpacing_m = 0.5;
constexpr double kMetricPathSpacing_m = 0.05;  // the metric path: chord error < 0.1 mm
// An open route is done when the car has rested this long; laps end at their count.
constexpr double kRestAtEnd_s = 3;
constexpr double kAtRest_mps = 0.05;

bool analytic(const std::string& path) { return path == "dlc" || path == "sine"; }

// The scenario's start on an analytic path: x = 0 on the curve, along it, with the steering of
// its curvature (SCENARIOS.md), from the formula itself.
struct StartPose { double x_m, y_m, heading_rad, curvature_1pm; };
StartPose analyticStart(const std::string& path) {
  auto f = [&](double x) { return path == "dlc" ? dlcY(x) : sineY(x); };
  const double h = 1e-3;
  const double d1 = (f(h) - f(-h)) / (2 * h), d2 = (f(h) - 2 * f(0) + f(-h)) / (h * h);
  return {0, f(0), std::atan(d1), d2 / std::pow(1 + d1 * d1, 1.5)};
}

// The resolution of the command frames' values (docs/can.md): a command read from a frame lies
// within half a step of the one the loop limited; a difference of two within one step.
struct CommandStep { double steer_rad, speed_mps; };
CommandStep commandStepOf(const RunSpec& spec) {
  if (spec.direct && !spec.quantize_can) return {0, 0};
  const protocol::SignalSpec& steer = protocol::kSteeringCommandSignals[std::size(protocol::kSteeringCommandSignals) - 1];
  const protocol::SignalSpec& speed = protocol::kSpeedCommandSignals[std::size(protocol::kSpeedCommandSignals) - 1];
  return {steer.factor, speed.factor};
}

// Counts, per step, every way the command can leave the actuator envelope (eq. 36).
int limitViolations(const MpcConfig& c, double period_s, const CommandStep& q, const Input& u, const Input& u_prev) {
  int n = 0;
  if (!std::isfinite(u(kV)) || !std::isfinite(u(kDelta))) return 1;
  const double tol_delta = limitTolerance(u(kDelta), u_prev(kDelta)), tol_v = limitTolerance(u(kV), u_prev(kV));
  if (std::abs(u(kDelta)) > c.steer_max_rad + tol_delta + q.steer_rad / 2) ++n;
  if (u(kV) < c.speed_min_mps - tol_v - q.speed_mps / 2 || u(kV) > c.speed_max_mps + tol_v + q.speed_mps / 2) ++n;
  if (std::abs(u(kDelta) - u_prev(kDelta)) > c.steer_rate_max_rps * period_s + tol_delta + q.steer_rad) ++n;
  const double dv = u(kV) - u_prev(kV);
  if (dv > c.accel_max_mps2 * period_s + tol_v + q.speed_mps ||
      dv < -c.decel_max_mps2 * period_s - tol_v - q.speed_mps)
    ++n;
  return n;
}

void finishMetrics(const RunSpec& spec, const std::vector<DriftSegment>& drift, RunResult& r) {
  RunMetrics& m = r.metrics;
  double sum = 0;
  int count = 0;
  double drift_end_s = -1;  // the last drift window's end: start of the recovery check
  for (const DriftSegment& d : drift) drift_end_s = std::max(drift_end_s, std::min(d.t1_s, spec.duration_s));
  int first_drift_step = -1;
  double after_max = -1, after_1s_road_max = -1;
  const double eps = 1e-9;
  for (size_t k = 0; k < r.log.size(); ++k) {
    const StepLog& s = r.log[k];
    const double lat = std::abs(s.e_lat_m);
    m.max_abs_road_err_m = std::max(m.max_abs_road_err_m, s.road_err_m);
    if (m.closed_route || s.progress_m < m.route_length_m - 1)
      m.max_abs_road_err_before_end_m = std::max(m.max_abs_road_err_before_end_m, s.road_err_m);
    m.route_end_reported = m.route_end_reported || s.route_end;
    if (s.t_s >= spec.window_t0_s - eps && s.t_s <= spec.window_t1_s + eps) {
      sum += lat;
      ++count;
    }
    m.max_abs_lat_m = std::max(m.max_abs_lat_m, lat);
    m.max_abs_heading_err_deg = std::max(m.max_abs_heading_err_deg, std::abs(s.e_heading_rad) * 180 / M_PI);
    m.qp_iterations_max = std::max(m.qp_iterations_max, s.qp_iterations);
    m.qp_status[s.qp_status] += 1;
    m.dead_reckoning_max_s = std::max(m.dead_reckoning_max_s, s.dead_reckoning_s);
    m.safe_stop_requested = m.safe_stop_requested || s.safe_stop;
    m.step_time_max_us = std::max(m.step_time_max_us, s.step_time_us);
    if (s.odo_faults != 0) {
      ++m.odo_fault_steps;
      m.odo_faults |= s.odo_faults;
      if (!m.odo_fault_first_s) m.odo_fault_first_s = s.t_s;
    }
    if (s.odo_lie_visible && !m.odo_lie_visible_s) m.odo_lie_visible_s = s.t_s;
    const MeasurementClass cls = classifyMeasurementError(s.drift_offset_m, s.drift_heading_offset_rad);
    if (cls == MeasurementClass::Clean && s.drift_flag) ++m.false_alarms;
    if (cls == MeasurementClass::Drifted && !s.drift_flag) ++m.misses;
    if (cls == MeasurementClass::Drifted && first_drift_step < 0) first_drift_step = static_cast<int>(k);
    if (first_drift_step >= 0 && !m.detection_latency_steps && s.drift_flag) {
      m.detection_latency_steps = static_cast<int>(k) - first_drift_step;
    }
    if (drift_end_s >= 0 && s.t_s >= drift_end_s + 2 - eps) after_max = std::max(after_max, lat);
    if (drift_end_s >= 0 && s.t_s >= drift_end_s + 1 - eps) after_1s_road_max = std::max(after_1s_road_max, s.road_err_m);
  }
  m.mean_abs_lat_window_m = count > 0 ? sum / count : 0;
  m.final_abs_lat_m = r.log.empty() ? 0 : std::abs(r.log.back().e_lat_m);
  m.steps = static_cast<int>(r.log.size());
  if (after_max >= 0) m.max_abs_lat_after_drift_m = after_max;
  if (after_1s_road_max >= 0) m.max_abs_road_err_after_drift_1s_m = after_1s_road_max;
  m.left_road = m.max_abs_road_err_m > kRoadLeftLimit_m;
  if (!r.log.empty()) {
    m.progress_m = r.log.back().progress_m;
    m.final_speed_mps = r.log.back().speed_true_mps;
  }
  // Identification time: the first step from which the estimate stays within the tolerance.
  if (!r.log.empty() && std::isfinite(r.log.back().steer_offset_est_rad)) {
    m.steer_offset_est_final_rad = r.log.back().steer_offset_est_rad;
    std::optional<double> since;
    for (const StepLog& s : r.log) {
      const bool near = std::abs(s.steer_offset_est_rad - spec.steer_offset_rad) < kSteerOffsetTolerance_rad;
      if (!near) since.reset();
      else if (!since) since = s.t_s;
    }
    m.steer_offset_identified_s = since;
  }
}

}  // namespace

bool scenarioStart(const RunSpec& spec, const MpcConfig& cfg, const Polyline& ctrl_poly, TruePose& out,
                   std::string& error) {
  StartPose st{};
  double v_start = spec.speed_kmh / 3.6;
  if (analytic(spec.path)) {
    st = analyticStart(spec.path);
  } else {
    auto start_path = std::make_unique<HostPath>();
    if (!conditionRoute(spec, cfg, ctrl_poly, *start_path, nullptr, error)) return false;
    const PathSample p = start_path->sampleAt(0);
    st = {p.x_m, p.y_m, p.heading_rad, p.curvature_1pm};
    v_start = std::min(v_start, static_cast<double>(p.speed_mps));
  }
  if (spec.start_speed_kmh >= 0) v_start = spec.start_speed_kmh / 3.6;
  const VehicleParams vp;
  const double steer0 = std::atan(vp.wheelbase_m() * st.curvature_1pm);
  out = TruePose{};
  out.x_m = st.x_m;
  out.y_m = st.y_m;
  out.yaw_rad = st.heading_rad;
  out.speed_mps = v_start;
  out.steer_rad = steer0;
  out.yaw_rate_rps = v_start * std::tan(steer0) / vp.wheelbase_m();
  return true;
}

bool runScenario(const RunSpec& spec, RunResult& out, std::string& error, QpDumpStream* dump) {
  out = RunResult{};
  out.spec = spec;
  Polyline ctrl_poly, metric_poly;
  if (!makePath(spec.path, kControllerPathSpacing_m, ctrl_poly, error)) return false;
  if (!spec.road_path.empty()) {
    if (!makePath(spec.road_path, kMetricPathSpacing_m, metric_poly, error)) return false;
  } else if (analytic(spec.path)) {
    if (!makePath(spec.path, kMetricPathSpacing_m, metric_poly, error)) return false;
  } else {
    metric_poly = ctrl_poly;  // a route file is what it is: the road is its own polyline
  }
  // The road for the metrics: the harness's own reading of the file, nothing of the controller.
  const bool road_closed = spec.closed == ClosedMode::Closed ||
                           (spec.closed == ClosedMode::Auto && !analytic(spec.path) &&
                            RoadMetric::looksClosed(metric_poly.x_m, metric_poly.y_m));
  RoadMetric road(metric_poly.x_m, metric_poly.y_m, road_closed);
  RoadProgress progress(road);
  DriftInjector drift(spec.drift, spec.seed ^ 0x9e3779b97f4a7c15ULL);
  if (!drift.ok()) {
    error = "--drift: " + drift.error();
    return false;
  }
  const OdometryLieParse lies = parseOdometryLie(spec.odo_lie);
  if (!lies.ok) {
    error = "--odo-lie: " + lies.error;
    return false;
  }
  if (!lies.lies.empty()) out.metrics.odo_lie_t0_s = lies.lies.front().t0_s;
  std::unique_ptr<SimController> ctrl;
  if (!makeController(spec, ctrl_poly, ctrl, error)) return false;

  VehicleParams vp;
  if (spec.plant_speed_lag_s > 0) vp.speed_lag_s = spec.plant_speed_lag_s;
  std::unique_ptr<Plant> plant;
  PlantOptions po;
  po.reference_point_m = referencePoint_m(spec);
  po.steer_offset_rad = spec.steer_offset_rad;
  if (spec.plant == PlantKind::Kinematic) plant = std::make_unique<KinematicPlant>(vp, po);
  else plant = std::make_unique<DynamicPlant>(vp, po);
  SensorModel sensors(spec.noise ? SensorNoise{} : SensorNoise::off(), spec.seed);

  const double period_s = spec.period_ms / 1000.0;
  TruePose start_pose;
  if (!scenarioStart(spec, ctrl->config(), ctrl_poly, start_pose, error)) return false;
  plant->reset(start_pose);
  // The actuator holds, and the previous command was, the sensor's angle of the start's wheels.
  Input u_prev(start_pose.speed_mps, plant->actuatorSetpoint().steer_rad);
  ctrl->reset(State(start_pose.x_m, start_pose.y_m, start_pose.yaw_rad), u_prev, spec.speed_kmh / 3.6);
  out.metrics.closed_route = road.closed();
  out.metrics.route_length_m = road.length_m();
  double rest_s = 0;

  const CommandStep can_step = commandStepOf(spec);
  const int steps = static_cast<int>(std::llround(spec.duration_s / period_s));
  out.log.reserve(steps + 1);
  for (int k = 0; k <= steps; ++k) {
    const double t = k * period_s;
    const TruePose truth = plant->pose();
    SensorReading meas = sensors.measure(truth);
    const GnssMeasurement clean = meas.gnss;
    drift.apply(t, meas.gnss);
    const Odometry true_odo{truth.speed_mps, truth.yaw_rate_rps, truth.steer_rad};
    applyOdometryLies(lies.lies, t, meas.odometry);
    bool lie_visible = false;
    for (const OdometryLie& l : lies.lies) lie_visible = lie_visible || odometryLieVisible(l, t, true_odo);

    const auto t_start = std::chrono::steady_clock::now();
    const ControlOut c = ctrl->step(meas.gnss, meas.odometry, t);
    const auto t_end = std::chrono::steady_clock::now();

    StepLog s;
    s.t_s = t;
    s.x_true_m = truth.x_m;
    s.y_true_m = truth.y_m;
    s.yaw_true_rad = truth.yaw_rad;
    s.speed_true_mps = truth.speed_mps;
    s.steer_true_rad = truth.steer_rad;
    s.x_meas_m = meas.gnss.x_m;
    s.y_meas_m = meas.gnss.y_m;
    s.heading_meas_rad = meas.gnss.heading_rad;
    s.x_est_m = c.estimate(kX);
    s.y_est_m = c.estimate(kY);
    s.phi_est_rad = c.estimate(kPhi);
    s.x_ref_m = c.ref_x_m;
    s.y_ref_m = c.ref_y_m;
    s.v_ref_mps = c.v_ref_mps;
    s.route_end = c.route_end;
    s.cmd_speed_mps = c.u(kV);
    s.cmd_steer_rad = c.u(kDelta);
    const RoadMetric::Nearest near = road.nearest(truth.x_m, truth.y_m);
    progress.update(near.s_m);
    s.e_lat_m = near.lat_m;
    s.road_err_m = near.dist_m;
    s.e_heading_rad = wrapAngle(truth.yaw_rad - near.heading_rad);
    s.progress_m = progress.progress_m();
    // Distance of the measurement from the truth, as SCENARIOS.md classifies it.
    s.drift_offset_m = std::hypot(meas.gnss.x_m - truth.x_m, meas.gnss.y_m - truth.y_m);
    s.drift_heading_offset_rad = std::abs(wrapAngle(meas.gnss.heading_rad - truth.yaw_rad));
    s.drift_active = std::hypot(meas.gnss.x_m - clean.x_m, meas.gnss.y_m - clean.y_m) > 0 ||
                     meas.gnss.heading_rad != clean.heading_rad;
    s.drift_flag = c.drift_flag;
    s.odo_faults = c.odo_faults;
    s.odo_lie_visible = lie_visible;
    s.reason = c.reason;
    s.dead_reckoning_s = c.dead_reckoning_s;
    s.safe_stop = c.safe_stop;
    s.qp_status = toString(c.qp_status);
    s.qp_iterations = c.qp_iterations;
    s.qp_fallback = c.qp_fallback;
    s.step_time_us = std::chrono::duration<double, std::micro>(t_end - t_start).count();
    s.steer_offset_est_rad = c.steer_offset_est_rad;
    // The loop starts from the car as measured (its first command's u(k-1) is the odometry of
    // its first period, docs/app.md): its first step is rated against what the car reported.
    if (k == 0 && can_step.speed_mps > 0) u_prev = Input(meas.odometry.wheel_speed_mps, meas.odometry.steer_rad);
    out.metrics.command_limit_violations += limitViolations(ctrl->config(), period_s, can_step, c.u, u_prev);
    out.log.push_back(s);
    if (dump) ctrl->dumpQp(*dump, k);

    u_prev = c.u;
    plant->step(Command{c.u(kV), c.u(kDelta)}, period_s);
    // Laps driven, or an open route's end reached and rested at: the run is over.
    if (spec.laps > 0 && road.closed() && progress.progress_m() >= spec.laps * road.length_m()) break;
    rest_s = !road.closed() && std::abs(truth.speed_mps) < kAtRest_mps && road.length_m() - near.s_m < 2 * kRoadLeftLimit_m
                 ? rest_s + period_s
                 : 0;
    if (rest_s >= kRestAtEnd_s) break;
  }
  finishMetrics(spec, drift.segments(), out);
  out.metrics.laps = progress.laps();
  if (!road.closed() && !out.log.empty()) {
    const StepLog& last = out.log.back();
    out.metrics.end_gap_m = std::hypot(last.x_true_m - road.x(road.points() - 1), last.y_true_m - road.y(road.points() - 1));
    out.metrics.route_completed = out.metrics.end_gap_m <= kRoadLeftLimit_m && std::abs(last.speed_true_mps) < kAtRest_mps;
  }
  return true;
}

}  // namespace lmpc::sim
