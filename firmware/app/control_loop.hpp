// The firmware loop (PX4 module style): owns the Lmpc, the input stage with its E2E receivers,
// the safety layer and the fault counters. Per period: feed the period's frames with onFrame(),
// then call step(now_us) once; it returns the frames to send. The loop reads no bus and knows
// no OS: now_us comes from the caller, step time from the MonotonicClock interface.
#pragma once

#include <cstdint>
#include <limits>

#include "app/fault_counters.hpp"
#include "app/input_stage.hpp"
#include "app/loop_params.hpp"
#include "app/output_stage.hpp"
#include "app/safety_limits.hpp"
#include "app/transmit_gate.hpp"
#include "control/fix_propagation.hpp"
#include "control/lmpc.hpp"
#include "hal/can_bus.hpp"
#include "hal/monotonic_clock.hpp"

namespace lmpc::app {

// Which controller the loop runs. Lmpc is the product; the other two are the paper's methods
// (Tables 3 and 4), kept so that the comparison runs on the ECU and over the bus too.
enum class ControllerMode : std::uint8_t {
  Lmpc,       // robust supervisor, product MPC configuration, online model adaptation
  LmpcPaper,  // the paper's supervisor (eqs. 10-21) and MPC weights, no adaptation
  Mpc,        // the paper's plain MPC: no supervisor, the measurement is used as it is
};

// Where the GNSS antenna of the SCENARIOS.md car sits: over the CG, this far ahead of the rear
// axle (m). Installation data of the vehicle, not a tuning; lmpc-ecu --reference-point-m.
constexpr Scalar kDefaultReferencePoint_m = static_cast<Scalar>(1.585);
constexpr Scalar kMaxReferencePoint_m = 10;  // an antenna further out is a typo

inline MpcConfig productMpcConfigAt(Scalar reference_point_m) {
  MpcConfig c = productMpcConfig();
  c.reference_point_m = reference_point_m;
  return c;
}

// The product's controller: the same configuration as tools/sim's `lmpc` controller.
struct LoopConfig {
  // The speed cap of the reference: the route's own speed profile (route_conditioning.hpp)
  // under it. A route conditioned with a constant profile at this speed drives it throughout.
  Scalar v_ref_mps = static_cast<Scalar>(30.0 / 3.6);
  ControllerMode mode = ControllerMode::Lmpc;
  MpcConfig mpc = productMpcConfigAt(kDefaultReferencePoint_m);
  SupervisorParams supervisor{};  // Robust mode
  AdaptationParams adaptation{};  // online rear-axle slip model, enabled
  SafetyLimits limits = kDefaultSafetyLimits;
  // Lifecycle (docs/integration.md). false (the product): Standby -> Ready -> engaged only on a
  // VehicleRequest.Engage edge while Ready; a stale VehicleRequest while engaged is a controlled
  // stop. true (lmpc-ecu --auto-engage, the SIL and the benches): engages by itself in the first
  // period with fresh GNSS and odometry, without the geometry check, as before the lifecycle
  // existed; VehicleRequest is optional (DriverOverride, ResetSafeStop and SpeedLimit still act,
  // and once one was received it is supervised like in the product).
  bool auto_engage = false;
  // Ready needs the reference point this close to the path and the heading this close to the
  // path's (lmpc-ecu --ready-distance-m, --ready-heading-deg).
  Scalar ready_distance_m = 1;
  Scalar ready_heading_rad = degToRad(15);
  std::uint8_t route_id = 0;  // reported in ControllerDiag (lmpc-ecu --route-id)
  // lmpc-ecu without --path: the loop starts without a route (an unloaded start-up path is not a
  // fault) and waits in Standby, NotReadyReasons bit 2 and RouteStatus.NoRoute, until a route
  // received over CAN is adopted (docs/integration.md, "Routes from a planner").
  bool wait_for_route = false;
  // The GNSS frame epoch (GNSS_Heading.FrameEpoch) the start-up route is in (lmpc-ecu
  // --frame-epoch); routes over CAN say theirs in RouteHeader.FrameEpoch (docs/can.md).
  std::uint8_t frame_epoch = 0;
};

// At or below this measured speed the car is at a standstill (ResetSafeStop, the exit).
inline constexpr Scalar kStandstill_mps = static_cast<Scalar>(0.1);
// Ready needs a complete GNSS fix and an odometry frame at most this many periods old (one lost
// or late frame does not toggle Ready), and an Engage edge while Ready engages in the first of
// this many periods that brings a fresh fix and odometry (the estimator starts on a fresh fix).
inline constexpr int kReadyInputPeriods = 2;
// The same in time: two control periods, and at least two periods of the slowest input the ECU
// is made for (kInputTiming, 10 Hz), so that a 10 Hz receiver keeps Ready at a 20 ms loop.
constexpr std::uint64_t readyInputAge_us(std::uint64_t control_period_us) {
  const std::uint64_t by_rate = kReadyInputPeriods * std::uint64_t{kInputTiming[0].period_ms} * 1000u;
  return kReadyInputPeriods * control_period_us > by_rate ? kReadyInputPeriods * control_period_us : by_rate;
}
inline constexpr int kEngagePendingPeriods = 3;
// The same in periods of a loop: at least kEngagePendingPeriods, and as many as Ready's input
// age spans (readyInputAge_us), so that an Engage edge finds a fresh fix of a 10 Hz receiver at
// a 20 ms loop (10 periods there; 3 at 100 ms). With 3 periods at 20 ms an edge 60 ms or more
// before the next fix was refused: 49 of 50 presses on vcan0 (docs/vehicle.md).
constexpr int engagePendingPeriods(std::uint64_t control_period_us) {
  const std::uint64_t n = (readyInputAge_us(control_period_us) + control_period_us - 1) / control_period_us;
  return n > static_cast<std::uint64_t>(kEngagePendingPeriods) ? static_cast<int>(n) : kEngagePendingPeriods;
}
static_assert(engagePendingPeriods(100000) == 3 && engagePendingPeriods(20000) == 10,
              "3 periods at 100 ms, 200 ms at 20 ms");

// The configuration of each mode, as tools/sim's controllers of the same name use it. The
// antenna's place is installation data, the same for every mode.
inline LoopConfig loopConfigFor(ControllerMode mode) {
  LoopConfig c;
  c.mode = mode;
  if (mode != ControllerMode::Lmpc) {
    c.mpc = MpcConfig{};  // the paper's weights, no delay compensation
    c.mpc.reference_point_m = kDefaultReferencePoint_m;
    c.supervisor.mode = SupervisorMode::Paper;
    c.adaptation.enabled = false;
  }
  return c;
}

inline const char* toString(ControllerMode m) {
  switch (m) {
    case ControllerMode::Lmpc: return "lmpc";
    case ControllerMode::LmpcPaper: return "lmpc-paper";
    case ControllerMode::Mpc: return "mpc";
  }
  return "?";
}

// Why the safe stop latched (the first cause wins; reported by safeStopCause()).
enum class SafeStopCause : std::uint8_t {
  None = 0, OdometryTimeout, DeadReckonBudget, StepFailed, TimeJump, External, BusOff, RequestTimeout,
  TransmitGate,  // the transmit gate refused a frame while engaged (transmit_gate.hpp)
  Count  // the number of causes, for tables indexed by cause
};
inline constexpr int kSafeStopCauses = static_cast<int>(SafeStopCause::Count);

// What each cause means, in logs and tables (lmpc-ecu, lmpc_longrun).
inline const char* toString(SafeStopCause c) {
  switch (c) {
    case SafeStopCause::None: return "none";
    case SafeStopCause::OdometryTimeout: return "odometry timeout";
    case SafeStopCause::DeadReckonBudget: return "dead-reckoning budget spent (GNSS lost or drifted)";
    case SafeStopCause::StepFailed: return "controller step failed";
    case SafeStopCause::TimeJump: return "time jump";
    case SafeStopCause::External: return "stop requested";
    case SafeStopCause::BusOff: return "CAN bus-off (commands were lost)";
    case SafeStopCause::RequestTimeout: return "VehicleRequest lost while engaged";
    case SafeStopCause::TransmitGate: return "transmit gate refused a frame";
    case SafeStopCause::Count: break;
  }
  return "?";
}

// MaxQpIterations: the QP's compile-time cap (a tiny one forces cap hits in the fault suite).
template <class Dims, class PathT, int MaxQpIterations = 100>
class ControlLoop {
 public:
  static constexpr Scalar kPeriod_s = Dims::kPeriod_s;
  static constexpr std::uint16_t kPeriodMs = static_cast<std::uint16_t>(Dims::kPeriodUs / 1000);
  static_assert(Dims::kPeriodUs % 1000 == 0 && kPeriodMs >= 1 && kPeriodMs <= 255,
                "the Heartbeat carries the period in whole ms, 1..255");

