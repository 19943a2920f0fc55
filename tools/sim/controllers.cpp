#include "sim/controllers.hpp"

#include <algorithm>
#include <iomanip>

#include "control/lmpc.hpp"
#include "control/ltv_mpc.hpp"
#include "app/control_loop.hpp"
#include "app/route_summary.hpp"
#include "sim/bus_link.hpp"
#include "sim/qp_dump.hpp"
#include "sim/quantize.hpp"

namespace lmpc::sim {

namespace {

template <class Dims>
class MpcController final : public SimController {
 public:
  MpcController(const MpcConfig& cfg, const AdaptationParams& adapt, std::unique_ptr<HostPath> path)
      : mpc_(cfg), adaptation_(cfg.wheelbase_m, adapt), path_(std::move(path)) {}

  void reset(const State&, const Input& u_start, double v_ref_mps) override {
    mpc_.reset();
    adaptation_.reset();
    u_prev_ = u_start;
    v_ref_ = v_ref_mps;
  }

  ControlOut step(const GnssMeasurement& gnss, const Odometry& odo, double) override {
    const State meas(gnss.x_m, gnss.y_m, gnss.heading_rad);
    const State chi = rearAxleFromPoint(meas, mpc_.config().reference_point_m);  // as Lmpc::step
    adaptation_.update(chi, true, odo.wheel_speed_mps, odo.yaw_rate_rps, odo.steer_rad, Dims::kPeriod_s);
    adaptation_.updateSteering(odo.steer_rad, u_prev_(kDelta), Dims::kPeriod_s);
    adaptation_.updateYawResponse(odo.wheel_speed_mps, odo.yaw_rate_rps, odo.steer_rad, Dims::kPeriod_s);
    adaptation_.updateSpeedResponse(odo.wheel_speed_mps, u_prev_(kV), Dims::kPeriod_s);
    last_ = mpc_.step(*path_, chi, u_prev_, v_ref_, adaptation_.correction(), odo.steer_rad, odo.yaw_rate_rps,
                      odo.wheel_speed_mps);

    u_prev_ = last_.u;
    ControlOut o;
    o.u = last_.u;
    o.estimate = meas;
    o.ref_x_m = last_.ref.x_m;
    o.ref_y_m = last_.ref.y_m;
    o.v_ref_mps = last_.v_ref_mps;
    o.route_end = last_.route_end;
    o.qp_status = last_.status;
    o.qp_iterations = last_.iterations;
    o.qp_fallback = last_.fallback;
    o.steer_offset_est_rad = adaptation_.correction().steer_offset_rad;
    return o;
  }

  void dumpQp(std::ostream& os, int step) const override { dumpMpcQp(os, step, mpc_, last_); }
  const MpcConfig& config() const override { return mpc_.config(); }

 private:
  LtvMpc<Dims> mpc_;
  ModelAdaptation adaptation_;
  std::unique_ptr<HostPath> path_;
  Input u_prev_ = Input::Zero();
  double v_ref_ = 0;
  MpcStepResult last_;
};

template <class Dims>
class LmpcController final : public SimController {
 public:
  LmpcController(const MpcConfig& cfg, const SupervisorParams& sup, const AdaptationParams& adapt,
                 std::unique_ptr<HostPath> path)
      : lmpc_(cfg, sup, adapt), path_(std::move(path)) {}

  void reset(const State& start, const Input& u_start, double v_ref_mps) override {
    lmpc_.reset(start);
    u_prev_ = u_start;
    v_ref_ = v_ref_mps;
  }

  ControlOut step(const GnssMeasurement& gnss, const Odometry& odo, double) override {
    const State meas(gnss.x_m, gnss.y_m, gnss.heading_rad);
    lmpc::Odometry o_fw;
    o_fw.wheel_speed_mps = odo.wheel_speed_mps;
    o_fw.yaw_rate_rps = odo.yaw_rate_rps;
    o_fw.valid = true;
    const LmpcStepResult& r = lmpc_.step(*path_, meas, o_fw, u_prev_, v_ref_, odo.steer_rad);
    u_prev_ = r.mpc.u;
    ControlOut o;
    o.u = r.mpc.u;
    o.estimate = r.estimate;
    o.ref_x_m = r.mpc.ref.x_m;
    o.ref_y_m = r.mpc.ref.y_m;
    o.v_ref_mps = r.mpc.v_ref_mps;
    o.route_end = r.mpc.route_end;
    o.drift_flag = r.verdict.drifted;
    o.odo_faults = r.odometry_faults;
    o.reason = r.verdict.reasons;
    o.dead_reckoning_s = r.verdict.dead_reckon_time_s;
    o.safe_stop = r.verdict.safe_stop_requested;
    o.qp_status = r.mpc.status;
    o.qp_iterations = r.mpc.iterations;
    o.qp_fallback = r.mpc.fallback;
    o.steer_offset_est_rad = lmpc_.adaptation().correction().steer_offset_rad;
    last_ = r.mpc;
    return o;
  }

  void dumpQp(std::ostream& os, int step) const override { dumpMpcQp(os, step, lmpc_.mpc(), last_); }
  const MpcConfig& config() const override { return lmpc_.mpc().config(); }

