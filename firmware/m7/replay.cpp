#include "m7/replay.hpp"

#include <cstring>

namespace lmpc::m7 {

namespace {

std::uint64_t scalarBits(Scalar v) {
  if constexpr (sizeof(Scalar) == 8) {
    std::uint64_t bits;
    std::memcpy(&bits, &v, sizeof bits);
    return bits;
  } else {
    std::uint32_t bits;
    std::memcpy(&bits, &v, sizeof bits);
    return bits;
  }
}

void printScalar(Console& out, Scalar v) { out.printHex(scalarBits(v), 2 * static_cast<int>(sizeof(Scalar))); }

void printField(Console& out, const char* name, std::int64_t value) {
  out.print(" ");
  out.print(name);
  out.print("=");
  out.printDec(value);
}

}  // namespace

ReplaySummary runReplay(ReplayWorkspace& ws, Console& out, StepClock& clock) {
  namespace sc = scenario;
  ReplaySummary sum;
  out.print("# lmpc-replay");
  printField(out, "scalar_bytes", sizeof(Scalar));
  printField(out, "sizeof_lmpc", sizeof(ws.controller));
  printField(out, "sizeof_path", sizeof(ws.path));
  printField(out, "path_capacity", kReplayPathCapacity);
  printField(out, "steps", sc::kSteps);
  out.print("\n");

  sum.path_status = static_cast<int>(ws.path.assign(sc::kPathX_m, sc::kPathY_m, sc::kPathHeading_rad,
                                                     sc::kPathCurvature_1pm, sc::kPathSpeed_mps, sc::kPathPoints,
                                                     sc::kPathSpacing_m, sc::kPathClosed, sc::kWheelbase_m));
  if (sum.path_status != static_cast<int>(PathStatus::Ok)) {
    out.print("# path load failed\n");
    return sum;
  }
  ws.controller.reset(State(sc::kStart[0], sc::kStart[1], sc::kStart[2]));

  for (int k = 0; k < sc::kSteps; ++k) {
    const sc::Sample& in = sc::kSamples[k];
    const State meas(in.meas[0], in.meas[1], in.meas[2]);
    Odometry odo;
    odo.wheel_speed_mps = in.odo_speed_mps;
    odo.yaw_rate_rps = in.odo_yaw_rate_rps;
    odo.valid = in.odo_valid;
    const Input u_prev(in.u_prev[0], in.u_prev[1]);
    const std::uint32_t t0 = clock.now();
    const LmpcStepResult& r = ws.controller.step(ws.path, meas, odo, u_prev, sc::kSpeedRef_mps);
    const std::uint32_t t1 = clock.now();

    if (clock.available()) {
      out.print("# step_ticks ");
      out.printDec(k);
      out.print(" ");
      out.printDec(clock.elapsed(t0, t1));
      out.print("\n");
    }

    out.printDec(k);
    out.print(" ");
    printScalar(out, r.mpc.u(kV));
    out.print(" ");
    printScalar(out, r.mpc.u(kDelta));
    out.print(" ");
    out.printDec(static_cast<int>(r.mpc.status));
    out.print(" ");
    out.printDec(r.mpc.iterations);
    out.print(r.mpc.fallback ? " 1" : " 0");
    out.print(r.verdict.drifted ? " 1 " : " 0 ");
    out.printHex(r.verdict.reasons, 4);
    out.print("\n");

    ++sum.steps;
    if (r.mpc.fallback) ++sum.fallbacks;
    if (r.verdict.drifted) ++sum.drifted;
  }
  out.print("# done");
  printField(out, "steps", sum.steps);
  printField(out, "fallbacks", sum.fallbacks);
  printField(out, "drifted", sum.drifted);
  out.print("\n");
  return sum;
}

}  // namespace lmpc::m7
