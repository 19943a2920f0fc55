#include "hal/linux/linux_clock.hpp"

#include <time.h>

namespace lmpc::hal {

std::uint64_t LinuxClock::driverNow_us() const {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<std::uint64_t>(ts.tv_sec) * 1000000u +
         static_cast<std::uint64_t>(ts.tv_nsec) / 1000u;
}

Status LinuxClock::driverSleepUntil_us(std::uint64_t deadline_us) {
  timespec ts{};
  ts.tv_sec = static_cast<time_t>(deadline_us / 1000000u);
  ts.tv_nsec = static_cast<long>((deadline_us % 1000000u) * 1000u);
  int rc;
  // clock_nanosleep returns the error number itself; a signal restarts the same deadline.
  while ((rc = clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &ts, nullptr)) == EINTR) {
  }
  return rc == 0 ? kOk : -rc;
}

}  // namespace lmpc::hal