  // path must outlive the loop and be loaded (or, with cfg.wait_for_route, may be unloaded: no
  // route until adoptRoute()); an invalid configuration or an unloaded path without
  // wait_for_route puts the loop in EcuState::Fault, where it never sends a command.
  ControlLoop(const LoopConfig& cfg, const PathT& path, const hal::MonotonicClock& clock)
      : cfg_(cfg),
        path_(&path),
        clock_(clock),
        lmpc_(cfg.mpc, cfg.supervisor, cfg.adaptation),
        gate_(gateTableFor(cfg.limits, static_cast<double>(Dims::kPeriodUs) / 1e6)) {
    lmpc_.setSupervision(cfg.mode != ControllerMode::Mpc);
    refusal_ = validateLoopConfig(cfg);  // every parameter table and the rules between them
    config_ok_ = (path.loaded() || cfg.wait_for_route) && refusal_.ok() && limitsValid(cfg.limits, cfg.mpc) &&
                 cfg.mpc.reference_point_m <= kMaxReferencePoint_m;
    budget_us_ = cfg.limits.step_budget_us != 0 ? cfg.limits.step_budget_us
                                                : static_cast<std::uint32_t>(Dims::kPeriodUs);
    max_gap_us_ = cfg.limits.max_step_gap_us != 0 ? cfg.limits.max_step_gap_us
                                                  : std::uint64_t{inputs_.timeoutMs(InputId::Odometry)} * 1000u;
  }

  // A received frame with the HAL's receive stamp (frame.stamp_us), or with rx_us, its arrival
  // on the loop's monotonic clock (docs/integration.md, "Timing contract").
  void onFrame(const hal::CanFrame& frame) { inputs_.onFrame(frame, counters_); }
  void onFrame(const hal::CanFrame& frame, std::uint64_t rx_us) { inputs_.onFrame(frame, rx_us, counters_); }

  // The bus's counters after a receive pass (app::reportBusState). A new bus-off event means
  // command frames were lost for an unknown time and the actuators may have fallen back on their
  // own command timeouts: an active loop latches a safe stop (docs/can.md). Counted always.
  void onBusState(const hal::CanCounters& bus) {
    if (bus.bus_off != bus_off_seen_) {
      const std::uint32_t events = bus.bus_off - bus_off_seen_;  // unsigned: wraps correctly
      bus_off_seen_ = bus.bus_off;
      counters_.bus_off = UINT32_MAX - counters_.bus_off < events ? UINT32_MAX : counters_.bus_off + events;
      if (active_) latch(SafeStopCause::BusOff);
    }
    in_bus_off_ = bus.in_bus_off;
  }

  // The only way out of a latched safe stop besides a restart: back to Standby, the Lmpc is
  // re-initialised from the next complete input set. The counters are kept. Called at a
  // standstill after a stop, the next engagement restarts from the pose carried through it (as
  // ResetSafeStop does; see pose_carried_).
  void reset() {
    pose_carried_ = safe_stop_ && active_ && steps_active_ > 0;
    active_ = false;
    safe_stop_ = false;
    route_complete_ = false;
    cause_ = SafeStopCause::None;
    fallback_run_ = 0;
    inputs_.clearValues();
    have_u_ = false;
    steps_active_ = 0;
    engage_pending_ = 0;
  }

