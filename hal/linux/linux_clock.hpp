// CLOCK_MONOTONIC in microseconds; sleeps to absolute deadlines (no drift from loop overhead).
#pragma once

#include <cstdint>

#include "hal/monotonic_clock.hpp"

namespace lmpc::hal {

class LinuxClock final : public MonotonicClock {
 public:
  LinuxClock() = default;

 private:
  std::uint64_t driverNow_us() const override;
  Status driverSleepUntil_us(std::uint64_t deadline_us) override;
};

}  // namespace lmpc::hal
