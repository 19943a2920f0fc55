#include "app/output_stage.hpp"

namespace lmpc::app {

namespace {

template <class Msg>
void push(const Msg& msg, std::uint8_t& counter, FaultCounters& c, StepOutput& out, bool& rejected) {
  const protocol::EncodeResult e = protocol::encode(msg, counter);
  if (e.status != protocol::Status::Ok) {
    bump(c.command_rejected);
    rejected = true;
    return;
  }
  counter = protocol::nextCounter(counter);
  if (out.frame_count < kMaxOutputFrames) out.frames[out.frame_count++] = e.frame;
}

std::uint16_t saturate(int v, int hi) { return static_cast<std::uint16_t>(v < 0 ? 0 : (v > hi ? hi : v)); }

// Inside [-lim, lim]; NaN (unknown) as 0.
double saturateSigned(double v, double lim) {
  if (!(v == v)) return 0.0;
  return v > lim ? lim : (v < -lim ? -lim : v);
}

}  // namespace

void encodeOutputs(const ControllerReport& rep, TxCounters& tx, FaultCounters& c, StepOutput& out) {
  bool rejected = false;
  if (out.send_commands) {
    push(protocol::SteeringCommand{static_cast<double>(out.command(kDelta))}, tx.steering, c, out, rejected);
    push(protocol::SpeedCommand{static_cast<double>(out.command(kV))}, tx.speed, c, out, rejected);
  }
  protocol::ControllerDiag& d = out.diag;
  d.state = rep.state;
  d.not_ready_reasons = rep.not_ready_reasons;
  d.lateral_error_m = saturateSigned(rep.lateral_error_m, 32.767);
  d.heading_error_rad = saturateSigned(rep.heading_error_rad, 3.142);
  d.request_timeout = rep.request_timeout;
  d.request_rejected = rep.request_rejected;
  d.speed_limited = rep.speed_limited;
  d.route_id = rep.route_id;
  bool diag_rejected = false;
  push(d, tx.diag, c, out, diag_rejected);
  protocol::ControllerStatus& s = out.status;
  s.verdict = rep.verdict;
  s.safe_stop_request = rep.safe_stop;
  s.qp_status = rep.qp_status;
  s.fault_flags = static_cast<std::uint8_t>(rep.fault_flags | (rejected ? protocol::fault::kCommandRejected : 0));
  s.drift_reasons = static_cast<std::uint16_t>(rep.drift_reasons & 0xFFu);
  const double dr = rep.dead_reckoning_s;
  s.dead_reckoning_s = dr > 12.75 ? 12.75 : (dr > 0 ? dr : 0.0);
  s.qp_iterations = saturate(rep.qp_iterations, 127);
  s.odometry_implausible = rep.odometry_implausible;
  s.step_time_us = rep.step_time_us > 65535u ? 65535u : rep.step_time_us;
  bool status_rejected = false;
  if (rep.status_due) push(s, tx.status, c, out, status_rejected);
  protocol::ModelStatus& m = out.model;
  m.steer_offset_rad = saturateSigned(rep.steer_offset_rad, 0.2);
  m.steer_offset_identified = rep.steer_offset_identified;
  m.steer_offset_at_bound = rep.steer_offset_at_bound;
  if (rep.status_due) push(m, tx.model, c, out, status_rejected);
  if (rep.heartbeat_due) {
    protocol::Heartbeat hb;
    hb.state = rep.state;
    hb.uptime_ms = rep.uptime_ms;
    hb.control_period_ms = rep.period_ms;
    hb.bus_off_count = rep.bus_off_count;
    push(hb, tx.heartbeat, c, out, status_rejected);
  }
  out.state = rep.state;
}

}  // namespace lmpc::app
