// Checks MmioCanBus against a register block in RAM that stands in for the controller (QEMU's
// MPS2 boards have no CAN): the same checks run on the MCU and on hosted builds.
#pragma once

#include "m7/console.hpp"
#include "m7/irq_mask.hpp"

namespace lmpc::m7 {

// Prints one line per failed check and a summary; returns the number of failures.
int runCanSelfTest(Console& out, IrqMask& irq);

}  // namespace lmpc::m7
