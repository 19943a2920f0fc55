// The steering offset through the firmware loop (docs/integration.md, "Steering offset across
// drives"): identified from odometry while the driver drives (not engaged), reported in
// ModelStatus every step, kept across an engagement, and started from a stored value.
#include <gtest/gtest.h>

#include <cmath>
#include <memory>

#include "app/control_loop.hpp"
#include "loop_bench.hpp"

namespace lmpc::app::test {
namespace {

// A car on the straight bench path whose road wheels point offset_rad off its angle sensor: the
// sensor reads wheels - offset. Not engaged, the driver holds the wheels straight; engaged, the
// actuator puts the sensor at the command. Frames every 100 ms (the product loop).
struct OffsetCar {
  explicit OffsetCar(double offset_rad, const LoopConfig& cfg = LoopConfig{})
      : offset(offset_rad), clock(1000000), path(straightPath()), loop(std::make_unique<BenchLoop>(cfg, *path, clock)) {
    car.v_mps = 30.0 / 3.6;
    now_us = clock.now_us();
  }
  Decoded tick(bool engage) {
    const std::uint64_t rx_us = now_us - 1000;
    loop->onFrame(src.position(car.x_m + 1.585, car.y_m, rx_us));
    loop->onFrame(src.heading(car.phi_rad, rx_us));
    loop->onFrame(src.odometry(car.v_mps, car.yawRate(), car.steer_rad - offset, rx_us));
    loop->onFrame(src.request({engage, false, false, 80}, rx_us));
    const StepOutput& out = loop->step(now_us);
    const Decoded d = decodeOutputs(out);
    const double wheels = out.send_commands ? out.command(kDelta) + offset : 0.0;
    car.step(car.v_mps, wheels, 0.1);
    now_us += 100000;
    clock.set_us(now_us);
    return d;
  }
  double offset;
  hal::ManualClock clock;
  std::unique_ptr<BenchPath> path;
  std::unique_ptr<BenchLoop> loop;
  Car car;
  FrameSource src;
  std::uint64_t now_us = 0;
};

TEST(SteerOffsetLoop, IdentifiedWhileTheDriverDrivesAndKeptThroughTheEngagement) {
  for (double offset : {0.02, -0.02}) {
    OffsetCar b(offset);
    Decoded d = b.tick(false);
    ASSERT_TRUE(d.has_model);
    EXPECT_FALSE(d.model.steer_offset_identified);
    int identified_after = -1;
    for (int k = 1; k < 30 && !b.loop->active(); ++k) {  // 3 s, not engaged
      d = b.tick(false);
      ASSERT_TRUE(d.has_model);
      if (identified_after < 0 && d.model.steer_offset_identified) identified_after = k;
    }
    ASSERT_FALSE(b.loop->active());
    EXPECT_GE(identified_after, 1) << offset;
    EXPECT_LE(identified_after, 15) << offset;  // about a second of samples at 8.3 m/s
    EXPECT_NEAR(d.model.steer_offset_rad, offset, 0.001) << offset;
    // Engage: the estimate carries over; the first commands already remove it (wheels straight).
    b.tick(true);
    for (int k = 0; k < 3 && !b.loop->active(); ++k) b.tick(true);
    ASSERT_TRUE(b.loop->active());
    double worst_wheels = 0, worst_y = 0;
    for (int k = 0; k < 50; ++k) {
      d = b.tick(true);
      ASSERT_TRUE(d.has_model && d.has_steer);
      EXPECT_NEAR(d.model.steer_offset_rad, offset, 0.001) << offset << " step " << k;
      worst_wheels = std::fmax(worst_wheels, std::fabs(d.steer.steer_rad + offset));
      worst_y = std::fmax(worst_y, std::fabs(b.car.y_m));
    }
    EXPECT_LT(worst_wheels, 0.003) << offset;
    EXPECT_LT(worst_y, 0.01) << offset;
  }
}

TEST(SteerOffsetLoop, AStoredOffsetIsReportedFromTheFirstStepAndAnOutOfRangeOneIsRefused) {
  LoopConfig cfg;
  cfg.adaptation.steer_offset_stored = true;
  cfg.adaptation.steer_offset_stored_rad = static_cast<Scalar>(0.015);
  OffsetCar b(0.015, cfg);
  const Decoded d = b.tick(false);
  ASSERT_TRUE(d.has_model);
  EXPECT_TRUE(d.model.steer_offset_identified);
  EXPECT_NEAR(d.model.steer_offset_rad, 0.015, 0.0002);
  // Beyond the offset's bound: refused by the rule, the loop in Fault, never a command.
  cfg.adaptation.steer_offset_stored_rad = static_cast<Scalar>(0.06);
  OffsetCar bad(0.0, cfg);
  EXPECT_FALSE(bad.loop->configValid());
  EXPECT_STREQ(bad.loop->configRefusal().table, "rule");
  for (int k = 0; k < 20; ++k) EXPECT_FALSE(bad.tick(true).has_steer);
}

TEST(SteerOffsetLoop, NoOffsetStaysAtZeroWhileNotEngaged) {
  OffsetCar b(0.0);
  Decoded d;
  for (int k = 0; k < 40; ++k) d = b.tick(false);
  ASSERT_TRUE(d.has_model);
  EXPECT_TRUE(d.model.steer_offset_identified);
  EXPECT_LT(std::fabs(d.model.steer_offset_rad), 1e-4);
  EXPECT_FALSE(d.model.steer_offset_at_bound);
}

}  // namespace
}  // namespace lmpc::app::test
