// Receive side of the loop: E2E receivers per input frame, the latest accepted values, and
// freshness per step. Frames are fed as they arrive; take() closes one control period.
#pragma once

#include <cstdint>

#include "app/fault_counters.hpp"
#include "control/bicycle.hpp"
#include "control/location_estimator.hpp"
#include "hal/can_frame.hpp"
#include "protocol/e2e.hpp"
#include "protocol/messages.hpp"

namespace lmpc::app {

enum class InputId : std::uint8_t { GnssPosition = 0, GnssHeading = 1, Odometry = 2, Count };
inline constexpr int kInputCount = static_cast<int>(InputId::Count);  // tables indexed by InputId
static_assert(kInputCount == 3, "one receiver per measurement frame");

// What one control period delivered.
struct InputSnapshot {
  // Position and heading accepted this period, both with a usable fix; or, when the two straddle
  // the period boundary, one this period and the other in the previous one within a quarter
  // period of it (a receiver sends them back to back; the ECU's wake-up can fall between them).
  bool gnss_fresh = false;
  State gnss_pose = State::Zero();  // NaN unless gnss_fresh: the supervisor then dead-reckons
  bool odometry_fresh = false;    // an odometry frame was accepted this period
  lmpc::Odometry odometry;        // latest accepted; valid false once timed out or never seen
  Scalar measured_steer_rad = 0;  // latest accepted road-wheel angle
  bool gnss_timeout = false;      // GNSS_Position or GNSS_Heading older than its timeout
  bool odometry_timeout = false;
  bool gnss_rejected = false;     // a GNSS frame failed its checks this period
  bool odometry_rejected = false;
  // The latest complete fix (as gnss_pose when it was fresh) and how old it is (the later stamp
  // of its two frames); UINT64_MAX: none yet. The lifecycle's Ready check uses these.
  State last_fix_pose = State::Zero();
  std::uint64_t fix_age_us = UINT64_MAX;
  std::uint64_t odometry_age_us = UINT64_MAX;  // since the last accepted Odometry
};

// What one control period delivered of VehicleRequest (docs/integration.md). Engage and
// ResetSafeStop count on their 0 -> 1 edge between two accepted frames; the first frame, and
// the first after an outage, arms nothing (a level of 1 there is "held", not an edge).
struct RequestSnapshot {
  bool ever = false;            // a VehicleRequest was accepted since start-up (or clearValues())
  bool present = false;         // the last one is within its timeout
  bool timed_out_now = false;   // the request went stale in this period (once per outage)
  bool rejected = false;        // a VehicleRequest frame failed its checks this period
  bool engage = false;          // latest accepted level (false unless present)
  bool engage_rise = false;     // Engage went 0 -> 1 this period
  bool driver_override = false; // DriverOverride = 1 in the latest frame or any frame this period
  bool reset_rise = false;      // ResetSafeStop went 0 -> 1 this period
  Scalar speed_limit_mps = 0;   // latest accepted (meaningful only when present)
};

class InputStage {
 public:
  // control_period_ms scales the tables' timeouts (3 periods at the table's 100 ms).
  explicit InputStage(std::uint16_t control_period_ms);

  // Decodes one received frame; every rejection is counted in c and in the frame's receiver.
  void onFrame(const hal::CanFrame& frame, FaultCounters& c);

  // Closes the period ending at now_us. check_timeouts false (before the loop is active) leaves
  // the timeout counters alone.
  InputSnapshot take(std::uint64_t now_us, bool check_timeouts, FaultCounters& c);

  // Closes the period of VehicleRequest (call once per step, after take()).
  RequestSnapshot takeRequest(std::uint64_t now_us);

  // Starts every timeout window at now_us (activation: no frame is "late" from before).
  void restartTimeouts(std::uint64_t now_us);

  // Forgets values and sequences (loop reset); the counters stay.
  void clearValues();

  const protocol::E2eReceiver& receiver(InputId id) const { return rx_[static_cast<int>(id)]; }
  std::uint32_t timeoutMs(InputId id) const { return timeout_ms_[static_cast<int>(id)]; }
  const protocol::E2eReceiver& requestReceiver() const { return req_rx_; }
  std::uint32_t requestTimeoutMs() const { return req_timeout_ms_; }

 private:
  protocol::E2eReceiver rx_[kInputCount];
  std::uint32_t timeout_ms_[kInputCount] = {};
  bool fresh_[kInputCount] = {};
  bool rejected_[kInputCount] = {};
  bool ever_[kInputCount] = {};
  bool half_[2] = {};             // an unpaired GNSS frame of the previous period (position, heading)
  std::uint32_t pair_window_us_ = 0;
  bool have_fix_ = false;
  State fix_pose_ = State::Zero();
  std::uint64_t fix_stamp_us_ = 0;
  protocol::GnssPosition pos_{};
  protocol::GnssHeading heading_{};
  protocol::Odometry odo_{};
  // VehicleRequest: its own receiver (it is not a measurement and is watched in every state).
  protocol::E2eReceiver req_rx_;
  std::uint32_t req_timeout_ms_ = 0;
  protocol::VehicleRequest req_{};
  bool req_ever_ = false;
  bool req_stale_ = true;        // no frame within the timeout (start-up: none yet)
  bool req_rejected_ = false;
  bool req_prev_engage_ = true;  // true: an Engage of 1 is not an edge (first frame, after an outage)
  bool req_prev_reset_ = true;
  bool req_engage_rise_ = false;
  bool req_reset_rise_ = false;
  bool req_override_seen_ = false;
};

}  // namespace lmpc::app
