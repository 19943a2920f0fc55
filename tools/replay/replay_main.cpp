// Hosted build of the replay program (host reference and the aarch64 ECU): same runner and
// CAN self-test as lmpc-m7.elf, printing to stdout. Exit status 0 when both pass.
#include <cstdio>

#include "m7/can_selftest.hpp"
#include "m7/replay.hpp"

namespace {

class StdoutConsole final : public lmpc::m7::Console {
 private:
  void driverWrite(const char* text) override { std::fputs(text, stdout); }
};

lmpc::m7::ReplayWorkspace workspace;  // static storage, as on the MCU

}  // namespace

int main() {
  StdoutConsole out;
  lmpc::m7::NoIrqMask irq;
  lmpc::m7::NoStepClock clock;
  const int can_failures = lmpc::m7::runCanSelfTest(out, irq);
  const lmpc::m7::ReplaySummary sum = lmpc::m7::runReplay(workspace, out, clock);
  const bool ok = can_failures == 0 && sum.steps == lmpc::m7::scenario::kSteps;
  return std::fflush(stdout) == 0 && ok ? 0 : 1;
}
