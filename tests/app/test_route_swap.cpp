// Routes received at run time by the loop (docs/can.md, "Route transfer"): a route sent while
// driving is followed from the next step; a corrupted transfer is refused and the old route
// kept; an 8 km route streamed in windows through a path buffer smaller than the Cortex-M7's
// (201 samples, firmware/m7/replay.hpp) is tracked to its end, where the car stops. Tracking
// errors are measured against the bench's own geometry (its dense polyline), never the loop's.
#include <gtest/gtest.h>

#include <algorithm>
#include <memory>

#include "app/route_receiver.hpp"
#include "loop_bench.hpp"
#include "route_sender.hpp"

namespace lmpc::app::test {
namespace {

constexpr double kT = 1e-6 * kPeriodUs;

// The bench's planner: queues a transfer's frames and puts frames_per_period of them on the bus
// each period; the receiver is polled and its route adopted between two steps, as lmpc-ecu does.
template <class Loop, class Receiver, class PathT>
struct Planner {
  std::vector<hal::CanFrame> queue;
  std::size_t next = 0;
  int frames_per_period = 60;
  RouteSender tx;

  void send(const RouteTransfer& t, std::uint32_t checksum_xor = 0) {
    const std::vector<hal::CanFrame> fs = tx.frames(t, checksum_xor);
    queue.insert(queue.end(), fs.begin(), fs.end());
  }
  bool idle() const { return next == queue.size(); }
  // Returns true when a route was adopted before this period's step.
  bool beforeStep(Receiver& rx, Loop& loop, std::uint64_t now_us) {
    for (int i = 0; i < frames_per_period && next < queue.size(); ++i) rx.onFrame(queue[next++], now_us);
    rx.poll(now_us);
    RouteHandover<PathT> h;
    if (!rx.takePending(h)) return false;
    return loop.adoptRoute(*h.path, h.route_id, h.window_start_m, h.more_follows);
  }
};

using BenchReceiver = RouteReceiver<BenchPath, 4095>;

// A straight line y = offset from x0, one point a metre, at v.
RouteTransfer line(std::uint8_t id, double x0, double offset_m, int n, double v_mps) {
  RouteTransfer t;
  t.route_id = id;
  for (int i = 0; i < n; ++i) t.points.push_back({x0 + i, offset_m, v_mps});
  return t;
}

TEST(AppRouteSwap, ARouteSentWhileDrivingIsFollowedFromTheNextStep) {
  Bench b;  // auto-engage, the straight path y = 0 from x = -10
  FaultCounters& c = b.loop->faultCounters();
  auto rx = std::make_unique<BenchReceiver>(c, RouteOptions{}, 0);
  Planner<BenchLoop, BenchReceiver, BenchPath> pl;
  for (int k = 0; k < 50; ++k) b.tick();
  ASSERT_TRUE(b.loop->active());
  EXPECT_NEAR(b.car.y_m, 0.0, 0.02);
  // A new route 1.5 m to the left, starting behind the car.
  pl.send(line(5, b.car.x_m - 20, 1.5, 400, 30.0 / 3.6));
  const BenchPath* old_path = &b.loop->path();
  int adopted_at = -1;
  for (int k = 0; k < 20 && adopted_at < 0; ++k) {
    if (pl.beforeStep(*rx, *b.loop, b.now_us)) adopted_at = k;
    const Decoded d = b.tick();
    if (adopted_at >= 0) {
      // The step right after the swap already runs on the new route.
      EXPECT_NE(&b.loop->path(), old_path);
      EXPECT_EQ(d.diag.route_id, 5);
      EXPECT_NEAR(b.loop->lastResult().mpc.projection.lateral_m, -1.5, 0.05);
      EXPECT_NEAR(d.diag.lateral_error_m, -1.5, 0.05);
      EXPECT_GT(d.steer.steer_rad, 0.0) << "steers left, towards the new route, in that step";
    }
  }
  ASSERT_GE(adopted_at, 0);
  EXPECT_EQ(c.routes_accepted, 1u);
  EXPECT_EQ(b.loop->routesAdopted(), 1u);
  for (int k = 0; k < 200; ++k) b.tick();
  EXPECT_NEAR(b.car.y_m, 1.5, 0.05) << "on the new line (bench geometry)";
  EXPECT_FALSE(b.loop->safeStopLatched());
}

TEST(AppRouteSwap, ACorruptedTransferIsRefusedReportedAndTheOldRouteKept) {
  Bench b;
  FaultCounters& c = b.loop->faultCounters();
  auto rx = std::make_unique<BenchReceiver>(c, RouteOptions{}, 0);
  Planner<BenchLoop, BenchReceiver, BenchPath> pl;
  for (int k = 0; k < 30; ++k) b.tick();
  const BenchPath* old_path = &b.loop->path();
  pl.send(line(6, b.car.x_m - 20, 3.0, 300, 30.0 / 3.6), 0x80u);  // a wrong checksum
  RouteTransfer lost = line(7, b.car.x_m - 20, 3.0, 300, 30.0 / 3.6);
  std::vector<hal::CanFrame> fs = pl.tx.frames(lost);
  fs.erase(fs.begin() + 100);  // a segment lost on the way
  pl.queue.insert(pl.queue.end(), fs.begin(), fs.end());
  for (int k = 0; k < 300; ++k) {
    EXPECT_FALSE(pl.beforeStep(*rx, *b.loop, b.now_us));
    const Decoded d = b.tick();
    EXPECT_EQ(d.diag.route_id, 0);
    EXPECT_NEAR(b.car.y_m, 0.0, 0.05);
  }
  EXPECT_TRUE(pl.idle());
  EXPECT_EQ(&b.loop->path(), old_path);
  EXPECT_EQ(c.route_refused_checksum, 1u);
  EXPECT_EQ(c.route_refused_order, 1u);
  EXPECT_EQ(c.routes_accepted, 0u);
  EXPECT_EQ(rx->lastRefusal(), RouteRefusal::OutOfOrder);
  EXPECT_EQ(rx->refusedRouteId(), 7);
  // Reported on the bus: RouteStatus with the refusal, the route in force still 0.
  protocol::SignalValues v;
  ASSERT_EQ(protocol::decodeFrame(protocol::kRouteStatus, rx->statusFrame(b.loop->routeProgress_m(), b.loop->windowAhead_m()), v),
            protocol::Status::Ok);
  EXPECT_EQ(v.v[protocol::signalIndex(protocol::kRouteStatus, "RouteRxState")], 3.0);
  EXPECT_EQ(v.v[protocol::signalIndex(protocol::kRouteStatus, "LastRefusal")], 2.0);
  EXPECT_EQ(v.v[protocol::signalIndex(protocol::kRouteStatus, "RouteId")], 0.0);
  EXPECT_TRUE(b.loop->active());
  EXPECT_FALSE(b.loop->safeStopLatched());
}

TEST(AppRouteSwap, AWindowWhoseSuccessorIsLateStopsTheCarAtItsEndAndTheNextOneGoesOn) {
  Bench b;
  FaultCounters& c = b.loop->faultCounters();
  auto rx = std::make_unique<BenchReceiver>(c, RouteOptions{}, 0);
  Planner<BenchLoop, BenchReceiver, BenchPath> pl;
  for (int k = 0; k < 20; ++k) b.tick();
  const double x0 = b.car.x_m;
  RouteTransfer w = line(30, x0 - 10, 0.0, 80, 30.0 / 3.6);  // 79 m, more follows, none is sent
  w.more_follows = true;
  pl.send(w);
  double max_x = 0;
  for (int k = 0; k < 300; ++k) {
    pl.beforeStep(*rx, *b.loop, b.now_us);
    b.tick();
    max_x = std::max(max_x, b.car.x_m);
  }
  EXPECT_EQ(b.loop->routesAdopted(), 1u);
  EXPECT_NEAR(b.car.v_mps, 0.0, 1e-9) << "stopped";
  EXPECT_LE(max_x, x0 - 10 + 79) << "never past the window's end";
  EXPECT_GT(max_x, x0 - 10 + 79 - 5) << "near it";
  EXPECT_FALSE(b.loop->safeStopLatched());
  EXPECT_FALSE(b.loop->routeComplete()) << "a window's end is not the route's";
  RouteTransfer next = line(30, x0 + 50, 0.0, 200, 30.0 / 3.6);
  next.continuation = true;
  next.window_start_m = 60;
  pl.send(next);
  for (int k = 0; k < 100; ++k) {
    pl.beforeStep(*rx, *b.loop, b.now_us);
    b.tick();
  }
  EXPECT_EQ(b.loop->routesAdopted(), 2u);
  EXPECT_GT(b.car.v_mps, 3.0) << "goes on";
  EXPECT_GT(b.car.x_m, max_x + 10);
}

// --- 8 km through a window of 160 samples ---------------------------------------------------

constexpr int kWindowSamples = 160;  // < 201, the Cortex-M7 replay path's capacity
using WindowPath = ReferencePath<kWindowSamples>;
using WindowLoop = ControlLoop<PaperDims, WindowPath>;
constexpr int kWindowPoints = 101;  // raw points per window, 1 m apart: 100 m
using WindowReceiver = RouteReceiver<WindowPath, kWindowPoints>;

// The bench's road: heading 0.25 sin(2 pi s / 500), 8 km, as a polyline every 0.1 m.
struct Road {
  static constexpr double kLength_m = 8000, kStep_m = 0.1;
  std::vector<double> x, y;
  Road() {
    const int n = static_cast<int>(kLength_m / kStep_m) + 1;
    x.resize(n);
    y.resize(n);
    double px = 0, py = 0;
    for (int i = 0; i < n; ++i) {
      x[i] = px;
      y[i] = py;
      const double sm = (i + 0.5) * kStep_m;  // midpoint rule
      const double th = 0.25 * std::sin(2 * M_PI * sm / 500);
      px += kStep_m * std::cos(th);
      py += kStep_m * std::sin(th);
    }
  }
  int size() const { return static_cast<int>(x.size()); }
  // Raw point k (1 m apart) of the route.
  RoutePoint point(int k, double v_mps) const {
    const int i = std::min(k * 10, size() - 1);
    return {x[i], y[i], v_mps};
  }
  // Distance of (px, py) to the polyline, searched from hint over +-600 vertices (60 m).
  double distance(double px, double py, int& hint) const {
    int best = hint;
    double best_d2 = 1e300;
    const int lo = std::max(0, hint - 600), hi = std::min(size() - 2, hint + 600);
    for (int i = lo; i <= hi; ++i) {
      const double ex = x[i + 1] - x[i], ey = y[i + 1] - y[i];
      const double t = std::clamp(((px - x[i]) * ex + (py - y[i]) * ey) / (ex * ex + ey * ey), 0.0, 1.0);
      const double dx = px - (x[i] + t * ex), dy = py - (y[i] + t * ey);
      if (dx * dx + dy * dy < best_d2) {
        best_d2 = dx * dx + dy * dy;
        best = i;
      }
    }
    hint = best;
    return std::sqrt(best_d2);
  }
};

RouteTransfer window(const Road& road, int first_point, int points, bool first, double v_mps) {
  RouteTransfer t;
  t.route_id = 21;
  t.continuation = !first;
  const int last_point = static_cast<int>(Road::kLength_m);  // 8001 raw points: 0..8000
  const int end = std::min(first_point + points - 1, last_point);
  t.more_follows = end < last_point;
  t.window_start_m = first_point;  // 1 m per raw point along the route
  for (int k = first_point; k <= end; ++k) t.points.push_back(road.point(k, v_mps));
  return t;
}

TEST(AppRouteSwap, AnEightKmRouteStreamsThroughAWindowSmallerThanTheM7BufferAndEndsAtAStandstill) {
  static_assert(kWindowSamples < 201, "smaller than the M7 replay path (firmware/m7/replay.hpp)");
  const Road road;
  const double v = 30.0 / 3.6;
  FaultCounters startup;
  hal::ManualClock clock(1000000);
  // The first window arrives before the loop starts (lmpc-ecu: the planner's first route).
  auto rx0 = std::make_unique<WindowReceiver>(startup, RouteOptions{}, 0);
  RouteSender first_tx;
  for (const hal::CanFrame& f : first_tx.frames(window(road, 0, kWindowPoints, true, v))) rx0->onFrame(f, 1000);
  RouteHandover<WindowPath> h0;
  ASSERT_TRUE(rx0->takePending(h0));
  ASSERT_EQ(h0.path->size(), kWindowSamples) << "the window fills the buffer";
  auto loop = std::make_unique<WindowLoop>(benchConfig(), *h0.path, clock);
  ASSERT_TRUE(loop->configValid());
  loop->adoptRoute(*h0.path, h0.route_id, h0.window_start_m, h0.more_follows);
  // From here the receiver counts into the loop's counters; it continues route 21 in rx0's
  // buffers (the one in force stays rx0's until the first window of rx is adopted).
  FaultCounters& c = loop->faultCounters();
  auto rx = std::make_unique<WindowReceiver>(c, RouteOptions{}, 21);
  Planner<WindowLoop, WindowReceiver, WindowPath> pl;
  Car car;
  car.v_mps = v;
  FrameSource src;
  std::uint64_t now_us = clock.now_us();
  int hint = 0, sent_from = 0, windows = 1, stopped_steps = 0;
  double max_err = 0, sum_err = 0;
  int steps = 0;
  bool waiting = false;
  for (; steps < 12000 && stopped_steps < 20; ++steps) {
    if (pl.beforeStep(*rx, *loop, now_us)) {
      ++windows;
      waiting = false;
    }
    loop->onFrame(src.position(car.x_m, car.y_m, now_us - 1));
    loop->onFrame(src.heading(car.phi_rad, now_us - 1));
    loop->onFrame(src.odometry(car.v_mps, car.yawRate(), car.steer_rad, now_us - 1));
    const StepOutput& out = loop->step(now_us);
    ASSERT_TRUE(out.send_commands) << "step " << steps;
    car.step(out.command(kV), out.command(kDelta), kT);
    now_us += kPeriodUs;
    clock.set_us(now_us);
    const double err = road.distance(car.x_m, car.y_m, hint);
    max_err = std::max(max_err, err);
    sum_err += err;
    // The planner reads RouteStatus: under 50 m left in the window, the next one from 20 m back.
    protocol::SignalValues st;
    const hal::CanFrame status = rx->statusFrame(loop->routeProgress_m(), loop->windowAhead_m());
    ASSERT_TRUE(loop->admitForSend(status)) << "the transmit gate lets RouteStatus through, step " << steps;
    loop->onSent(status);
    ASSERT_EQ(protocol::decodeFrame(protocol::kRouteStatus, status, st), protocol::Status::Ok);
    const double progress = st.v[protocol::signalIndex(protocol::kRouteStatus, "Progress")];
    const double ahead = st.v[protocol::signalIndex(protocol::kRouteStatus, "WindowAhead")];
    const int next_from = std::max(0, static_cast<int>(progress) - 20);
    if (!waiting && pl.idle() && ahead < 50 && h0.more_follows && next_from > sent_from &&
        sent_from + kWindowPoints - 1 < static_cast<int>(Road::kLength_m)) {
      pl.send(window(road, next_from, kWindowPoints, false, v));
      sent_from = next_from;
      waiting = true;
    }
    stopped_steps = loop->routeComplete() && car.v_mps == 0 ? stopped_steps + 1 : 0;
  }
  const double end_gap = std::hypot(car.x_m - road.x.back(), car.y_m - road.y.back());
  std::printf("8 km in windows of %d samples: %d windows, %d steps, lateral error max %.4f m mean %.4f m, "
              "stopped %.2f m from the end\n",
              kWindowSamples, windows, steps, max_err, sum_err / steps, end_gap);
  EXPECT_GT(windows, 80) << "8 km in windows of 100 m";
  EXPECT_EQ(c.routes_accepted, static_cast<std::uint32_t>(windows - 1));
  EXPECT_EQ(loop->routesAdopted(), static_cast<std::uint32_t>(windows));
  EXPECT_EQ(c.route_refused_e2e + c.route_refused_order + c.route_refused_count + c.route_refused_checksum +
                c.route_refused_conditioning + c.route_refused_too_long + c.route_refused_timeout +
                c.route_refused_continuation,
            0u);
  EXPECT_LT(max_err, 0.10) << "against the bench's polyline";
  EXPECT_TRUE(loop->routeComplete());
  EXPECT_EQ(car.v_mps, 0.0);
  EXPECT_LT(end_gap, 1.0) << "at the route's end";
  EXPECT_FALSE(loop->safeStopLatched());
}

}  // namespace
}  // namespace lmpc::app::test
