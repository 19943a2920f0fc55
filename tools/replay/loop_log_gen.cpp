// lmpc-loop-log-gen: the input of lmpc-m7.elf's loop replay (firmware/m7/loop_replay.cpp).
//   lmpc-loop-log-gen route OUT.csv
//     writes the recorded run's route: the paper's double lane change (tools/sim's dlc) from
//     x = -5 m to 70 m at 1 m spacing, 76 points (short enough for the M7's 64 KiB RAM).
//   lmpc-loop-log-gen header LOG.candump ROUTE.csv OUT.hpp [--speed-kmh V]
//     turns a candump -L log of an lmpc-ecu --lockstep run (tools/replay/record-loop-log) into
//     OUT.hpp: every frame sent to the ECU in log order (the SilTicks mark the step boundaries),
//     the ECU's frames of each step and of the final safe-stop set, and the route conditioned as
//     lmpc-ecu conditions ROUTE.csv for that run (the M7 takes the samples as they are:
//     ReferencePath::assign; the conditioner's scratch does not fit beside the loop).
// Host tool. Exit 0 written, 1 bad input, 2 usage.
#include <cctype>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <memory>
#include <string>
#include <vector>

#include "app/control_loop.hpp"
#include "app/route_file.hpp"
#include "control/reference_path.hpp"
#include "control/route_conditioning.hpp"
#include "protocol/frames.hpp"
#include "sim/paths.hpp"
#include "sim/runner.hpp"

