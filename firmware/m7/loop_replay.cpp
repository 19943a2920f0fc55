#include "m7/loop_replay.hpp"

#include <cerrno>
#include <cstring>

#include "app/bus_io.hpp"
#include "protocol/messages.hpp"

namespace lmpc::m7 {

namespace lg = looplog;

hal::Status LogCanBus::driverSend(const hal::CanFrame& frame) {
  if (sent_count_ == kMaxSent) return -ENOBUFS;
  sent_[sent_count_++] = frame;
  return hal::kOk;
}

hal::Status LogCanBus::driverReceive(hal::CanFrame& frame) {
  if (next_ == lg::kInputsFrames) return -EAGAIN;
  const lg::Frame& f = lg::kInputs[next_++];
  frame = hal::CanFrame{};
  frame.id = f.id;
  frame.len = f.len;
  std::memcpy(frame.data, f.data, sizeof frame.data);
  return hal::kOk;
}

hal::Status LogCanBus::driverWaitReadable(std::uint32_t /*timeout_us*/) {
  return next_ < lg::kInputsFrames ? hal::kOk : -ETIMEDOUT;
}

hal::Status LogCanBus::driverApplyFilters(const hal::CanIdFilter& /*filter*/) { return hal::kOk; }

app::LoopConfig recordedLoopConfig() {
  app::LoopConfig c = app::loopConfigFor(app::ControllerMode::Lmpc);
  c.v_ref_mps = static_cast<Scalar>(lg::kSpeedKmh / 3.6);
  c.mpc.reference_point_m = static_cast<Scalar>(lg::kReferencePoint_m);
  c.mpc.accel_max_mps2 = static_cast<Scalar>(lg::kAccelMax_mps2);
  const Scalar decel = static_cast<Scalar>(lg::kDecelMax_mps2);
  if (decel > c.mpc.decel_max_mps2) c.mpc.decel_max_mps2 = decel;
  c.auto_engage = true;                  // tools/sil runs lmpc-ecu --auto-engage
  c.limits.step_budget_us = UINT32_MAX;  // lmpc-ecu --lockstep: a slow step is no overrun
  return c;
}

namespace {

PathStatus loadRecordedPath(LoopPath& path) {
  return path.assign(lg::kPathX_m, lg::kPathY_m, lg::kPathHeading_rad, lg::kPathCurvature_1pm, lg::kPathSpeed_mps,
                     lg::kPathPoints, lg::kPathSpacing_m, lg::kPathClosed, lg::kWheelbase_m);
}

int signedRaw16(const std::uint8_t* data) {  // Intel order, bytes 2..3 (the command signals)
  return static_cast<std::int16_t>(static_cast<std::uint16_t>(data[2] | (data[3] << 8)));
}

int absDiff(int a, int b) { return a > b ? a - b : b - a; }

// Equal to the log's frame: every byte, except ControllerStatus' StepTime (bytes 6-7: the ECU's
// wall time) and the CRC over it (byte 0).
bool sameFrame(const hal::CanFrame& got, const lg::Frame& want) {
  if (got.id != want.id || got.len != want.len) return false;
  for (int i = 0; i < want.len; ++i) {
    const bool wall_time = want.id == protocol::kControllerStatus.id && (i == 0 || i >= 6);
    if (!wall_time && got.data[i] != want.data[i]) return false;
  }
  return true;
}

void printFrame(Console& out, const hal::CanFrame& f) {
  out.print(" ");
  out.printHex(f.id, 3);
  out.print("#");
  for (int i = 0; i < f.len; ++i) out.printHex(f.data[i], 2);
}

void printField(Console& out, const char* name, std::int64_t value) {
  out.print(" ");
  out.print(name);
  out.print("=");
  out.printDec(value);
}

// The frames the loop sent for one step against the log's [first, end).
void compareStep(const LogCanBus& bus, int first, int end, LoopSummary& sum) {
  const int n = bus.sentCount();
  if (n != end - first) ++sum.count_mismatches;
  for (int i = 0; i < n && first + i < end; ++i) {
    const hal::CanFrame& got = bus.sent(i);
    const lg::Frame& want = lg::kOutputs[first + i];
    const bool command = want.id == protocol::kSteeringCommand.id || want.id == protocol::kSpeedCommand.id;
    if (!sameFrame(got, want)) {
      ++sum.frames_differ;
      if (command) ++sum.command_frames_differ;
    }
    if (command && got.id == want.id) {
      int& worst = want.id == protocol::kSteeringCommand.id ? sum.max_steer_raw_diff : sum.max_speed_raw_diff;
      const int d = absDiff(signedRaw16(got.data), signedRaw16(want.data));
      if (d > worst) worst = d;
    }
  }
  sum.frames += n;
}

void printStep(Console& out, const LogCanBus& bus, int k) {
  out.print("L ");
  out.printDec(k);
  for (int i = 0; i < bus.sentCount(); ++i) printFrame(out, bus.sent(i));
  out.print("\n");
}

}  // namespace

LoopWorkspace::LoopWorkspace() : path_status(loadRecordedPath(path)), loop(recordedLoopConfig(), path, clock) {
  bus.setFilterBlocks(app::kInputBlock, sizeof app::kInputBlock / sizeof app::kInputBlock[0]);
}

LoopSummary runLoopReplay(LoopWorkspace& ws, Console& out, StepClock& clock) {
  LoopSummary sum;
  sum.config_ok = ws.loop.configValid();
  out.print("# loop-replay");
  printField(out, "scalar_bytes", sizeof(Scalar));
  printField(out, "sizeof_loop", sizeof(ws.loop));
  printField(out, "sizeof_path", sizeof(ws.path));
  printField(out, "path_capacity", kLoopPathCapacity);
  printField(out, "steps", lg::kSteps);
  printField(out, "config_ok", sum.config_ok ? 1 : 0);
  out.print("\n");
  if (ws.path_status != PathStatus::Ok || !sum.config_ok) return sum;

  // lmpc-ecu's lockstep rule itself (app/sil_lockstep.hpp); the tick's clock reading is taken
  // before each frame, and kept for the frame that turns out to be the tick.
  app::SilLockstep<kMaxPendingFrames>& lockstep = ws.lockstep;
  std::uint64_t last_tick_us = 0;
  hal::CanFrame f;
  int k = 0;
  while (ws.bus.receive(f) == hal::kOk) {
    const std::uint32_t t0 = clock.now();
    const app::SilLockstep<kMaxPendingFrames>::Event ev = lockstep.onFrame(f, ws.loop, ws.bus);
    if (ev == app::SilLockstep<kMaxPendingFrames>::Event::BadTick) ++sum.bad_ticks;  // that period's step is lost
    if (ev != app::SilLockstep<kMaxPendingFrames>::Event::Tick) continue;
    const std::uint64_t now_us = lockstep.tick_us();
    ws.bus.clearSent();
    ws.clock.set_us(now_us);
    app::sendOutputs(ws.bus, ws.loop.step(now_us), ws.loop);
    const std::uint32_t t1 = clock.now();
    last_tick_us = now_us;
    if (clock.available()) {
      out.print("# loop_ticks ");
      out.printDec(k);
      out.print(" ");
      out.printDec(clock.elapsed(t0, t1));
      out.print("\n");
    }
    compareStep(ws.bus, k == 0 ? 0 : lg::kStepEnd[k - 1], k < lg::kSteps ? lg::kStepEnd[k] : 0, sum);
    printStep(out, ws.bus, k);
    ++k;
  }
  sum.steps = k;
  // lmpc-ecu on SIGTERM: one last safe-stop step a period after the last tick (the stop set).
  ws.bus.clearSent();
  ws.loop.requestSafeStop();
  if (ws.loop.active()) app::sendOutputs(ws.bus, ws.loop.step(last_tick_us + PaperDims::kPeriodUs), ws.loop);
  if (k == lg::kSteps) {
    compareStep(ws.bus, lg::kStepEnd[k - 1], lg::kStepEnd[k], sum);
    out.print("S");
    printStep(out, ws.bus, k);
  }
  const bool exact = sizeof(Scalar) == 8;
  sum.ok = k == lg::kSteps && lockstep.framesDropped() == 0 && sum.bad_ticks == 0 && sum.count_mismatches == 0 &&
           (exact ? sum.frames_differ == 0 : sum.max_steer_raw_diff <= 1 && sum.max_speed_raw_diff <= 1);
  out.print("# loop done");
  printField(out, "steps", sum.steps);
  printField(out, "frames", sum.frames);
  printField(out, "frames_differ", sum.frames_differ);
  printField(out, "command_frames_differ", sum.command_frames_differ);
  printField(out, "max_steer_raw_diff", sum.max_steer_raw_diff);
  printField(out, "max_speed_raw_diff", sum.max_speed_raw_diff);
  printField(out, "count_mismatches", sum.count_mismatches);
  printField(out, "frames_dropped", lockstep.framesDropped());
  printField(out, "bad_ticks", sum.bad_ticks);
  out.print(sum.ok ? " ok\n" : " FAILED\n");
  return sum;
}

}  // namespace lmpc::m7
