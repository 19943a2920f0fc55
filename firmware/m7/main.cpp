// lmpc-m7.elf: runs the CAN backend self-test, the recorded replay through Lmpc<PaperDims> and,
// when built with a recorded log (LMPC_M7_LOOP_DIR), the replay of an lmpc-ecu --lockstep run
// through the firmware loop (loop_replay.hpp) on the MPS2-AN500 (QEMU mps2-an500), prints over
// semihosting and reports the stack high-water mark measured by painting.
#include <cstddef>
#include <cstdint>
#include <new>

#include "m7/can_selftest.hpp"
#include "m7/irq_mask.hpp"
#include "m7/replay.hpp"
#if LMPC_M7_LOOP
#include "m7/loop_replay.hpp"
#endif
#include "m7/semihosting.hpp"
#include "m7/step_clock.hpp"

extern "C" std::uint32_t __stack_limit, __stack_top;

namespace {

class SemihostingConsole final : public lmpc::m7::Console {
 private:
  void driverWrite(const char* text) override { lmpc::m7::semihosting::write0(text); }
};

// PRIMASK: masks every configurable interrupt, nests through the returned previous value.
class PrimaskIrqMask final : public lmpc::m7::IrqMask {
 private:
  unsigned driverMask() override {
    unsigned previous;
    asm volatile("mrs %0, primask\n\tcpsid i" : "=r"(previous)::"memory");
    return previous;
  }
  void driverRestore(unsigned previous) override { asm volatile("msr primask, %0" ::"r"(previous) : "memory"); }
};

// SysTick (ARMv7-M core timer, on every Cortex-M7 part): 24-bit down counter on the processor
// clock, no interrupt. On QEMU's mps2-an500 the processor clock is 25 MHz and, under -icount,
// tied to the instructions executed (tools/timing/m7_icount.py).
class SysTickStepClock final : public lmpc::m7::StepClock {
 public:
  SysTickStepClock() {
    reg(kRvr) = kMask;
    reg(kCvr) = 0;           // any write clears the counter, which then reloads kMask
    reg(kCsr) = 0x5u;        // ENABLE | CLKSOURCE = processor clock, TICKINT off
  }

 private:
  static constexpr std::uintptr_t kCsr = 0xE000E010u, kRvr = 0xE000E014u, kCvr = 0xE000E018u;
  static constexpr std::uint32_t kMask = 0x00FFFFFFu;
  static volatile std::uint32_t& reg(std::uintptr_t a) { return *reinterpret_cast<volatile std::uint32_t*>(a); }