  // Latches a safe stop from outside (e.g. the program is asked to stop).
  void requestSafeStop() { latch(SafeStopCause::External); }

  // The last output of a program that stops (docs/integration.md): no command frames and no
  // ControllerStatus, only the ControllerDiag and a Heartbeat with EcuState Released. The loop is disengaged; call it once,
  // after the stop ramp, as the last thing sent.
  const StepOutput& release(std::uint64_t now_us) {
    disengage();
    StepOutput& out = out_;
    out = StepOutput{};
    ControllerReport rep;
    rep.state = protocol::EcuState::Released;
    rep.safe_stop = safe_stop_;
    rep.not_ready_reasons = last_reasons_;
    rep.lateral_error_m = rep.heading_error_rad = std::numeric_limits<double>::quiet_NaN();
    rep.route_id = cfg_.route_id;
    rep.uptime_ms = static_cast<std::uint32_t>((now_us > start_us_ ? now_us - start_us_ : 0) / 1000u);
    rep.period_ms = kPeriodMs;
    rep.bus_off_count = counters_.bus_off > 255u ? 255u : static_cast<std::uint8_t>(counters_.bus_off);
    rep.heartbeat_due = true;
    rep.status_due = false;
    encodeOutputs(rep, tx_, counters_, out);
    gate_.newPeriod(out.send_commands);
    return out;
  }

  const StepOutput& step(std::uint64_t now_us) {
    const std::uint64_t t0_us = clock_.now_us();
    StepOutput& out = out_;
    out = StepOutput{};
    checkTime(now_us);
    InputSnapshot in = inputs_.take(now_us, active_, counters_);
    pairFrame(in, now_us);  // a fix of a re-anchored GNSS frame, into the route's (docs/can.md, "Frame epochs")
    const RequestSnapshot rq = inputs_.takeRequest(now_us);
    last_in_ = in;
    if (!have_start_) {
      start_us_ = now_us;
      have_start_ = true;
    }
    const bool request_lost = rq.ever && !rq.present;
    if (rq.timed_out_now) bump(counters_.request_timeouts);
    lifecycleRequests(in, rq);
    if (active_ && request_lost) latch(SafeStopCause::RequestTimeout);  // the vehicle side is gone

    // Not engaged: the fix against the path decides Ready (engaged: see below).
    const bool was_active = active_;
    // The pose carried through a stop holds while the car stands (no odometry: unknown, dropped).
    const bool standing =
        in.odometry_recent && in.odometry.valid && std::fabs(in.odometry.wheel_speed_mps) <= kStandstill_mps;
    if (!active_ && !standing) pose_carried_ = false;
    Geometry geo = was_active ? Geometry{} : geometry(in);
    std::uint8_t reasons = was_active ? 0 : notReadyReasons(in, rq, geo);
    const bool ready = config_ok_ && !was_active && reasons == 0;
    if (!active_ && config_ok_) {
      if (cfg_.auto_engage) {
        // The behaviour before the lifecycle: fresh inputs engage, no geometry check.
        if (in.gnss_fresh && in.odometry_recent && !rq.driver_override && !request_lost && hasRoute())
          activate(in, now_us);
      } else {
        productEngage(in, rq, ready, now_us);
      }
    }
    // Still not engaged (the step that engages gives its sample to the controller instead).
    if (!active_) observeWhileDisengaged(in, now_us);

    ControllerReport rep;
    rep.fault_flags = static_cast<std::uint8_t>(faultFlags(in) | takeGateFlag());
    rep.request_timeout = cfg_.auto_engage ? request_lost : !rq.present;  // the product: from the start
    rep.request_rejected = rq.rejected;
    rep.route_id = cfg_.route_id;
    const ModelCorrection& mc = lmpc_.adaptation().correction();
    rep.steer_offset_rad = static_cast<double>(mc.steer_offset_rad);
    rep.steer_offset_identified = mc.steer_offset_identified;
    rep.steer_offset_at_bound = mc.steer_offset_at_bound;
    const Scalar cap = windowCap(cruiseCap(rq));
    rep.speed_limited = cruiseCap(rq) < cfg_.v_ref_mps;
    if (!config_ok_) {
      rep.state = protocol::EcuState::Fault;
    } else if (!active_) {
      rep.state = ready ? protocol::EcuState::Ready : protocol::EcuState::Standby;
    } else {
      runController(in, cap, rep, now_us);
      // Engaged: the errors of this step's estimate; the reasons say what would keep a new
      // engagement from Ready now (Engage is not "held" while engaged).
      geo = geometry(in);
      reasons = static_cast<std::uint8_t>(notReadyReasons(in, rq, geo) & ~protocol::not_ready::kEngageHeld);
      out.command = u_sent_;
      out.send_commands = true;
      rep.state = safe_stop_ ? protocol::EcuState::SafeStop
                             : (route_complete_ ? protocol::EcuState::RouteComplete : protocol::EcuState::Active);
      rep.verdict = safe_stop_ ? protocol::Verdict::SafeStop
                               : (last_.verdict.drifted ? protocol::Verdict::DeadReckoning : protocol::Verdict::Trusted);
    }
    last_reasons_ = reasons;
    rep.not_ready_reasons = reasons;
    rep.lateral_error_m = static_cast<double>(geo.lateral_m);
    rep.heading_error_rad = static_cast<double>(geo.heading_err_rad);
    rep.safe_stop = safe_stop_;
    const std::uint64_t t1_us = clock_.now_us();
    const std::uint64_t dt_us = t1_us > t0_us ? t1_us - t0_us : 0;
    rep.step_time_us = dt_us > 65535u ? 65535u : static_cast<std::uint32_t>(dt_us);
    if (dt_us > budget_us_) {
      bump(counters_.overruns);
      rep.fault_flags |= protocol::fault::kOverrun;
    }
    rep.uptime_ms = static_cast<std::uint32_t>((now_us > start_us_ ? now_us - start_us_ : 0) / 1000u);
    rep.period_ms = kPeriodMs;
    rep.bus_off_count = counters_.bus_off > 255u ? 255u : static_cast<std::uint8_t>(counters_.bus_off);
    rep.heartbeat_due = steps_ % (protocol::kHeartbeatPeriodMs / kPeriodMs) == 0;
    encodeOutputs(rep, tx_, counters_, out);
    gate_.newPeriod(out.send_commands);
    ++steps_;
    last_step_us_ = now_us;
    have_step_us_ = true;
    return out;
  }

