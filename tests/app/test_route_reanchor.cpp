// A re-anchored GNSS frame paired with its route (docs/can.md, "Frame epochs"): the GNSS node
// moves its local origin and counts GNSS_Heading.FrameEpoch up; the planner sends the route again
// in the new frame with that RouteHeader.FrameEpoch. In either order (GNSS first, or the route
// first) the loop sees no position jump: no drift verdict, no safe stop, and the same commands as
// a twin bench that gets the same route in the old frame. Tracking is judged on the bench's own
// geometry (the car's y on the straight line), never the loop's projection.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <memory>

#include "app/route_io.hpp"
#include "app/route_receiver.hpp"
#include "loop_bench.hpp"
#include "route_sender.hpp"

namespace lmpc::app::test {
namespace {

using BenchReceiver = RouteReceiver<BenchPath, 4095>;

// The new origin of the GNSS frame in the old one: a point p of the old frame is p - kOrigin in
// the new one.
constexpr double kOriginX_m = 300, kOriginY_m = -50;

RouteTransfer line(std::uint8_t id, double x0, double y_m, int n, double v_mps, std::uint8_t epoch) {
  RouteTransfer t;
  t.route_id = id;
  t.frame_epoch = epoch;
  for (int i = 0; i < n; ++i) t.points.push_back({x0 + i, y_m, v_mps});
  return t;
}

// A bench with its receiver; routes reach the loop through route_io's adoptPendingRoute.
struct RxBench {
  explicit RxBench(const LoopConfig& cfg = benchConfig()) : b(cfg) {
    rx = std::make_unique<BenchReceiver>(b.loop->faultCounters(), RouteOptions{}, 0);
  }
  void send(const RouteTransfer& t) {
    for (const hal::CanFrame& f : tx.frames(t)) rx->onFrame(f, b.now_us);
  }
  bool adoptedBeforeTick() { return adoptPendingRoute(*b.loop, *rx, b.now_us); }
  void reanchor() {  // the GNSS node moves its origin: positions and epoch change together
    b.gnss_offset_m = -kOriginX_m;
    b.gnss_offset_y_m = -kOriginY_m;
    b.frame_epoch = 1;
  }
  Bench b;
  std::unique_ptr<BenchReceiver> rx;
  RouteSender tx;
};

// Runs the re-anchored bench and its twin (same route in the old frame, no re-anchor) side by
// side. reanchor_at and route_at: the periods of the GNSS switch and of the route transfer.
// late_at: a period whose step comes one period late (the car drives on, no step), as a loaded
// ECU's late wake-up.
void lateStep(Bench& b) {
  b.car.step(b.car.v_mps, b.car.steer_rad, 1e-6 * kPeriodUs);
  b.now_us += kPeriodUs;
  b.clock.set_us(b.now_us);
}

void runTwins(int reanchor_at, int route_at, int late_at = -1) {
  RxBench moved, twin;
  int adopted_moved = -1, adopted_twin = -1;
  double max_steer_diff = 0, max_speed_diff = 0, max_step_steer = 0, max_abs_y = 0;
  double last_steer = std::nan("");
  for (int k = 0; k < 300; ++k) {
    if (k == late_at) {
      lateStep(moved.b);
      lateStep(twin.b);
    }
    if (k == reanchor_at) moved.reanchor();
    if (k == route_at) {
      const double x0 = moved.b.car.x_m - 20;
      moved.send(line(2, x0 - kOriginX_m, 0 - kOriginY_m, 400, 30.0 / 3.6, 1));
      twin.send(line(2, x0, 0, 400, 30.0 / 3.6, 0));
    }
    if (moved.adoptedBeforeTick()) adopted_moved = k;
    if (twin.adoptedBeforeTick()) adopted_twin = k;
    const Decoded dm = moved.b.tick();
    const Decoded dt = twin.b.tick();
    ASSERT_TRUE(dm.has_steer && dm.has_speed && dm.has_status) << "period " << k;
    // No safe stop, and the verdict of the twin in every period: Trusted throughout unless a late
    // step made the twin dead-reckon too (the supervisor judges a step one period after the last).
    EXPECT_EQ(dm.status.verdict, dt.status.verdict) << "period " << k;
    EXPECT_EQ(dm.status.drift_reasons, dt.status.drift_reasons) << "period " << k;
    if (late_at < 0) {
      EXPECT_EQ(dm.status.verdict, protocol::Verdict::Trusted) << "period " << k;
      EXPECT_EQ(dm.status.drift_reasons, 0) << "period " << k;
    }
    EXPECT_FALSE(moved.b.loop->safeStopLatched()) << "period " << k;
    // The commands before the CAN encoding's quantum (1e-4 rad, 0.01 m/s).
    const Input um = moved.b.loop->lastCommand(), ut = twin.b.loop->lastCommand();
    max_steer_diff = std::fmax(max_steer_diff, std::fabs(static_cast<double>(um(kDelta) - ut(kDelta))));
    max_speed_diff = std::fmax(max_speed_diff, std::fabs(static_cast<double>(um(kV) - ut(kV))));
    const double steer = static_cast<double>(um(kDelta));
    if (std::isfinite(last_steer)) max_step_steer = std::fmax(max_step_steer, std::fabs(steer - last_steer));
    last_steer = steer;
    if (k > 20) max_abs_y = std::fmax(max_abs_y, std::fabs(moved.b.car.y_m));  // bench geometry: on y = 0
    if (adopted_moved >= 0 && k > adopted_moved) {
      EXPECT_EQ(dm.diag.route_id, 2);
      EXPECT_NEAR(dm.diag.lateral_error_m, dt.diag.lateral_error_m, 0.005) << "period " << k;
    }
  }
  std::printf("re-anchor at %d, route at %d: adopted at %d; max |steer - twin| %.2e rad, |speed - twin| %.2e m/s, "
              "steering step %.2e rad, |y| %.3f m\n",
              reanchor_at, route_at, adopted_moved, max_steer_diff, max_speed_diff, max_step_steer, max_abs_y);
  ASSERT_GE(adopted_moved, 0);
  ASSERT_GE(adopted_twin, 0);
  // The route of the new frame is adopted once a fix of that frame came (the period after the
  // first one at the latest), never before.
  EXPECT_GE(adopted_moved, reanchor_at);
  EXPECT_LE(adopted_moved, std::max(route_at, reanchor_at) + 3);
  const FaultCounters& c = moved.b.loop->counters();
  EXPECT_EQ(c.frame_reanchors, 1u);
  EXPECT_EQ(c.frame_moves, 1u);
  EXPECT_EQ(c.frame_epoch_unpaired, 0u);
  EXPECT_EQ(c.gnss_missing_steps, 0u);
  EXPECT_EQ(moved.b.loop->frameEpoch(), 1);
  // No jump in the command: the same commands as the twin's, and no step in the steering.
  EXPECT_LT(max_steer_diff, 1e-4);
  EXPECT_LT(max_speed_diff, 1e-4);
  EXPECT_LT(max_step_steer, 1e-3);
  EXPECT_LT(max_abs_y, 0.05);
  EXPECT_GT(moved.b.car.x_m, 200.0);
}

TEST(AppRouteReanchor, TheGnssFrameSwitchesFirstThenItsRouteArrives) { runTwins(60, 63); }

TEST(AppRouteReanchor, TheRouteOfTheNewFrameArrivesFirstAndWaitsForItsFixes) { runTwins(70, 60); }

TEST(AppRouteReanchor, BothInTheSamePeriod) { runTwins(60, 60); }

TEST(AppRouteReanchor, TheFirstFixOfTheNewFrameComesWithALateStep) { runTwins(60, 63, 60); }

TEST(AppRouteReanchor, WithoutTheEpochTheSameReanchorIsAPositionJump) {
  // The same re-anchor with FrameEpoch left at 0: the loop cannot tell it from a jump of the fix
  // (this is what the epoch is for): the supervisor reports a drift.
  RxBench moved;
  bool drifted = false;
  for (int k = 0; k < 80; ++k) {
    if (k == 60) {
      moved.reanchor();
      moved.b.frame_epoch = 0;
    }
    const Decoded d = moved.b.tick();
    drifted = drifted || d.status.verdict != protocol::Verdict::Trusted;
  }
  EXPECT_TRUE(drifted);
  EXPECT_EQ(moved.b.loop->counters().frame_reanchors, 0u);
}

TEST(AppRouteReanchor, NotEngagedAFixOfAnotherFrameIsNotUsedUntilTheRouteOfThatFrameIsAdopted) {
  // Given the product loop, standing on the path, Engage 0, the GNSS already in frame epoch 1
  RxBench nb(LoopConfig{});
  Bench& b = nb.b;
  b.car.v_mps = 0;
  b.send_request = true;
  nb.reanchor();
  Decoded d;
  for (int k = 0; k < 5; ++k) d = b.tick();
  // Then it is not Ready: the fix is in a frame the route is not in (counted, as no fresh GNSS)
  EXPECT_EQ(d.diag.state, protocol::EcuState::Standby);
  EXPECT_TRUE((d.diag.not_ready_reasons & protocol::not_ready::kGnss) != 0);
  EXPECT_GE(b.loop->counters().frame_epoch_unpaired, 5u);
  // When the route of epoch 1 comes, it is adopted at once (nothing to move) and the car is Ready
  nb.send(line(3, b.car.x_m - 20 - kOriginX_m, -kOriginY_m, 300, 5, 1));
  EXPECT_TRUE(nb.adoptedBeforeTick());
  d = b.tick();
  EXPECT_EQ(d.diag.state, protocol::EcuState::Ready);
  EXPECT_NEAR(d.diag.lateral_error_m, 0.0, 0.01);
  EXPECT_EQ(b.loop->counters().frame_moves, 0u);
}

TEST(AppRouteReanchor, AFixOfAnOlderEpochWhileEngagedIsNotUsedAndCounted) {
  // Given an engaged loop whose route is of epoch 0, a fix tagged 15 (older, modulo 16)
  RxBench nb;
  for (int k = 0; k < 30; ++k) nb.b.tick();
  ASSERT_TRUE(nb.b.loop->active());
  nb.b.frame_epoch = 15;
  nb.b.tick();
  // Then it is not used (no offset is measured from it): counted, dead reckoning
  EXPECT_EQ(nb.b.loop->counters().frame_epoch_unpaired, 1u);
  EXPECT_EQ(nb.b.loop->counters().frame_reanchors, 0u);
  EXPECT_EQ(nb.b.loop->counters().gnss_missing_steps, 1u);
  nb.b.frame_epoch = 0;
  for (int k = 0; k < 10; ++k) nb.b.tick();
  EXPECT_FALSE(nb.b.loop->safeStopLatched());
  EXPECT_NEAR(nb.b.car.y_m, 0.0, 0.05);
}

}  // namespace
}  // namespace lmpc::app::test
