#include "hal/linux/linux_clock.hpp"

#include <gtest/gtest.h>

namespace lmpc::hal {
namespace {

TEST(LinuxClock, IsMonotonicAndSleepsToAnAbsoluteDeadline) {
  LinuxClock clock;
  const std::uint64_t t0 = clock.now_us();
  EXPECT_GT(t0, 0u);
  const std::uint64_t deadline = t0 + 2000;
  ASSERT_EQ(kOk, clock.sleepUntil_us(deadline));
  EXPECT_GE(clock.now_us(), deadline);  // never early; lateness is not asserted (shared CI)
}

TEST(LinuxClock, PastDeadlineReturnsAtOnce) {
  LinuxClock clock;
  const std::uint64_t t0 = clock.now_us();
  ASSERT_EQ(kOk, clock.sleepUntil_us(t0 > 1000 ? t0 - 1000 : 0));
  EXPECT_LT(clock.now_us() - t0, 1000000u);
}

}  // namespace
}  // namespace lmpc::hal
