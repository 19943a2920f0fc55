// Transmit side of the loop: the frames of one step, encoded with one alive counter per frame.
// A value the codec refuses is never sent (fail closed) and is counted.
#pragma once

#include <cstdint>

#include "app/fault_counters.hpp"
#include "control/bicycle.hpp"
#include "hal/can_frame.hpp"
#include "protocol/messages.hpp"

namespace lmpc::app {

inline constexpr int kMaxOutputFrames = 6;  // steering, speed, diag, status, model, heartbeat

// Everything the status and heartbeat frames report about one step.
struct ControllerReport {
  protocol::EcuState state = protocol::EcuState::Init;
  protocol::Verdict verdict = protocol::Verdict::Init;
  bool safe_stop = false;
  protocol::QpStatusCode qp_status = protocol::QpStatusCode::NotRun;
  std::uint8_t fault_flags = 0;
  std::uint16_t drift_reasons = 0;
  double dead_reckoning_s = 0;
  int qp_iterations = 0;
  bool odometry_implausible = false;  // ControllerStatus.OdometryImplausible
  std::uint32_t step_time_us = 0;  // already saturated at 65535
  std::uint32_t uptime_ms = 0;
  std::uint8_t period_ms = 100;
  std::uint8_t bus_off_count = 0;  // saturating
  bool heartbeat_due = false;
  bool status_due = true;  // false: the Released output (ControllerDiag and Heartbeat only)
  // ControllerDiag (saturated and made finite by encodeOutputs).
  std::uint8_t not_ready_reasons = 0;
  double lateral_error_m = 0;    // NaN: unknown (sent as 0, NotReadyReasons says why)
  double heading_error_rad = 0;
  bool request_timeout = false;
  bool request_rejected = false;
  bool speed_limited = false;
  std::uint8_t route_id = 0;
  // ModelStatus (with the status frame; the offset saturated to the signal's range).
  double steer_offset_rad = 0;
  bool steer_offset_identified = false;
  bool steer_offset_at_bound = false;
};

struct StepOutput {
  hal::CanFrame frames[kMaxOutputFrames] = {};
  int frame_count = 0;
  bool send_commands = false;      // false in Standby and Fault: no command frames at all
  Input command = Input::Zero();   // [speed_mps, steer_rad] after the safety layer (unquantized)
  protocol::ControllerStatus status{};  // as encoded into the ControllerStatus frame
  protocol::ControllerDiag diag{};      // as encoded into the ControllerDiag frame
  protocol::ModelStatus model{};        // as encoded into the ModelStatus frame
  protocol::EcuState state = protocol::EcuState::Init;
};

// Alive counters of the frames we send, 0..14 each.
struct TxCounters {
  std::uint8_t steering = 0, speed = 0, status = 0, heartbeat = 0, diag = 0, model = 0;
};

// Encodes the step's frames into out (command frames only when out.send_commands), in the order
// SteeringCommand, SpeedCommand, ControllerDiag, ControllerStatus, ModelStatus (both but in the
// Released output), Heartbeat (when due).
void encodeOutputs(const ControllerReport& rep, TxCounters& tx, FaultCounters& c, StepOutput& out);

}  // namespace lmpc::app
