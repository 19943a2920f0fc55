#include "timing/phase_loop.hpp"

#include <chrono>
#include <cmath>
#include <limits>
#include <algorithm>
#include <memory>

#include "app/safety_limits.hpp"
#include "control/drift_supervisor.hpp"
#include "control/lmpc.hpp"
#include "control/ltv_mpc.hpp"
#include "control/model_adaptation.hpp"
#include "protocol/messages.hpp"
#include "sim/controllers.hpp"
#include "sim/drift.hpp"
#include "sim/paths.hpp"
#include "sim/plant.hpp"
#include "sim/quantize.hpp"
#include "sim/sensors.hpp"

#if defined(LMPC_HAVE_CALLGRIND)
#include <valgrind/callgrind.h>
#define LMPC_COLLECT_TOGGLE() CALLGRIND_TOGGLE_COLLECT
#define LMPC_DUMP_PART(name) CALLGRIND_DUMP_STATS_AT(name)
#else
#define LMPC_COLLECT_TOGGLE() ((void)0)
#define LMPC_DUMP_PART(name) ((void)0)
#endif

namespace lmpc::timing {

const char* phaseName(int phase) {
  static const char* const kNames[kPhaseCount] = {"decode", "supervisor", "condense", "qp", "factorize", "iterations", "safety", "encode"};
  return phase >= 0 && phase < kPhaseCount ? kNames[phase] : "?";
}

namespace {

using Clock = std::chrono::steady_clock;
double us(Clock::time_point a, Clock::time_point b) { return std::chrono::duration<double, std::micro>(b - a).count(); }

// Keeps the optimizer from dropping a result that is only timed.
template <class T>
void keep(const T& v) {
  asm volatile("" : : "g"(&v) : "memory");
}

// The controller as the firmware runs it, in its two parts (Lmpc::prepare, Lmpc::plan), timed apart.
template <class Dims>
class PhasedController {
 public:
  using Mpc = LtvMpc<Dims>;

  PhasedController(const sim::RunSpec& spec, const MpcConfig& cfg, const AdaptationParams& adapt)
      : lmpc_(cfg, supervisorParams(spec), adapt), qp_copy_(std::make_unique<typename Mpc::Solver>()) {
    lmpc_.setSupervision(spec.controller != sim::ControllerKind::Mpc);
  }

  void reset(const State& start) {
    lmpc_.reset(start);
    first_ = true;
  }

  static constexpr int qpCap() { return typename Mpc::Solver{}.maxIterations(); }

