// Test bench for the ControlLoop: a straight path, a kinematic car driven by the loop's
// commands, a sender that encodes GNSS and odometry frames, and decoders for the outputs.
#pragma once

#include <cmath>
#include <cstdint>
#include <memory>

#include "app/control_loop.hpp"
#include "control/route_conditioning.hpp"
#include "hal/manual_clock.hpp"
#include "protocol/messages.hpp"

namespace lmpc::app::test {

using BenchPath = ReferencePath<4096>;
using BenchLoop = ControlLoop<PaperDims, BenchPath>;
constexpr std::uint64_t kPeriodUs = PaperDims::kPeriodUs;

// The benches of the loop's control behaviour engage by themselves (lmpc-ecu --auto-engage);
// the lifecycle tests use LoopConfig{} (the product) and send VehicleRequest frames.
inline LoopConfig benchConfig() {
  LoopConfig c;
  c.auto_engage = true;
  return c;
}

// Encodes the inputs with one alive counter per frame, as the GNSS node and the gateway do.
struct FrameSource {
  std::uint8_t c_pos = 0, c_head = 0, c_odo = 0, c_req = 0;

  static hal::CanFrame stamped(protocol::EncodeResult e, std::uint64_t t_us) {
    e.frame.stamp_us = t_us;
    return e.frame;
  }
  hal::CanFrame position(double x_m, double y_m, std::uint64_t t_us,
                         protocol::FixQuality fix = protocol::FixQuality::RtkFixed) {
    const auto e = protocol::encode(protocol::GnssPosition{x_m, y_m, fix}, c_pos);
    c_pos = protocol::nextCounter(c_pos);
    return stamped(e, t_us);
  }
  hal::CanFrame heading(double phi_rad, std::uint64_t t_us, std::uint8_t frame_epoch = 0) {
    const auto e = protocol::encode(
        protocol::GnssHeading{wrapAngle(phi_rad), 0.001, protocol::HeadingQuality::DualAntennaFixed, frame_epoch},
        c_head);
    c_head = protocol::nextCounter(c_head);
    return stamped(e, t_us);
  }
  hal::CanFrame odometry(double v_mps, double yaw_rps, double steer_rad, std::uint64_t t_us) {
    const auto e = protocol::encode(protocol::Odometry{v_mps, yaw_rps, steer_rad}, c_odo);
    c_odo = protocol::nextCounter(c_odo);
    return stamped(e, t_us);
  }
  hal::CanFrame request(const protocol::VehicleRequest& r, std::uint64_t t_us) {
    const auto e = protocol::encode(r, c_req);
    c_req = protocol::nextCounter(c_req);
    return stamped(e, t_us);
  }
};

// Rear-axle kinematic bicycle that follows the commands exactly (no actuator lag).
struct Car {
  double x_m = 0, y_m = 0, phi_rad = 0, v_mps = 0, steer_rad = 0;
  double yawRate() const { return v_mps * std::tan(steer_rad) / 2.6; }
  void step(double v_cmd, double steer_cmd, double t_s) {
    v_mps = v_cmd;
    steer_rad = steer_cmd;
    const double w = yawRate();
    x_m += v_mps * std::cos(phi_rad + w * t_s / 2) * t_s;
    y_m += v_mps * std::sin(phi_rad + w * t_s / 2) * t_s;
    phi_rad = wrapAngle(phi_rad + w * t_s);
  }
};

struct Decoded {
  bool has_steer = false, has_speed = false, has_status = false, has_heartbeat = false, has_diag = false,
       has_model = false;
  protocol::ControllerDiag diag{};
  protocol::SteeringCommand steer{};
  protocol::SpeedCommand speed{};
  protocol::ControllerStatus status{};
  protocol::Heartbeat heartbeat{};
  protocol::ModelStatus model{};
};

inline Decoded decodeOutputs(const StepOutput& out) {
  Decoded d;
  for (int i = 0; i < out.frame_count; ++i) {
    const hal::CanFrame& f = out.frames[i];
    if (f.id == protocol::kSteeringCommand.id) {
      const auto r = protocol::decode<protocol::SteeringCommand>(f);
      d.has_steer = r.status == protocol::Status::Ok;
      d.steer = r.value;
    } else if (f.id == protocol::kSpeedCommand.id) {
      const auto r = protocol::decode<protocol::SpeedCommand>(f);
      d.has_speed = r.status == protocol::Status::Ok;
      d.speed = r.value;
    } else if (f.id == protocol::kControllerStatus.id) {
      const auto r = protocol::decode<protocol::ControllerStatus>(f);
      d.has_status = r.status == protocol::Status::Ok;
      d.status = r.value;
    } else if (f.id == protocol::kControllerDiag.id) {
      const auto r = protocol::decode<protocol::ControllerDiag>(f);
      d.has_diag = r.status == protocol::Status::Ok;
      d.diag = r.value;
    } else if (f.id == protocol::kModelStatus.id) {
      const auto r = protocol::decode<protocol::ModelStatus>(f);
      d.has_model = r.status == protocol::Status::Ok;
      d.model = r.value;
    } else if (f.id == protocol::kHeartbeat.id) {
      const auto r = protocol::decode<protocol::Heartbeat>(f);
      d.has_heartbeat = r.status == protocol::Status::Ok;
      d.heartbeat = r.value;
    }
  }
  return d;
}

// Straight path along +x from x = -10 m, 0.5 m spacing, 1 km long.
inline std::unique_ptr<BenchPath> straightPath() {
  auto p = std::make_unique<BenchPath>();
  static constexpr int kN = 2001;
  auto xs = std::make_unique<Scalar[]>(kN);
  auto ys = std::make_unique<Scalar[]>(kN);
  for (int i = 0; i < kN; ++i) {
    xs[i] = static_cast<Scalar>(-10 + 0.5 * i);
    ys[i] = 0;
  }
  auto cond = std::make_unique<RouteConditioner<kN>>();
  loadRoute(*p, *cond, xs.get(), ys.get(), kN, static_cast<Scalar>(2.6));
  return p;
}

// Closed loop of loop + car: each tick() sends this period's frames, steps, drives the car.
struct Bench {
  explicit Bench(const LoopConfig& cfg = benchConfig(), double v0_mps = 30.0 / 3.6)
      : clock(1000000), path(straightPath()), loop(std::make_unique<BenchLoop>(cfg, *path, clock)) {
    car.v_mps = v0_mps;
    now_us = clock.now_us();
  }

