// Receive side of the loop: E2E receivers per input frame, the latest accepted values with their
// receive stamps, and what is new per step. Frames are fed as they arrive; take() closes one
// control period. Timing contract (rates, ages, timeouts): docs/integration.md, "Timing contract".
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

// What the ECU expects of one input, in milliseconds of the loop's monotonic clock and the same
// at every control period: the slowest period it is made for, the oldest a new value may be at
// a step to be used (moved to the step's instant), and the timeout after the last accepted frame.
struct InputTiming {
  std::uint16_t period_ms;   // sent at least this often (10 Hz); faster is fine
  std::uint16_t max_age_ms;  // older at the step that takes it: not used (GNSS) / not propagated with (odometry)
  std::uint16_t timeout_ms;  // no accepted frame for longer: timeout (FaultFlags, docs/can.md)
};
inline constexpr InputTiming kInputTiming[kInputCount] = {
    {100, 150, 300},  // GNSS_Position
    {100, 150, 300},  // GNSS_Heading
    {100, 150, 300},  // Odometry
};
inline constexpr InputTiming kRequestTiming = {100, 0, 300};  // VehicleRequest (not a measurement)
// GNSS_Position and GNSS_Heading received at most this far apart are one fix.
inline constexpr std::uint32_t kGnssPairWindowMs = 25;
static_assert(kInputTiming[0].timeout_ms == protocol::kGnssPosition.timeout_ms &&
                  kInputTiming[1].timeout_ms == protocol::kGnssHeading.timeout_ms &&
                  kInputTiming[2].timeout_ms == protocol::kOdometry.timeout_ms &&
                  kRequestTiming.timeout_ms == protocol::kVehicleRequest.timeout_ms,
              "the timeouts are the DBC's LmpcTimeoutMs");

// What one control period delivered.
struct InputSnapshot {
  // A new fix this step: a position and a heading accepted since the last fix, received within
  // kGnssPairWindowMs of each other (wherever the step falls between them), both with a usable
  // fix and at most max_age_ms old.
  bool gnss_fresh = false;
  State gnss_pose = State::Zero();  // NaN unless gnss_fresh; as received (not moved to now_us)
  std::uint64_t gnss_age_us = 0;    // of gnss_pose at now_us (from the earlier of its two stamps)
  // No new fix is due: none arrived, nothing GNSS was rejected this step, no timeout, and the
  // last fix is younger than the GNSS timeout (a receiver slower than the control rate). The
  // supervisor predicts without counting it as drift (FixInput::NoNewFix).
  bool gnss_between_fixes = false;
  bool gnss_too_old = false;      // a complete pair came, older than its max age: not used, counted
  bool odometry_fresh = false;    // an odometry frame was accepted this period
  bool odometry_recent = false;   // valid and at most its max age old: the fix is moved with it
  lmpc::Odometry odometry;        // latest accepted; valid false once timed out or never seen
  Scalar measured_steer_rad = 0;  // latest accepted road-wheel angle
  bool gnss_timeout = false;      // GNSS_Position or GNSS_Heading older than its timeout
  bool odometry_timeout = false;
  bool gnss_rejected = false;     // a GNSS frame failed its checks this period
  bool odometry_rejected = false;
  // The latest complete fix (as gnss_pose when it was fresh) and how old it is (the earlier stamp
  // of its two frames); UINT64_MAX: none yet. The lifecycle's Ready check uses these.
  State last_fix_pose = State::Zero();
  std::uint64_t fix_age_us = UINT64_MAX;
  std::uint64_t odometry_age_us = UINT64_MAX;  // since the last accepted Odometry
  // GNSS_Heading.FrameEpoch of the latest complete fix (gnss_pose when fresh, last_fix_pose):
  // the local frame its position is in (docs/can.md, "Frame epochs").
  std::uint8_t fix_frame_epoch = 0;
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
  // Timeouts and ages come from kInputTiming, the same at every control period.
  InputStage();

  // Decodes one received frame stamped rx_us on arrival (the loop's monotonic clock); every
  // rejection is counted in c and in the frame's receiver. A stamp behind the input's previous
  // accepted one is raised to it and counted (stamp_behind); one ahead of the next step's time is
  // pulled back to it there and counted (stamp_future).
  void onFrame(const hal::CanFrame& frame, std::uint64_t rx_us, FaultCounters& c);
  // The same with the HAL's receive stamp, frame.stamp_us.
  void onFrame(const hal::CanFrame& frame, FaultCounters& c) { onFrame(frame, frame.stamp_us, c); }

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
  std::uint64_t stamp_us_[kInputCount] = {};  // receive stamp of the last accepted frame
  bool pending_[2] = {};          // a GNSS frame not yet part of a fix (position, heading)
  bool pair_arrived_ = false;     // a fix completed since the last take()
  std::uint64_t pair_us_ = 0;     // its earlier stamp: the first frame sent is nearest the fix's epoch
  protocol::GnssPosition pair_pos_{};
  protocol::GnssHeading pair_heading_{};
  void pairGnss(int i, FaultCounters& c);
  void clampFutureStamps(std::uint64_t now_us, FaultCounters& c);
  bool have_fix_ = false;
  State fix_pose_ = State::Zero();
  std::uint64_t fix_stamp_us_ = 0;
  std::uint8_t fix_epoch_ = 0;  // FrameEpoch of fix_pose_
  protocol::GnssPosition pos_{};
  protocol::GnssHeading heading_{};
  protocol::Odometry odo_{};
  // VehicleRequest: its own receiver (it is not a measurement and is watched in every state).
  protocol::E2eReceiver req_rx_;
  std::uint32_t req_timeout_ms_ = 0;
  protocol::VehicleRequest req_{};
  bool req_ever_ = false;
  std::uint64_t req_stamp_us_ = 0;
  bool req_stale_ = true;        // no frame within the timeout (start-up: none yet)
  bool req_rejected_ = false;
  bool req_prev_engage_ = true;  // true: an Engage of 1 is not an edge (first frame, after an outage)
  bool req_prev_reset_ = true;
  bool req_engage_rise_ = false;
  bool req_reset_rise_ = false;
  bool req_override_seen_ = false;
};

}  // namespace lmpc::app