  void countTxFailure() { bump(counters_.tx_failed); }

  // app::sendOutputs asks this for every frame just before CanBus::send: the transmit gate's
  // verdict (transmit_gate.hpp). A refused frame is not sent; it is counted (tx_refused, and by
  // verdict in transmitGate().counts()), reported as FaultFlags.CommandRejected in the next
  // ControllerStatus, and while engaged it latches a safe stop (SafeStopCause::TransmitGate).
  bool admitForSend(const hal::CanFrame& f) {
    if (gate_.check(f) == GateVerdict::Pass) return true;
    bump(counters_.tx_refused);
    gate_refused_ = true;
    if (active_) latch(SafeStopCause::TransmitGate);
    return false;
  }
  // f was admitted and CanBus::send took it: the gate's reference for the next frame of its id.
  void onSent(const hal::CanFrame& f) { gate_.sent(f); }
  const TransmitGate& transmitGate() const { return gate_; }

  const FaultCounters& counters() const { return counters_; }
  // The route receiver (route_receiver.hpp) counts its refusals into the loop's counters.
  FaultCounters& faultCounters() { return counters_; }

  // A route received at run time, between two steps (never inside one): the next step follows
  // it. path must stay valid and unchanged while in force (RouteReceiver's buffers do). The MPC's
  // warm start, plan and route progress are re-seeded: the next step projects the car onto the
  // new path by a search over all of it along the car's heading (a window of a long route:
  // where the car is on it; a re-anchored frame: the new coordinates). An unloaded path is
  // refused (false) and the route in force is kept.
  // frame_epoch: the GNSS frame epoch of its points (RouteHeader.FrameEpoch; -1: the frame of the
  // route in force). A route of another epoch than the route in force is adopted when the loop is
  // not engaged, or once a fix of that epoch measured the offset between the two frames
  // (canAdoptFrame()); then the loop's state moves into the new frame with it (Lmpc::moveFrame)
  // and fixes of that epoch are used as they are again.
  bool adoptRoute(const PathT& path, std::uint8_t route_id, Scalar window_start_m, bool more_follows,
                  int frame_epoch = -1) {
    if (!path.loaded()) return false;
    if (frame_epoch >= 0 && !canAdoptFrame(static_cast<std::uint8_t>(frame_epoch))) return false;
    if (frame_epoch >= 0 && static_cast<std::uint8_t>(frame_epoch) != route_epoch_) {
      if (engagedEstimate()) {
        lmpc_.moveFrame(remap_dx_m_, remap_dy_m_);
        for (State* s : {&last_.estimate, &last_.verdict.estimate}) {
          (*s)(kX) += remap_dx_m_;
          (*s)(kY) += remap_dy_m_;
        }
        bump(counters_.frame_moves);
      }
      route_epoch_ = static_cast<std::uint8_t>(frame_epoch);
      remap_known_ = false;
    }
    path_ = &path;
    cfg_.route_id = route_id;
    window_start_m_ = window_start_m;
    more_follows_ = more_follows;
    route_complete_ = false;
    lmpc_.newRoute();
    ++routes_adopted_;
    return true;
  }
  const PathT& path() const { return *path_; }
  // Whether a route of this frame epoch can be taken now (adoptRoute): the route's own epoch, or
  // not engaged (no state to move), or the offset to it measured from a fix of that epoch.
  bool canAdoptFrame(std::uint8_t frame_epoch) const {
    return frame_epoch == route_epoch_ || !engagedEstimate() || (remap_known_ && remap_epoch_ == frame_epoch);
  }
  std::uint8_t frameEpoch() const { return route_epoch_; }  // of the route in force
  // A route is in force (false only while a loop with wait_for_route has not adopted one yet).
  bool hasRoute() const { return path_->loaded(); }
  Scalar windowStart_m() const { return window_start_m_; }
  bool moreFollows() const { return more_follows_; }
  std::uint32_t routesAdopted() const { return routes_adopted_; }
  // The car along the whole route (the window's start plus its arc length in the window) and the
  // route left ahead of it in the window (a lap: its length), from the last step's projection.
  Scalar routeProgress_m() const { return window_start_m_ + lastArcLength_m(); }
  Scalar windowAhead_m() const {
    return path_->closed() ? path_->length_m() : path_->length_m() - lastArcLength_m();
  }
  const InputStage& inputs() const { return inputs_; }
  const LmpcStepResult& lastResult() const { return last_; }
  const Lmpc<Dims, MaxQpIterations>& lmpc() const { return lmpc_; }
  const Input& lastCommand() const { return u_sent_; }
  bool active() const { return active_; }
  bool safeStopLatched() const { return safe_stop_; }
  bool routeComplete() const { return route_complete_; }
  SafeStopCause safeStopCause() const { return cause_; }
  bool configValid() const { return config_ok_; }
  // What the configuration check refused (ok(): nothing; an unloaded path is configValid() false).
  const params::Refusal& configRefusal() const { return refusal_; }
  bool inBusOff() const { return in_bus_off_; }
  std::uint8_t notReadyReasons() const { return last_reasons_; }
  const InputSnapshot& lastInputs() const { return last_in_; }  // of the last step
  const LoopConfig& config() const { return cfg_; }