  // Frames of this period as the bench's switches say, then one step.
  // The frames carry the car's state at now_us and are stamped rx_lead_us before it (default
  // 1 us: sampled at the step, as the SIL's lockstep stamps them).
  Decoded tick() {
    const std::uint64_t rx_us = now_us - rx_lead_us;
    if (send_gnss) {
      loop->onFrame(src.position(car.x_m + gnss_offset_m, car.y_m + gnss_offset_y_m, rx_us));
      loop->onFrame(src.heading(car.phi_rad, rx_us, frame_epoch));
    }
    const double odo_v = std::isfinite(odometry_speed_mps) ? odometry_speed_mps : car.v_mps;
    if (send_odometry) loop->onFrame(src.odometry(odo_v, car.yawRate(), car.steer_rad, rx_us));
    if (send_request) loop->onFrame(src.request(request, rx_us));
    const StepOutput& out = loop->step(now_us);
    last_out = &out;
    last = decodeOutputs(out);
    if (out.send_commands) car.step(out.command(kV), out.command(kDelta), 1e-6 * kPeriodUs);
    else car.step(car.v_mps, car.steer_rad, 1e-6 * kPeriodUs);
    now_us += kPeriodUs;
    clock.set_us(now_us);
    return last;
  }

  hal::ManualClock clock;
  std::unique_ptr<BenchPath> path;
  std::unique_ptr<BenchLoop> loop;
  Car car;
  FrameSource src;
  std::uint64_t now_us = 0;
  std::uint64_t rx_lead_us = 1;
  bool send_gnss = true, send_odometry = true;
  bool send_request = false;         // VehicleRequest each period (the lifecycle tests)
  protocol::VehicleRequest request{false, false, false, 80};
  double gnss_offset_m = 0;
  double gnss_offset_y_m = 0;     // with gnss_offset_m: the GNSS frame's origin moved (a re-anchor)
  std::uint8_t frame_epoch = 0;   // GNSS_Heading.FrameEpoch sent
  double odometry_speed_mps = std::nan("");  // finite: the wheel speed sent instead of the car's
  Decoded last;
  const StepOutput* last_out = nullptr;  // the loop's output of the last tick (valid until the next)
};

}  // namespace lmpc::app::test
