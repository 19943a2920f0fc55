#include "hal/manual_clock.hpp"

#include <gtest/gtest.h>

namespace lmpc::hal {
namespace {

TEST(ManualClock, MovesOnlyWhenTold) {
  ManualClock clock(5);
  EXPECT_EQ(5u, clock.now_us());
  clock.advance_us(20);
  EXPECT_EQ(25u, clock.now_us());
  clock.set_us(100);
  EXPECT_EQ(100u, clock.now_us());
}

TEST(ManualClock, SleepUntilJumpsToTheDeadlineAndNeverBack) {
  ManualClock clock(100);
  MonotonicClock& c = clock;  // used through the interface, as the runner does
  EXPECT_EQ(kOk, c.sleepUntil_us(10100));
  EXPECT_EQ(10100u, c.now_us());
  EXPECT_EQ(kOk, c.sleepUntil_us(50));
  EXPECT_EQ(10100u, c.now_us());
}

}  // namespace
}  // namespace lmpc::hal
