// E2E: CRC-8 SAE J1850 against the AUTOSAR check values and an independent bitwise CRC, alive
// counter arithmetic, sequence and timeout checks of E2eReceiver.
#include <gtest/gtest.h>

#include <cstdint>
#include <vector>

#include "protocol/e2e.hpp"

namespace {

using namespace lmpc::protocol;

// Reference: bit by bit, MSB first, straight from the polynomial definition.
std::uint8_t referenceCrc(const std::vector<std::uint8_t>& bytes) {
  std::uint8_t crc = 0xFF;
  for (std::uint8_t b : bytes) {
    for (int bit = 7; bit >= 0; --bit) {
      const bool in = ((b >> bit) & 1u) != 0;
      const bool top = (crc & 0x80u) != 0;
      crc = static_cast<std::uint8_t>(crc << 1);
      if (in != top) crc ^= 0x1D;
    }
  }
  return static_cast<std::uint8_t>(crc ^ 0xFF);
}

struct CheckValue {
  std::vector<std::uint8_t> data;
  std::uint8_t crc;
};

// AUTOSAR SWS CRC Library, CRC-8 SAE J1850 check values.
const CheckValue kCheckValues[] = {
    {{0x00, 0x00, 0x00, 0x00}, 0x59},
    {{0xF2, 0x01, 0x83}, 0x37},
    {{0x0F, 0xAA, 0x00, 0x55}, 0x79},
    {{0x00, 0xFF, 0x55, 0x11}, 0xB8},
    {{0x33, 0x22, 0x55, 0xAA, 0xBB, 0xCC, 0xDD, 0xEE, 0xFF}, 0xCB},
    {{0x92, 0x6B, 0x55}, 0x8C},
    {{0xFF, 0xFF, 0xFF, 0xFF}, 0x74},
};

TEST(ProtocolCrc8J1850, GivenAutosarCheckValues_WhenComputed_ThenBothImplementationsMatchThem) {
  for (const CheckValue& c : kCheckValues) {
    EXPECT_EQ(referenceCrc(c.data), c.crc);
    EXPECT_EQ(crc8J1850(c.data.data(), c.data.size()), c.crc);
  }
}

TEST(ProtocolCrc8J1850, GivenStandardCheckString_WhenComputed_ThenCatalogueCheckIs0x4B) {
  const std::vector<std::uint8_t> s = {'1', '2', '3', '4', '5', '6', '7', '8', '9'};
  EXPECT_EQ(crc8J1850(s.data(), s.size()), 0x4B);  // CRC-8/SAE-J1850 "check" parameter
  EXPECT_EQ(referenceCrc(s), 0x4B);
}

TEST(ProtocolCrc8J1850, GivenEverySingleByteAndPairs_WhenComputed_ThenTableMatchesBitwise) {
  for (unsigned a = 0; a < 256; ++a) {
    const std::vector<std::uint8_t> one = {static_cast<std::uint8_t>(a)};
    ASSERT_EQ(crc8J1850(one.data(), 1), referenceCrc(one)) << a;
    const std::vector<std::uint8_t> two = {static_cast<std::uint8_t>(a), static_cast<std::uint8_t>(255 - a)};
    ASSERT_EQ(crc8J1850(two.data(), 2), referenceCrc(two)) << a;
  }
}

TEST(ProtocolE2eCrc, GivenFrame_WhenComputed_ThenEqualsCrcOverDataIdLowHighAndBytes1To7) {
  const std::uint8_t frame[8] = {0xAA, 0x13, 0x22, 0x33, 0x44, 0x55, 0x66, 0x77};
  const std::vector<std::uint8_t> stream = {0x10, 0x4C, 0x13, 0x22, 0x33, 0x44, 0x55, 0x66, 0x77};
  EXPECT_EQ(e2eCrc(0x4C10, frame, 8), referenceCrc(stream));
  // Byte 0 (the CRC slot) does not take part; the data ID does.
  std::uint8_t other[8];
  for (int i = 0; i < 8; ++i) other[i] = frame[i];
  other[0] = 0x00;
  EXPECT_EQ(e2eCrc(0x4C10, other, 8), e2eCrc(0x4C10, frame, 8));
  EXPECT_NE(e2eCrc(0x4C11, frame, 8), e2eCrc(0x4C10, frame, 8));
  EXPECT_NE(e2eCrc(0x104C, frame, 8), e2eCrc(0x4C10, frame, 8));  // byte order of the data ID matters
}

TEST(ProtocolAliveCounter, GivenCounter14_WhenAdvanced_ThenWrapsTo0AndDeltaIs1) {
  EXPECT_EQ(nextCounter(0), 1);
  EXPECT_EQ(nextCounter(13), 14);
  EXPECT_EQ(nextCounter(14), 0);
  EXPECT_EQ(counterDelta(14, 0), 1);
  EXPECT_EQ(counterDelta(13, 1), 3);
  EXPECT_EQ(counterDelta(5, 5), 0);
  EXPECT_EQ(counterDelta(0, 14), 14);
}

TEST(ProtocolCheckSequence, GivenFirstFrame_WhenAnyCounter_ThenAcceptedAsStart) {
  E2eReceiver rx;
  EXPECT_EQ(checkSequence(rx, 9), Status::Ok);
  EXPECT_TRUE(rx.have_counter);
  EXPECT_EQ(rx.last_counter, 9);
}

TEST(ProtocolCheckSequence, GivenRunningStream_WhenCounterWrapsFrom14_ThenOk) {
  E2eReceiver rx;
  std::uint8_t c = 10;
  for (int i = 0; i < 40; ++i, c = nextCounter(c)) ASSERT_EQ(checkSequence(rx, c), Status::Ok) << i;
  EXPECT_EQ(rx.lost_frames, 0u);
}

TEST(ProtocolCheckSequence, GivenRepeatedCounter_ThenCounterRepeatedAndStateKept) {
  E2eReceiver rx;
  ASSERT_EQ(checkSequence(rx, 4), Status::Ok);
  EXPECT_EQ(checkSequence(rx, 4), Status::CounterRepeated);
  EXPECT_EQ(rx.last_counter, 4);
  EXPECT_EQ(checkSequence(rx, 5), Status::Ok);
}

TEST(ProtocolCheckSequence, GivenLossesWithinMaxDelta_ThenOkAndLostFramesCounted) {
  E2eReceiver rx;
  ASSERT_EQ(checkSequence(rx, 13), Status::Ok);
  EXPECT_EQ(checkSequence(rx, 1), Status::Ok);  // 14 and 0 lost: delta 3 = default max
  EXPECT_EQ(rx.lost_frames, 2u);
}

TEST(ProtocolCheckSequence, GivenJumpBeyondMaxDelta_ThenCounterJumpAndResynchronised) {
  E2eReceiver rx;
  ASSERT_EQ(checkSequence(rx, 0), Status::Ok);
  EXPECT_EQ(checkSequence(rx, 4), Status::CounterJump);  // delta 4 > 3
  EXPECT_EQ(checkSequence(rx, 5), Status::Ok);            // next in sequence after the new start
}

TEST(ProtocolCheckSequence, GivenMaxDelta1_WhenOneFrameLost_ThenCounterJump) {
  E2eReceiver rx;
  rx.max_delta_counter = 1;
  ASSERT_EQ(checkSequence(rx, 14), Status::Ok);
  EXPECT_EQ(checkSequence(rx, 0), Status::Ok);
  EXPECT_EQ(checkSequence(rx, 2), Status::CounterJump);
}

TEST(ProtocolCheckTimeout, GivenValidFrameAt1s_WhenChecked_ThenTimeoutOnlyAfterTimeoutAndCountedOnce) {
  E2eReceiver rx;
  ASSERT_EQ(checkSequence(rx, 3), Status::Ok);
  rx.last_valid_us = 1'000'000;
  EXPECT_EQ(checkTimeout(rx, 300, 1'300'000), Status::Ok);  // exactly the timeout: still alive
  EXPECT_EQ(checkTimeout(rx, 300, 1'300'001), Status::Timeout);
  EXPECT_EQ(checkTimeout(rx, 300, 2'000'000), Status::Timeout);
  EXPECT_EQ(rx.timeouts, 1u);
  EXPECT_TRUE(rx.timed_out);
  EXPECT_FALSE(rx.have_counter);  // the next frame starts a new sequence instead of a jump
  EXPECT_EQ(checkSequence(rx, 12), Status::Ok);
}

TEST(ProtocolCheckTimeout, GivenNothingEverReceived_WhenTimeoutSinceStartUp_ThenTimeout) {
  E2eReceiver rx;
  EXPECT_EQ(checkTimeout(rx, 300, 200'000), Status::Ok);
  EXPECT_EQ(checkTimeout(rx, 300, 400'000), Status::Timeout);
}

TEST(ProtocolCount, GivenEachStatus_ThenExactlyItsCounterMoves) {
  E2eReceiver rx;
  count(rx, Status::Ok);
  count(rx, Status::UnknownId);
  count(rx, Status::WrongLength);
  count(rx, Status::WrongLength);
  count(rx, Status::BadCrc);
  count(rx, Status::CounterRepeated);
  count(rx, Status::CounterJump);
  count(rx, Status::OutOfRange);
  count(rx, Status::Timeout);
  EXPECT_EQ(rx.valid, 1u);
  EXPECT_EQ(rx.unknown_id, 1u);
  EXPECT_EQ(rx.wrong_length, 2u);
  EXPECT_EQ(rx.bad_crc, 1u);
  EXPECT_EQ(rx.counter_repeated, 1u);
  EXPECT_EQ(rx.counter_jump, 1u);
  EXPECT_EQ(rx.out_of_range, 1u);
  EXPECT_EQ(rx.timeouts, 1u);
  rx.bad_crc = UINT32_MAX;
  count(rx, Status::BadCrc);
  EXPECT_EQ(rx.bad_crc, UINT32_MAX);  // saturates
}

}  // namespace
