#include "m7/semihosting.hpp"

namespace lmpc::m7::semihosting {

namespace {

constexpr unsigned kSysWrite0 = 0x04;
constexpr unsigned kSysExit = 0x18;
constexpr unsigned kAdpStoppedApplicationExit = 0x20026;  // QEMU exits with status 0
constexpr unsigned kAdpStoppedRunTimeErrorUnknown = 0x20023;  // QEMU exits with status 1

unsigned call(unsigned op, const void* arg) {
  register unsigned r0 asm("r0") = op;
  register const void* r1 asm("r1") = arg;
  asm volatile("bkpt 0xab" : "+r"(r0) : "r"(r1) : "memory");
  return r0;
}

}  // namespace

void write0(const char* text) { call(kSysWrite0, text); }

void exit(bool success) {
  // On 32-bit Arm the parameter of SYS_EXIT is the reason code itself, not a block.
  const unsigned reason = success ? kAdpStoppedApplicationExit : kAdpStoppedRunTimeErrorUnknown;
  call(kSysExit, reinterpret_cast<const void*>(reason));
  for (;;) {
  }
}

}  // namespace lmpc::m7::semihosting
