// A planner-fed ECU starts without a route (lmpc-ecu without --path, LoopConfig::wait_for_route):
// it waits in Standby with NotReadyReasons bit 2 and RouteStatus.NoRoute 1, sends no command,
// refuses Engage and a Continuation, and takes the usual lifecycle once a route received over
// CAN is adopted. Without wait_for_route an unloaded start-up path stays a configuration fault.
#include <gtest/gtest.h>

#include <memory>

#include "app/route_io.hpp"
#include "app/route_receiver.hpp"
#include "hal/loopback/loopback_pair.hpp"
#include "loop_bench.hpp"
#include "route_sender.hpp"

namespace lmpc::app::test {
namespace {

using BenchReceiver = RouteReceiver<BenchPath, 4095>;
namespace nr = protocol::not_ready;

RouteTransfer line(std::uint8_t id, double x0, double offset_m, int n, double v_mps) {
  RouteTransfer t;
  t.route_id = id;
  for (int i = 0; i < n; ++i) t.points.push_back({x0 + i, offset_m, v_mps});
  return t;
}

// The bench with its start-up path replaced by an unloaded one, and a receiver that knows it.
struct NoRouteBench {
  explicit NoRouteBench(LoopConfig cfg) : b(cfg, 0.0) {
    cfg.wait_for_route = true;
    b.path = std::make_unique<BenchPath>();  // unloaded: no route
    b.loop = std::make_unique<BenchLoop>(cfg, *b.path, b.clock);
    rx = std::make_unique<BenchReceiver>(b.loop->faultCounters(), RouteOptions{}, 0);
    rx->startWithoutRoute();
  }
  // The RouteStatus of now, decoded.
  protocol::SignalValues status() {
    protocol::SignalValues v;
    EXPECT_EQ(protocol::decodeFrame(protocol::kRouteStatus, rx->statusFrame(b.loop->routeProgress_m(),
                                                                             b.loop->windowAhead_m()), v),
              protocol::Status::Ok);
    return v;
  }
  static double sig(const protocol::SignalValues& v, const char* name) {
    return v.v[protocol::signalIndex(protocol::kRouteStatus, name)];
  }
  // Feeds a whole transfer to the receiver and adopts it before the next step (as route_io does).
  bool sendAndAdopt(const RouteTransfer& t) {
    for (const hal::CanFrame& f : tx.frames(t)) rx->onFrame(f, b.now_us);
    return adoptPendingRoute(*b.loop, *rx, b.now_us);
  }
  Bench b;
  std::unique_ptr<BenchReceiver> rx;
  RouteSender tx;
};

TEST(AppRouteNone, TheProductWaitsInStandbyWithNoRouteThenTheUsualLifecycleOnceOneIsAdopted) {
  // Given a product loop (VehicleRequest lifecycle) started without a route, the car on y = 0
  NoRouteBench nb(LoopConfig{});
  Bench& b = nb.b;
  b.send_request = true;
  b.request.engage = false;
  ASSERT_TRUE(b.loop->configValid());
  ASSERT_FALSE(b.loop->hasRoute());
  // Then it is Standby (not Fault, not Ready), only for the want of a route, and sends no command
  for (int k = 0; k < 10; ++k) {
    const Decoded d = b.tick();
    ASSERT_TRUE(d.has_diag);
    EXPECT_EQ(d.diag.state, protocol::EcuState::Standby);
    EXPECT_EQ(d.diag.not_ready_reasons, nr::kOffPath);
    EXPECT_FALSE(b.last_out->send_commands);
    EXPECT_FALSE(d.has_steer);
  }
  EXPECT_EQ(NoRouteBench::sig(nb.status(), "NoRoute"), 1.0);
  EXPECT_EQ(NoRouteBench::sig(nb.status(), "WindowAhead"), 0.0);
  // When Engage rises without a route: refused and counted, still no command
  b.request.engage = true;
  b.tick();
  EXPECT_EQ(b.loop->counters().engage_refused, 1u);
  EXPECT_FALSE(b.loop->active());
  b.request.engage = false;
  b.tick();
  // A Continuation has no route to continue: refused (NotContinuation), still no route
  RouteTransfer cont = line(0, -20, 0, 300, 5);
  cont.continuation = true;
  cont.more_follows = true;
  EXPECT_FALSE(nb.sendAndAdopt(cont));
  EXPECT_EQ(b.loop->counters().route_refused_continuation, 1u);
  EXPECT_EQ(NoRouteBench::sig(nb.status(), "NoRoute"), 1.0);
  // When a route arrives over CAN and is adopted between two steps
  ASSERT_TRUE(nb.sendAndAdopt(line(9, -20, 0, 300, 5)));
  EXPECT_TRUE(b.loop->hasRoute());
  EXPECT_EQ(NoRouteBench::sig(nb.status(), "NoRoute"), 0.0);
  EXPECT_EQ(NoRouteBench::sig(nb.status(), "RouteId"), 9.0);
  // Then the next step is Ready (on the path, nothing missing), with the route's id
  Decoded d = b.tick();
  EXPECT_EQ(d.diag.state, protocol::EcuState::Ready);
  EXPECT_EQ(d.diag.not_ready_reasons, 0);
  EXPECT_EQ(d.diag.route_id, 9);
  EXPECT_NEAR(d.diag.lateral_error_m, 0.0, 0.01);
  // And an Engage edge engages, the car follows the route (bench geometry: y = 0)
  b.request.engage = true;
  for (int k = 0; k < 100; ++k) d = b.tick();
  EXPECT_TRUE(b.loop->active());
  EXPECT_EQ(d.diag.state, protocol::EcuState::Active);
  EXPECT_TRUE(d.has_steer && d.has_speed);
  EXPECT_GT(b.car.x_m, 5.0);
  EXPECT_NEAR(b.car.y_m, 0.0, 0.05);
  EXPECT_FALSE(b.loop->safeStopLatched());
}

TEST(AppRouteNone, AutoEngageDoesNotEngageWithoutARouteAndEngagesOnceOneIsAdopted) {
  // Given the SIL's auto-engage loop without a route, fresh GNSS and odometry every period
  NoRouteBench nb(benchConfig());
  Bench& b = nb.b;
  b.car.v_mps = 2;
  for (int k = 0; k < 20; ++k) {
    const Decoded d = b.tick();
    EXPECT_FALSE(b.loop->active());
    EXPECT_FALSE(b.last_out->send_commands);
    EXPECT_EQ(d.diag.state, protocol::EcuState::Standby);
    EXPECT_TRUE((d.diag.not_ready_reasons & nr::kOffPath) != 0);
    EXPECT_NE(d.status.verdict, protocol::Verdict::SafeStop);
    EXPECT_NE(d.status.verdict, protocol::Verdict::DeadReckoning);
  }
  EXPECT_EQ(b.loop->counters().safe_stops, 0u);
  // When a route is adopted, it engages in the next step and tracks it
  ASSERT_TRUE(nb.sendAndAdopt(line(4, b.car.x_m - 20, 0, 300, 5)));
  b.tick();
  EXPECT_TRUE(b.loop->active());
  for (int k = 0; k < 100; ++k) b.tick();
  EXPECT_NEAR(b.car.y_m, 0.0, 0.05);
  EXPECT_FALSE(b.loop->safeStopLatched());
}

TEST(AppRouteNone, WithoutWaitForRouteAnUnloadedPathIsAConfigurationFault) {
  Bench b;
  b.path = std::make_unique<BenchPath>();
  b.loop = std::make_unique<BenchLoop>(benchConfig(), *b.path, b.clock);
  EXPECT_FALSE(b.loop->configValid());
  const Decoded d = b.tick();
  EXPECT_EQ(d.heartbeat.state, protocol::EcuState::Fault);
  EXPECT_FALSE(b.last_out->send_commands);
}

TEST(AppRouteNone, OverALoopbackBusTheRouteStatusSaysNoRouteUntilTheTransferIsAdopted) {
  // Given the loop behind a loopback bus with route_io's glue (lmpc-ecu's period), no route
  NoRouteBench nb(benchConfig());
  Bench& b = nb.b;
  hal::ManualClock bus_clock{1};
  auto pair = std::make_unique<hal::LoopbackPair<512>>(bus_clock);
  hal::CanBus& ecu = pair->a();
  hal::CanBus& planner = pair->b();
  auto period = [&]() {  // drain, adopt, step, send; returns the RouteStatus the planner saw
    drainBus(ecu, *b.loop, *nb.rx, b.now_us, 256);
    adoptPendingRoute(*b.loop, *nb.rx, b.now_us);
    b.tick();
    sendOutputs(ecu, *b.last_out, *b.loop);
    EXPECT_TRUE(sendRouteStatus(ecu, *b.loop, *nb.rx));
    protocol::SignalValues st{};
    hal::CanFrame f;
    int n = 0;
    while (planner.receive(f) == hal::kOk) {
      if (f.id != protocol::kRouteStatus.id) continue;
      EXPECT_EQ(protocol::decodeFrame(protocol::kRouteStatus, f, st), protocol::Status::Ok);
      ++n;
    }
    EXPECT_EQ(n, 1);
    return st;
  };
  for (int k = 0; k < 5; ++k) EXPECT_EQ(NoRouteBench::sig(period(), "NoRoute"), 1.0);
  // When the planner sends a route (in two periods' worth of frames)
  const std::vector<hal::CanFrame> fs = nb.tx.frames(line(3, -20, 0, 300, 5));
  ASSERT_LT(fs.size(), 2u * 256u);
  std::size_t i = 0;
  protocol::SignalValues st{};
  for (int k = 0; k < 4; ++k) {
    for (int j = 0; j < 256 && i < fs.size(); ++j) ASSERT_EQ(planner.send(fs[i++]), hal::kOk);
    st = period();
  }
  // Then RouteStatus reports it in force, and the loop is engaged on it
  EXPECT_EQ(NoRouteBench::sig(st, "NoRoute"), 0.0);
  EXPECT_EQ(NoRouteBench::sig(st, "RouteId"), 3.0);
  EXPECT_EQ(NoRouteBench::sig(st, "RouteRxState"), 2.0);
  EXPECT_TRUE(b.loop->active());
  EXPECT_EQ(b.loop->counters().routes_accepted, 1u);
}

}  // namespace
}  // namespace lmpc::app::test
