// Typed view of the frames for the app: one struct per frame, encode(msg, counter) and
// decode<Msg>(frame[, receiver]). All bit work is done by the generic codec over frames.hpp.
#pragma once

#include <cstdint>

#include "hal/can_frame.hpp"
#include "protocol/codec.hpp"
#include "protocol/e2e.hpp"
#include "protocol/frames.hpp"
#include "protocol/status.hpp"

namespace lmpc::protocol {

struct GnssPosition {  // local frame of the path, metres
  double x_m = 0;
  double y_m = 0;
  FixQuality fix = FixQuality::NoFix;
};

struct GnssHeading {
  double heading_rad = 0;           // (-pi, pi], wrap before encoding
  double heading_accuracy_rad = 0;  // 1-sigma
  HeadingQuality quality = HeadingQuality::None;
  std::uint8_t frame_epoch = 0;  // the GNSS node's local frame, 0..15 (docs/can.md, "Frame epochs")
};

struct Odometry {
  double wheel_speed_mps = 0;  // negative when reversing
  double yaw_rate_rps = 0;
  double steer_rad = 0;        // measured road-wheel angle
};

struct SteeringCommand {
  double steer_rad = 0;  // road-wheel angle
};

struct SpeedCommand {
  double speed_mps = 0;
};

struct ControllerStatus {
  Verdict verdict = Verdict::Init;
  bool safe_stop_request = false;
  QpStatusCode qp_status = QpStatusCode::NotRun;
  std::uint8_t fault_flags = 0;      // fault::k* bits, 0..63
  std::uint16_t drift_reasons = 0;   // SupervisorVerdict::reasons, bits 0..7 only
  double dead_reckoning_s = 0;       // since the last trusted measurement, 0..12.75 s
  std::uint16_t qp_iterations = 0;   // 0..127 (the QP's cap is 100)
  std::uint32_t step_time_us = 0;    // 0..65535; saturate and set fault::kOverrun above
  // An odometry channel (wheel speed, yaw rate, steering angle) disagrees with the GNSS motion
  // and the command model and is no longer used (lmpc::OdometryMonitor); latched per engagement.
  bool odometry_implausible = false;
};

struct Heartbeat {
  EcuState state = EcuState::Init;
  std::uint32_t uptime_ms = 0;  // wraps after 49.7 days
  std::uint8_t control_period_ms = kControlPeriodMs;  // 1..255
  std::uint8_t bus_off_count = 0;  // CAN bus-off events since start-up, saturating at 255
};

// From the vehicle, once per control period (docs/integration.md).
struct VehicleRequest {
  bool engage = false;           // 0 -> 1 while Ready engages; 0 disengages at once
  bool driver_override = false;  // 1 disengages at once, and keeps the loop out of Ready
  bool reset_safe_stop = false;  // 0 -> 1 at standstill clears a latched safe stop
  double speed_limit_mps = 0;    // caps the reference speed, 0..80 m/s
};

// Per step beside ControllerStatus.
struct ControllerDiag {
  EcuState state = EcuState::Init;
  std::uint8_t not_ready_reasons = 0;  // not_ready::k* bits
  double lateral_error_m = 0;          // to the path, left positive, -32.768..32.767
  double heading_error_rad = 0;        // vehicle minus path heading, -3.142..3.142
  bool request_timeout = false;        // VehicleRequest supervised and older than its timeout
  bool request_rejected = false;       // a VehicleRequest frame failed its checks this step
  bool speed_limited = false;          // VehicleRequest.SpeedLimit is below the cruise speed
  std::uint8_t route_id = 0;
};

// Per step: the identified model an integrator keeps across drives.
struct ModelStatus {
  double steer_offset_rad = 0;  // road wheels minus the angle sensor, -0.2..0.2
  bool steer_offset_identified = false;
  bool steer_offset_at_bound = false;
};

// SIL lockstep clock (tools/sil --bus): the end of the simulated period whose step is due.
struct SilTick {
  std::uint32_t sim_time_ms = 0;  // wraps after 49.7 days
};

// Frame table of each message type.
template <class Msg> struct FrameOf;
template <> struct FrameOf<GnssPosition> { static constexpr const FrameSpec& spec = kGnssPosition; };
template <> struct FrameOf<GnssHeading> { static constexpr const FrameSpec& spec = kGnssHeading; };
template <> struct FrameOf<Odometry> { static constexpr const FrameSpec& spec = kOdometry; };
template <> struct FrameOf<SteeringCommand> { static constexpr const FrameSpec& spec = kSteeringCommand; };
template <> struct FrameOf<SpeedCommand> { static constexpr const FrameSpec& spec = kSpeedCommand; };
template <> struct FrameOf<ControllerStatus> { static constexpr const FrameSpec& spec = kControllerStatus; };
template <> struct FrameOf<Heartbeat> { static constexpr const FrameSpec& spec = kHeartbeat; };
template <> struct FrameOf<SilTick> { static constexpr const FrameSpec& spec = kSilTick; };
template <> struct FrameOf<VehicleRequest> { static constexpr const FrameSpec& spec = kVehicleRequest; };
template <> struct FrameOf<ControllerDiag> { static constexpr const FrameSpec& spec = kControllerDiag; };
template <> struct FrameOf<ModelStatus> { static constexpr const FrameSpec& spec = kModelStatus; };

struct EncodeResult {
  Status status = Status::Ok;
  hal::CanFrame frame{};  // empty (id 0, len 0) unless status is Ok
};

template <class Msg>
struct DecodeResult {
  Status status = Status::Ok;
  Msg value{};  // default-constructed unless status is Ok
};

// counter is 0..14 (see nextCounter); a value out of range or non-finite fails the whole frame.
EncodeResult encode(const GnssPosition& msg, std::uint8_t counter);
EncodeResult encode(const GnssHeading& msg, std::uint8_t counter);
EncodeResult encode(const Odometry& msg, std::uint8_t counter);
EncodeResult encode(const SteeringCommand& msg, std::uint8_t counter);
EncodeResult encode(const SpeedCommand& msg, std::uint8_t counter);
EncodeResult encode(const ControllerStatus& msg, std::uint8_t counter);
EncodeResult encode(const Heartbeat& msg, std::uint8_t counter);
EncodeResult encode(const SilTick& msg, std::uint8_t counter);
EncodeResult encode(const VehicleRequest& msg, std::uint8_t counter);
EncodeResult encode(const ControllerDiag& msg, std::uint8_t counter);
EncodeResult encode(const ModelStatus& msg, std::uint8_t counter);

// Stateless: id, length, CRC and ranges (for logs and tools).
template <class Msg>
DecodeResult<Msg> decode(const hal::CanFrame& frame);

// Receive path: the stateless checks plus the counter sequence, counted in rx.
template <class Msg>
DecodeResult<Msg> decode(const hal::CanFrame& frame, E2eReceiver& rx);

}  // namespace lmpc::protocol
