// lmpc_sim: the SIL runner behind tools/sil. Runs one scenario or a suite in-process and prints
// tables, or with --json exactly one JSON document on stdout.
#include <algorithm>
#include <climits>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <iostream>
#include <sstream>
#include <string>
#include <vector>

#include "app/safety_limits.hpp"
#include "sim/bus_link.hpp"
#include "sim/faults.hpp"
#include "sim/report.hpp"
#include "sim/runner.hpp"
#include "sim/suites.hpp"

using namespace lmpc;
using namespace lmpc::sim;

namespace {

const char* kUsage =
    "usage: tools/sil [--suite paper|noise|drifts|odolies|core|qp|faults|routes|envelope|speed]\n"
    "                 [--path dlc|sine|FILE.csv] [--speed-kmh V] [--start-speed-kmh V] [--plant-speed-lag-s TAU]\n"
    "                 [--controller mpc|lmpc|lmpc-paper] [--plant kinematic|dynamic] [--duration S]\n"
    "                 [--ref-point cg|rear-axle] [--closed auto|yes|no] [--laps N]\n"
    "                 [--speed-profile const|curvature|file] [--lat-accel-max A] [--accel-max A]\n"
    "                 [--decel-max A] [--seeds N] [--route-dir DIR] [--road FILE.csv]\n"
    "                 [--drift none|SPEC[,SPEC...]] [--odo-lie none|LIE[,LIE...]] [--noise] [--seed N]\n"
    "                 [--window T0:T1]\n"
    "                 [--period-ms 100|20] [--linearization ltv|single] [--json] [--out DIR]\n"
    "                 [--dump-qp FILE] [--tune q_pos=W,q_phi=W,r_dv=W,r_ddelta=W]\n"
    "                 [--adapt on|off] [--bus IFNAME|loopback] [--candump FILE] [--direct [--quantize can]]\n"
    "                 [--steer-offset-rad O]\n"
    "With no arguments: the paper suite (Tables 3 and 4). Any of --path/--speed-kmh/--controller/\n"
    "--plant/--drift selects a single run (defaults: dlc, 30 km/h, mpc, dynamic, step:5:6:10:10).\n"
    "Drift SPEC: step:T0:T1:DX:DY[:DPHI_DEG] ramp:T0:T1:VX:VY walk:T0:T1:SIGMA_M\n"
    "            outlier:T0:T1:PROB:MAG_M heading:T0:T1:DPHI_DEG\n"
    "Odometry LIE (valid frames, wrong values from T0 on): speed-scale:T0:K speed:T0:V_MPS\n"
    "            yaw:T0:R_RPS steer:T0:D_RAD\n"
    "Every run drives the firmware loop (ControlLoop: codec, input stage, controller, safety layer,\n"
    "transmit gate) in this process behind a loopback bus, stepped by lmpc-ecu's lockstep rule.\n"
    "--bus IFNAME: lmpc-ecu --lockstep as a separate process on a SocketCAN interface instead\n"
    "(vcan0 through tools/vcan-run's VM where this kernel has no CAN; no --tune, --adapt, --dump-qp);\n"
    "--bus loopback is the default. --candump FILE: every frame of the invocation (candump -L).\n"
    "--direct: the controller alone, without the loop (--quantize can: with the codec's rounding).\n"
    "--ref-point: the point GNSS measures and e_lat is taken at (default cg, the paper's Q).\n"
    "Routes (docs/routes.md): --closed: lap detection (auto: the last point within 1.5 spacings of\n"
    "the first); --laps N ends the run after N laps; --speed-profile: const (--speed-kmh), curvature\n"
    "(v <= sqrt(A_lat / |kappa|) under --speed-kmh) or file (the route's third column), with\n"
    "--accel-max (m/s^2, default 0.5, at most 0.5) and --decel-max (default 0.5, at most 2); an open\n"
    "route ends at a standstill at its last point. e_lat and road_err are taken against the file's\n"
    "own polyline by the harness (--road: against another file, e.g. the true road densely).\n"
    "--start-speed-kmh: the car's speed at the start (default: the route's there; 0: from rest);\n"
    "--plant-speed-lag-s: the simulated speed loop's time constant (default 0.5 s; docs/plant.md).\n"
    "--steer-offset-rad O: the car's road wheels point O rad off what its angle sensor reads (a\n"
    "misaligned steering, |O| <= 0.1); the JSON reports the identified offset and when it was found.\n";

[[noreturn]] void fail(const std::string& msg) {
  std::cerr << "tools/sil: " << msg << "\n";
  std::exit(2);
}

double parseNumber(const std::string& flag, const std::string& v) {
  char* end = nullptr;
  const double d = std::strtod(v.c_str(), &end);
  if (v.empty() || *end != '\0' || !std::isfinite(d)) fail(flag + ": expected a number, got '" + v + "'");
  return d;
}

struct Options {
  std::string suite;
  bool single = false;
  RunSpec spec;
  bool json = false;
  std::string out_dir;
  std::string dump_qp;
};

Options parse(int argc, char** argv) {
  Options o;
  o.spec.drift = "step:5:6:10:10";
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    auto value = [&]() -> std::string {
      if (i + 1 >= argc) fail(a + ": missing value");
      return argv[++i];
    };
    if (a == "--help" || a == "-h") {
      std::cout << kUsage;
      std::exit(0);
    } else if (a == "--suite") {
      o.suite = value();
      if (!isSuite(o.suite))
        fail("--suite: unknown suite '" + o.suite +
             "' (paper, noise, drifts, odolies, core, qp, faults, routes, envelope, speed)");
    } else if (a == "--path") {
      o.spec.path = value();
      o.single = true;
    } else if (a == "--start-speed-kmh") {
      o.spec.start_speed_kmh = parseNumber(a, value());
      if (o.spec.start_speed_kmh < 0 || o.spec.start_speed_kmh > 108) fail("--start-speed-kmh: must be in [0, 108]");
      o.single = true;
    } else if (a == "--plant-speed-lag-s") {
      o.spec.plant_speed_lag_s = parseNumber(a, value());
      if (o.spec.plant_speed_lag_s < 0.01 || o.spec.plant_speed_lag_s > 3) fail("--plant-speed-lag-s: must be in [0.01, 3]");
    } else if (a == "--speed-kmh") {
      o.spec.speed_kmh = parseNumber(a, value());
      if (o.spec.speed_kmh <= 0 || o.spec.speed_kmh > 108) fail("--speed-kmh: must be in (0, 108]");
      o.single = true;
    } else if (a == "--controller") {
      const std::string v = value();
      if (v == "mpc") o.spec.controller = ControllerKind::Mpc;
      else if (v == "lmpc") o.spec.controller = ControllerKind::Lmpc;
      else if (v == "lmpc-paper") o.spec.controller = ControllerKind::LmpcPaper;
      else fail("--controller: unknown controller '" + v + "' (mpc, lmpc, lmpc-paper)");
      o.single = true;
    } else if (a == "--plant") {
      const std::string v = value();
      if (v == "kinematic") o.spec.plant = PlantKind::Kinematic;
      else if (v == "dynamic") o.spec.plant = PlantKind::Dynamic;
      else fail("--plant: unknown plant '" + v + "' (kinematic, dynamic)");
      o.single = true;
    } else if (a == "--ref-point") {
      const std::string v = value();
      if (v == "cg") o.spec.ref_point = RefPoint::Cg;
      else if (v == "rear-axle") o.spec.ref_point = RefPoint::RearAxle;
      else fail("--ref-point: unknown point '" + v + "' (cg, rear-axle)");
    } else if (a == "--closed") {
      const std::string v = value();
      if (v == "auto") o.spec.closed = ClosedMode::Auto;
      else if (v == "yes") o.spec.closed = ClosedMode::Closed;
      else if (v == "no") o.spec.closed = ClosedMode::Open;
      else fail("--closed: expected auto, yes or no, got '" + v + "'");
    } else if (a == "--speed-profile") {
      const std::string v = value();
      if (v == "const") o.spec.speed_profile = SpeedProfile::Constant;
      else if (v == "curvature") o.spec.speed_profile = SpeedProfile::Curvature;
      else if (v == "file") o.spec.speed_profile = SpeedProfile::File;
      else fail("--speed-profile: expected const, curvature or file, got '" + v + "'");
    } else if (a == "--lat-accel-max") {
      o.spec.lat_accel_max_mps2 = parseNumber(a, value());
      if (!(o.spec.lat_accel_max_mps2 >= 0.1 && o.spec.lat_accel_max_mps2 <= 20))
        fail("--lat-accel-max: must be in [0.1, 20] m/s^2");
    } else if (a == "--accel-max") {
      o.spec.accel_max_mps2 = parseNumber(a, value());
      const double lim = app::kDefaultSafetyLimits.accel_max_mps2;
      if (!(o.spec.accel_max_mps2 >= 0.01 && o.spec.accel_max_mps2 <= lim))
        fail("--accel-max: must be in [0.01, " + jsonNumber(lim) + "] m/s^2 (the safety table's acceleration limit)");
    } else if (a == "--decel-max") {
      o.spec.decel_max_mps2 = parseNumber(a, value());
      const double lim = app::kDefaultSafetyLimits.decel_max_mps2;
      if (!(o.spec.decel_max_mps2 >= 0.01 && o.spec.decel_max_mps2 <= lim))
        fail("--decel-max: must be in [0.01, " + jsonNumber(lim) + "] m/s^2 (the safety table's deceleration limit)");
    } else if (a == "--road") {
      o.spec.road_path = value();
    } else if (a == "--route-dir") {
      o.spec.route_dir = value();
    } else if (a == "--seeds") {
      o.spec.seeds = static_cast<int>(parseNumber(a, value()));
      if (o.spec.seeds < 1 || o.spec.seeds > 100) fail("--seeds: must be in [1, 100]");
    } else if (a == "--laps") {
      o.spec.laps = parseNumber(a, value());
      if (!(o.spec.laps >= 0 && o.spec.laps <= 100)) fail("--laps: must be in [0, 100]");
    } else if (a == "--duration") {
      o.spec.duration_s = parseNumber(a, value());
      if (o.spec.duration_s <= 0 || o.spec.duration_s > 7200) fail("--duration: must be in (0, 7200] s");
    } else if (a == "--odo-lie") {
      o.spec.odo_lie = value();
      o.single = true;
    } else if (a == "--drift") {
      o.spec.drift = value();
      o.single = true;
    } else if (a == "--noise") {
      o.spec.noise = true;
    } else if (a == "--seed") {
      const std::string v = value();
      char* end = nullptr;
      o.spec.seed = std::strtoull(v.c_str(), &end, 10);
      if (v.empty() || *end != '\0') fail("--seed: expected a non-negative integer, got '" + v + "'");
    } else if (a == "--window") {
      const std::string v = value();
      const size_t c = v.find(':');
      if (c == std::string::npos) fail("--window: expected T0:T1, got '" + v + "'");
      o.spec.window_t0_s = parseNumber(a, v.substr(0, c));
      o.spec.window_t1_s = parseNumber(a, v.substr(c + 1));
      if (o.spec.window_t1_s < o.spec.window_t0_s) fail("--window: T1 must not be before T0");
    } else if (a == "--period-ms") {
      const double p = parseNumber(a, value());
      if (p != 100 && p != 20) fail("--period-ms: must be 100 or 20 (the compiled controller variants)");
      o.spec.period_ms = static_cast<int>(p);
    } else if (a == "--linearization") {
      const std::string v = value();
      if (v == "ltv") o.spec.linearization = Linearization::AlongHorizon;
      else if (v == "single") o.spec.linearization = Linearization::SinglePoint;
      else fail("--linearization: unknown mode '" + v + "' (ltv, single)");
    } else if (a == "--tune") {
      std::stringstream ss(value());
      std::string item;
      while (std::getline(ss, item, ',')) {
        const size_t eq = item.find('=');
        if (eq == std::string::npos) fail("--tune: expected NAME=VALUE, got '" + item + "'");
        const double v = parseNumber("--tune", item.substr(eq + 1));
        if (v < 0) fail("--tune: weights must be non-negative");
        o.spec.tune.emplace_back(item.substr(0, eq), v);
      }
    } else if (a == "--adapt") {
      const std::string v = value();
      if (v == "on") o.spec.adapt = true;
      else if (v == "off") o.spec.adapt = false;
      else fail("--adapt: expected on or off, got '" + v + "'");
    } else if (a == "--steer-offset-rad") {
      o.spec.steer_offset_rad = parseNumber(a, value());
      if (!(std::abs(o.spec.steer_offset_rad) <= 0.1)) fail("--steer-offset-rad: must be in [-0.1, 0.1] rad");
    } else if (a == "--json") {
      o.json = true;
    } else if (a == "--out") {
      o.out_dir = value();
    } else if (a == "--dump-qp") {
      o.dump_qp = value();
    } else if (a == "--bus") {  // SIL over CAN: sim/bus_link.hpp
      o.spec.bus = value();
      if (o.spec.bus.empty()) fail("--bus: expected an interface name or 'loopback'");
    } else if (a == "--candump") {
      o.spec.candump = value();
    } else if (a == "--direct") {
      o.spec.direct = true;
    } else if (a == "--quantize") {
      const std::string v = value();
      if (v != "can") fail("--quantize: expected 'can', got '" + v + "'");
      o.spec.quantize_can = true;
    } else {
      fail("unknown argument '" + a + "' (see --help)");
    }
  }
  if (o.single && !o.suite.empty()) fail("--suite: cannot be combined with single-run flags");
  if (o.suite.empty() && !o.single) o.suite = "paper";
  if (o.spec.direct && o.suite == "faults") fail("--direct: the fault suite injects into the firmware loop");
  if (o.spec.direct && !o.spec.bus.empty()) fail("--direct: the controller alone has no bus (drop --bus)");
  if (o.spec.direct && !o.spec.candump.empty()) fail("--candump: the controller alone (--direct) sends no frames");
  if (o.spec.quantize_can && !o.spec.direct) fail("--quantize can: with --direct only (the loop quantizes by itself)");
  const bool socket = !o.spec.bus.empty() && o.spec.bus != kLoopbackBus;
  if (socket && !o.dump_qp.empty()) fail("--dump-qp: the QPs stay inside the ECU with --bus " + o.spec.bus);
  if (o.single && !o.spec.bus.empty() && !busUnsupported(o.spec).empty()) fail(busUnsupported(o.spec));
  return o;
}

