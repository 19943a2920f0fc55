// Seed corpus of the fuzz targets, generated at run time from a short closed-loop SIL run:
// the dynamic plant drives the fuzz path under the ControlLoop, with sensor noise and a
// drift; its measurements, frames and trajectory are written in each target's input format.
// Deterministic (fixed seeds). Usage: fuzz_make_seeds DIR  (writes DIR/<target>/seed-*).
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "app/control_loop.hpp"
#include "fuzz_path.hpp"
#include "hal/manual_clock.hpp"
#include "protocol/messages.hpp"
#include "sim/drift.hpp"
#include "sim/plant.hpp"
#include "sim/sensors.hpp"

namespace {

using namespace lmpc;
using Bytes = std::vector<std::uint8_t>;

struct Record {  // one period of the run
  sim::SensorReading m;  // after drift
  sim::TruePose truth;
  hal::CanFrame in[3];   // GNSS position, heading, odometry as sent
  std::vector<hal::CanFrame> out;
};

void put8(Bytes& b, unsigned v) { b.push_back(static_cast<std::uint8_t>(v)); }
void put16(Bytes& b, unsigned v) { put8(b, v & 0xFF), put8(b, (v >> 8) & 0xFF); }
void put64(Bytes& b, std::uint64_t v) {
  for (int i = 0; i < 8; ++i) put8(b, static_cast<unsigned>(v >> (8 * i)) & 0xFF);
}
unsigned i16(double v) { return static_cast<std::uint16_t>(static_cast<std::int16_t>(std::lround(v))); }
unsigned i8(double v) {
  const long r = std::lround(v);
  return static_cast<std::uint8_t>(static_cast<std::int8_t>(r < -127 ? -127 : (r > 127 ? 127 : r)));
}

std::vector<Record> silRun(const std::string& drift_spec, std::uint64_t seed, int steps) {
  std::vector<Record> log;
  sim::DynamicPlant plant;
  sim::SensorModel sensors(sim::SensorNoise{}, seed);
  sim::DriftInjector drift(drift_spec, seed);
  hal::ManualClock clock(0);
  app::LoopConfig cfg;
  cfg.auto_engage = true;  // the seeds drive the loop engaged
  app::ControlLoop<PaperDims, fuzz::FuzzPath> loop(cfg, fuzz::fuzzPath(), clock);
  sim::TruePose start;
  start.yaw_rad = std::atan2(fuzz::fuzzPathY(0.5) - fuzz::fuzzPathY(-0.5), 1.0);
  start.speed_mps = cfg.v_ref_mps;
  plant.reset(start);
  std::uint8_t c[3] = {};
  for (int k = 0; k < steps; ++k) {
    Record r;
    r.truth = plant.pose();
    r.m = sensors.measure(r.truth);
    drift.apply(k * 0.1, r.m.gnss);
    const std::uint64_t t_us = static_cast<std::uint64_t>(k) * 100000u;
    r.in[0] = protocol::encode(protocol::GnssPosition{r.m.gnss.x_m, r.m.gnss.y_m, protocol::FixQuality::RtkFixed}, c[0]).frame;
    r.in[1] = protocol::encode(protocol::GnssHeading{r.m.gnss.heading_rad, 0.001, protocol::HeadingQuality::DualAntennaFixed}, c[1]).frame;
    r.in[2] = protocol::encode(protocol::Odometry{r.m.odometry.wheel_speed_mps, r.m.odometry.yaw_rate_rps, r.m.odometry.steer_rad}, c[2]).frame;
    for (int i = 0; i < 3; ++i) {
      c[i] = protocol::nextCounter(c[i]);
      r.in[i].stamp_us = t_us + 1;
      loop.onFrame(r.in[i]);
    }
    const app::StepOutput& out = loop.step(t_us + 100000u);
    for (int i = 0; i < out.frame_count; ++i) r.out.push_back(out.frames[i]);
    plant.step(sim::Command{out.command(kV), out.command(kDelta)}, 0.1);
    log.push_back(r);
  }
  return log;
}

void write(const std::filesystem::path& dir, const std::string& name, const Bytes& b) {
  std::filesystem::create_directories(dir);
  std::ofstream(dir / name, std::ios::binary).write(reinterpret_cast<const char*>(b.data()), static_cast<std::streamsize>(b.size()));
}

int specIndex(std::uint32_t id) {
  for (std::size_t i = 0; i < std::size(protocol::kFrames); ++i)
    if (protocol::kFrames[i]->id == id) return static_cast<int>(i);
  return 0;
}

// fuzz_frame_decode: first frame, CRC byte, max delta, then per frame: frame, CRC byte, spec, op.
void putDecodeFrame(Bytes& b, const hal::CanFrame& f) {
  put8(b, specIndex(f.id)), put8(b, 0);
  for (std::uint8_t d : f.data) put8(b, d);
  put64(b, f.stamp_us);
}
Bytes decodeSeed(const std::vector<Record>& log, int which) {
  Bytes b;
  auto pick = [&](const Record& r) { return which < 3 ? r.in[which] : r.out[which - 3]; };
  putDecodeFrame(b, pick(log[0]));
  put8(b, 0), put8(b, 2);
  for (std::size_t k = 1; k < log.size() && k < 40; ++k) {
    const hal::CanFrame f = pick(log[k]);
    putDecodeFrame(b, f);
    put8(b, 0), put8(b, specIndex(f.id)), put8(b, 255);
  }
  return b;
}

// fuzz_control_loop: op 5 = GNSS position + heading, odometry, step one period later.
void putPeriod(Bytes& b, const Record& r) {
  put8(b, 5);
  const double x = r.m.gnss.x_m < 0 ? 0 : r.m.gnss.x_m;
  put16(b, static_cast<unsigned>(std::lround(x * 100)));
  put8(b, i8((r.m.gnss.y_m - fuzz::fuzzPathY(x)) / 0.05));
  put8(b, 255), put8(b, 0), put8(b, 0), put8(b, 0);  // not arbitrary, RtkFixed, next counter, on time
  put16(b, i16(r.m.gnss.heading_rad / 1e-4)), put8(b, 1), put8(b, 0), put8(b, 0), put8(b, 0);
  put8(b, 0), put16(b, static_cast<unsigned>(std::lround(r.m.odometry.wheel_speed_mps / 5e-4)));
  put16(b, i16(r.m.odometry.yaw_rate_rps / 2e-5)), put16(b, i16(r.m.odometry.steer_rad / 1.5e-5));
  put8(b, 0), put8(b, 0);
}
void putRawFrame(Bytes& b, const hal::CanFrame& f) {
  put8(b, 0), put8(b, f.id - protocol::kGnssPosition.id), put8(b, 0);
  for (std::uint8_t d : f.data) put8(b, d);
  put8(b, 0), put8(b, 0);
}

// fuzz_lmpc_step: mode, reset, then per step: near-truth selector and offsets, op.
Bytes lmpcSeed(const std::vector<Record>& log, std::uint8_t mode) {
  Bytes b;
  put8(b, mode), put8(b, 1);
  for (std::size_t k = 0; k < log.size() && k < 40; ++k) {
    const Record& r = log[k];
    put8(b, 0);
    put8(b, i8((r.m.gnss.x_m - r.truth.x_m) / 0.05)), put8(b, i8((r.m.gnss.y_m - r.truth.y_m) / 0.05));
    put8(b, i8((r.m.gnss.heading_rad - r.truth.yaw_rad) / 2e-3));
    put8(b, 1);
  }
  return b;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 2) {
    std::fprintf(stderr, "usage: fuzz_make_seeds DIR\n");
    return 2;
  }
  const std::filesystem::path dir = argv[1];
  const std::vector<Record> clean = silRun("none", 1, 60);
  const std::vector<Record> drifted = silRun("step:2:3:10:10,outlier:3:6:0.3:5", 2, 60);

