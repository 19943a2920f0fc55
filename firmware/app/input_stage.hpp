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

enum class InputId : std::uint8_t { GnssPosition = 0, GnssHeading = 1, Odometry = 2 };
inline constexpr int kInputCount = 3;

// What one control period delivered.
struct InputSnapshot {
  bool gnss_fresh = false;        // position and heading accepted this period, both with a fix
  State gnss_pose = State::Zero();  // NaN unless gnss_fresh: the supervisor then dead-reckons
  bool odometry_fresh = false;    // an odometry frame was accepted this period
  lmpc::Odometry odometry;        // latest accepted; valid false once timed out or never seen
  Scalar measured_steer_rad = 0;  // latest accepted road-wheel angle
  bool gnss_timeout = false;      // GNSS_Position or GNSS_Heading older than its timeout
  bool odometry_timeout = false;
  bool gnss_rejected = false;     // a GNSS frame failed its checks this period
  bool odometry_rejected = false;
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

  // Starts every timeout window at now_us (activation: no frame is "late" from before).
  void restartTimeouts(std::uint64_t now_us);

  // Forgets values and sequences (loop reset); the counters stay.
  void clearValues();

  const protocol::E2eReceiver& receiver(InputId id) const { return rx_[static_cast<int>(id)]; }
  std::uint32_t timeoutMs(InputId id) const { return timeout_ms_[static_cast<int>(id)]; }

 private:
  protocol::E2eReceiver rx_[kInputCount];
  std::uint32_t timeout_ms_[kInputCount] = {};
  bool fresh_[kInputCount] = {};
  bool rejected_[kInputCount] = {};
  bool ever_[kInputCount] = {};
  protocol::GnssPosition pos_{};
  protocol::GnssHeading heading_{};
  protocol::Odometry odo_{};
};

}  // namespace lmpc::app