  // One step from the three received frames to the frames to send; fills the phase times.
  template <class PathT>
  void step(const PathT& path, const hal::CanFrame (&in)[3], const Input& u_prev, double v_ref, bool heartbeat,
            bool dumps, StepTiming& t, hal::CanFrame (&out)[4]) {
    LMPC_COLLECT_TOGGLE();
    const Clock::time_point t0 = Clock::now();
    const auto pos = protocol::decode<protocol::GnssPosition>(in[0], rx_[0]);
    const auto head = protocol::decode<protocol::GnssHeading>(in[1], rx_[1]);
    const auto odo_msg = protocol::decode<protocol::Odometry>(in[2], rx_[2]);
    const Clock::time_point t1 = Clock::now();

    // The loop's numbers are the raw measurement (as tools/sim in-process), so the closed loop is
    // the SIL's; the decoded values are checked against it instead (quantization only).
    const State meas_point(raw_gnss.x_m, raw_gnss.y_m, raw_gnss.heading_rad);
    Odometry odo;
    odo.wheel_speed_mps = raw_odo.wheel_speed_mps;
    odo.yaw_rate_rps = raw_odo.yaw_rate_rps;
    odo.valid = odo_msg.status == protocol::Status::Ok;
    decode_ok = pos.status == protocol::Status::Ok && head.status == protocol::Status::Ok && odo.valid &&
                std::abs(pos.value.x_m - meas_point(kX)) < 0.01 &&
                std::abs(head.value.heading_rad - meas_point(kPhi)) < 0.01;
    lmpc_.prepare(meas_point, odo, u_prev, raw_odo.steer_rad);
    const SupervisorVerdict& verdict = lmpc_.lastResult().verdict;
    const Clock::time_point t2 = Clock::now();
    LMPC_COLLECT_TOGGLE();
    if (dumps) LMPC_DUMP_PART("pre");
    *qp_copy_ = lmpc_.mpc().solver();  // the warm start the step will see
    LMPC_COLLECT_TOGGLE();
    const Clock::time_point t3 = Clock::now();
    const MpcStepResult& r = lmpc_.plan(path, u_prev, v_ref).mpc;
    const Clock::time_point t4 = Clock::now();
    LMPC_COLLECT_TOGGLE();
    if (dumps) LMPC_DUMP_PART("mpc");
    if (!first_) qp_copy_->shiftWarmStart(kNu);
    LMPC_COLLECT_TOGGLE();
    const Clock::time_point t5 = Clock::now();
    qp_copy_->solve(lmpc_.mpc().problem());
    const Clock::time_point t6 = Clock::now();
    LMPC_COLLECT_TOGGLE();
    if (dumps) LMPC_DUMP_PART("qp");
    keep(qp_copy_->x());
    first_ = false;
    LMPC_COLLECT_TOGGLE();
    const Clock::time_point t7 = Clock::now();
    const app::LimitResult lim = app::limitCommand(limits_, r.u, u_prev, Dims::kPeriod_s);
    const Clock::time_point t8 = Clock::now();

    sim::ControlOut c;
    c.drift_flag = verdict.drifted;
    c.reason = verdict.reasons;
    c.dead_reckoning_s = verdict.dead_reckon_time_s;
    c.safe_stop = verdict.safe_stop_requested;
    c.qp_status = r.status;
    c.qp_iterations = r.iterations;
    const protocol::ControllerStatus status = sim::statusFor(c);
    out[0] = protocol::encode(protocol::SteeringCommand{lim.u(kDelta)}, tx_counter_).frame;
    out[1] = protocol::encode(protocol::SpeedCommand{lim.u(kV)}, tx_counter_).frame;
    out[2] = protocol::encode(status, tx_counter_).frame;
    if (heartbeat) out[3] = protocol::encode(protocol::Heartbeat{protocol::EcuState::Active, 0, Dims::kPeriodUs / 1000}, hb_counter_).frame;
    tx_counter_ = protocol::nextCounter(tx_counter_);
    if (heartbeat) hb_counter_ = protocol::nextCounter(hb_counter_);
    const Clock::time_point t9 = Clock::now();
    LMPC_COLLECT_TOGGLE();
    if (dumps) LMPC_DUMP_PART("post");
    // The factorization alone, on a scratch factor, outside the step.
    LMPC_COLLECT_TOGGLE();
    const Clock::time_point t10 = Clock::now();
    keep(factor_.factorize(lmpc_.mpc().problem().H));
    const Clock::time_point t11 = Clock::now();
    LMPC_COLLECT_TOGGLE();
    if (dumps) LMPC_DUMP_PART("factorize");
    keep(factor_.j());

    t.phase_us[kDecode] = us(t0, t1);
    t.phase_us[kSupervisor] = us(t1, t2);
    t.phase_us[kQp] = us(t5, t6);
    t.phase_us[kFactorize] = us(t10, t11);
    t.phase_us[kIterations] = std::max(0.0, t.phase_us[kQp] - t.phase_us[kFactorize]);
    t.phase_us[kCondense] = std::max(0.0, us(t3, t4) - t.phase_us[kQp]);
    t.phase_us[kSafety] = us(t7, t8);
    t.phase_us[kEncode] = us(t8, t9);
    t.step_us = us(t0, t2) + us(t3, t4) + us(t7, t9);
    t.qp_iterations = r.iterations;
    // The closed loop is tools/sim's (its check: the same commands step by step), which applies
    // the MPC's command to the car; the safety layer's result is encoded and timed above. The two
    // differ only where limitCommand clamps (round-off at a bound).
    t.cmd_speed_mps = r.u(kV);
    t.cmd_steer_rad = r.u(kDelta);
  }

  // The measurement behind this step's frames (see step()).
  sim::GnssMeasurement raw_gnss;
  sim::Odometry raw_odo;
  bool decode_ok = true;

 private:
  static SupervisorParams supervisorParams(const sim::RunSpec& spec) {
    SupervisorParams sup;
    sup.mode = spec.controller == sim::ControllerKind::Lmpc ? SupervisorMode::Robust : SupervisorMode::Paper;
    return sup;
  }

