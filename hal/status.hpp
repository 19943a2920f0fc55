// HAL call outcome: 0 on success, otherwise a negative errno value (as Zephyr's CAN API).
#pragma once

#include <cerrno>

namespace lmpc::hal {

using Status = int;

constexpr Status kOk = 0;

constexpr bool isOk(Status s) { return s == kOk; }

}  // namespace lmpc::hal