// --bus: the runs the ECU can do, and a SocketCAN interface (the VM's vcan0 if need be).
void prepareBus(const Options& o, std::vector<RunSpec>& specs, int argc, char** argv) {
  std::vector<std::string> rw;
  auto dirOf = [](const std::string& f) {
    std::string d = f.find('/') == std::string::npos ? "." : f.substr(0, f.rfind('/'));
    char buf[4096];
    return realpath(d.empty() ? "/" : d.c_str(), buf) ? std::string(buf) : d;
  };
  if (!o.spec.candump.empty()) rw.push_back(dirOf(o.spec.candump));
  if (!o.out_dir.empty()) rw.push_back(dirOf(o.out_dir + "/x"));
  std::string error;
  if (!reexecWhereCanExists(o.spec.bus, argc, argv, rw, error)) fail(error);
  const size_t before = specs.size();
  specs.erase(std::remove_if(specs.begin(), specs.end(), [](const RunSpec& s) { return !busUnsupported(s).empty(); }),
              specs.end());
  if (specs.size() != before) {
    std::cerr << "tools/sil: --bus: " << before - specs.size() << " of " << before
              << " runs skipped: " << busUnsupported(o.spec) << "\n";
  }
  if (!o.spec.candump.empty() && !startCandumpLog(o.spec.candump, error)) fail(error);
}

}  // namespace