  Lmpc<Dims> lmpc_;
  std::unique_ptr<typename Mpc::Solver> qp_copy_;
  ActiveSetFactor<Mpc::N> factor_;
  app::SafetyLimits limits_ = app::kDefaultSafetyLimits;
  protocol::E2eReceiver rx_[3];
  std::uint8_t tx_counter_ = 0, hb_counter_ = 0;
  bool first_ = true;
};

// Same weights and switches as sim/controllers.cpp makeController() (no --tune here).
MpcConfig configFor(const sim::RunSpec& spec) {
  MpcConfig cfg = spec.controller == sim::ControllerKind::Lmpc ? productMpcConfig() : MpcConfig{};
  cfg.linearization = spec.linearization;
  cfg.reference_point_m = static_cast<Scalar>(sim::referencePoint_m(spec));
  sim::applyRouteLimits(spec, cfg);
  return cfg;
}

AdaptationParams adaptationFor(const sim::RunSpec& spec) {
  AdaptationParams a;
  a.enabled = spec.adapt.value_or(spec.controller == sim::ControllerKind::Lmpc);
  return a;
}

template <class Dims>
bool runWith(const sim::RunSpec& spec, bool dumps, TimedRun& out, std::string& error) {
  sim::Polyline ctrl_poly;
  if (!sim::makePath(spec.path, 0.5, ctrl_poly, error)) return false;
  const MpcConfig cfg = configFor(spec);
  auto path = std::make_unique<sim::HostPath>();
  if (!sim::conditionRoute(spec, cfg, ctrl_poly, *path, nullptr, error)) {
    error = "path '" + spec.path + "' does not load";
    return false;
  }
  sim::DriftInjector drift(spec.drift, spec.seed ^ 0x9e3779b97f4a7c15ULL);
  if (!drift.ok()) {
    error = "--drift: " + drift.error();
    return false;
  }
  auto ctrl = std::make_unique<PhasedController<Dims>>(spec, cfg, adaptationFor(spec));
  out.qp_cap = PhasedController<Dims>::qpCap();

  sim::VehicleParams vp;
  std::unique_ptr<sim::Plant> plant;
  sim::PlantOptions po;
  po.reference_point_m = sim::referencePoint_m(spec);
  if (spec.plant == sim::PlantKind::Kinematic) plant = std::make_unique<sim::KinematicPlant>(vp, po);
  else plant = std::make_unique<sim::DynamicPlant>(vp, po);
  sim::SensorModel sensors(spec.noise ? sim::SensorNoise{} : sim::SensorNoise::off(), spec.seed);

  // Start as sim/runner.cpp does: on the analytic path at x = 0, aligned, at the reference speed.
  const double v_ref = spec.speed_kmh / 3.6;
  const double period_s = Dims::kPeriod_s;
  sim::TruePose pose;
  if (!sim::scenarioStart(spec, cfg, ctrl_poly, pose, error)) return false;
  plant->reset(pose);
  Input u_prev(pose.speed_mps, pose.steer_rad);
  ctrl->reset(State(pose.x_m, pose.y_m, pose.yaw_rad));

  const int steps = static_cast<int>(std::llround(spec.duration_s / period_s));
  out.spec = spec;
  out.steps.assign(steps + 1, StepTiming{});
  std::uint8_t counter = 0;
  const int heartbeat_every = static_cast<int>(std::llround(1.0 / period_s));
  for (int k = 0; k <= steps; ++k) {
    const double t = k * period_s;
    sim::SensorReading meas = sensors.measure(plant->pose());
    drift.apply(t, meas.gnss);
    // The sender side (GNSS receiver, odometry ECU): encoded outside the timed step.
    const sim::CanInputs msgs = sim::toCanInputs(meas.gnss, meas.odometry);
    const hal::CanFrame in[3] = {protocol::encode(msgs.position, counter).frame,
                                 protocol::encode(msgs.heading, counter).frame,
                                 protocol::encode(msgs.odometry, counter).frame};
    counter = protocol::nextCounter(counter);
    ctrl->raw_gnss = meas.gnss;
    ctrl->raw_odo = meas.odometry;
    hal::CanFrame frames[4];
    StepTiming& st = out.steps[k];
    ctrl->step(*path, in, u_prev, v_ref, k % heartbeat_every == 0, dumps, st, frames);
    if (!ctrl->decode_ok) {
      error = "step " + std::to_string(k) + ": an input frame did not decode to its measurement";
      return false;
    }
    u_prev = Input(st.cmd_speed_mps, st.cmd_steer_rad);
    plant->step(sim::Command{st.cmd_speed_mps, st.cmd_steer_rad}, period_s);
  }
  return true;
}

}  // namespace

bool runTimed(const sim::RunSpec& spec, bool callgrind_dumps, TimedRun& out, std::string& error) {
  out = TimedRun{};
  if (spec.path != "dlc" && spec.path != "sine") {
    error = "only the dlc and sine paths";
    return false;
  }
  if (spec.period_ms == 100) return runWith<PaperDims>(spec, callgrind_dumps, out, error);
  if (spec.period_ms == 20) return runWith<FastDims>(spec, callgrind_dumps, out, error);
  error = "--controller-period-ms: 100 or 20 (the compiled controller variants)";
  return false;
}

}  // namespace lmpc::timing