 private:
  void latch(SafeStopCause cause) {
    if (safe_stop_) return;
    safe_stop_ = true;
    cause_ = cause;
    bump(counters_.safe_stops);
  }

  // A clock that runs backwards, or a gap longer than the odometry timeout, leaves the estimate
  // and the actuators' last command of unknown age: fail closed.
  void checkTime(std::uint64_t now_us) {
    if (have_now_ && now_us < last_now_us_) {
      bump(counters_.time_backward);
      if (active_) latch(SafeStopCause::TimeJump);
    } else if (have_now_ && now_us - last_now_us_ > max_gap_us_) {
      bump(counters_.time_forward_jump);
      if (active_) latch(SafeStopCause::TimeJump);
    }
    last_now_us_ = now_us;
    have_now_ = true;
  }

  // First complete input set: the pose starts the estimator, the measured speed and steering
  // are the input "applied over the last period".
  void activate(const InputSnapshot& in, std::uint64_t now_us) {
    if (pose_carried_) {
      if (lmpc_.restart(fixAtStep(in))) bump(counters_.restarts_carried);
    } else {
      lmpc_.reset(fixAtStep(in));
    }
    pose_carried_ = false;
    Input measured(in.odometry.wheel_speed_mps, in.measured_steer_rad);
    if (!have_u_) {
      const Scalar l = cfg_.limits.steer_max_rad;
      u_sent_ = Input(clamp(measured(kV), cfg_.limits.speed_min_mps, cfg_.limits.speed_max_mps),
                      clamp(measured(kDelta), -l, l));
      if (!allFinite(u_sent_.data(), kNu)) u_sent_.setZero();
      have_u_ = true;
    }
    inputs_.restartTimeouts(now_us);
    gate_.newEngagement();  // the first commands start from the measurement
    have_odo_cmd_ = false;
    active_ = true;
    steps_active_ = 0;
    fallback_run_ = 0;
  }

  // Not engaged, the driver drives: each new odometry sample feeds the steering offset's
  // identification (Lmpc::observe), so that an engagement starts with the offset known.
  void observeWhileDisengaged(const InputSnapshot& in, std::uint64_t now_us) {
    if (!config_ok_ || !in.odometry_fresh || !in.odometry.valid) return;
    // The gap since the last sample, at most 1 s: a car that stood (or sent nothing) for a while
    // forgets no more than over one second of driving.
    std::uint64_t gap_us = have_observed_ && now_us > observed_us_ ? now_us - observed_us_ : Dims::kPeriodUs;
    if (gap_us > 1000000u) gap_us = 1000000u;
    lmpc_.observe(in.odometry, in.measured_steer_rad, static_cast<Scalar>(gap_us) / static_cast<Scalar>(1e6));
    observed_us_ = now_us;
    have_observed_ = true;
  }

  bool engagedEstimate() const { return active_ && steps_active_ > 0 && allFinite(last_.estimate.data(), kNx); }

  // Frame epochs (docs/can.md): the fix's GNSS frame against the route's. A fix of a newer epoch
  // (1..7 ahead, modulo 16) while engaged: its first one defines the offset between the frames
  // as the fix (moved to now) minus the estimate carried on to now, and it and the next ones
  // of that epoch are moved into the route's frame until the route of that epoch is adopted
  // (adoptRoute moves the loop's state by the same offset). A fix of any other epoch (older, or
  // newer while not engaged: nothing to measure against) is not used: counted, and not Ready.
  // The estimate is carried over the time since the last step (a late step is not one period).
  void pairFrame(InputSnapshot& in, std::uint64_t now_us) {
    if (in.fix_age_us == UINT64_MAX || in.fix_frame_epoch == route_epoch_) return;
    const std::uint8_t e = in.fix_frame_epoch;
    const int ahead = (e - route_epoch_ + 16) % 16;
    if (!(remap_known_ && remap_epoch_ == e) && in.gnss_fresh && ahead >= 1 && ahead <= 7 && engagedEstimate()) {
      const State now_fix = fixAtStep(in);
      const Odometry& o = in.odometry;
      const bool odo = in.odometry_recent && odometryUsable(o);
      const Scalar v = odo ? o.wheel_speed_mps : u_sent_(kV);
      const Scalar r = odo ? o.yaw_rate_rps : KinematicBicycle{cfg_.mpc.wheelbase_m}.yawRate(u_sent_);
      const Scalar dt_s = have_step_us_ && now_us > last_step_us_
                              ? static_cast<Scalar>(now_us - last_step_us_) * static_cast<Scalar>(1e-6)
                              : kPeriod_s;
      const State pred = propagatePose(last_.estimate, cfg_.mpc.reference_point_m, v, r, dt_s);
      if (allFinite(now_fix.data(), kNx) && allFinite(pred.data(), kNx)) {
        remap_dx_m_ = now_fix(kX) - pred(kX);
        remap_dy_m_ = now_fix(kY) - pred(kY);
        remap_epoch_ = e;
        remap_known_ = true;
        bump(counters_.frame_reanchors);
      }
    }
    if (remap_known_ && remap_epoch_ == e) {
      for (State* s : {&in.gnss_pose, &in.last_fix_pose}) {
        (*s)(kX) -= remap_dx_m_;
        (*s)(kY) -= remap_dy_m_;
      }
      return;
    }
    if (in.gnss_fresh) bump(counters_.frame_epoch_unpaired);
    in.gnss_fresh = false;  // a fix in a frame the route is not in: as a missing one
    in.gnss_pose.setConstant(std::numeric_limits<Scalar>::quiet_NaN());
    in.fix_age_us = UINT64_MAX;  // no fix to judge Ready by
  }

  struct Geometry {
    bool known = false;
    Scalar lateral_m = std::numeric_limits<Scalar>::quiet_NaN();
    Scalar heading_err_rad = std::numeric_limits<Scalar>::quiet_NaN();
  };

