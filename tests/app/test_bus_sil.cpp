// SIL over the in-memory bus: the ControlLoop behind a LoopbackPair, fed with the frames of a
// tools/sim scenario (plant, sensors, drift), against the in-process controller of tools/sim.
//
// The CAN frames quantize the inputs (1 mm, 1e-5 rad, 0.01 m/s, 1e-4 rad/s), so the in-process
// controller is given the same quantized values: the harness passes each measurement through
// decode(encode(.)) before handing it over (the quantization hook lives here, not in tools/sim).
// First the harness itself is certified: without the hook and without the bus it reproduces
// runScenario() step for step. Then loop and in-process controller must agree to 1e-9 in the
// command the loop encodes; the command decoded from the bus to half a quantization step.
#include <gtest/gtest.h>

#include <cmath>
#include <memory>

#include "app/bus_io.hpp"
#include "app/control_loop.hpp"
#include "hal/loopback/loopback_pair.hpp"
#include "hal/manual_clock.hpp"
#include "sim/controllers.hpp"
#include "sim/drift.hpp"
#include "sim/paths.hpp"
#include "sim/plant.hpp"
#include "sim/runner.hpp"
#include "sim/sensors.hpp"

namespace lmpc::app {
namespace {

using sim::HostPath;

sim::RunSpec scenario() {
  sim::RunSpec s;
  s.path = "dlc";
  s.speed_kmh = 30;
  s.controller = sim::ControllerKind::Lmpc;
  s.plant = sim::PlantKind::Dynamic;
  s.duration_s = 10;
  s.drift = "step:5:6:10:10";  // the paper's case: the supervisor must act
  s.noise = true;
  s.seed = 3;
  s.period_ms = 100;
  s.direct = true;  // the controller alone: this test puts the loop around it itself
  return s;
}

// The pieces of runScenario() (tools/sim/runner.cpp), rebuilt here so that the measurement can
// be quantized and routed over the bus.
struct World {
  explicit World(const sim::RunSpec& spec)
      : spec(spec), drift(spec.drift, spec.seed ^ 0x9e3779b97f4a7c15ULL),
        sensors(spec.noise ? sim::SensorNoise{} : sim::SensorNoise::off(), spec.seed) {
    std::string err;
    EXPECT_TRUE(sim::makePath(spec.path, 0.5, ctrl_poly, err)) << err;
    EXPECT_TRUE(sim::makeController(spec, ctrl_poly, ctrl, err)) << err;
    path = std::make_unique<HostPath>();
    EXPECT_TRUE(sim::conditionRoute(spec, ctrl->config(), ctrl_poly, *path, nullptr, err)) << err;
    sim::PlantOptions po;
    po.reference_point_m = sim::referencePoint_m(spec);
    plant = std::make_unique<sim::DynamicPlant>(sim::VehicleParams{}, po);
    v_ref = spec.speed_kmh / 3.6;
    EXPECT_TRUE(sim::scenarioStart(spec, ctrl->config(), ctrl_poly, start, err)) << err;
    plant->reset(start);
  }

