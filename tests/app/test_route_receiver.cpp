// RouteReceiver: the route transfer over CAN (docs/can.md, "Route transfer"): every refusal,
// reordering, duplicates, a route exactly at the capacity, and the CRC-32 against the
// bit-by-bit one of route_sender.hpp.
#include <gtest/gtest.h>

#include <memory>

#include "app/route_receiver.hpp"
#include "route_sender.hpp"

namespace lmpc::app::test {
namespace {

constexpr int kRaw = 300;
using SmallPath = ReferencePath<512>;
using Receiver = RouteReceiver<SmallPath, kRaw>;

struct Rx {
  FaultCounters c;
  std::unique_ptr<Receiver> r = std::make_unique<Receiver>(c, RouteOptions{}, 0);
  RouteSender tx;
  std::uint64_t now_us = 1000000;

  void feed(const std::vector<hal::CanFrame>& fs) {
    for (const hal::CanFrame& f : fs) {
      now_us += 500;
      r->onFrame(f, now_us);
    }
  }
};

RouteTransfer arc(std::uint8_t id, int n = 120) {
  RouteTransfer t;
  t.route_id = id;
  t.points = arcPoints(n, 1.0, 80.0, 8.0, 100.0, -50.0);
  return t;
}

void expectRefused(Rx& x, RouteRefusal why, std::uint32_t FaultCounters::*counter) {
  EXPECT_EQ(x.r->state(), RouteRxState::Refused);
  EXPECT_EQ(x.r->lastRefusal(), why);
  EXPECT_EQ(x.c.*counter, 1u);
  EXPECT_EQ(x.c.routes_accepted, 0u);
  RouteHandover<SmallPath> h;
  EXPECT_FALSE(x.r->takePending(h));
}

TEST(RouteReceiver, Crc32IsZlibsOnTheCheckStringAndOnArbitraryBytes) {
  Crc32 c;
  for (const char* p = "123456789"; *p != 0; ++p) c.add(static_cast<std::uint8_t>(*p));
  EXPECT_EQ(c.value(), 0xCBF43926u);  // the CRC-32 check value
  std::vector<std::uint8_t> bytes;
  Crc32 d;
  std::uint32_t seed = 12345;
  for (int i = 0; i < 1000; ++i) {
    seed = seed * 1103515245u + 12345u;
    bytes.push_back(static_cast<std::uint8_t>(seed >> 16));
    d.add(bytes.back());
  }
  EXPECT_EQ(d.value(), crc32Bitwise(bytes));
}

TEST(RouteReceiver, AWholeTransferIsConditionedAndHandedOverOnce) {
  Rx x;
  const RouteTransfer t = arc(7);
  x.feed(x.tx.frames(t));
  EXPECT_EQ(x.r->state(), RouteRxState::Accepted);
  EXPECT_EQ(x.c.routes_accepted, 1u);
  RouteHandover<SmallPath> h;
  ASSERT_TRUE(x.r->takePending(h));
  EXPECT_FALSE(x.r->takePending(h)) << "handed over once";
  ASSERT_NE(h.path, nullptr);
  EXPECT_EQ(h.route_id, 7);
  EXPECT_FALSE(h.continuation);
  EXPECT_EQ(x.r->routeIdInForce(), 7);
  const SmallPath& p = *h.path;
  ASSERT_TRUE(p.loaded());
  EXPECT_NEAR(p.x(0), 100.0, 1e-3);
  EXPECT_NEAR(p.y(0), -50.0, 1e-3);
  EXPECT_NEAR(p.length_m(), 119.0, 0.05);  // 119 m of arc
  EXPECT_NEAR(p.speed(p.size() / 4), 8.0, 1e-3);  // (the stop ramp at 0.5 m/s^2 takes the last 64 m)
  EXPECT_NEAR(p.speed(p.size() - 1), 0.0, 1e-6) << "an open route stops at its end";
  EXPECT_NEAR(p.curvature(p.size() / 2), 1.0 / 80.0, 1e-3);
}

TEST(RouteReceiver, ARouteExactlyAtTheCapacityIsAcceptedOneMoreIsTooLong) {
  Rx x;
  x.feed(x.tx.frames(arc(1, kRaw)));
  EXPECT_EQ(x.c.routes_accepted, 1u);
  Rx y;
  y.feed(y.tx.frames(arc(2, kRaw + 1)));
  expectRefused(y, RouteRefusal::TooLong, &FaultCounters::route_refused_too_long);
  EXPECT_EQ(y.r->refusedRouteId(), 2);
  EXPECT_EQ(y.c.route_frames_ignored, static_cast<std::uint32_t>(kRaw + 1 + 2)) << "start, segments, end";
}

TEST(RouteReceiver, ACorruptedFrameRefusesTheTransferAsBadE2e) {
  Rx x;
  std::vector<hal::CanFrame> fs = x.tx.frames(arc(3));
  fs[40].data[4] ^= 0x10;  // one bit of a segment's DeltaY: the frame's CRC-8 fails
  x.feed(fs);
  expectRefused(x, RouteRefusal::BadE2e, &FaultCounters::route_refused_e2e);
}

TEST(RouteReceiver, SwappedSegmentsAreOutOfOrder) {
  Rx x;
  std::vector<hal::CanFrame> fs = x.tx.frames(arc(3));
  std::swap(fs[10], fs[11]);
  x.feed(fs);
  expectRefused(x, RouteRefusal::OutOfOrder, &FaultCounters::route_refused_order);
}

TEST(RouteReceiver, SegmentsBeforeTheStartFrameAreOutOfOrder) {
  Rx x;
  std::vector<hal::CanFrame> fs = x.tx.frames(arc(3));
  std::swap(fs[1], fs[2]);  // segment 0 before RouteStart
  x.feed(fs);
  expectRefused(x, RouteRefusal::OutOfOrder, &FaultCounters::route_refused_order);
}

TEST(RouteReceiver, ARepeatedSegmentIsIgnoredAndCountedARepeatWithOtherContentIsRefused) {
  Rx x;
  std::vector<hal::CanFrame> fs = x.tx.frames(arc(4));
  std::vector<hal::CanFrame> dup(fs.begin(), fs.begin() + 31);
  dup.push_back(fs[30]);  // segment 28 again, same content (its alive counter too)
  dup.insert(dup.end(), fs.begin() + 31, fs.end());
  x.feed(dup);
  EXPECT_EQ(x.c.routes_accepted, 1u);
  EXPECT_EQ(x.c.route_duplicates, 1u);

  Rx y;
  RouteSender other;
  RouteTransfer t = arc(4);
  std::vector<hal::CanFrame> a = y.tx.frames(t);
  t.points[28].v_mps = 5;  // the same index with another speed
  const std::vector<hal::CanFrame> b = other.frames(t);
  std::vector<hal::CanFrame> mixed(a.begin(), a.begin() + 31);
  mixed.push_back(b[30]);
  mixed.insert(mixed.end(), a.begin() + 31, a.end());
  y.feed(mixed);
  expectRefused(y, RouteRefusal::OutOfOrder, &FaultCounters::route_refused_order);
}

TEST(RouteReceiver, AMissingSegmentIsRefused) {
  Rx x;
  std::vector<hal::CanFrame> fs = x.tx.frames(arc(5));
  fs.erase(fs.begin() + 50);  // the next index arrives early: out of order
  x.feed(fs);
  expectRefused(x, RouteRefusal::OutOfOrder, &FaultCounters::route_refused_order);
  Rx y;
  std::vector<hal::CanFrame> gs = y.tx.frames(arc(5));
  gs.erase(gs.end() - 2);  // the last segment: the end comes one short
  y.feed(gs);
  expectRefused(y, RouteRefusal::WrongCount, &FaultCounters::route_refused_count);
}

TEST(RouteReceiver, ACountInTheEndFrameThatDiffersFromTheHeaderIsWrongCount) {
  Rx x;
  std::vector<hal::CanFrame> fs = x.tx.frames(arc(5, 100));
  RouteSender other;
  const std::vector<hal::CanFrame> longer = other.frames(arc(5, 101));
  fs.back() = longer.back();  // RouteEnd of 101 segments after 100
  x.feed(fs);
  expectRefused(x, RouteRefusal::WrongCount, &FaultCounters::route_refused_count);
}

TEST(RouteReceiver, AChecksumMismatchIsRefused) {
  Rx x;
  x.feed(x.tx.frames(arc(6), 0x00010000u));
  expectRefused(x, RouteRefusal::Checksum, &FaultCounters::route_refused_checksum);
}

TEST(RouteReceiver, PointsTheConditionerRefusesAreRefusedWithItsReport) {
  Rx x;
  RouteTransfer t;
  t.route_id = 8;
  t.points = arcPoints(60, 1.0, 3.0, 5.0);  // a 3 m radius: tighter than the steering can drive
  x.feed(x.tx.frames(t));
  expectRefused(x, RouteRefusal::Conditioning, &FaultCounters::route_refused_conditioning);
  EXPECT_EQ(x.r->lastReport().status, PathStatus::CurvatureTooTight);
  Rx y;
  RouteTransfer u;
  u.points = {{1, 1, 5}, {1, 1, 5}, {1, 1, 5}, {1, 1, 5}};  // one point four times
  y.feed(y.tx.frames(u));
  expectRefused(y, RouteRefusal::Conditioning, &FaultCounters::route_refused_conditioning);
  EXPECT_EQ(y.r->lastReport().status, PathStatus::TooFewPoints);
}

TEST(RouteReceiver, ATransferThatStopsIsRefusedAfterTheGap) {
  Rx x;
  std::vector<hal::CanFrame> fs = x.tx.frames(arc(9));
  fs.resize(60);
  x.feed(fs);
  x.r->poll(x.now_us + protocol::kRouteFrameGapMs * 1000u);
  EXPECT_EQ(x.r->state(), RouteRxState::Receiving) << "at the gap: still waiting";
  x.r->poll(x.now_us + protocol::kRouteFrameGapMs * 1000u + 1);
  expectRefused(x, RouteRefusal::Timeout, &FaultCounters::route_refused_timeout);
}

TEST(RouteReceiver, AWindowOfARouteNotInForceIsRefusedALapAsWindowsToo) {
  Rx x;
  RouteTransfer t = arc(10);
  t.continuation = true;  // route 0 is in force
  x.feed(x.tx.frames(t));
  expectRefused(x, RouteRefusal::NotContinuation, &FaultCounters::route_refused_continuation);
  Rx y;
  RouteTransfer lap = arc(11);
  lap.closed = true;
  lap.more_follows = true;
  y.feed(y.tx.frames(lap));
  expectRefused(y, RouteRefusal::TooLong, &FaultCounters::route_refused_too_long);
}

TEST(RouteReceiver, AHeaderInsideATransferRefusesItAndStartsTheNewOne) {
  Rx x;
  std::vector<hal::CanFrame> fs = x.tx.frames(arc(12));
  fs.resize(40);
  x.feed(fs);
  x.feed(x.tx.frames(arc(13)));
  EXPECT_EQ(x.c.route_refused_order, 1u);
  EXPECT_EQ(x.r->refusedRouteId(), 12);
  EXPECT_EQ(x.c.routes_accepted, 1u);
  RouteHandover<SmallPath> h;
  ASSERT_TRUE(x.r->takePending(h));
  EXPECT_EQ(h.route_id, 13);
}

TEST(RouteReceiver, ARefusalLeavesTheBufferInForceAloneAndTheNextRouteUsesTheOther) {
  Rx x;
  x.feed(x.tx.frames(arc(1)));
  RouteHandover<SmallPath> first;
  ASSERT_TRUE(x.r->takePending(first));
  const Scalar x0 = first.path->x(10), len = first.path->length_m();
  RouteTransfer moved = arc(2);
  for (RoutePoint& p : moved.points) p.x_m += 500;
  x.feed(x.tx.frames(moved, 1u));  // checksum wrong
  EXPECT_EQ(x.r->lastRefusal(), RouteRefusal::Checksum);
  EXPECT_EQ(first.path->x(10), x0);
  EXPECT_EQ(first.path->length_m(), len);
  EXPECT_EQ(x.r->routeIdInForce(), 1);
  x.feed(x.tx.frames(moved));
  RouteHandover<SmallPath> second;
  ASSERT_TRUE(x.r->takePending(second));
  EXPECT_NE(second.path, first.path) << "conditioned into the standby buffer";
  EXPECT_NEAR(second.path->x(0), 600.0, 1e-3);
  EXPECT_EQ(first.path->x(10), x0) << "the previous one untouched until the swap";
}

TEST(RouteReceiver, FramesOutsideATransferAreIgnoredAndCounted) {
  Rx x;
  const std::vector<hal::CanFrame> fs = x.tx.frames(arc(1));
  x.feed({fs[5], fs[6], fs.back()});
  EXPECT_EQ(x.r->state(), RouteRxState::Idle);
  EXPECT_EQ(x.c.route_frames_ignored, 3u);
  hal::CanFrame other = fs[5];
  other.id = protocol::kOdometry.id;
  EXPECT_FALSE(x.r->onFrame(other, x.now_us)) << "not a route frame";
}

TEST(RouteReceiver, StatusFrameCarriesTheStateTheRefusalAndTheProgress) {
  Rx x;
  x.feed(x.tx.frames(arc(9), 5u));
  const hal::CanFrame f = x.r->statusFrame(static_cast<Scalar>(1234.56), static_cast<Scalar>(300));
  protocol::SignalValues v;
  ASSERT_EQ(protocol::decodeFrame(protocol::kRouteStatus, f, v), protocol::Status::Ok);
  const auto& s = protocol::kRouteStatus;
  EXPECT_EQ(v.v[protocol::signalIndex(s, "RouteId")], 0.0);
  EXPECT_EQ(v.v[protocol::signalIndex(s, "RouteRxState")], 3.0);
  EXPECT_EQ(v.v[protocol::signalIndex(s, "LastRefusal")], 4.0);
  EXPECT_EQ(v.v[protocol::signalIndex(s, "Transfers")], 1.0);
  EXPECT_NEAR(v.v[protocol::signalIndex(s, "Progress")], 1234.6, 1e-6);
  EXPECT_EQ(v.v[protocol::signalIndex(s, "WindowAhead")], 255.0) << "saturated";
}

}  // namespace
}  // namespace lmpc::app::test
