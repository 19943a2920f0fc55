// lmpc-m7.elf: runs the CAN backend self-test and the recorded replay through Lmpc<PaperDims>
// on the MPS2-AN500 (QEMU mps2-an500), prints over semihosting and reports the stack
// high-water mark measured by painting.
#include <cstdint>

#include "m7/can_selftest.hpp"
#include "m7/irq_mask.hpp"
#include "m7/replay.hpp"
#include "m7/semihosting.hpp"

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

// The controller and its path in .bss: their size is in the link map, not hidden in the stack.
lmpc::m7::ReplayWorkspace workspace;

}  // namespace

int main() {
  SemihostingConsole out;
  PrimaskIrqMask irq;
  const std::uint32_t main_depth =
      static_cast<std::uint32_t>(reinterpret_cast<std::uintptr_t>(&__stack_top) - reinterpret_cast<std::uintptr_t>(currentSp()));
  paintStack();

  const int can_failures = lmpc::m7::runCanSelfTest(out, irq);
  const lmpc::m7::ReplaySummary sum = lmpc::m7::runReplay(workspace, out);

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
  return can_failures == 0 && sum.steps == lmpc::m7::scenario::kSteps ? 0 : 1;
}