namespace {

using namespace lmpc;

// 76 points, conditioned into 151 samples: with Lmpc<PaperDims> in the loop, the most the M7's
// 64 KiB hold beside a 12 KiB stack in double (docs/targets.md, "Loop replay").
constexpr double kRouteFirstX_m = -5, kRouteLastX_m = 70, kRouteSpacing_m = 1;

struct LogFrame {
  std::uint32_t id = 0;
  int len = 0;
  std::uint8_t data[8] = {};
};

int fail(const char* what, const std::string& detail) {
  std::fprintf(stderr, "lmpc-loop-log-gen: %s: %s\n", what, detail.c_str());
  return 1;
}

int writeRoute(const char* out) {
  std::FILE* f = std::fopen(out, "w");
  if (f == nullptr) return fail("cannot write", out);
  std::fprintf(f, "x_m,y_m\n");
  const int n = static_cast<int>(std::lround((kRouteLastX_m - kRouteFirstX_m) / kRouteSpacing_m)) + 1;
  for (int i = 0; i < n; ++i) {
    const double x = kRouteFirstX_m + i * kRouteSpacing_m;
    std::fprintf(f, "%.17g,%.17g\n", x, sim::dlcY(x));
  }
  return std::fclose(f) == 0 ? 0 : fail("cannot write", out);
}

// "(t) IFACE ID#HEX" (candump -L); false for anything else.
bool parseLine(const char* line, LogFrame& fr) {
  const char* hash = std::strchr(line, '#');
  const char* sp = std::strrchr(line, ' ');
  if (line[0] != '(' || hash == nullptr || sp == nullptr || sp > hash) return false;
  char* end = nullptr;
  fr.id = static_cast<std::uint32_t>(std::strtoul(sp + 1, &end, 16));
  if (end != hash || fr.id > 0x7FF) return false;
  const char* p = hash + 1;
  fr.len = 0;
  while (std::isxdigit(static_cast<unsigned char>(p[0])) && std::isxdigit(static_cast<unsigned char>(p[1]))) {
    if (fr.len == 8) return false;
    const char byte[3] = {p[0], p[1], 0};
    fr.data[fr.len++] = static_cast<std::uint8_t>(std::strtoul(byte, nullptr, 16));
    p += 2;
  }
  return *p == '\0' || *p == '\n' || *p == '\r';
}

void printFrames(std::FILE* f, const char* name, const std::vector<LogFrame>& v) {
  std::fprintf(f, "inline constexpr int k%sFrames = %zu;\ninline constexpr Frame k%s[k%sFrames] = {\n", name, v.size(),
               name, name);
  for (const LogFrame& fr : v) {
    std::fprintf(f, "    {0x%03X, %d, {", static_cast<unsigned>(fr.id), fr.len);
    for (int i = 0; i < 8; ++i) std::fprintf(f, "0x%02X%s", fr.data[i], i < 7 ? ", " : "");
    std::fprintf(f, "}},\n");
  }
  std::fprintf(f, "};\n");
}

void printArray(std::FILE* f, const char* name, const std::vector<double>& v) {
  std::fprintf(f, "inline constexpr Scalar %s[kPathPoints] = {\n", name);
  for (std::size_t i = 0; i < v.size(); ++i) std::fprintf(f, "    Scalar(%a),%s", v[i], (i % 4 == 3) ? "\n" : "");
  std::fprintf(f, "\n};\n");
}

struct Split {
  std::vector<LogFrame> inputs, outputs;
  std::vector<int> step_end;  // outputs of step k: [step_end[k-1], step_end[k]); the last: the stop set
  int steps = 0;
};

// The log in steps: frames below 0x200 go to the ECU (a SilTick closes a step), the ECU's own
// frames follow the tick of their step. After the last tick the step's set ends with its
// ControllerStatus, the ModelStatus that follows every ControllerStatus and, when due, the
// Heartbeat right after them; what follows is the set lmpc-ecu
// sends on SIGTERM (one safe-stop step at the last tick + one period).
bool splitLog(const std::vector<LogFrame>& log, Split& s, std::string& error) {
  bool after_tick = false, stop_set = false;
  for (std::size_t i = 0; i < log.size(); ++i) {
    const LogFrame& fr = log[i];
    if (fr.id < 0x200) {
      if (stop_set) return error = "an input frame after the stop set", false;
      if (after_tick) s.step_end.push_back(static_cast<int>(s.outputs.size()));
      after_tick = false;
      s.inputs.push_back(fr);
      if (fr.id == protocol::kSilTick.id) {
        after_tick = true;
        ++s.steps;
      }
      continue;
    }
    if (!after_tick && !stop_set) return error = "an ECU frame before the first SilTick", false;
    s.outputs.push_back(fr);
    if (stop_set || fr.id != protocol::kControllerStatus.id) continue;
    // A ControllerStatus ends a step's set; the last tick's set then takes its ModelStatus and
    // its Heartbeat.
    bool later_input = false;
    for (std::size_t j = i + 1; j < log.size() && !later_input; ++j) later_input = log[j].id < 0x200;
    if (later_input) continue;
    if (i + 1 < log.size() && log[i + 1].id == protocol::kModelStatus.id) s.outputs.push_back(log[++i]);
    if (i + 1 < log.size() && log[i + 1].id == protocol::kHeartbeat.id) s.outputs.push_back(log[++i]);
    s.step_end.push_back(static_cast<int>(s.outputs.size()));
    after_tick = false;
    stop_set = true;
  }
  if (s.steps == 0) return error = "no SilTick", false;
  if (static_cast<int>(s.step_end.size()) != s.steps) return error = "the last step has no ControllerStatus", false;
  s.step_end.push_back(static_cast<int>(s.outputs.size()));  // the stop set (may be empty)
  return true;
}

int writeHeader(const char* log_file, const char* route_file, const char* out, double speed_kmh) {
  std::FILE* lf = std::fopen(log_file, "r");
  if (lf == nullptr) return fail("cannot read the log", log_file);
  std::vector<LogFrame> log;
  char line[256];
  int line_no = 0;
  while (std::fgets(line, sizeof line, lf) != nullptr) {
    ++line_no;
    LogFrame fr;
    if (!parseLine(line, fr)) {
      std::fclose(lf);
      return fail(log_file, "line " + std::to_string(line_no) + ": not a candump -L frame");
    }
    log.push_back(fr);
  }
  std::fclose(lf);
  Split s;
  std::string error;
  if (!splitLog(log, s, error)) return fail(log_file, error);

  // The route as lmpc-ecu conditions it for tools/sil's run (bus_link.cpp's options).
  const sim::RunSpec spec;  // the options tools/sil passes besides --speed-kmh
  const app::LoopConfig lc = app::loopConfigFor(app::ControllerMode::Lmpc);
  std::vector<Scalar> xs(app::kRouteCapacity), ys(app::kRouteCapacity), vs(app::kRouteCapacity);
  const app::RouteFileResult fr = app::readRouteFile(route_file, {xs.data(), ys.data(), vs.data(), app::kRouteCapacity});
  if (fr.status != app::RouteFileStatus::Ok) return fail("cannot read the route", route_file);
  const RouteOptions ro = makeRouteOptions(
      spec.closed, spec.speed_profile, static_cast<Scalar>(speed_kmh / 3.6), static_cast<Scalar>(spec.lat_accel_max_mps2),
      static_cast<Scalar>(spec.accel_max_mps2), static_cast<Scalar>(spec.decel_max_mps2), lc.mpc.wheelbase_m,
      lc.mpc.steer_max_rad);
  auto path = std::make_unique<ReferencePath<app::kRouteCapacity>>();
  auto conditioner = std::make_unique<RouteConditioner<app::kRouteCapacity>>();
  RouteInput in;
  in.x_m = xs.data();
  in.y_m = ys.data();
  in.v_mps = fr.has_speed ? vs.data() : nullptr;
  in.n = fr.points;
  if (conditioner->condition(in, ro, *path).status != PathStatus::Ok) return fail("route refused", route_file);

  std::FILE* f = std::fopen(out, "w");
  if (f == nullptr) return fail("cannot write", out);
  std::fprintf(f,
               "// Generated by tools/replay/loop_log_gen.cpp from %s (lmpc-loop-log-gen); do not edit.\n"
               "// lmpc-ecu --lockstep: %d steps, %zu frames to the ECU, %zu from it (%d in the stop set).\n"
               "#pragma once\n\n#include <cstdint>\n\n#include \"control/scalar.hpp\"\n\n"
               "namespace lmpc::m7::looplog {\n\n",
               log_file, s.steps, s.inputs.size(), s.outputs.size(), s.step_end[s.steps] - s.step_end[s.steps - 1]);
  std::fprintf(f, "// The options tools/sil gave lmpc-ecu (tools/sim/bus_link.cpp) that differ from the loop's own.\n");
  std::fprintf(f, "inline constexpr double kSpeedKmh = %a;\n", speed_kmh);
  std::fprintf(f, "inline constexpr double kReferencePoint_m = %a;\n", sim::referencePoint_m(spec));
  std::fprintf(f, "inline constexpr double kAccelMax_mps2 = %a;\n", spec.accel_max_mps2);
  std::fprintf(f, "inline constexpr double kDecelMax_mps2 = %a;\n", spec.decel_max_mps2);
  std::vector<double> sx, sy, sh, sk, sv;
  for (int i = 0; i < path->size(); ++i) {
    sx.push_back(path->x(i)), sy.push_back(path->y(i)), sh.push_back(path->heading(i));
    sk.push_back(path->curvature(i)), sv.push_back(path->speed(i));
  }
  std::fprintf(f, "// The route %s (%d points) as lmpc-ecu conditioned it.\n", route_file, fr.points);
  std::fprintf(f, "inline constexpr int kPathPoints = %d;\n", path->size());
  std::fprintf(f, "inline constexpr Scalar kPathSpacing_m = Scalar(%a);\n", static_cast<double>(path->spacing_m()));
  std::fprintf(f, "inline constexpr bool kPathClosed = %s;\n", path->closed() ? "true" : "false");
  std::fprintf(f, "inline constexpr Scalar kWheelbase_m = Scalar(%a);\n", static_cast<double>(lc.mpc.wheelbase_m));
  printArray(f, "kPathX_m", sx);
  printArray(f, "kPathY_m", sy);
  printArray(f, "kPathHeading_rad", sh);
  printArray(f, "kPathCurvature_1pm", sk);
  printArray(f, "kPathSpeed_mps", sv);
  std::fprintf(f, "\nstruct Frame {\n  std::uint16_t id;\n  std::uint8_t len;\n  std::uint8_t data[8];\n};\n\n");
  std::fprintf(f, "// Every frame to the ECU in log order; each SilTick closes a step.\n");
  printFrames(f, "Inputs", s.inputs);
  std::fprintf(f, "// The ECU's frames: step k's are [kStepEnd[k - 1], kStepEnd[k]) (k = 0 from 0); the stop set\n"
                  "// (SIGTERM: one safe-stop step) is [kStepEnd[kSteps - 1], kStepEnd[kSteps]).\n");
  printFrames(f, "Outputs", s.outputs);
  std::fprintf(f, "inline constexpr int kSteps = %d;\ninline constexpr std::uint16_t kStepEnd[kSteps + 1] = {", s.steps);
  for (std::size_t i = 0; i < s.step_end.size(); ++i) std::fprintf(f, "%s%d,", i % 16 == 0 ? "\n    " : " ", s.step_end[i]);
  std::fprintf(f, "};\n\n}  // namespace lmpc::m7::looplog\n");
  return std::fclose(f) == 0 ? 0 : fail("cannot write", out);
}

}  // namespace

int main(int argc, char** argv) {
  if (argc == 3 && std::strcmp(argv[1], "route") == 0) return writeRoute(argv[2]);
  if ((argc == 5 || argc == 7) && std::strcmp(argv[1], "header") == 0) {
    double speed_kmh = 30;
    if (argc == 7) {
      char* end = nullptr;
      speed_kmh = std::strtod(argv[6], &end);
      if (std::strcmp(argv[5], "--speed-kmh") != 0 || *end != '\0' || !(speed_kmh >= 0 && speed_kmh <= 108)) {
        std::fprintf(stderr, "lmpc-loop-log-gen: --speed-kmh: a number in [0, 108]\n");
        return 2;
      }
    }
    return writeHeader(argv[2], argv[3], argv[4], speed_kmh);
  }
  std::fprintf(stderr,
               "usage: lmpc-loop-log-gen route OUT.csv\n"
               "       lmpc-loop-log-gen header LOG.candump ROUTE.csv OUT.hpp [--speed-kmh V]\n");
  return 2;
}
