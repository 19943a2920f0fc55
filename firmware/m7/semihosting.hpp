// Arm semihosting (Arm DUI 0471, "Semihosting operations"): a BKPT 0xAB trap that the debugger
// or QEMU (-semihosting-config enable=on) services. Only console output and exit are used.
#pragma once

namespace lmpc::m7::semihosting {

void write0(const char* text);                 // SYS_WRITE0: NUL-terminated string to the console
[[noreturn]] void exit(bool success);          // SYS_EXIT: ApplicationExit or RunTimeErrorUnknown

}  // namespace lmpc::m7::semihosting