  for (int which = 0; which < 6; ++which) {
    write(dir / "fuzz_frame_decode", "seed-clean-" + std::to_string(which), decodeSeed(clean, which));
  }
  write(dir / "fuzz_frame_decode", "seed-drift-0", decodeSeed(drifted, 0));

  const std::vector<Record>* runs[] = {&clean, &drifted};
  for (int i = 0; i < 2; ++i) {
    Bytes b;
    for (std::size_t k = 0; k < 45; ++k) putPeriod(b, (*runs[i])[k]);
    write(dir / "fuzz_control_loop", "seed-run-" + std::to_string(i), b);
  }
  {  // raw frames of the recorded bus traffic, a lost heading, a late step, a reset
    Bytes b;
    for (std::size_t k = 0; k < 30; ++k) {
      for (int j = 0; j < 3; ++j)
        if (!(k == 12 && j == 1)) putRawFrame(b, clean[k].in[j]);
      put8(b, 3), put8(b, k == 20 ? 200 : 0), put8(b, 255);
    }
    put8(b, 4);
    for (std::size_t k = 30; k < 45; ++k) putPeriod(b, clean[k]);
    write(dir / "fuzz_control_loop", "seed-raw", b);
  }

  {  // the recorded trajectory as a route file, the fuzz path itself, and one seed per rule
    std::string csv = "# recorded SIL trajectory\nx_m,y_m\n";
    for (const Record& r : clean) csv += std::to_string(r.truth.x_m) + "," + std::to_string(r.truth.y_m) + "\n";
    write(dir / "fuzz_path_csv", "seed-trajectory", Bytes(csv.begin(), csv.end()));
    std::string sine = "\xEF\xBB\xBFx_m;y_m;v_mps\r\n";
    for (int i = 0; i < 50; ++i)
      sine += std::to_string(i * 2.0) + "; " + std::to_string(fuzz::fuzzPathY(i * 2.0)) + ";8.5\r\n";
    write(dir / "fuzz_path_csv", "seed-sine", Bytes(sine.begin(), sine.end()));
    const std::string seeds[][2] = {
        {"seed-small", "x,y\n0,0\n\n1,0.1\n  # c\n2,0.4"},
        {"seed-hash-header", "# x_m,y_m,v_mps,z_m\n0,0,5,100\n1,0.5,6,100\n2,1.5,7,100\n3,3,7.5,100\n"},
        {"seed-swapped", "\"Y\"\t\"X\"\tspeed\n0\t0\t1\n0.5\t1\t2\n1.5\t2\t3e0\n"},
        {"seed-spaces", "  0   0\n 1.25e1  -3\n 30  -6.5E-1 \n# end\n"},
        {"seed-decimal-comma", "x;y\n76,152;832,192\n"},
        {"seed-degrees", "lat,lon\n48.13700,11.57500\n48.13705,11.57502\n48.13710,11.57504\n48.13715,11.57506\n"},
        {"seed-speed", "0,0,0\n1,0,80\n2,0,80.5\n"},
        {"seed-words", "0,0\n1,nan\n2,inf\n1e400,0\n"},
    };
    for (const auto& sd : seeds) write(dir / "fuzz_path_csv", sd[0], Bytes(sd[1].begin(), sd[1].end()));
  }

  for (std::uint8_t mode : {0, 1, 4, 9, 17}) {
    write(dir / "fuzz_lmpc_step", "seed-clean-" + std::to_string(mode), lmpcSeed(clean, mode));
    write(dir / "fuzz_lmpc_step", "seed-drift-" + std::to_string(mode), lmpcSeed(drifted, mode));
  }
  std::printf("fuzz_make_seeds: corpus in %s\n", argv[1]);
  return 0;
}
