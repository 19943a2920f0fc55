#include "sim/controllers.hpp"

#include <algorithm>
#include <iomanip>

#include "control/lmpc.hpp"
#include "control/ltv_mpc.hpp"
#include "app/route_summary.hpp"
#include "sim/bus_link.hpp"
#include "sim/quantize.hpp"

namespace lmpc::sim {

namespace {

template <class Derived>
void writeMatrix(std::ostream& os, const Eigen::MatrixBase<Derived>& m) {
  os << '[';
  for (int i = 0; i < m.rows(); ++i) {
    os << (i ? ",[" : "[");
    for (int j = 0; j < m.cols(); ++j) os << (j ? "," : "") << static_cast<double>(m(i, j));
    os << ']';
  }
  os << ']';
}

template <class Derived>
void writeVector(std::ostream& os, const Eigen::MatrixBase<Derived>& v) {
  os << '[';
  for (int i = 0; i < v.size(); ++i) os << (i ? "," : "") << static_cast<double>(v(i));
  os << ']';
}

template <class Mpc>
void dumpMpcQp(std::ostream& os, int step, const Mpc& mpc, const MpcStepResult& r) {
  const auto& p = mpc.problem();
  const auto& s = mpc.solver();
  os << std::setprecision(17) << "{\"step\":" << step << ",\"H\":";
  writeMatrix(os, p.H);
  os << ",\"f\":";
  writeVector(os, p.f);
  os << ",\"A\":";
  writeMatrix(os, p.A);
  os << ",\"lbA\":";
  writeVector(os, p.lbA);
  os << ",\"ubA\":";
  writeVector(os, p.ubA);
  os << ",\"lb\":";
  writeVector(os, p.lb);
  os << ",\"ub\":";
  writeVector(os, p.ub);
  os << ",\"x\":";
  writeVector(os, s.x());
  os << ",\"y_bounds\":";
  writeVector(os, s.yBounds());
  os << ",\"y_rows\":";
  writeVector(os, s.yRows());
  os << ",\"status\":\"" << toString(r.status) << "\",\"iterations\":" << r.iterations << "}\n";
}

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
std::unique_ptr<SimController> makeFor(const RunSpec& spec, const MpcConfig& cfg, const AdaptationParams& tuned,
                                       std::unique_ptr<HostPath> path) {
  switch (spec.controller) {
    case ControllerKind::Mpc: {
      AdaptationParams adapt = tuned;
      adapt.enabled = spec.adapt.value_or(false);

      return std::make_unique<MpcController<Dims>>(cfg, adapt, std::move(path));
    }
    case ControllerKind::Lmpc:
    case ControllerKind::LmpcPaper: {
      SupervisorParams sup;
      sup.mode = spec.controller == ControllerKind::Lmpc ? SupervisorMode::Robust : SupervisorMode::Paper;
      AdaptationParams adapt = tuned;
      adapt.enabled = spec.adapt.value_or(spec.controller == ControllerKind::Lmpc);
      return std::make_unique<LmpcController<Dims>>(cfg, sup, adapt, std::move(path));
    }
  }
  return nullptr;
}

}  // namespace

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
  if (!spec.bus.empty()) return makeBusController(spec, poly, out, error);  // the firmware over CAN
  auto path = std::make_unique<HostPath>();
  // The paper's methods run with the paper's weights; the product with its own.
  MpcConfig cfg = spec.controller == ControllerKind::Lmpc ? productMpcConfig() : MpcConfig{};
  cfg.linearization = spec.linearization;
  applyRouteLimits(spec, cfg);
  cfg.reference_point_m = static_cast<Scalar>(referencePoint_m(spec));
  AdaptationParams adapt;
  for (const auto& [name, value] : spec.tune) {
    if (name == "q_pos") cfg.q_x = cfg.q_y = value;
    else if (name == "q_phi") cfg.q_phi = value;
    else if (name == "r_dv") cfg.r_dv = value;
    else if (name == "r_ddelta") cfg.r_ddelta = value;
    else if (name == "delay") cfg.delay_compensation_s = value;
    else if (name == "understeer") adapt.understeer = value != 0;
    else if (name == "steer_offset") adapt.steer_offset = value != 0;
    else if (name == "offset_filter") adapt.steady_state_filter_s = value;
    else if (name == "steer_lag") cfg.model_steer_lag = value != 0;
    else if (name == "yaw_lag") cfg.model_yaw_lag = value != 0;
    else if (name == "speed_lag") cfg.model_speed_lag = value != 0;
    else if (name == "midpoint") cfg.discretization = value != 0 ? Discretization::Midpoint : Discretization::Euler;
    else if (name == "point") cfg.reference_point_m = value;  // the controller's idea of the antenna's place
    else {
      error = "--tune: unknown parameter '" + name +
              "' (q_pos, q_phi, r_dv, r_ddelta, delay, understeer, steer_offset, offset_filter, steer_lag, yaw_lag, "
              "speed_lag, midpoint, point)";
      return false;
    }
  }
  if (!conditionRoute(spec, cfg, poly, *path, nullptr, error)) return false;
  if (spec.period_ms == 100) out = makeFor<PaperDims>(spec, cfg, adapt, std::move(path));
  else if (spec.period_ms == 20) out = makeFor<FastDims>(spec, cfg, adapt, std::move(path));
  else {
    error = "--period-ms: must be 100 or 20 (the compiled controller variants)";
    return false;
  }
  if (!out) {
    error = std::string("--controller: '") + toString(spec.controller) + "' is not available";
    return false;
  }
  if (spec.quantize_can) out = makeCanQuantized(std::move(out));  // --quantize can
  return true;
}

}  // namespace lmpc::sim
