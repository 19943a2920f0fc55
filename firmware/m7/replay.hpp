// Deterministic replay of a recorded scenario (scenario.hpp, written by tools/replay) through
// Lmpc<PaperDims>: the same inputs on every target, the commands printed bit-exact as hex, so
// a cross build can be compared with the host build of the same code.
#pragma once

#include "control/lmpc.hpp"
#include "control/reference_path.hpp"
#include "control/route_conditioning.hpp"
#include "m7/console.hpp"
#include "m7/scenario.hpp"

namespace lmpc::m7 {

// Path capacity equals the recorded path: the host's 2048-point path would need 80 KiB on its own.
constexpr int kReplayPathCapacity = scenario::kPathPoints;

// Everything the control step touches, in one object the caller places (in .bss on the MCU).
struct ReplayWorkspace {
  Lmpc<PaperDims> controller;
  ReferencePath<kReplayPathCapacity> path;
  RouteConditioner<kReplayPathCapacity> conditioner;  // start-up only
};

struct ReplaySummary {
  int steps = 0;
  int fallbacks = 0;
  int drifted = 0;
  int path_status = 0;  // PathStatus of the load; the replay stops unless it is Ok
};

// Prints a header line, one line per step and a summary line; returns the counts.
// Line: "<k> <u_v hex> <u_delta hex> <QpStatus> <iterations> <fallback> <drifted> <reasons hex>"
ReplaySummary runReplay(ReplayWorkspace& ws, Console& out);

}  // namespace lmpc::m7
