// Generic codec: Intel bit access, physical/raw conversion, frame encode/decode checks and the
// compile-time table rules.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <limits>

#include "protocol/codec.hpp"
#include "protocol/frames.hpp"

namespace {

using namespace lmpc::protocol;
using lmpc::hal::CanFrame;

TEST(ProtocolBits, GivenFieldAcrossBytes_WhenWritten_ThenIntelLayoutAndNeighboursUntouched) {
  std::uint8_t d[8] = {0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF};
  writeBits(d, 12, 8, 0x00);  // high nibble of byte 1, low nibble of byte 2
  EXPECT_EQ(d[1], 0x0F);
  EXPECT_EQ(d[2], 0xF0);
  EXPECT_EQ(d[0], 0xFF);
  EXPECT_EQ(d[3], 0xFF);
  writeBits(d, 12, 8, 0xA5);
  EXPECT_EQ(d[1], 0x5F);
  EXPECT_EQ(d[2], 0xFA);
  EXPECT_EQ(readBits(d, 12, 8), 0xA5u);
}

TEST(ProtocolBits, Given24BitAtByte2_WhenWritten_ThenLittleEndianBytes) {
  std::uint8_t d[8] = {};
  writeBits(d, 16, 24, 0x123456);
  EXPECT_EQ(d[2], 0x56);
  EXPECT_EQ(d[3], 0x34);
  EXPECT_EQ(d[4], 0x12);
  writeBits(d, 40, 24, 0xFFFFFFFF);  // only 24 bits land
  EXPECT_EQ(d[5], 0xFF);
  EXPECT_EQ(d[7], 0xFF);
  EXPECT_EQ(d[4], 0x12);
}

TEST(ProtocolRaw, GivenSignedField_WhenTopBitSet_ThenSignExtended) {
  const SignalSpec s{"S", 16, 24, true, 1, 0, -8388608, 8388607, ""};
  std::uint8_t d[8] = {};
  writeBits(d, 16, 24, 0xFFFFFF);
  EXPECT_EQ(readRaw(s, d), -1);
  writeBits(d, 16, 24, 0x800000);
  EXPECT_EQ(readRaw(s, d), -8388608);
  writeBits(d, 16, 24, 0x7FFFFF);
  EXPECT_EQ(readRaw(s, d), 8388607);
}

TEST(ProtocolPhysToRaw, GivenValues_ThenRoundedToNearestStep) {
  const SignalSpec& x = kGnssPositionSignals[3];  // PosX, 1 mm
  std::int64_t raw = 0;
  ASSERT_EQ(physToRaw(x, 1.0004, raw), Status::Ok);
  EXPECT_EQ(raw, 1000);
  ASSERT_EQ(physToRaw(x, -1.0006, raw), Status::Ok);
  EXPECT_EQ(raw, -1001);
  ASSERT_EQ(physToRaw(x, 8388.607, raw), Status::Ok);
  EXPECT_EQ(raw, 8388607);
  ASSERT_EQ(physToRaw(x, -8388.608, raw), Status::Ok);
  EXPECT_EQ(raw, -8388608);
}

TEST(ProtocolPhysToRaw, GivenNonFiniteOrOutOfRange_ThenErrorNotClamped) {
  const SignalSpec& v = kOdometrySignals[2];  // WheelSpeed [-20, 80]
  std::int64_t raw = 77;
  EXPECT_EQ(physToRaw(v, std::numeric_limits<double>::quiet_NaN(), raw), Status::NonFinite);
  EXPECT_EQ(physToRaw(v, std::numeric_limits<double>::infinity(), raw), Status::NonFinite);
  EXPECT_EQ(physToRaw(v, -std::numeric_limits<double>::infinity(), raw), Status::NonFinite);
  EXPECT_EQ(physToRaw(v, 80.006, raw), Status::OutOfRange);
  EXPECT_EQ(physToRaw(v, -20.006, raw), Status::OutOfRange);
  EXPECT_EQ(physToRaw(v, 1e300, raw), Status::OutOfRange);
  EXPECT_EQ(physToRaw(v, -1e300, raw), Status::OutOfRange);
  EXPECT_EQ(raw, 77);  // untouched on error
  EXPECT_EQ(physToRaw(v, 80.004, raw), Status::Ok);  // rounds onto max
  EXPECT_EQ(raw, 8000);
}

TEST(ProtocolRawToPhys, GivenRawOutsideLimits_ThenOutOfRange) {
  const SignalSpec& v = kOdometrySignals[2];
  double phys = 0;
  EXPECT_EQ(rawToPhys(v, 8001, phys), Status::OutOfRange);
  EXPECT_EQ(rawToPhys(v, -2001, phys), Status::OutOfRange);
  ASSERT_EQ(rawToPhys(v, -2000, phys), Status::Ok);
  EXPECT_DOUBLE_EQ(phys, -20.0);
}

SignalValues speedValues(double speed) {
  SignalValues v;
  v.v[signalIndex(kSpeedCommand, "SpeedCmd")] = speed;
  return v;
}

TEST(ProtocolEncodeFrame, GivenValidValues_ThenIdLenCounterAndCrcSet) {
  CanFrame f;
  ASSERT_EQ(encodeFrame(kSpeedCommand, speedValues(8.33), 14, f), Status::Ok);
  EXPECT_EQ(f.id, 0x201u);
  EXPECT_EQ(f.len, 8);
  EXPECT_EQ(f.data[1] & 0x0F, 14);
  EXPECT_EQ(f.data[1] >> 4, 0);  // spare bits zero
  EXPECT_EQ(f.data[2] | (f.data[3] << 8), 833);
  for (int i = 4; i < 8; ++i) EXPECT_EQ(f.data[i], 0);
  EXPECT_EQ(f.data[0], e2eCrc(kSpeedCommand.data_id, f.data, 8));
  EXPECT_EQ(f.stamp_us, 0u);
}

TEST(ProtocolEncodeFrame, GivenBadValueOrCounter15_ThenEmptyFrame) {
  CanFrame f;
  f.id = 0x123;
  f.len = 8;
  EXPECT_EQ(encodeFrame(kSpeedCommand, speedValues(std::nan("")), 0, f), Status::NonFinite);
  EXPECT_EQ(f.id, 0u);
  EXPECT_EQ(f.len, 0);
  EXPECT_EQ(encodeFrame(kSpeedCommand, speedValues(81), 0, f), Status::OutOfRange);
  EXPECT_EQ(f.len, 0);
  EXPECT_EQ(encodeFrame(kSpeedCommand, speedValues(1), 15, f), Status::OutOfRange);
  EXPECT_EQ(f.len, 0);
}

CanFrame validSpeedFrame(std::uint8_t counter = 3) {
  CanFrame f;
  EXPECT_EQ(encodeFrame(kSpeedCommand, speedValues(-1.5), counter, f), Status::Ok);
  return f;
}

void reseal(const FrameSpec& spec, CanFrame& f) { f.data[0] = e2eCrc(spec.data_id, f.data, f.len); }

TEST(ProtocolDecodeFrame, GivenValidFrame_ThenValuesIncludingE2eSignals) {
  SignalValues v;
  const CanFrame f = validSpeedFrame(3);
  ASSERT_EQ(decodeFrame(kSpeedCommand, f, v), Status::Ok);
  EXPECT_DOUBLE_EQ(v.v[kCounterSignal], 3);
  EXPECT_DOUBLE_EQ(v.v[kCrcSignal], f.data[0]);
  EXPECT_NEAR(v.v[signalIndex(kSpeedCommand, "SpeedCmd")], -1.5, 0.005);
}

TEST(ProtocolDecodeFrame, GivenEachDefect_ThenItsStatusInCheckOrder) {
  SignalValues v;
  CanFrame f = validSpeedFrame();
  f.id = 0x200;
  EXPECT_EQ(decodeFrame(kSpeedCommand, f, v), Status::UnknownId);
  f.len = 7;  // id is checked first
  EXPECT_EQ(decodeFrame(kSpeedCommand, f, v), Status::UnknownId);

  f = validSpeedFrame();
  f.len = 7;
  EXPECT_EQ(decodeFrame(kSpeedCommand, f, v), Status::WrongLength);
  f.len = 9;
  EXPECT_EQ(decodeFrame(kSpeedCommand, f, v), Status::WrongLength);

  f = validSpeedFrame();
  for (int byte = 0; byte < 8; ++byte) {
    for (int bit = 0; bit < 8; ++bit) {
      CanFrame g = f;
      g.data[byte] ^= static_cast<std::uint8_t>(1u << bit);
      EXPECT_EQ(decodeFrame(kSpeedCommand, g, v), Status::BadCrc) << byte << ":" << bit;
    }
  }

  f = validSpeedFrame();
  writeBits(f.data, 16, 16, 8001);  // 80.01 m/s
  reseal(kSpeedCommand, f);
  EXPECT_EQ(decodeFrame(kSpeedCommand, f, v), Status::OutOfRange);

  f = validSpeedFrame();
  writeBits(f.data, 8, 4, 15);  // counter 15 is never sent
  reseal(kSpeedCommand, f);
  EXPECT_EQ(decodeFrame(kSpeedCommand, f, v), Status::OutOfRange);
}

TEST(ProtocolReceive, GivenStream_ThenEveryOutcomeCountedAndStampKept) {
  E2eReceiver rx;
  SignalValues v;
  CanFrame f = validSpeedFrame(5);
  f.stamp_us = 123;
  EXPECT_EQ(receive(kSpeedCommand, f, rx, v), Status::Ok);
  EXPECT_EQ(rx.last_valid_us, 123u);
  f.stamp_us = 456;
  EXPECT_EQ(receive(kSpeedCommand, f, rx, v), Status::CounterRepeated);
  EXPECT_EQ(rx.last_valid_us, 123u);  // a rejected frame does not refresh the timeout
  EXPECT_DOUBLE_EQ(v.v[signalIndex(kSpeedCommand, "SpeedCmd")], 0.0);
  f.data[3] ^= 1;
  EXPECT_EQ(receive(kSpeedCommand, f, rx, v), Status::BadCrc);
  EXPECT_EQ(rx.valid, 1u);
  EXPECT_EQ(rx.counter_repeated, 1u);
  EXPECT_EQ(rx.bad_crc, 1u);
}

TEST(ProtocolFindFrame, GivenIds_ThenTableOrNull) {
  for (const FrameSpec* f : kFrames) EXPECT_EQ(findFrame(f->id), f);
  EXPECT_EQ(findFrame(0x7FF), nullptr);
  EXPECT_EQ(findFrame(0x000), nullptr);
}

// The layout rules reject broken tables (the real ones are static_asserted in frames.hpp).
constexpr SignalSpec kOverlap[] = {{"Crc", 0, 8, false, 1, 0, 0, 255, ""},
                                   {"Counter", 8, 4, false, 1, 0, 0, 14, ""},
                                   {"A", 16, 8, false, 1, 0, 0, 255, ""},
                                   {"B", 20, 8, false, 1, 0, 0, 255, ""}};
constexpr SignalSpec kTooWideRange[] = {{"Crc", 0, 8, false, 1, 0, 0, 255, ""},
                                        {"Counter", 8, 4, false, 1, 0, 0, 14, ""},
                                        {"A", 16, 8, true, 1, 0, -128, 128, ""}};
constexpr SignalSpec kOffGrid[] = {{"Crc", 0, 8, false, 1, 0, 0, 255, ""},
                                   {"Counter", 8, 4, false, 1, 0, 0, 14, ""},
                                   {"A", 16, 8, false, 0.1, 0, 0, 10.05, ""}};
constexpr SignalSpec kNoCounter[] = {{"Crc", 0, 8, false, 1, 0, 0, 255, ""},
                                     {"Counter", 8, 4, false, 1, 0, 0, 15, ""}};
constexpr SignalSpec kDuplicate[] = {{"Crc", 0, 8, false, 1, 0, 0, 255, ""},
                                     {"Counter", 8, 4, false, 1, 0, 0, 14, ""},
                                     {"A", 16, 8, false, 1, 0, 0, 255, ""},
                                     {"A", 24, 8, false, 1, 0, 0, 255, ""}};
constexpr FrameSpec frameOf(const SignalSpec* s, std::uint8_t n) { return {"T", 0x400, 8, 100, 300, 1, "X", s, n}; }
static_assert(!isValidFrame(frameOf(kOverlap, 4)));
static_assert(!isValidFrame(frameOf(kTooWideRange, 3)));
static_assert(!isValidFrame(frameOf(kOffGrid, 3)));
static_assert(!isValidFrame(frameOf(kNoCounter, 2)));
static_assert(!isValidFrame(frameOf(kDuplicate, 4)));
static_assert(isValidFrame(frameOf(kOverlap, 3)));

TEST(ProtocolTables, GivenAllFrames_ThenTimeoutIsThreePeriodsAndIdsInTheirBlocks) {
  for (const FrameSpec* f : kFrames) {
    const bool burst = f->id >= kRouteHeader.id && f->id <= kRouteEnd.id;  // the route transfer
    if (burst) {  // not periodic: the longest gap inside a transfer, its timeout one period more
      EXPECT_EQ(f->period_ms, kRouteFrameGapMs) << f->name;
      EXPECT_EQ(f->timeout_ms, kRouteFrameGapMs + kControlPeriodMs) << f->name;
    } else {
      EXPECT_EQ(f->timeout_ms, 3 * f->period_ms) << f->name;
    }
    EXPECT_TRUE(isValidFrame(*f)) << f->name;
  }
  EXPECT_EQ(kRouteHeader.id & 0xF00, 0x100u);
  EXPECT_EQ(kRouteEnd.id & 0xF00, 0x100u);
  EXPECT_EQ(kRouteStatus.id & 0xF00, 0x300u);
  EXPECT_EQ(kGnssPosition.id & 0xF00, 0x100u);
  EXPECT_EQ(kOdometry.id & 0xF00, 0x100u);
  EXPECT_EQ(kSteeringCommand.id & 0xF00, 0x200u);
  EXPECT_EQ(kControllerStatus.id & 0xF00, 0x300u);
}

}  // namespace
