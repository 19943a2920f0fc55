// Deterministic replay of a recorded scenario (scenario.hpp, written by tools/replay) through
// Lmpc<PaperDims>: the same inputs on every target, the commands printed bit-exact as hex, so
// a cross build can be compared with the host build of the same code.
#pragma once

#include "control/lmpc.hpp"
#include "control/reference_path.hpp"
#include "m7/console.hpp"
#include "m7/scenario.hpp"
#include "m7/step_clock.hpp"

namespace lmpc::m7 {

// Path capacity equals the recorded route's samples: the host's 16384-sample route would need
// 640 KiB on its own. The samples are conditioned by the generator (tools/replay) and taken as
// they are (ReferencePath::assign): the conditioner's scratch does not fit a 64 KiB part next to
// the controller.
constexpr int kReplayPathCapacity = scenario::kPathPoints;

// Everything the control step touches, in one object the caller places (in .bss on the MCU).
struct ReplayWorkspace {
  Lmpc<PaperDims> controller;
  ReferencePath<kReplayPathCapacity> path;  // the recorded route's conditioned samples
};

struct ReplaySummary {
  int steps = 0;
  int fallbacks = 0;
  int drifted = 0;
  int path_status = 0;  // PathStatus of the load; the replay stops unless it is Ok
};

// Prints a header line, one line per step and a summary line; returns the counts.
// Line: "<k> <u_v hex> <u_delta hex> <QpStatus> <iterations> <fallback> <drifted> <reasons hex>"
// With a clock (clock.available()), each step line is preceded by "# step_ticks <k> <ticks>":
// the ticks of that step's Lmpc::step call alone (inputs built before, printing after).
ReplaySummary runReplay(ReplayWorkspace& ws, Console& out, StepClock& clock);

}  // namespace lmpc::m7