  // Distance and heading of a pose at the reference point (the GNSS antenna, whose path the
  // route is) to the path. Engaged: the controller's estimate, searched around its last segment.
  // Otherwise the fresh fix over the whole route: first among the segments that run within
  // 90 deg of the heading (where the route passes twice, the branch the car drives along); when
  // none of those is within the ready distance, the nearest segment of any direction, so that a
  // car facing backwards on the path is reported as a heading error, not as off the path.
  Geometry geometry(const InputSnapshot& in) const {
    Geometry g;
    if (!path_->loaded()) return g;
    const bool engaged_pose = active_ && steps_active_ > 0 && allFinite(last_.estimate.data(), kNx);
    // (steps_active_ > 0: the estimate is this engagement's)
    const State pose = engaged_pose ? last_.estimate : in.last_fix_pose;
    if (!engaged_pose && !fixRecent(in)) return g;
    if (!allFinite(pose.data(), kNx)) return g;
    PathProjection p;
    if (engaged_pose) {
      p = path_->project(pose(0), pose(1), last_.mpc.projection.segment, cfg_.mpc.search_window_segments);
    } else {
      p = path_->project(pose(0), pose(1), 0, path_->size(), std::cos(pose(2)), std::sin(pose(2)));
      if (p.segment < 0 || !(std::fabs(p.lateral_m) <= cfg_.ready_distance_m)) p = path_->projectGlobal(pose(0), pose(1));
    }
    if (p.segment < 0) return g;
    g.known = true;
    g.lateral_m = p.lateral_m;
    g.heading_err_rad = wrapAngle(pose(2) - path_->sampleAt(p.s_m).heading_rad);
    return g;
  }

  // Every reason that keeps the loop from Ready (protocol::not_ready bits).
  std::uint8_t notReadyReasons(const InputSnapshot& in, const RequestSnapshot& rq, const Geometry& geo) const {
    namespace nr = protocol::not_ready;
    std::uint8_t r = 0;
    if (!fixRecent(in)) r |= nr::kGnss;
    if (in.odometry_age_us > readyInputAge_us(Dims::kPeriodUs)) r |= nr::kOdometry;
    if (!hasRoute()) {
      r |= nr::kOffPath;  // no route yet (wait_for_route): there is no path to be on
    } else if (geo.known) {
      if (!(std::fabs(geo.lateral_m) <= cfg_.ready_distance_m)) r |= nr::kOffPath;
      if (!(std::fabs(geo.heading_err_rad) <= cfg_.ready_heading_rad)) r |= nr::kHeading;
    } else if (fixRecent(in)) {
      r |= nr::kOffPath;  // a fix but no path point to compare with
    }
    if (cfg_.auto_engage ? (rq.ever && !rq.present) : !rq.present) r |= nr::kNoRequest;
    if (rq.driver_override) r |= nr::kOverride;
    if (safe_stop_) r |= nr::kSafeStop;
    if (!cfg_.auto_engage && rq.present && rq.engage && !rq.engage_rise && engage_pending_ == 0) r |= nr::kEngageHeld;
    return r;
  }

  static bool fixRecent(const InputSnapshot& in) {
    return in.fix_age_us <= readyInputAge_us(Dims::kPeriodUs);
  }

  // An Engage edge while Ready engages at once when this period's fix and odometry are fresh,
  // or in the first such period within kEngagePendingPeriods while still Ready; otherwise it is
  // refused and counted. Engage released meanwhile cancels it.
  void productEngage(const InputSnapshot& in, const RequestSnapshot& rq, bool ready, std::uint64_t now_us) {
    if (rq.engage_rise) {
      if (ready) {
        engage_pending_ = engagePendingPeriods(Dims::kPeriodUs);
      } else {
        engage_pending_ = 0;
        bump(counters_.engage_refused);
        return;
      }
    }
    if (engage_pending_ == 0) return;
    if (!rq.present || !rq.engage) {
      engage_pending_ = 0;  // released before it took effect
    } else if (!ready) {
      engage_pending_ = 0;
      bump(counters_.engage_refused);
    } else if (in.gnss_fresh && in.odometry_recent) {
      engage_pending_ = 0;
      activate(in, now_us);
    } else if (--engage_pending_ == 0) {
      bump(counters_.engage_refused);
    }
  }

  // DriverOverride and Engage = 0 disengage at once (no command frame this step); ResetSafeStop
  // clears a latched stop only at a standstill.
  void lifecycleRequests(const InputSnapshot& in, const RequestSnapshot& rq) {
    if (active_ && rq.present && rq.driver_override) {
      disengage();
      bump(counters_.driver_overrides);
    } else if (active_ && !cfg_.auto_engage && rq.present && !rq.engage) {
      disengage();
      bump(counters_.disengages);
    }
    if (rq.present && rq.reset_rise && safe_stop_) {
      const bool standstill = in.odometry.valid && std::fabs(in.odometry.wheel_speed_mps) <= kStandstill_mps &&
                              (!active_ || u_sent_(kV) <= 0);
      if (standstill) {
        pose_carried_ = active_ && steps_active_ > 0;
        disengage();
        safe_stop_ = false;
        cause_ = SafeStopCause::None;
        fallback_run_ = 0;
        bump(counters_.safe_stop_resets);
      } else {
        bump(counters_.reset_refused);
      }
    }
  }

  // Back to not engaged: no more command frames; the next engagement starts the estimator and
  // u(k-1) from the measurements again. A latched safe stop stays latched.
  void disengage() {
    active_ = false;
    engage_pending_ = 0;
    route_complete_ = false;
    have_u_ = false;
    steps_active_ = 0;
  }

  // A window of a longer route (more_follows_): the speed that still stops at the window's end at
  // the safe-stop deceleration. The planner keeps the next window ahead (RouteStatus.WindowAhead)
  // and this never binds; a planner that falls behind gets a car that stops at the end of what it
  // was given and goes on once the next window is adopted.
  Scalar windowCap(Scalar v) const {
    if (!more_follows_ || path_->closed()) return v;
    const Scalar ahead = windowAhead_m() - kWindowEndMargin_m;
    const Scalar stop = ahead > 0 ? std::sqrt(2 * cfg_.limits.safe_stop_decel_mps2 * ahead) : Scalar(0);
    return stop < v ? stop : v;
  }
  static constexpr Scalar kWindowEndMargin_m = 2;