  bool driverAvailable() const override { return true; }
  std::uint32_t driverNow() override {
    asm volatile("" ::: "memory");
    const std::uint32_t v = reg(kCvr);
    asm volatile("" ::: "memory");
    return v;
  }
  std::uint32_t driverElapsed(std::uint32_t first, std::uint32_t second) const override {
    return (first - second) & kMask;  // counts down
  }
};

// A loop of exactly 2 * kCalibrationLoops instructions (subs, bne), timed by the step clock:
// lets the reader of the output turn ticks into instructions without trusting the board's
// clock rate (tools/timing/m7_icount.py checks it).
constexpr std::uint32_t kCalibrationLoops = 100000u;

void printClockCalibration(lmpc::m7::Console& out, lmpc::m7::StepClock& clock) {
  std::uint32_t n = kCalibrationLoops;
  const std::uint32_t t0 = clock.now();
  asm volatile("1: subs %0, %0, #1\n\tbne 1b" : "+r"(n)::"cc");
  const std::uint32_t t1 = clock.now();
  out.print("# step_clock loop_instructions=");
  out.printDec(2 * kCalibrationLoops);
  out.print(" ticks=");
  out.printDec(clock.elapsed(t0, t1));
  out.print("\n");
}

constexpr std::uint32_t kPaint = 0xC5AC5AC5u;

std::uint32_t* currentSp() {
  std::uint32_t* sp;
  asm volatile("mov %0, sp" : "=r"(sp));
  return sp;
}

// Fills the free stack below this frame (minus a margin for this function itself).
void paintStack() {
  std::uint32_t* const end = currentSp() - 64;
  for (volatile std::uint32_t* p = &__stack_limit; p < end; ++p) *p = kPaint;
}

// Bytes from the top of RAM down to the deepest word that no longer holds the paint.
std::uint32_t stackHighWater_bytes() {
  const std::uint32_t* p = &__stack_limit;
  while (p < &__stack_top && *p == kPaint) ++p;
  return static_cast<std::uint32_t>(reinterpret_cast<std::uintptr_t>(&__stack_top) - reinterpret_cast<std::uintptr_t>(p));
}

// The two replays run one after the other and share one .bss arena (64 KiB of RAM hold either
// workspace, not both): each is constructed in it (placement new, no heap), run and destroyed.
// Its size is in the link map, not hidden in the stack.
using lmpc::m7::ReplayWorkspace;
#if LMPC_M7_LOOP
using lmpc::m7::LoopWorkspace;
constexpr std::size_t kArenaBytes = sizeof(ReplayWorkspace) > sizeof(LoopWorkspace) ? sizeof(ReplayWorkspace) : sizeof(LoopWorkspace);
constexpr std::size_t kArenaAlign = alignof(ReplayWorkspace) > alignof(LoopWorkspace) ? alignof(ReplayWorkspace) : alignof(LoopWorkspace);
#else
constexpr std::size_t kArenaBytes = sizeof(ReplayWorkspace);
constexpr std::size_t kArenaAlign = alignof(ReplayWorkspace);
#endif
alignas(kArenaAlign) unsigned char workspace[kArenaBytes];

lmpc::m7::ReplaySummary runLmpcReplay(lmpc::m7::Console& out, lmpc::m7::StepClock& clock) {
  ReplayWorkspace* ws = new (workspace) ReplayWorkspace();
  const lmpc::m7::ReplaySummary sum = lmpc::m7::runReplay(*ws, out, clock);
  ws->~ReplayWorkspace();
  return sum;
}

#if LMPC_M7_LOOP
bool runLoopReplay(lmpc::m7::Console& out, lmpc::m7::StepClock& clock) {
  LoopWorkspace* ws = new (workspace) LoopWorkspace();
  const lmpc::m7::LoopSummary sum = lmpc::m7::runLoopReplay(*ws, out, clock);
  ws->~LoopWorkspace();
  return sum.ok;
}
#else
bool runLoopReplay(lmpc::m7::Console& out, lmpc::m7::StepClock&) {
  out.print("# loop-replay not built (no LMPC_M7_LOOP_DIR: tools/replay/loop-data)\n");
  return true;
}
#endif

}  // namespace

int main() {
  SemihostingConsole out;
  PrimaskIrqMask irq;
  SysTickStepClock clock;
  const std::uint32_t main_depth =
      static_cast<std::uint32_t>(reinterpret_cast<std::uintptr_t>(&__stack_top) - reinterpret_cast<std::uintptr_t>(currentSp()));
  paintStack();

  const int can_failures = lmpc::m7::runCanSelfTest(out, irq);
  printClockCalibration(out, clock);
  const lmpc::m7::ReplaySummary sum = runLmpcReplay(out, clock);
  const bool loop_ok = runLoopReplay(out, clock);

  const std::uint32_t high_water = stackHighWater_bytes();
  out.print("# stack high_water_bytes=");
  out.printDec(high_water);
  out.print(" at_main_bytes=");
  out.printDec(main_depth);
  out.print(" available_bytes=");
  out.printDec(reinterpret_cast<std::uintptr_t>(&__stack_top) - reinterpret_cast<std::uintptr_t>(&__stack_limit));
  out.print(" sizeof_workspace=");
  out.printDec(sizeof(workspace));
  out.print("\n");
  return can_failures == 0 && sum.steps == lmpc::m7::scenario::kSteps && loop_ok ? 0 : 1;
}