int main(int argc, char** argv) {
  const Options o = parse(argc, argv);
  std::vector<RunSpec> specs;
  if (o.single) specs.push_back(o.spec);
  else specs = suiteSpecs(o.suite, o.spec);
  if (o.suite == "faults") {  // sim/faults.hpp: its own evaluation and JSON
    if (!o.spec.bus.empty() && o.spec.bus != kLoopbackBus) prepareBus(o, specs, argc, argv);
    return runFaultSuite(specs, o.json, std::cout);
  }

  std::string error_at_start;
  std::ofstream dump;
  if (!o.dump_qp.empty()) {
    dump.open(o.dump_qp);
    if (!dump) fail("--dump-qp: cannot write '" + o.dump_qp + "'");
  }
  if (!o.out_dir.empty()) {
    std::string cmd = "mkdir -p '" + o.out_dir + "'";
    if (std::system(cmd.c_str()) != 0) fail("--out: cannot create '" + o.out_dir + "'");
  }
  if (!o.spec.bus.empty()) prepareBus(o, specs, argc, argv);
  else if (!o.spec.candump.empty() && !startCandumpLog(o.spec.candump, error_at_start)) fail(error_at_start);
  std::vector<RunResult> runs;
  runs.reserve(specs.size());
  for (const RunSpec& s : specs) {
    RunResult r;
    std::string error;
    try {
      if (!runScenario(s, r, error, dump.is_open() ? &dump : nullptr)) fail(error);
    } catch (const std::exception& e) {  // --bus (no reply, ECU died) and --quantize (unencodable value)
      std::cerr << "tools/sil: " << runFileStem(s) << ": " << e.what() << "\n";
      return 1;
    }
    if (!o.out_dir.empty() && !writeCsv(o.out_dir + "/" + runFileStem(s) + ".csv", r, error)) fail(error);
    r.log.clear();
    r.log.shrink_to_fit();
    runs.push_back(std::move(r));
  }
  const std::string suite = o.single ? "single" : o.suite;
  if (o.json) {
    writeJson(std::cout, runs, suite);
  } else if (suite == "paper") {
    printPaperTables(std::cout, runs);
  } else {
    printRunLines(std::cout, runs);
  }
  if (!o.out_dir.empty()) {
    std::ofstream js(o.out_dir + "/runs.json");
    writeJson(js, runs, suite);
  }
  return 0;
}