  sim::RunSpec spec;
  sim::Polyline ctrl_poly;
  std::unique_ptr<sim::SimController> ctrl;
  std::unique_ptr<HostPath> path;
  std::unique_ptr<sim::Plant> plant;
  sim::DriftInjector drift;
  sim::SensorModel sensors;
  sim::TruePose start;
  double v_ref = 0;
};

TEST(AppBusSil, HarnessReproducesRunScenario) {
  const sim::RunSpec spec = scenario();
  sim::RunResult ref;
  std::string err;
  ASSERT_TRUE(sim::runScenario(spec, ref, err)) << err;
  World w(spec);
  w.ctrl->reset(State(w.start.x_m, w.start.y_m, w.start.yaw_rad), Input(w.v_ref, w.start.steer_rad), w.v_ref);
  const int steps = static_cast<int>(std::llround(spec.duration_s / (spec.period_ms / 1000.0)));
  ASSERT_EQ(static_cast<int>(ref.log.size()), steps + 1);
  for (int k = 0; k <= steps; ++k) {
    const double t = k * spec.period_ms / 1000.0;
    sim::SensorReading m = w.sensors.measure(w.plant->pose());
    w.drift.apply(t, m.gnss);
    const sim::ControlOut c = w.ctrl->step(m.gnss, m.odometry, t);
    ASSERT_EQ(c.u(kV), ref.log[k].cmd_speed_mps) << k;
    ASSERT_EQ(c.u(kDelta), ref.log[k].cmd_steer_rad) << k;
    w.plant->step(sim::Command{c.u(kV), c.u(kDelta)}, spec.period_ms / 1000.0);
  }
}

// What the loop will decode from these frames: the quantization hook for the in-process side.
struct Quantized {
  sim::GnssMeasurement gnss;
  sim::Odometry odo;
};

template <class Msg>
Msg roundTrip(const Msg& m) {
  const protocol::EncodeResult e = protocol::encode(m, 0);
  EXPECT_EQ(e.status, protocol::Status::Ok);
  return protocol::decode<Msg>(e.frame).value;
}

TEST(AppBusSil, LoopOverLoopbackBusMatchesInProcessController) {
  const sim::RunSpec spec = scenario();
  World w(spec);
  hal::ManualClock clock(0);
  auto pair = std::make_unique<hal::LoopbackPair<64>>(clock);
  hal::CanBus& ecu_bus = pair->a();
  hal::CanBus& sim_bus = pair->b();
  ASSERT_EQ(ecu_bus.setFilterBlocks(kInputBlock, std::size(kInputBlock)), hal::kOk);
  LoopConfig cfg;
  cfg.auto_engage = true;  // the SIL: engages with the first fresh inputs
  cfg.mpc.reference_point_m = static_cast<Scalar>(sim::referencePoint_m(spec));
  cfg.v_ref_mps = w.v_ref;
  auto loop = std::make_unique<ControlLoop<PaperDims, HostPath>>(cfg, *w.path, clock);
  std::uint8_t c_pos = 0, c_head = 0, c_odo = 0;

  const double T = spec.period_ms / 1000.0;
  const int steps = static_cast<int>(std::llround(spec.duration_s / T));
  double max_loop_diff = 0, max_bus_steer = 0, max_bus_speed = 0;
  int drifted_steps = 0;
  for (int k = 0; k <= steps; ++k) {
    const double t = k * T;
    sim::SensorReading m = w.sensors.measure(w.plant->pose());
    w.drift.apply(t, m.gnss);
    // Sender: the GNSS node and the vehicle gateway, 1 us before the step that uses them (the
    // in-process controller takes the reading as of the step; an age under 250 us is not moved).
    clock.set_us(static_cast<std::uint64_t>(k + 1) * PaperDims::kPeriodUs - 1);
    const protocol::GnssPosition pos{m.gnss.x_m, m.gnss.y_m, protocol::FixQuality::RtkFixed};
    const protocol::GnssHeading head{m.gnss.heading_rad, 0.001, protocol::HeadingQuality::DualAntennaFixed};
    const protocol::Odometry odo{m.odometry.wheel_speed_mps, m.odometry.yaw_rate_rps, m.odometry.steer_rad};
    ASSERT_EQ(sim_bus.send(protocol::encode(pos, c_pos).frame), hal::kOk);
    ASSERT_EQ(sim_bus.send(protocol::encode(head, c_head).frame), hal::kOk);
    ASSERT_EQ(sim_bus.send(protocol::encode(odo, c_odo).frame), hal::kOk);
    c_pos = protocol::nextCounter(c_pos);
    c_head = protocol::nextCounter(c_head);
    c_odo = protocol::nextCounter(c_odo);

    // ECU: drain, step at the end of the period, send.
    clock.set_us(static_cast<std::uint64_t>(k + 1) * PaperDims::kPeriodUs);
    ASSERT_EQ(drainBus(ecu_bus, *loop), 3u);
    const StepOutput& out = loop->step(clock.now_us());
    ASSERT_TRUE(out.send_commands) << k;
    ASSERT_EQ(sendOutputs(ecu_bus, out, *loop), out.frame_count);

    // In-process controller on exactly what the loop decoded.
    const protocol::GnssPosition qp = roundTrip(pos);
    const protocol::GnssHeading qh = roundTrip(head);
    const protocol::Odometry qo = roundTrip(odo);
    Quantized q;
    q.gnss = sim::GnssMeasurement{qp.x_m, qp.y_m, qh.heading_rad};
    q.odo = sim::Odometry{qo.wheel_speed_mps, qo.yaw_rate_rps, qo.steer_rad};
    if (k == 0) {  // the loop's activation: first pose, measured speed and steering
      w.ctrl->reset(State(q.gnss.x_m, q.gnss.y_m, q.gnss.heading_rad), Input(q.odo.wheel_speed_mps, q.odo.steer_rad),
                    w.v_ref);
    }
    const sim::ControlOut c = w.ctrl->step(q.gnss, q.odo, t);

    // Vehicle side: decode the commands from the bus.
    hal::CanFrame f;
    bool got_steer = false, got_speed = false;
    double steer = 0, speed = 0;
    while (sim_bus.receive(f) == hal::kOk) {
      if (f.id == protocol::kSteeringCommand.id) {
        const auto r = protocol::decode<protocol::SteeringCommand>(f);
        got_steer = r.status == protocol::Status::Ok;
        steer = r.value.steer_rad;
      } else if (f.id == protocol::kSpeedCommand.id) {
        const auto r = protocol::decode<protocol::SpeedCommand>(f);
        got_speed = r.status == protocol::Status::Ok;
        speed = r.value.speed_mps;
      }
    }
    ASSERT_TRUE(got_steer && got_speed) << k;
    const Input u_loop = loop->lastCommand();
    max_loop_diff = std::max({max_loop_diff, std::abs(u_loop(kV) - c.u(kV)), std::abs(u_loop(kDelta) - c.u(kDelta))});
    ASSERT_NEAR(u_loop(kV), c.u(kV), 1e-9) << k;
    ASSERT_NEAR(u_loop(kDelta), c.u(kDelta), 1e-9) << k;
    ASSERT_EQ(loop->lastResult().verdict.drifted, c.drift_flag) << k;
    max_bus_steer = std::max(max_bus_steer, std::abs(steer - c.u(kDelta)));
    max_bus_speed = std::max(max_bus_speed, std::abs(speed - c.u(kV)));
    drifted_steps += c.drift_flag;
    w.plant->step(sim::Command{speed, steer}, T);  // the vehicle gets what the bus carried
  }
  EXPECT_LE(max_bus_steer, 0.5e-4 + 1e-9);
  EXPECT_LE(max_bus_speed, 0.5e-2 + 1e-9);
  EXPECT_GT(drifted_steps, 5);  // the supervisor did act on the drift
  EXPECT_FALSE(loop->safeStopLatched());
  const FaultCounters& fc = loop->counters();
  EXPECT_EQ(fc.bad_crc + fc.counter_jump + fc.counter_repeated + fc.gnss_timeouts + fc.odometry_timeouts, 0u);
  EXPECT_EQ(fc.limit_clamps + fc.non_finite_commands + fc.tx_failed + fc.command_rejected, 0u);
  std::printf("loop vs in-process max |du| %.3g; bus vs in-process steer %.3g rad, speed %.3g m/s; "
              "%d drifted steps\n", max_loop_diff, max_bus_steer, max_bus_speed, drifted_steps);
}

}  // namespace
}  // namespace lmpc::app