  // The cruise speed, capped by a present VehicleRequest.SpeedLimit.
  Scalar cruiseCap(const RequestSnapshot& rq) const {
    Scalar v = cfg_.v_ref_mps;
    if (rq.present && rq.speed_limit_mps < v) v = rq.speed_limit_mps > cfg_.mpc.speed_min_mps ? rq.speed_limit_mps : cfg_.mpc.speed_min_mps;
    return v;
  }

  // This step's fix moved from its receive instant to now over its age (gnss_age_us): with the
  // odometry's speed and yaw rate when it is at most its max age old, otherwise with the last
  // command through the model (as the supervisor predicts without odometry). NaN when not fresh.
  State fixAtStep(const InputSnapshot& in, const Odometry& odo_now) const {
    if (!in.gnss_fresh) return in.gnss_pose;
    const Scalar age_s = static_cast<Scalar>(in.gnss_age_us) * static_cast<Scalar>(1e-6);
    // A channel the odometry monitor blamed (last step's verdict) is not used: the command is.
    const std::uint8_t bad = last_.odometry_faults;
    const bool odo = in.odometry_recent && odometryUsable(odo_now);
    const Scalar v = odo && (bad & odometry_fault::kWheelSpeed) == 0 ? odo_now.wheel_speed_mps : u_sent_(kV);
    const Scalar r = odo && (bad & odometry_fault::kYawRate) == 0
                         ? odo_now.yaw_rate_rps
                         : KinematicBicycle{cfg_.mpc.wheelbase_m}.yawRate(u_sent_);
    return propagatePose(in.gnss_pose, cfg_.mpc.reference_point_m, v, r, age_s);
  }
  State fixAtStep(const InputSnapshot& in) const { return fixAtStep(in, in.odometry); }

  // The odometry of this step. A frame new this period is used as it is, and the model's yaw rate
  // of the command in force when it was sampled is kept. A loop faster than the odometry's 10 Hz
  // (kInputTiming) has steps without a new frame by design: there its yaw rate is carried on by
  // the change of that model yaw rate since, so the steering the loop commanded after the sample
  // is not lost until the next frame. At the 100 ms period a step without a frame is a loss and
  // the value is held (the commanded change leads a lagging car's yaw rate: the faults suite's
  // reorder case dead-reckons at 50 km/h with it).
  // A road-wheel angle older than this is not the actuator's state at the step (its lag is
  // ~0.1 s): the prediction starts from the commanded angle instead (as without a measurement).
  static constexpr std::uint64_t kMaxSteerAge_us = 50000;
  static constexpr bool kOdometrySlowerThanLoop =
      static_cast<std::uint64_t>(Dims::kPeriodUs) < std::uint64_t{kInputTiming[2].period_ms} * 1000u;
  Odometry odometryAtStep(const InputSnapshot& in) {
    Odometry o = in.odometry;
    if (!kOdometrySlowerThanLoop) return o;
    const Scalar r_cmd = KinematicBicycle{cfg_.mpc.wheelbase_m}.yawRate(u_sent_);
    if (in.odometry_fresh) {
      odo_cmd_yaw_rps_ = r_cmd;
      have_odo_cmd_ = std::isfinite(r_cmd);
    } else if (have_odo_cmd_ && in.odometry_recent && odometryUsable(o) && std::isfinite(r_cmd)) {
      o.yaw_rate_rps += r_cmd - odo_cmd_yaw_rps_;
    }
    return o;
  }

  void runController(const InputSnapshot& in, Scalar cruise_mps, ControllerReport& rep, std::uint64_t now_us) {
    if (in.odometry_timeout) latch(SafeStopCause::OdometryTimeout);
    // No fix this step: between two fixes of a slower GNSS (predicted, not drift), or one was
    // due (lost, rejected, timed out, too old: dead reckoning as a drift).
    const FixInput fix_in = !in.gnss_fresh && in.gnss_between_fixes ? FixInput::NoNewFix : FixInput::Measured;
    if (!in.gnss_fresh) bump(fix_in == FixInput::NoNewFix ? counters_.gnss_between_steps : counters_.gnss_missing_steps);
    // In a safe stop the reference runs at the ramp's speed, so the horizon matches the car.
    const Scalar ramp_v = safeStopSpeed(cfg_.limits, u_sent_(kV), kPeriod_s);
    const Scalar v_ref = safe_stop_ ? ramp_v : cruise_mps;
    // The road-wheel angle travels in the odometry frame: stale with it.
    const Scalar steer_meas = in.odometry_fresh && in.odometry_age_us <= kMaxSteerAge_us
                                  ? in.measured_steer_rad
                                  : std::numeric_limits<Scalar>::quiet_NaN();
    Odometry odo = odometryAtStep(in);
    odo.fresh = in.odometry_fresh;  // a held sample is not compared with the fixes (OdometryMonitor)
    // The command acted since the previous step: a late wake-up or a skipped period is predicted
    // over its real length (the loop's timing contract, docs/integration.md).
    const Scalar elapsed_s = steps_active_ > 0 && now_us > last_control_step_us_
                                 ? static_cast<Scalar>(now_us - last_control_step_us_) / static_cast<Scalar>(1e6)
                                 : kPeriod_s;
    last_control_step_us_ = now_us;
    last_ = lmpc_.step(*path_, fixAtStep(in, odo), odo, u_sent_, v_ref, steer_meas, fix_in, elapsed_s);
    ++steps_active_;
    const MpcStepResult& m = last_.mpc;
    if (m.status != QpStatus::Solved) bump(counters_.qp_not_solved);
    if (m.projected) bump(counters_.projections);
    fallback_run_ = m.fallback ? fallback_run_ + 1 : 0;
    if (m.fallback) bump(counters_.qp_fallbacks);
    const bool finite = allFinite(m.u.data(), kNu);
    if (!finite || fallback_run_ >= cfg_.limits.max_consecutive_fallbacks) latch(SafeStopCause::StepFailed);
    if (last_.verdict.safe_stop_requested) latch(SafeStopCause::DeadReckonBudget);
    if (last_.verdict.has(drift_reason::kRestartUnconfirmed)) bump(counters_.restart_fixes_refused);
    // The end of an open route, reached at a standstill: hold there (speed 0, steering tracks).
    // A window of a longer route (more_follows_) is not its end: at a standstill there the MPC
    // holds the car (speed reference 0 at the end) until the next window is adopted.
    if (m.route_end && !more_follows_) route_complete_ = true;

    Input want = m.u;
    if (route_complete_) want(kV) = 0;
    if (safe_stop_) want(kV) = safeStopSpeed(cfg_.limits, u_sent_(kV), kPeriod_s);
    const LimitResult lim = limitCommand(cfg_.limits, want, u_sent_, kPeriod_s);
    if (lim.non_finite) bump(counters_.non_finite_commands);
    if (lim.clamped) bump(counters_.limit_clamps);
    u_sent_ = lim.u;  // fed back as u(k-1): what was really commanded

    rep.qp_status = static_cast<protocol::QpStatusCode>(m.status);
    rep.qp_iterations = m.iterations;
    // Odometry channels the controller no longer uses (docs/supervisor.md, "Odometry plausibility").
    const std::uint8_t odo_new = last_.odometry_faults_new;
    if ((odo_new & odometry_fault::kWheelSpeed) != 0) bump(counters_.wheel_speed_implausible);
    if ((odo_new & odometry_fault::kYawRate) != 0) bump(counters_.yaw_rate_implausible);
    if ((odo_new & odometry_fault::kSteerAngle) != 0) bump(counters_.steer_angle_implausible);
    rep.odometry_implausible = last_.odometry_faults != odometry_fault::kNone;
    rep.drift_reasons = static_cast<std::uint16_t>(last_.verdict.reasons & 0xFFu);
    const Scalar dr = last_.verdict.dead_reckon_time_s;
    rep.dead_reckoning_s = std::isfinite(dr) ? static_cast<double>(dr) : 0.0;
  }

