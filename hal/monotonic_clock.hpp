// Monotonic time in microseconds and an absolute-deadline sleep: the only time source the
// runner sees. Lockstep simulation substitutes ManualClock.
#pragma once

#include <cstdint>

#include "hal/status.hpp"

namespace lmpc::hal {

class MonotonicClock {
 public:
  MonotonicClock(const MonotonicClock&) = delete;
  MonotonicClock& operator=(const MonotonicClock&) = delete;

  std::uint64_t now_us() const { return driverNow_us(); }

  // Returns at or after deadline_us (absolute, same epoch as now_us); at once if past.
  Status sleepUntil_us(std::uint64_t deadline_us) { return driverSleepUntil_us(deadline_us); }

 protected:
  MonotonicClock() = default;
  ~MonotonicClock() = default;

 private:
  virtual std::uint64_t driverNow_us() const = 0;
  virtual Status driverSleepUntil_us(std::uint64_t deadline_us) = 0;
};

}  // namespace lmpc::hal
