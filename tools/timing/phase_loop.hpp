// The SIL closed loop of tools/sim (plant -> sensors -> drift -> controller -> plant) with the
// controller's pieces called one by one, so each phase of a step can be timed on its own.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "sim/runner.hpp"

namespace lmpc::timing {

enum Phase : int { kDecode, kSupervisor, kCondense, kQp, kFactorize, kIterations, kSafety, kEncode, kPhaseCount };
const char* phaseName(int phase);

struct StepTiming {
  double phase_us[kPhaseCount] = {};
  double step_us = 0;  // decode .. encode, without the QP re-solve used to split condense from QP
  int qp_iterations = 0;
  double cmd_speed_mps = 0, cmd_steer_rad = 0;  // after the safety layer, as sent to the plant
};

struct TimedRun {
  sim::RunSpec spec;
  std::vector<StepTiming> steps;
  int qp_cap = 0;
};

// Phases: decode = the three input frames through protocol::decode with E2E receivers;
// supervisor = DriftSupervisor::update and the model adaptation (the plain MPC: adaptation only);
// condense = LtvMpc::step minus its QP (projection, reference, linearization, condensing,
// bounds, first move); qp = the same QP re-solved from the same warm start on a copy of the
// solver (LtvMpc does not expose its own split); factorize = ActiveSetFactor::factorize of the
// step's H on a scratch factor (the part of every QP that does not depend on the active set);
// iterations = qp minus factorize (unconstrained minimizer, warm start, GI iterations,
// multipliers); safety = app::limitCommand; encode = the steering, speed, status (and every
// 1 s heartbeat) frames. Under callgrind, instructions are collected over exactly the step's
// phases with the QP counted once, in the dumps "pre" (decode, supervisor), "mpc" (LtvMpc::step)
// and "post" (safety, encode) per step, followed by "qp" (the re-solve) and "factorize".
bool runTimed(const sim::RunSpec& spec, bool callgrind_dumps, TimedRun& out, std::string& error);

}  // namespace lmpc::timing