  // FaultFlags.CommandRejected for a refusal of the gate since the last report, once.
  std::uint8_t takeGateFlag() {
    const bool refused = gate_refused_;
    gate_refused_ = false;
    return refused ? protocol::fault::kCommandRejected : 0;
  }

  std::uint8_t faultFlags(const InputSnapshot& in) const {
    std::uint8_t f = 0;
    if (active_ && in.gnss_timeout) f |= protocol::fault::kGnssTimeout;
    if (active_ && in.odometry_timeout) f |= protocol::fault::kOdometryTimeout;
    if (in.gnss_rejected) f |= protocol::fault::kGnssE2e;
    if (in.odometry_rejected) f |= protocol::fault::kOdometryE2e;
    return f;
  }

  Scalar lastArcLength_m() const {
    const Scalar s = last_.mpc.projection.s_m;
    return active_ && steps_active_ > 0 && std::isfinite(s) ? s : Scalar(0);
  }

  LoopConfig cfg_;
  std::uint8_t route_epoch_ = cfg_.frame_epoch;  // GNSS frame epoch of the route in force
  // The offset of a newer frame epoch's positions to the route's (pairFrame).
  bool remap_known_ = false;
  std::uint8_t remap_epoch_ = 0;
  Scalar remap_dx_m_ = 0, remap_dy_m_ = 0;
  std::uint64_t last_step_us_ = 0;  // now_us of the last step() (pairFrame's prediction)
  bool have_step_us_ = false;
  Scalar window_start_m_ = 0;
  bool more_follows_ = false;
  std::uint32_t routes_adopted_ = 0;
  const PathT* path_;  // the route in force: the start-up one, then each adopted one
  const hal::MonotonicClock& clock_;
  Lmpc<Dims, MaxQpIterations> lmpc_;
  InputStage inputs_;
  FaultCounters counters_;
  TxCounters tx_;
  StepOutput out_;
  TransmitGate gate_;
  bool gate_refused_ = false;  // a frame was refused since the last ControllerStatus was built
  LmpcStepResult last_;
  Input u_sent_ = Input::Zero();
  bool have_u_ = false;
  bool config_ok_ = false;
  params::Refusal refusal_;
  bool active_ = false;
  // A safe stop was cleared at a standstill (reset(), ResetSafeStop) and the car has stood since:
  // the Lmpc's estimate is where the car is, and the next engagement restarts from it
  // (Lmpc::restart) instead of taking that step's fix as the start.
  bool pose_carried_ = false;
  bool safe_stop_ = false;
  bool route_complete_ = false;
  SafeStopCause cause_ = SafeStopCause::None;
  int fallback_run_ = 0;
  std::uint32_t budget_us_ = 0;
  std::uint64_t max_gap_us_ = 0;
  std::uint64_t last_now_us_ = 0;
  bool have_now_ = false;
  std::uint64_t start_us_ = 0;
  bool have_start_ = false;
  std::uint64_t steps_ = 0;
  std::uint32_t bus_off_seen_ = 0;  // the HAL's bus_off count at the last onBusState()
  bool in_bus_off_ = false;
  std::uint8_t last_reasons_ = 0;
  int engage_pending_ = 0;  // periods left for an accepted Engage edge to find fresh inputs
  InputSnapshot last_in_;
  Scalar odo_cmd_yaw_rps_ = 0;  // model yaw rate of the command when the odometry was sampled
  bool have_odo_cmd_ = false;
  std::uint64_t steps_active_ = 0;  // controller steps since the last activation
  std::uint64_t last_control_step_us_ = 0;  // now_us of the last controller step
  std::uint64_t observed_us_ = 0;   // step of the last odometry sample observed while disengaged
  bool have_observed_ = false;
};

}  // namespace lmpc::app
