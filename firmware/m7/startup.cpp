// Cortex-M7 reset and vector table: FPU on, .data copied from flash, .bss zeroed, C++
// constructors run, then main(); its return value goes to the host through SYS_EXIT.
// Faults print their name over semihosting and exit with failure instead of hanging.
#include <cstdint>

#include "m7/semihosting.hpp"

extern "C" {
extern std::uint32_t __stack_top;
extern std::uint32_t __data_start, __data_end, __data_load;
extern std::uint32_t __bss_start, __bss_end;
using InitFn = void (*)();
extern InitFn __init_array_start[], __init_array_end[];
int main();
void Reset_Handler();
}

namespace {

[[noreturn]] void fault(const char* name) {
  lmpc::m7::semihosting::write0("# fault: ");
  lmpc::m7::semihosting::write0(name);
  lmpc::m7::semihosting::write0("\n");
  lmpc::m7::semihosting::exit(false);
}

void nmiHandler() { fault("NMI"); }
void hardFaultHandler() { fault("HardFault"); }
void memManageHandler() { fault("MemManage"); }
void busFaultHandler() { fault("BusFault"); }
void usageFaultHandler() { fault("UsageFault"); }
void unexpectedIrq() { fault("unexpected interrupt"); }

// Runs with the FPU already enabled: from here on the compiler may use FP registers.
[[noreturn]] __attribute__((noinline)) void startC() {
  const std::uint32_t* src = &__data_load;
  for (std::uint32_t* dst = &__data_start; dst < &__data_end;) *dst++ = *src++;
  for (std::uint32_t* dst = &__bss_start; dst < &__bss_end;) *dst++ = 0;
  for (InitFn* fn = __init_array_start; fn < __init_array_end; ++fn) (*fn)();
  lmpc::m7::semihosting::exit(main() == 0);
}

using Vector = void (*)();
constexpr int kExternalIrqs = 32;  // MPS2 AN500: UARTs, timers, GPIO, Ethernet ...

struct VectorTable {
  std::uint32_t* initial_sp;
  Vector exceptions[15];
  Vector irqs[kExternalIrqs];
};

}  // namespace

// SCB->CPACR: full access to CP10/CP11 before any floating-point instruction executes.
extern "C" void Reset_Handler() {
  volatile std::uint32_t& cpacr = *reinterpret_cast<volatile std::uint32_t*>(0xE000ED88u);
  cpacr = cpacr | (0xFu << 20);
  asm volatile("dsb\n\tisb" ::: "memory");
  startC();
}

namespace {

constexpr VectorTable makeTable() {
  VectorTable t{&__stack_top, {}, {}};
  t.exceptions[0] = Reset_Handler;
  t.exceptions[1] = nmiHandler;
  t.exceptions[2] = hardFaultHandler;
  t.exceptions[3] = memManageHandler;
  t.exceptions[4] = busFaultHandler;
  t.exceptions[5] = usageFaultHandler;
  for (int i = 6; i < 15; ++i) t.exceptions[i] = unexpectedIrq;  // reserved, SVCall, PendSV, SysTick
  t.exceptions[6] = t.exceptions[7] = t.exceptions[8] = t.exceptions[9] = nullptr;  // reserved
  t.exceptions[12] = nullptr;  // reserved
  for (Vector& v : t.irqs) v = unexpectedIrq;
  return t;
}

}  // namespace

__attribute__((section(".isr_vector"), used)) const VectorTable g_vector_table = makeTable();
