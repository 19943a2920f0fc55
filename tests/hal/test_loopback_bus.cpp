#include "hal/loopback/loopback_bus.hpp"

#include <gtest/gtest.h>

#include "hal/loopback/loopback_pair.hpp"
#include "hal/manual_clock.hpp"

namespace lmpc::hal {
namespace {

CanFrame makeFrame(std::uint32_t id, std::uint8_t tag) {
  CanFrame f;
  f.id = id;
  f.len = 2;
  f.data[0] = tag;
  f.data[1] = static_cast<std::uint8_t>(~tag);
  return f;
}

TEST(LoopbackBus, DeliversFramesInSendOrderWithClockStamps) {
  // Given a pair on a manual clock
  ManualClock clock(1000);
  LoopbackPair<8> pair(clock);
  // When the firmware side sends three frames at distinct times
  for (std::uint8_t i = 0; i < 3; ++i) {
    ASSERT_EQ(kOk, pair.a().send(makeFrame(0x100 + i, i)));
    clock.advance_us(10);
  }
  // Then the other side reads them in order, stamped at send time, and then runs dry
  for (std::uint8_t i = 0; i < 3; ++i) {
    CanFrame f;
    ASSERT_EQ(kOk, pair.b().receive(f));
    EXPECT_EQ(0x100u + i, f.id);
    EXPECT_EQ(2, f.len);
    EXPECT_EQ(i, f.data[0]);
    EXPECT_EQ(1000u + 10u * i, f.stamp_us);
  }
  CanFrame f;
  EXPECT_EQ(-EAGAIN, pair.b().receive(f));
  EXPECT_EQ(3u, pair.a().counters().tx_ok);
  EXPECT_EQ(3u, pair.b().counters().rx_ok);
}

TEST(LoopbackBus, IsFullDuplexAndDoesNotEchoToSender) {
  ManualClock clock;
  LoopbackPair<4> pair(clock);
  ASSERT_EQ(kOk, pair.a().send(makeFrame(0x10, 1)));
  ASSERT_EQ(kOk, pair.b().send(makeFrame(0x20, 2)));
  CanFrame f;
  ASSERT_EQ(kOk, pair.a().receive(f));
  EXPECT_EQ(0x20u, f.id);
  EXPECT_EQ(-EAGAIN, pair.a().receive(f));
  ASSERT_EQ(kOk, pair.b().receive(f));
  EXPECT_EQ(0x10u, f.id);
}

TEST(LoopbackBus, FullRingCountsOverflowAtReceiverAndKeepsOldestFrames) {
  // Given a receiver with room for 4 frames
  ManualClock clock;
  LoopbackPair<4> pair(clock);
  // When 6 frames are sent before it reads
  for (std::uint8_t i = 0; i < 6; ++i) EXPECT_EQ(kOk, pair.a().send(makeFrame(0x100, i)));
  // Then the sender saw no failure, the receiver counts 2 lost, and reads the first 4
  EXPECT_EQ(6u, pair.a().counters().tx_ok);
  EXPECT_EQ(0u, pair.a().counters().tx_dropped);
  EXPECT_EQ(2u, pair.b().counters().rx_overflow);
  for (std::uint8_t i = 0; i < 4; ++i) {
    CanFrame f;
    ASSERT_EQ(kOk, pair.b().receive(f));
    EXPECT_EQ(i, f.data[0]);
  }
  // And the ring is usable again after draining
  EXPECT_EQ(kOk, pair.a().send(makeFrame(0x100, 9)));
  CanFrame f;
  ASSERT_EQ(kOk, pair.b().receive(f));
  EXPECT_EQ(9, f.data[0]);
}

TEST(LoopbackBus, FiltersKeepOnlyListedIdsAndDoNotOccupyTheRing) {
  ManualClock clock;
  LoopbackPair<2> pair(clock);
  const std::uint32_t ids[] = {0x120, 0x7FF};
  ASSERT_EQ(kOk, pair.b().setFilters(ids, 2));
  // Frames not on the list are dropped before queueing: no overflow although the ring is small
  for (std::uint32_t id : {0x100u, 0x120u, 0x121u, 0x000u, 0x7FFu, 0x500u}) {
    ASSERT_EQ(kOk, pair.a().send(makeFrame(id, 0)));
  }
  EXPECT_EQ(0u, pair.b().counters().rx_overflow);
  CanFrame f;
  ASSERT_EQ(kOk, pair.b().receive(f));
  EXPECT_EQ(0x120u, f.id);
  ASSERT_EQ(kOk, pair.b().receive(f));
  EXPECT_EQ(0x7FFu, f.id);
  EXPECT_EQ(-EAGAIN, pair.b().receive(f));
}

TEST(LoopbackBus, FilterBlocksAcceptARangeByMask) {
  ManualClock clock;
  LoopbackPair<8> pair(clock);
  const CanIdBlock blocks[] = {{0x100, 0x700}, {0x7FF, 0x7FF}};
  ASSERT_EQ(kOk, pair.b().setFilterBlocks(blocks, 2));
  EXPECT_TRUE(pair.b().filters().accepts(0x100));
  EXPECT_TRUE(pair.b().filters().accepts(0x1FF));
  EXPECT_FALSE(pair.b().filters().accepts(0x0FF));
  EXPECT_FALSE(pair.b().filters().accepts(0x200));
  EXPECT_EQ(0x700u, pair.b().filters().mask(0));
  for (std::uint32_t id : {0x0FFu, 0x100u, 0x1A5u, 0x200u, 0x7FEu, 0x7FFu}) {
    ASSERT_EQ(kOk, pair.a().send(makeFrame(id, 0)));
  }
  CanFrame f;
  for (std::uint32_t want : {0x100u, 0x1A5u, 0x7FFu}) {
    ASSERT_EQ(kOk, pair.b().receive(f));
    EXPECT_EQ(want, f.id);
  }
  EXPECT_EQ(-EAGAIN, pair.b().receive(f));
  // Invalid blocks are refused and the previous filter stays
  const CanIdBlock wide[] = {{0x800, 0x7FF}};
  const CanIdBlock wide_mask[] = {{0x100, 0xFFF}};
  EXPECT_EQ(-EINVAL, pair.b().setFilterBlocks(wide, 1));
  EXPECT_EQ(-EINVAL, pair.b().setFilterBlocks(wide_mask, 1));
  EXPECT_EQ(-EINVAL, pair.b().setFilterBlocks(nullptr, 1));
  EXPECT_EQ(2u, pair.b().filters().size());
}

TEST(LoopbackBus, EmptyFilterListAcceptsNothing) {
  ManualClock clock;
  LoopbackPair<2> pair(clock);
  ASSERT_EQ(kOk, pair.b().setFilters(nullptr, 0));
  ASSERT_EQ(kOk, pair.a().send(makeFrame(0x1, 0)));
  CanFrame f;
  EXPECT_EQ(-EAGAIN, pair.b().receive(f));
}

TEST(LoopbackBus, RejectsInvalidFiltersAndKeepsThePreviousList) {
  ManualClock clock;
  LoopbackPair<2> pair(clock);
  const std::uint32_t good[] = {0x10};
  ASSERT_EQ(kOk, pair.b().setFilters(good, 1));
  const std::uint32_t extended[] = {0x800};
  EXPECT_EQ(-EINVAL, pair.b().setFilters(extended, 1));
  std::uint32_t many[CanIdFilter::kCapacity + 1] = {};
  EXPECT_EQ(-EINVAL, pair.b().setFilters(many, CanIdFilter::kCapacity + 1));
  EXPECT_EQ(-EINVAL, pair.b().setFilters(nullptr, 1));
  ASSERT_EQ(1u, pair.b().filters().size());
  EXPECT_EQ(0x10u, pair.b().filters()[0]);
  EXPECT_EQ(kOk, pair.b().setFilters(many, CanIdFilter::kCapacity));
}

TEST(LoopbackBus, RejectsInvalidFramesWithoutCountingThem) {
  ManualClock clock;
  LoopbackPair<2> pair(clock);
  CanFrame too_long = makeFrame(0x10, 0);
  too_long.len = 9;
  CanFrame extended = makeFrame(0x800, 0);
  EXPECT_EQ(-EINVAL, pair.a().send(too_long));
  EXPECT_EQ(-EINVAL, pair.a().send(extended));
  EXPECT_EQ(0u, pair.a().counters().tx_ok);
  EXPECT_EQ(0u, pair.a().counters().tx_dropped);
  EXPECT_EQ(0u, pair.b().pending());
}

TEST(LoopbackBus, UnconnectedEndpointRefusesToSend) {
  ManualClock clock;
  FrameRingStorage<2> ring;
  LoopbackBus lonely(ring, clock);
  EXPECT_EQ(-ENOTCONN, lonely.send(makeFrame(0x10, 0)));
  EXPECT_EQ(0u, lonely.counters().tx_ok);
}

TEST(LoopbackBus, WaitReadableAnswersAtOnce) {
  ManualClock clock;
  LoopbackPair<2> pair(clock);
  EXPECT_EQ(-ETIMEDOUT, pair.b().waitReadable(1000000));
  EXPECT_EQ(0u, clock.now_us());  // a lockstep wait does not move time
  ASSERT_EQ(kOk, pair.a().send(makeFrame(0x10, 0)));
  EXPECT_EQ(kOk, pair.b().waitReadable(0));
}

TEST(LoopbackBus, InjectedBusOffIsCountedUntilRestart) {
  ManualClock clock;
  LoopbackPair<2> pair(clock);
  pair.a().injectErrorFrame(false);
  EXPECT_EQ(1u, pair.a().counters().error_frames);
  EXPECT_FALSE(pair.a().counters().in_bus_off);
  pair.a().injectErrorFrame(true);
  EXPECT_EQ(2u, pair.a().counters().error_frames);
  EXPECT_EQ(1u, pair.a().counters().bus_off);
  EXPECT_TRUE(pair.a().counters().in_bus_off);
  pair.a().injectRestart();
  EXPECT_FALSE(pair.a().counters().in_bus_off);
  EXPECT_EQ(1u, pair.a().counters().bus_off);
  EXPECT_EQ(3u, pair.a().counters().error_frames);  // the restart report is an error frame
}

TEST(LoopbackBus, TwoPairsAreIndependent) {
  ManualClock clock;
  LoopbackPair<2> first(clock);
  LoopbackPair<2> second(clock);
  ASSERT_EQ(kOk, first.a().send(makeFrame(0x10, 0)));
  EXPECT_EQ(1u, first.b().pending());
  EXPECT_EQ(0u, second.b().pending());
}

}  // namespace
}  // namespace lmpc::hal
