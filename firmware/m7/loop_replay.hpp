// Replay of a recorded lmpc-ecu --lockstep run through the firmware loop (app::ControlLoop with
// decode, input stage, safety layer, transmit gate and encode): the log's frames to the ECU come
// out of a memory-backed CanBus, are stepped by lmpc-ecu's lockstep rule (docs/app.md: the frames
// since the last SilTick are the period's, stamped at its simulated time - 1 us), and the frames
// the loop sends are compared with the ECU's frames of the same step in the log. The log is
// compiled in (loop_log.hpp, written by tools/replay/loop_log_gen.cpp from a candump -L log).
#pragma once

#include <cstddef>
#include <cstdint>

#include "app/control_loop.hpp"
#include "app/sil_lockstep.hpp"
#include "control/reference_path.hpp"
#include "hal/can_bus.hpp"
#include "hal/manual_clock.hpp"
#include "loop_log.hpp"
#include "m7/console.hpp"
#include "m7/step_clock.hpp"
#include "protocol/e2e.hpp"

namespace lmpc::m7 {

// The route of the recorded run, conditioned by the generator: its sample count is the capacity
// (lmpc-ecu's ReferencePath<16384> would need 896 KiB).
constexpr int kLoopPathCapacity = looplog::kPathPoints;
using LoopPath = ReferencePath<kLoopPathCapacity>;
using ReplayLoop = app::ControlLoop<PaperDims, LoopPath>;

// A CanBus over memory: receive() hands out the log's frames to the ECU in order (then -EAGAIN),
// send() keeps the frames of one step for the comparison (-ENOBUFS beyond the loop's maximum).
class LogCanBus final : public hal::CanBus {
 public:
  static constexpr int kMaxSent = app::kMaxOutputFrames;
  void clearSent() { sent_count_ = 0; }
  int sentCount() const { return sent_count_; }
  const hal::CanFrame& sent(int i) const { return sent_[i]; }
  int remaining() const { return looplog::kInputsFrames - next_; }

 private:
  hal::Status driverSend(const hal::CanFrame& frame) override;
  hal::Status driverReceive(hal::CanFrame& frame) override;
  hal::Status driverWaitReadable(std::uint32_t timeout_us) override;
  hal::Status driverApplyFilters(const hal::CanIdFilter& filter) override;

  int next_ = 0;
  hal::CanFrame sent_[kMaxSent] = {};
  int sent_count_ = 0;
};

// Frames of one lockstep period held until its tick (lmpc-ecu's 64 are host-sized: a lockstep
// period brings 3 input frames, 4 with a VehicleRequest).
constexpr std::size_t kMaxPendingFrames = 16;

// lmpc-ecu's configuration for the recorded run: the loop's own (controller lmpc) with the options
// tools/sil passed (speed, antenna, accelerations, --auto-engage) and the lockstep step budget.
app::LoopConfig recordedLoopConfig();

// Everything the loop replay touches, in one object the caller places (.bss or an arena). The path
// is loaded before the loop is constructed (the loop checks it then).
struct LoopWorkspace {
  LoopWorkspace();
  LoopPath path;
  PathStatus path_status;
  hal::ManualClock clock;  // the loop's step-time clock; StepTime is wall time on the ECU
  ReplayLoop loop;
  LogCanBus bus;
  app::SilLockstep<kMaxPendingFrames> lockstep;  // lmpc-ecu's lockstep rule
};

struct LoopSummary {
  int steps = 0;             // SilTick steps run (plus the stop set, when the log has one)
  int frames = 0;            // frames the loop sent
  int frames_differ = 0;     // frames not equal to the log's (ControllerStatus: StepTime and CRC excepted)
  int command_frames_differ = 0;
  int max_steer_raw_diff = 0;  // SteerAngleCmd, raw CAN units (0.0001 rad)
  int max_speed_raw_diff = 0;  // SpeedCmd, raw CAN units (0.01 m/s)
  int count_mismatches = 0;    // steps whose number of frames differs from the log's
  int bad_ticks = 0;
  bool config_ok = false;
  bool ok = false;  // double: every frame equal; float: every command within one raw unit
};

// Prints "# loop-replay ..." once, per step "# loop_ticks <k> <ticks>" (with a clock: the
// whole step: the period's frames into the loop, ControlLoop::step, the transmit gate and the
// sends) and "L <k> <ID#HEX>..." (the frames sent, candump style), then "# loop done ...".
LoopSummary runLoopReplay(LoopWorkspace& ws, Console& out, StepClock& clock);

}  // namespace lmpc::m7
