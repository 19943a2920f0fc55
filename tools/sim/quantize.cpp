#include "sim/quantize.hpp"

#include "app/output_stage.hpp"

#include <stdexcept>
#include <string>

namespace lmpc::sim {

namespace {

template <class Msg>
Msg roundTripOf(const Msg& m) {
  const protocol::EncodeResult e = protocol::encode(m, 0);
  if (e.status != protocol::Status::Ok) {
    throw std::runtime_error(std::string("CAN codec refuses a ") + protocol::FrameOf<Msg>::spec.name +
                             " value (" + protocol::toString(e.status) + ")");
  }
  return protocol::decode<Msg>(e.frame).value;
}

class CanQuantized final : public SimController {
 public:
  explicit CanQuantized(std::unique_ptr<SimController> inner) : inner_(std::move(inner)) {}

  void reset(const State&, const Input&, double v_ref_mps) override {
    v_ref_ = v_ref_mps;
    started_ = false;
  }

  ControlOut step(const GnssMeasurement& gnss, const Odometry& odo, double t_s) override {
    GnssMeasurement g = gnss;
    Odometry o = odo;
    quantizeInputs(g, o);
    if (!started_) {  // the loop's activation (app/control_loop.hpp activate())
      inner_->reset(State(g.x_m, g.y_m, g.heading_rad), Input(o.wheel_speed_mps, o.steer_rad), v_ref_);
      started_ = true;
    }
    ControlOut c = inner_->step(g, o, t_s);
    const protocol::ControllerStatus s = roundTrip(statusFor(c));
    c.u(kDelta) = roundTrip(protocol::SteeringCommand{c.u(kDelta)}).steer_rad;
    c.u(kV) = roundTrip(protocol::SpeedCommand{c.u(kV)}).speed_mps;
    applyStatus(s, c);
    return c;
  }

  void dumpQp(std::ostream& os, int step) const override { inner_->dumpQp(os, step); }
  const MpcConfig& config() const override { return inner_->config(); }

 private:
  std::unique_ptr<SimController> inner_;
  double v_ref_ = 0;
  bool started_ = false;
};

}  // namespace

CanInputs toCanInputs(const GnssMeasurement& gnss, const Odometry& odo) {
  CanInputs in;
  in.position = protocol::GnssPosition{gnss.x_m, gnss.y_m, protocol::FixQuality::RtkFixed};
  in.heading = protocol::GnssHeading{gnss.heading_rad, 0.001, protocol::HeadingQuality::DualAntennaFixed};
  in.odometry = protocol::Odometry{odo.wheel_speed_mps, odo.yaw_rate_rps, odo.steer_rad};
  return in;
}

protocol::GnssPosition roundTrip(const protocol::GnssPosition& m) { return roundTripOf(m); }
protocol::GnssHeading roundTrip(const protocol::GnssHeading& m) { return roundTripOf(m); }
protocol::Odometry roundTrip(const protocol::Odometry& m) { return roundTripOf(m); }
protocol::SteeringCommand roundTrip(const protocol::SteeringCommand& m) { return roundTripOf(m); }
protocol::SpeedCommand roundTrip(const protocol::SpeedCommand& m) { return roundTripOf(m); }
protocol::ControllerStatus roundTrip(const protocol::ControllerStatus& m) { return roundTripOf(m); }

void quantizeInputs(GnssMeasurement& gnss, Odometry& odo) {
  const CanInputs in = toCanInputs(gnss, odo);
  const protocol::GnssPosition p = roundTrip(in.position);
  const protocol::GnssHeading h = roundTrip(in.heading);
  const protocol::Odometry o = roundTrip(in.odometry);
  gnss = GnssMeasurement{p.x_m, p.y_m, h.heading_rad};
  odo = Odometry{o.wheel_speed_mps, o.yaw_rate_rps, o.steer_rad};
}

protocol::ControllerStatus statusFor(const ControlOut& c) {
  app::ControllerReport rep;  // what the loop reports for a step (control_loop.hpp)
  rep.verdict = c.safe_stop ? protocol::Verdict::SafeStop
                            : (c.drift_flag ? protocol::Verdict::DeadReckoning : protocol::Verdict::Trusted);
  rep.safe_stop = c.safe_stop;
  rep.qp_status = static_cast<protocol::QpStatusCode>(c.qp_status);
  rep.drift_reasons = static_cast<std::uint16_t>(c.reason);
  rep.dead_reckoning_s = c.dead_reckoning_s;
  rep.qp_iterations = c.qp_iterations;
  rep.odometry_implausible = c.odo_faults != 0;
  // The status field as the firmware's output stage encodes it (saturations and all).
  app::TxCounters tx;
  app::FaultCounters counters;
  app::StepOutput out;
  app::encodeOutputs(rep, tx, counters, out);
  return out.status;
}

void applyStatus(const protocol::ControllerStatus& s, ControlOut& c) {
  c.drift_flag = s.verdict == protocol::Verdict::DeadReckoning;
  c.reason = s.drift_reasons;
  c.dead_reckoning_s = s.dead_reckoning_s;
  c.odo_faults = s.odometry_implausible ? (c.odo_faults != 0 ? c.odo_faults : 1u) : 0u;
  c.safe_stop = s.safe_stop_request;
  // NotRun (5) has no QpStatus; the harness only reads statuses of steps that sent commands.
  c.qp_status = s.qp_status == protocol::QpStatusCode::NotRun ? QpStatus::InvalidProblem
                                                               : static_cast<QpStatus>(s.qp_status);
  c.qp_iterations = s.qp_iterations;
}

std::unique_ptr<SimController> makeCanQuantized(std::unique_ptr<SimController> inner) {
  return std::make_unique<CanQuantized>(std::move(inner));
}

}  // namespace lmpc::sim
