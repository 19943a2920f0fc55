// Randomized property of the loop's safety layer under random frame streams: the bench car
// drives the straight path while each period's frames are dropped, corrupted, repeated,
// shortened, reordered, joined by foreign or garbage frames, mis-stamped, and the step times
// jitter, jump forward or run backwards; now and then the latch is cleared with reset().
// Properties, every step: commands only when active; every command finite, inside the absolute
// envelope and, between consecutive commanded steps, inside the rate window (the safe-stop ramp
// only goes down); the encoded command frames decode to the same values within half a step; a
// latched safe stop stays latched until reset().
#include <gtest/gtest.h>

#include <algorithm>
#include <random>
#include <vector>

#include "loop_bench.hpp"

namespace lmpc::app::test {
namespace {

constexpr double kT_s = 1e-6 * kPeriodUs;
constexpr double kTol = 1e-9;

struct Mangler {
  std::mt19937_64 rng;
  std::vector<hal::CanFrame> last;  // previous period's frames, for replays

  explicit Mangler(std::uint64_t seed) : rng(seed) {}
  double uni() { return std::uniform_real_distribution<double>(0, 1)(rng); }

  std::vector<hal::CanFrame> apply(std::vector<hal::CanFrame> in) {
    std::vector<hal::CanFrame> out;
    for (hal::CanFrame f : in) {
      const double p = uni();
      if (p < 0.05) continue;                                             // lost
      if (p < 0.09) f.data[1 + rng() % 7] ^= static_cast<std::uint8_t>(1u << (rng() % 8));  // bit flip
      else if (p < 0.11) f.len = static_cast<std::uint8_t>(rng() % 8);    // short frame
      else if (p < 0.13) f.stamp_us = rng();                              // nonsense stamp
      out.push_back(f);
      if (uni() < 0.03) out.push_back(f);                                 // duplicated
    }
    if (!last.empty() && uni() < 0.04) out.push_back(last[rng() % last.size()]);  // replayed
    if (uni() < 0.05) {  // garbage: an input id with random payload, or a foreign id
      hal::CanFrame g;
      g.id = uni() < 0.5 ? protocol::kGnssPosition.id + static_cast<std::uint32_t>(rng() % 3)
                         : static_cast<std::uint32_t>(rng() % 0x800);
      g.len = 8;
      for (auto& b : g.data) b = static_cast<std::uint8_t>(rng());
      out.push_back(g);
    }
    if (uni() < 0.1) std::shuffle(out.begin(), out.end(), rng);
    last = in;
    return out;
  }
};

void runStream(std::uint64_t seed, int steps) {
  Bench b;
  Mangler m(seed);
  const SafetyLimits& l = b.loop->config().limits;
  bool prev_sent = false, prev_latched = false;
  Input prev = Input::Zero();
  int commanded = 0, latched_steps = 0, resets = 0;
  for (int k = 0; k < steps; ++k) {
    SCOPED_TRACE(::testing::Message() << "seed " << seed << " step " << k);
    const std::uint64_t rx_us = b.now_us - kPeriodUs / 2;
    std::vector<hal::CanFrame> frames;
    if (m.uni() > 0.02) {  // a whole period lost now and then (two in a row are tolerated)
      frames.push_back(b.src.position(b.car.x_m, b.car.y_m, rx_us));
      frames.push_back(b.src.heading(b.car.phi_rad, rx_us));
    }
    if (m.uni() > 0.01) frames.push_back(b.src.odometry(b.car.v_mps, b.car.yawRate(), b.car.steer_rad, rx_us));
    for (const hal::CanFrame& f : m.apply(frames)) b.loop->onFrame(f);

    const double t = m.uni();
    std::uint64_t now = b.now_us;
    if (t < 0.05) now += static_cast<std::uint64_t>(m.rng() % 50000);          // late
    else if (t < 0.06) now -= static_cast<std::uint64_t>(m.rng() % 200000);    // backwards
    else if (t < 0.065) now += 400000 + m.rng() % 5000000;                      // gap
    const StepOutput& out = b.loop->step(now);
    const Decoded d = decodeOutputs(out);
    const bool latched = b.loop->safeStopLatched();

    ASSERT_EQ(out.send_commands, b.loop->active());
    ASSERT_EQ(d.has_steer, out.send_commands);
    ASSERT_EQ(d.has_speed, out.send_commands);
    ASSERT_TRUE(d.has_status);
    if (prev_latched) {
      ASSERT_TRUE(latched);
    }
    if (out.send_commands) {
      ++commanded;
      const Input u = out.command;
      ASSERT_TRUE(std::isfinite(u(kV)) && std::isfinite(u(kDelta)));
      ASSERT_GE(u(kV), l.speed_min_mps);
      ASSERT_LE(u(kV), l.speed_max_mps);
      ASSERT_LE(std::abs(u(kDelta)), l.steer_max_rad);
      EXPECT_NEAR(d.steer.steer_rad, u(kDelta), 0.5e-4 + kTol);
      EXPECT_NEAR(d.speed.speed_mps, u(kV), 0.5e-2 + kTol);
      if (prev_sent) {
        ASSERT_LE(u(kV) - prev(kV), l.accel_max_mps2 * kT_s + kTol);
        ASSERT_GE(u(kV) - prev(kV), -l.decel_max_mps2 * kT_s - kTol);
        ASSERT_LE(std::abs(u(kDelta) - prev(kDelta)), l.steer_rate_max_rps * kT_s + kTol);
        if (latched && prev_latched) {
          ASSERT_LE(u(kV), prev(kV) + kTol);
        }
      }
      b.car.step(u(kV), u(kDelta), kT_s);
    } else {
      b.car.step(b.car.v_mps, b.car.steer_rad, kT_s);
    }
    latched_steps += latched;
    prev_sent = out.send_commands;
    prev = out.command;
    prev_latched = latched;
    if (latched && out.command(kV) == 0 && m.uni() < 0.2) {  // stopped: the driver restarts
      b.loop->reset();
      prev_sent = prev_latched = false;
      ++resets;
    }
    b.now_us += kPeriodUs;
    b.clock.set_us(b.now_us);
  }
  EXPECT_GT(commanded, steps / 2);  // the stream is hostile, but the loop mostly drives
  ::testing::Test::RecordProperty("latched_steps_" + std::to_string(seed), latched_steps);
  ::testing::Test::RecordProperty("resets_" + std::to_string(seed), resets);
}

TEST(AppLoopProperties, GivenRandomFrameStreamsAndStepTimesThenEveryCommandIsInsideTheEnvelope) {
  for (std::uint64_t seed : {1u, 2u, 3u, 4u, 5u}) runStream(seed, 2000);
}

}  // namespace
}  // namespace lmpc::app::test