 private:
  Lmpc<Dims> lmpc_;
  std::unique_ptr<HostPath> path_;
  Input u_prev_ = Input::Zero();
  double v_ref_ = 0;
  MpcStepResult last_;
};

template <class Dims>
std::unique_ptr<SimController> makeFor(const RunSpec& spec, const app::LoopConfig& loop, std::unique_ptr<HostPath> path) {
  if (spec.controller == ControllerKind::Mpc)
    return std::make_unique<MpcController<Dims>>(loop.mpc, loop.adaptation, std::move(path));
  return std::make_unique<LmpcController<Dims>>(loop.mpc, loop.supervisor, loop.adaptation, std::move(path));
}

}  // namespace

app::ControllerMode modeOf(ControllerKind k) {
  switch (k) {
    case ControllerKind::Mpc: return app::ControllerMode::Mpc;
    case ControllerKind::LmpcPaper: return app::ControllerMode::LmpcPaper;
    case ControllerKind::Lmpc: break;
  }
  return app::ControllerMode::Lmpc;
}

bool loopConfigForRun(const RunSpec& spec, app::LoopConfig& cfg, std::string& error) {
  cfg = app::loopConfigFor(modeOf(spec.controller));  // the paper's methods: the paper's weights
  cfg.auto_engage = true;                              // as lmpc-ecu --auto-engage
  cfg.v_ref_mps = static_cast<Scalar>(spec.speed_kmh / 3.6);
  cfg.mpc.linearization = spec.linearization;
  cfg.mpc.reference_point_m = static_cast<Scalar>(referencePoint_m(spec));
  applyRouteLimits(spec, cfg.mpc);
  if (spec.adapt) cfg.adaptation.enabled = *spec.adapt;
  MpcConfig& m = cfg.mpc;
  AdaptationParams& a = cfg.adaptation;
  for (const auto& [name, value] : spec.tune) {
    if (name == "q_pos") m.q_x = m.q_y = value;
    else if (name == "q_phi") m.q_phi = value;
    else if (name == "r_dv") m.r_dv = value;
    else if (name == "r_ddelta") m.r_ddelta = value;
    else if (name == "delay") m.delay_compensation_s = value;
    else if (name == "understeer") a.understeer = value != 0;
    else if (name == "steer_offset") a.steer_offset = value != 0;
    else if (name == "offset_filter") a.steady_state_filter_s = value;
    else if (name == "steer_lag") m.model_steer_lag = value != 0;
    else if (name == "yaw_lag") m.model_yaw_lag = value != 0;
    else if (name == "speed_lag") m.model_speed_lag = value != 0;
    else if (name == "midpoint") m.discretization = value != 0 ? Discretization::Midpoint : Discretization::Euler;
    else if (name == "point") m.reference_point_m = value;  // the controller's idea of the antenna's place
    else {
      error = "--tune: unknown parameter '" + name +
              "' (q_pos, q_phi, r_dv, r_ddelta, delay, understeer, steer_offset, offset_filter, steer_lag, yaw_lag, "
              "speed_lag, midpoint, point)";
      return false;
    }
  }
  return true;
}

RouteOptions routeOptionsFor(const RunSpec& spec, const MpcConfig& cfg) {
  return makeRouteOptions(spec.closed, spec.speed_profile, static_cast<Scalar>(spec.speed_kmh / 3.6),
                          static_cast<Scalar>(spec.lat_accel_max_mps2), static_cast<Scalar>(spec.accel_max_mps2),
                          static_cast<Scalar>(spec.decel_max_mps2), cfg.wheelbase_m, cfg.steer_max_rad);
}

void applyRouteLimits(const RunSpec& spec, MpcConfig& cfg) {
  cfg.accel_max_mps2 = static_cast<Scalar>(spec.accel_max_mps2);
  cfg.decel_max_mps2 = std::max(cfg.decel_max_mps2, static_cast<Scalar>(spec.decel_max_mps2));
}

bool conditionRoute(const RunSpec& spec, const MpcConfig& cfg, const Polyline& poly, HostPath& out,
                    RouteReport* report, std::string& error) {
  std::vector<Scalar> x(poly.x_m.begin(), poly.x_m.end()), y(poly.y_m.begin(), poly.y_m.end());
  std::vector<Scalar> v(poly.v_mps.begin(), poly.v_mps.end());
  if (spec.speed_profile == SpeedProfile::File && v.size() != x.size()) {
    error = "--speed-profile file: " + poly.name + " has no speed column";
    return false;
  }
  RouteInput in;
  in.x_m = x.data();
  in.y_m = y.data();
  in.v_mps = v.size() == x.size() ? v.data() : nullptr;
  in.n = static_cast<int>(x.size());
  auto cond = std::make_unique<HostConditioner>();
  const RouteReport r = cond->condition(in, routeOptionsFor(spec, cfg), out);
  if (report) *report = r;
  if (r.status != PathStatus::Ok) {
    char buf[320];
    app::formatRouteRefusal(r, buf, sizeof buf);
    error = "--path: " + poly.name + ": " + buf;
    return false;
  }
  return true;
}

bool makeController(const RunSpec& spec, const Polyline& poly, std::unique_ptr<SimController>& out,
                    std::string& error) {
  if (!spec.direct) return makeBusController(spec, poly, out, error);  // the firmware loop (default: loopback)
  // --direct: the controller alone, configured as the loop's mode is (app::loopConfigFor).
  app::LoopConfig loop;
  if (!loopConfigForRun(spec, loop, error)) return false;
  auto path = std::make_unique<HostPath>();
  if (!conditionRoute(spec, loop.mpc, poly, *path, nullptr, error)) return false;
  if (spec.period_ms == 100) out = makeFor<PaperDims>(spec, loop, std::move(path));
  else if (spec.period_ms == 20) out = makeFor<FastDims>(spec, loop, std::move(path));
  else {
    error = "--period-ms: must be 100 or 20 (the compiled controller variants)";
    return false;
  }
  if (spec.quantize_can) out = makeCanQuantized(std::move(out));  // --quantize can
  return true;
}

}  // namespace lmpc::sim
