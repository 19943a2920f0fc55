// lmpc_longrun's count of safe stops by cause: every SafeStopCause has its own slot and its own
// name in the printed line (the table used to hold 6 slots indexed % 6, so bus-off landed in
// slot 0 and the last causes were never printed).
#include <gtest/gtest.h>

#include <cstring>
#include <string>

#include "sim/cause_tally.hpp"

namespace lmpc::sim {
namespace {

using app::SafeStopCause;

TEST(CauseTally, EveryCauseHasItsOwnSlot) {
  CauseTally t;
  // Cause i is added i times: a shared or wrapped slot shows as a wrong count.
  for (int i = 0; i < app::kSafeStopCauses; ++i)
    for (int n = 0; n < i; ++n) EXPECT_TRUE(t.add(static_cast<SafeStopCause>(i)));
  for (int i = 0; i < app::kSafeStopCauses; ++i) EXPECT_EQ(t.of(static_cast<SafeStopCause>(i)), i) << i;
  EXPECT_EQ(t.of(SafeStopCause::BusOff), static_cast<int>(SafeStopCause::BusOff));
  EXPECT_EQ(t.of(SafeStopCause::TransmitGate), static_cast<int>(SafeStopCause::TransmitGate));
}

TEST(CauseTally, AValueOutsideTheEnumIsNotCounted) {
  CauseTally t;
  EXPECT_FALSE(t.add(SafeStopCause::Count));
  EXPECT_FALSE(t.add(static_cast<SafeStopCause>(200)));
  for (int i = 0; i < app::kSafeStopCauses; ++i) EXPECT_EQ(t.count[i], 0);
}

TEST(CauseTally, TheLineNamesEveryCauseWithItsCount) {
  CauseTally t;
  t.add(SafeStopCause::External);
  t.add(SafeStopCause::BusOff);
  t.add(SafeStopCause::BusOff);
  t.add(SafeStopCause::RequestTimeout);
  char line[512];
  const int n = t.format(line, sizeof line);
  ASSERT_GT(n, 0);
  ASSERT_LT(static_cast<std::size_t>(n), sizeof line);
  const std::string s(line);
  for (int i = 1; i < app::kSafeStopCauses; ++i) {
    const char* name = app::toString(static_cast<SafeStopCause>(i));
    EXPECT_STRNE(name, "?") << i;
    EXPECT_NE(s.find(name), std::string::npos) << name;
  }
  EXPECT_NE(s.find("stop requested 1"), std::string::npos) << s;
  EXPECT_NE(s.find("CAN bus-off (commands were lost) 2"), std::string::npos) << s;
  EXPECT_NE(s.find("VehicleRequest lost while engaged 1"), std::string::npos) << s;
  EXPECT_NE(s.find("transmit gate refused a frame 0"), std::string::npos) << s;
  EXPECT_EQ(s.find("none"), std::string::npos) << s;
}

TEST(CauseTally, AShortBufferIsCutNotOverrun) {
  CauseTally t;
  char line[16];
  std::memset(line, 'x', sizeof line);
  volatile std::size_t small = 8;  // not a constant: the truncation is what is tested
  const int n = t.format(line, small);
  EXPECT_GT(n, 8);
  EXPECT_EQ(std::strlen(line), 7u);
  EXPECT_EQ(line[8], 'x');
}

}  // namespace
}  // namespace lmpc::sim
