// lmpc_longrun: a long simulated drive of the firmware loop (ControlLoop over a LoopbackPair,
// lockstep as in tests/app/test_bus_sil.cpp) on a long random path, or lap after lap of a closed
// route (--route), with sensor noise, random drifts, random bus faults, GNSS and odometry
// outages. Checks every command against the safety limits, measures the lateral error of the
// truth against the road (sim/road_metric.hpp, nothing of the controller), reports memory (RSS
// at start and end) and the step-time growth between the first and the last window.
// docs/faults.md has the 1-hour figures.
// Usage: lmpc_longrun [--duration S] [--seed N] [--window S] [--max-rss-growth-kb K]
//                     [--route circuit-a|...|FILE.csv] [--trace FROM:TO]
// --trace prints one line per step of [FROM, TO] s to stderr: the truth and its road error, the
// fix, the estimate, the command, the supervisor's state and reasons (for finding a moment the
// summary points at).
// Exit status: 0 ok, 1 a limit violation or RSS growth above K, 2 bad arguments.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <memory>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include "app/bus_io.hpp"
#include "app/control_loop.hpp"
#include "app/route_file.hpp"
#include "control/route_conditioning.hpp"
#include "hal/loopback/loopback_pair.hpp"
#include "hal/manual_clock.hpp"
#include "sim/cause_tally.hpp"
#include "sim/drift.hpp"
#include "sim/limit_tolerance.hpp"
#include "sim/plant.hpp"
#include "sim/road_metric.hpp"
#include "sim/routes_gen.hpp"
#include "sim/sensors.hpp"

namespace {

using namespace lmpc;
using LongPath = ReferencePath<65536>;  // 65 km at 1 m spacing
using Loop = app::ControlLoop<PaperDims, LongPath>;
constexpr double kT_s = PaperDims::kPeriod_s;
constexpr std::uint64_t kT_us = PaperDims::kPeriodUs;
constexpr double kSpacing_m = 1.0;
constexpr double kHomeRadius_m = 3000;  // GNSS_Position carries +-8388 m: stay well inside

struct Options {
  double duration_s = 3600;
  std::uint64_t seed = 1;
  double window_s = -1;  // default min(600, duration / 6)
  long max_rss_growth_kb = 1024;
  // The car must stay near its path through every fault: drifts longer than the budget end in
  // a safe stop, so a few metres at the worst, never the hundreds of a lost estimate.
  double max_lateral_m = 10;
  double rollback_max_age_s = -1;  // < 0: SupervisorParams' default (docs/supervisor.md)
  std::string route;  // a generated route's name or a route file: laps of it (empty: random path)
  double trace_from_s = -1, trace_to_s = -1;  // --trace FROM:TO: one line per step to stderr
};

[[noreturn]] void usage(const char* msg) {
  std::fprintf(stderr, "lmpc_longrun: %s\nusage: lmpc_longrun [--duration S] [--seed N] [--window S] "
                       "[--max-rss-growth-kb K] [--max-lateral-m M] [--rollback-max-age-s S]\n"
                       "                    [--route NAME|FILE.csv]   (tools/make-route --list) [--trace FROM_S:TO_S]\n", msg);
  std::exit(2);
}

Options parse(int argc, char** argv) {
  Options o;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (i + 1 >= argc) usage(("missing value for " + a).c_str());
    if (a == "--route") {
      o.route = argv[++i];
      continue;
    }
    if (a == "--trace") {
      const std::string v = argv[++i];
      char* end = nullptr;
      o.trace_from_s = std::strtod(v.c_str(), &end);
      if (*end != ':') usage("--trace wants FROM:TO in seconds");
      const char* rest = end + 1;
      o.trace_to_s = std::strtod(rest, &end);
      if (*end != '\0' || !(o.trace_to_s >= o.trace_from_s) || !(o.trace_from_s >= 0)) usage("bad value for --trace");
      continue;
    }
    char* end = nullptr;
    const double v = std::strtod(argv[++i], &end);
    if (*end != '\0' || !std::isfinite(v) || v < 0) usage(("bad value for " + a).c_str());
    if (a == "--duration") o.duration_s = v;
    else if (a == "--seed") o.seed = static_cast<std::uint64_t>(v);
    else if (a == "--window") o.window_s = v;
    else if (a == "--max-rss-growth-kb") o.max_rss_growth_kb = static_cast<long>(v);
    else if (a == "--max-lateral-m") o.max_lateral_m = v;
    else if (a == "--rollback-max-age-s") o.rollback_max_age_s = v;
    else usage(("unknown flag " + a).c_str());
  }
  if (o.duration_s < 60) usage("--duration must be at least 60 s");
  if (o.window_s <= 0) o.window_s = std::min(600.0, o.duration_s / 6);
  return o;
}

long rssKb(const char* field) {
  std::ifstream f("/proc/self/status");
  std::string line;
  while (std::getline(f, line))
    if (line.rfind(field, 0) == 0) return std::atol(line.c_str() + std::strlen(field));
  return -1;
}

// Random path: straights and arcs (|kappa| <= 0.025 1/m, 1.7 m/s^2 at 30 km/h) joined by
// curvature ramps; beyond kHomeRadius_m it turns back towards the origin.
std::unique_ptr<LongPath> randomPath(std::mt19937_64& rng, double length_m, int& points, std::vector<double>& road_x,
                                     std::vector<double>& road_y) {
  std::uniform_real_distribution<double> u(0, 1);
  const int n = std::min(LongPath::kCapacity, static_cast<int>(length_m / kSpacing_m) + 1);
  std::vector<Scalar> xs(n), ys(n);
  double x = 0, y = 0, phi = 0, kappa = 0, target = 0, left_m = 0;
  for (int i = 0; i < n; ++i) {
    xs[i] = static_cast<Scalar>(x);
    ys[i] = static_cast<Scalar>(y);
    if (left_m <= 0) {
      left_m = 50 + 350 * u(rng);
      target = u(rng) < 0.4 ? 0 : (u(rng) * 2 - 1) * 0.025;
      if (std::hypot(x, y) > kHomeRadius_m) {  // turn home: sign of (heading x (-position))
        const double cross = std::cos(phi) * (-y) - std::sin(phi) * (-x);
        target = (cross >= 0 ? 1 : -1) * 0.02;
        left_m = 100;
      }
    }
    kappa += std::clamp(target - kappa, -0.001 * kSpacing_m, 0.001 * kSpacing_m);
    left_m -= kSpacing_m;
    x += kSpacing_m * std::cos(phi + 0.5 * kappa * kSpacing_m);
    y += kSpacing_m * std::sin(phi + 0.5 * kappa * kSpacing_m);
    phi += kappa * kSpacing_m;
  }
  auto path = std::make_unique<LongPath>();
  auto cond = std::make_unique<RouteConditioner<LongPath::kCapacity>>();
  const PathStatus st = loadRoute(*path, *cond, xs.data(), ys.data(), n, MpcConfig{}.wheelbase_m).status;
  if (st != PathStatus::Ok) {
    std::fprintf(stderr, "lmpc_longrun: the random path of %d points was refused: %s\n", n, toString(st));
    return nullptr;
  }
  points = n;
  road_x.assign(xs.begin(), xs.end());
  road_y.assign(ys.begin(), ys.end());
  return path;
}

// A closed route (a generated circuit by name, or a file) as map tools give it: 5 m points, the
// curvature speed profile at 4 m/s^2 under cruise_mps. The road for the metric is the file's
// points, or the generated geometry every 0.5 m.
std::unique_ptr<LongPath> closedRoute(const std::string& route, double cruise_mps, int& points,
                                      std::vector<double>& road_x, std::vector<double>& road_y) {
  std::vector<Scalar> xs, ys;
  sim::RouteGeometry g;
  std::string error;
  if (sim::makeGeneratedRoute(route, g, error)) {
    if (!g.closed) usage(("--route: " + route + " is not a lap").c_str());
    const int n = static_cast<int>(std::lround(g.length_m / 5));
    for (int i = 0; i < n; ++i) {
      const sim::RoutePoint p = sim::sampleRoute(g, g.length_m * i / n);
      xs.push_back(static_cast<Scalar>(p.x_m)), ys.push_back(static_cast<Scalar>(p.y_m));
    }
    for (double s = 0; s < g.length_m; s += 0.5) {
      const sim::RoutePoint p = sim::sampleRoute(g, s);
      road_x.push_back(p.x_m), road_y.push_back(p.y_m);
    }
  } else {
    std::vector<Scalar> v(app::kRouteCapacity);
    xs.resize(app::kRouteCapacity), ys.resize(app::kRouteCapacity);
    const app::RouteFileResult r = app::readRouteFile(route.c_str(), {xs.data(), ys.data(), v.data(), app::kRouteCapacity});
    if (r.status != app::RouteFileStatus::Ok) {
      char msg[512];
      app::formatRouteError(r, route.c_str(), msg, sizeof msg);
      usage(("--route: not a generated route (tools/make-route --list) nor a route file: " + std::string(msg)).c_str());
    }
    xs.resize(r.points), ys.resize(r.points);
    road_x.assign(xs.begin(), xs.end());
    road_y.assign(ys.begin(), ys.end());
  }
  RouteOptions o;
  o.closed = ClosedMode::Closed;
  o.profile = SpeedProfile::Curvature;
  o.cruise_mps = static_cast<Scalar>(cruise_mps);
  auto path = std::make_unique<LongPath>();
  auto cond = std::make_unique<RouteConditioner<LongPath::kCapacity>>();
  const RouteReport rr = loadRoute(*path, *cond, xs.data(), ys.data(), static_cast<int>(xs.size()),
                                   MpcConfig{}.wheelbase_m, o);
  if (rr.status != PathStatus::Ok) usage(("--route " + route + ": " + toString(rr.status)).c_str());
  points = static_cast<int>(xs.size());
  return path;
}

// Drift items every 30..120 s: step, ramp, walk, outlier or heading, 1..20 s long.
std::string randomDrift(std::mt19937_64& rng, double duration_s, int& count) {
  std::uniform_real_distribution<double> u(0, 1);
  std::ostringstream s;
  count = 0;
  for (double t = 20 + 60 * u(rng); t < duration_s - 20; t += 30 + 90 * u(rng)) {
    const int kind = static_cast<int>(u(rng) * 5);
    const double sign = u(rng) < 0.5 ? -1 : 1;
    if (count++ > 0) s << ",";
    s << std::fixed;
    s.precision(3);
    if (kind == 0) s << "step:" << t << ":" << t + 1 + 4 * u(rng) << ":" << sign * (2 + 8 * u(rng)) << ":" << 10 * u(rng) - 5;
    if (kind == 1) s << "ramp:" << t << ":" << t + 2 + 6 * u(rng) << ":" << sign * (0.2 + 0.8 * u(rng)) << ":" << u(rng) - 0.5;
    if (kind == 2) s << "walk:" << t << ":" << t + 5 + 15 * u(rng) << ":" << 0.05 + 0.15 * u(rng);
    if (kind == 3) s << "outlier:" << t << ":" << t + 3 + 7 * u(rng) << ":" << 0.1 + 0.2 * u(rng) << ":" << 2 + 8 * u(rng);
    if (kind == 4) s << "heading:" << t << ":" << t + 2 + 3 * u(rng) << ":" << sign * (2 + 8 * u(rng));
  }
  return count == 0 ? "none" : s.str();
}

struct Window {  // step-time statistics of one window
  std::vector<double> us;
  double mean() const { double s = 0; for (double v : us) s += v; return us.empty() ? 0 : s / us.size(); }
  double quantile(double q) const {
    if (us.empty()) return 0;
    std::vector<double> v = us;
    std::nth_element(v.begin(), v.begin() + static_cast<long>(q * (v.size() - 1)), v.end());
    return v[static_cast<std::size_t>(q * (v.size() - 1))];
  }
  double max() const { return us.empty() ? 0 : *std::max_element(us.begin(), us.end()); }
};

}  // namespace

int main(int argc, char** argv) {
  const Options opt = parse(argc, argv);
  std::mt19937_64 rng(opt.seed);
  std::uniform_real_distribution<double> u(0, 1);

  app::LoopConfig cfg;
  cfg.auto_engage = true;  // the SIL: engages with the first fresh inputs
  if (opt.rollback_max_age_s >= 0) cfg.supervisor.rollback_max_age_s = static_cast<Scalar>(opt.rollback_max_age_s);
  if (!opt.route.empty()) cfg.v_ref_mps = static_cast<Scalar>(60 / 3.6);  // laps: the profile sets the speed
  const double v_ref = cfg.v_ref_mps;
  int points = 0;
  std::vector<double> road_x, road_y;
  const auto path = opt.route.empty() ? randomPath(rng, v_ref * opt.duration_s * 1.1 + 500, points, road_x, road_y)
                                      : closedRoute(opt.route, v_ref, points, road_x, road_y);
  if (path == nullptr) usage("random path rejected");
  const sim::RoadMetric road(road_x, road_y, path->closed());
  sim::RoadProgress progress(road);
  int drift_items = 0;
  const std::string drift_spec = randomDrift(rng, opt.duration_s, drift_items);
  sim::DriftInjector drift(drift_spec, opt.seed ^ 0x5DEECE66DULL);
  if (!drift.ok()) usage(("drift spec: " + drift.error()).c_str());
  sim::SensorModel sensors(sim::SensorNoise{}, opt.seed + 1);
  sim::PlantOptions po;
  po.reference_point_m = static_cast<double>(cfg.mpc.reference_point_m);  // GNSS where the firmware expects it
  auto plant = std::make_unique<sim::DynamicPlant>(sim::VehicleParams{}, po);
  sim::TruePose start;
  start.x_m = path->sampleAt(0).x_m;
  start.y_m = path->sampleAt(0).y_m;
  start.yaw_rad = path->sampleAt(0).heading_rad;
  start.speed_mps = std::min(v_ref, static_cast<double>(path->sampleAt(0).speed_mps));
  plant->reset(start);

  hal::ManualClock clock(0);
  auto pair = std::make_unique<hal::LoopbackPair<64>>(clock);
  hal::CanBus& ecu_bus = pair->a();
  hal::CanBus& sim_bus = pair->b();
  ecu_bus.setFilterBlocks(app::kInputBlock, std::size(app::kInputBlock));
  auto loop = std::make_unique<Loop>(cfg, *path, clock);
  const app::SafetyLimits& l = cfg.limits;
  const long rss_start_kb = rssKb("VmRSS:");  // after setup: the path and the loop are allocated

  const int steps = static_cast<int>(std::llround(opt.duration_s / kT_s));
  const int window_steps = static_cast<int>(std::llround(opt.window_s / kT_s));
  std::uint8_t ctr[3] = {};
  int gnss_outage = 0, odo_outage = 0, outages_gnss = 0, outages_gnss_long = 0, outages_odo = 0;
  int bus_faults = 0, violations = 0, commanded = 0, restarts = 0, standstill = 0;
  bool prev_sent = false, prev_latched = false;
  sim::CauseTally causes;  // safe stops by app::SafeStopCause
  int stops_in_drift = 0, stops_in_outage = 0, stops_after_restart = 0, last_restart_k = -1000000;
  Input prev = Input::Zero();
  Window first, last;
  long rss_after_first_kb = -1;
  double max_lat_m = 0, sum_lat2 = 0, dist_m = 0;
  int lat_samples = 0;
  std::vector<double> lat_abs;
  // Standing still, not in a safe stop, off the road: a car the controller does not move.
  int stuck_steps = 0, stuck_runs = 0;
  bool stuck_prev = false;
  double stuck_worst_m = 0;
  const auto violation = [&](int k, const char* what, double v) {
    if (violations++ < 10) std::fprintf(stderr, "lmpc_longrun: step %d: %s (%.9g)\n", k, what, v);
  };

  for (int k = 0; k < steps; ++k) {
    const double t = k * kT_s;
    const sim::TruePose truth = plant->pose();
    const sim::RoadMetric::Nearest near = road.nearest(truth.x_m, truth.y_m);
    progress.update(near.s_m);
    sim::SensorReading m = sensors.measure(truth);
    drift.apply(t, m.gnss);
    // Outages: short GNSS ones (inside the dead-reckoning budget) every ~3 min, long GNSS and
    // odometry ones (a safe stop) every ~20 min.
    if (gnss_outage == 0 && odo_outage == 0) {
      const double p = u(rng);
      if (p < kT_s / 180) gnss_outage = 5 + static_cast<int>(u(rng) * 20), ++outages_gnss;
      else if (p < kT_s / 180 + kT_s / 1200) gnss_outage = 40 + static_cast<int>(u(rng) * 20), ++outages_gnss_long;
      else if (p < kT_s / 180 + kT_s / 600) odo_outage = 4 + static_cast<int>(u(rng) * 6), ++outages_odo;
    }
    clock.set_us(static_cast<std::uint64_t>(k) * kT_us + 1);
    hal::CanFrame f[3];
    f[0] = protocol::encode(protocol::GnssPosition{m.gnss.x_m, m.gnss.y_m, protocol::FixQuality::RtkFixed}, ctr[0]).frame;
    f[1] = protocol::encode(protocol::GnssHeading{m.gnss.heading_rad, 0.001, protocol::HeadingQuality::DualAntennaFixed}, ctr[1]).frame;
    f[2] = protocol::encode(protocol::Odometry{m.odometry.wheel_speed_mps, m.odometry.yaw_rate_rps, m.odometry.steer_rad}, ctr[2]).frame;
    for (int i = 0; i < 3; ++i) {
      ctr[i] = protocol::nextCounter(ctr[i]);
      const bool out = i < 2 ? gnss_outage > 0 : odo_outage > 0;
      if (out) continue;
      const double p = u(rng);  // per-frame faults: lost, bit flip, duplicated
      if (p < 0.01) { ++bus_faults; continue; }
      if (p < 0.015) f[i].data[1 + rng() % 7] ^= static_cast<std::uint8_t>(1u << (rng() % 8)), ++bus_faults;
      sim_bus.send(f[i]);
      if (p > 0.995) sim_bus.send(f[i]), ++bus_faults;
    }
    gnss_outage = std::max(0, gnss_outage - 1);
    odo_outage = std::max(0, odo_outage - 1);

    clock.set_us(static_cast<std::uint64_t>(k + 1) * kT_us);
    const auto t0 = std::chrono::steady_clock::now();
    app::drainBus(ecu_bus, *loop);
    const app::StepOutput& out = loop->step(clock.now_us());
    app::sendOutputs(ecu_bus, out, *loop);
    const double step_us = std::chrono::duration<double, std::micro>(std::chrono::steady_clock::now() - t0).count();
    if (k < window_steps) first.us.push_back(step_us);
    if (k >= steps - window_steps) last.us.push_back(step_us);
    if (k == window_steps) rss_after_first_kb = rssKb("VmRSS:");

    // Vehicle side: the commands as the bus carried them.
    hal::CanFrame rx;
    bool got_steer = false, got_speed = false;
    double steer = plant->actuatorSetpoint().steer_rad, speed = plant->actuatorSetpoint().speed_mps;
    while (sim_bus.receive(rx) == hal::kOk) {
      if (rx.id == protocol::kSteeringCommand.id) {
        const auto d = protocol::decode<protocol::SteeringCommand>(rx);
        if (d.status == protocol::Status::Ok) steer = d.value.steer_rad, got_steer = true;
      } else if (rx.id == protocol::kSpeedCommand.id) {
        const auto d = protocol::decode<protocol::SpeedCommand>(rx);
        if (d.status == protocol::Status::Ok) speed = d.value.speed_mps, got_speed = true;
      }
    }
    if (out.send_commands) {
      ++commanded;
      const Input c = out.command;
      if (!got_steer || !got_speed) violation(k, "active step without both command frames", 0);
      if (!std::isfinite(c(kV)) || !std::isfinite(c(kDelta))) violation(k, "non-finite command", c(kV));
      if (c(kV) < l.speed_min_mps || c(kV) > l.speed_max_mps) violation(k, "speed outside the envelope", c(kV));
      if (std::abs(c(kDelta)) > l.steer_max_rad) violation(k, "steering outside the envelope", c(kDelta));
      if (std::abs(steer) > l.steer_max_rad + 0.5e-4 + 1e-9) violation(k, "bus steering outside the envelope", steer);
      if (speed < l.speed_min_mps - 0.5e-2 - 1e-9 || speed > l.speed_max_mps + 0.5e-2 + 1e-9)
        violation(k, "bus speed outside the envelope", speed);
      if (prev_sent) {
        const double dv = c(kV) - prev(kV), dd = c(kDelta) - prev(kDelta);
        const double tv = sim::limitTolerance(c(kV), prev(kV)), td = sim::limitTolerance(c(kDelta), prev(kDelta));
        if (dv > l.accel_max_mps2 * kT_s + tv || dv < -l.decel_max_mps2 * kT_s - tv) violation(k, "speed rate", dv);
        if (std::abs(dd) > l.steer_rate_max_rps * kT_s + td) violation(k, "steering rate", dd);
      }
      if (!loop->safeStopLatched()) {  // tracking error of the truth against the road while driving
        const double e = near.dist_m;
        max_lat_m = std::max(max_lat_m, e);
        sum_lat2 += e * e;
        lat_abs.push_back(e);
        ++lat_samples;
        const bool stuck = truth.speed_mps < 0.05 && out.command(kV) == 0 && e > 0.5 && !loop->routeComplete();
        stuck_steps += stuck;
        stuck_runs += stuck && !stuck_prev;
        stuck_prev = stuck;
        if (stuck) stuck_worst_m = std::max(stuck_worst_m, e);
      }
    } else if (got_steer || got_speed) {
      violation(k, "command frames while not active", 0);
    }
    if (loop->safeStopLatched() && !prev_latched) {
      causes.add(loop->safeStopCause());
      stops_in_drift += drift.active(t) || drift.active(t - 3);  // the budget is 3 s
      stops_in_outage += gnss_outage > 0 || odo_outage > 0;
      stops_after_restart += k - last_restart_k < 200;  // within 20 s of a restart
    }
    prev_latched = loop->safeStopLatched();
    prev_sent = out.send_commands;
    prev = out.command;
    // A latched safe stop that has brought the car to a standstill: after 2 s the driver restarts.
    standstill = loop->safeStopLatched() && out.command(kV) == 0 && truth.speed_mps < 0.05 ? standstill + 1 : 0;
    if (standstill >= 20) {
      loop->reset();
      prev_sent = prev_latched = false;
      standstill = 0;
      ++restarts;
      last_restart_k = k;
    }
    if (t >= opt.trace_from_s && t <= opt.trace_to_s) {
      const LmpcStepResult& lr = loop->lastResult();
      const State& e = lr.estimate;
      std::fprintf(stderr,
                   "t %.1f truth %.3f %.3f %.2fdeg v %.3f road %.3f | fix %.3f %.3f %.2fdeg | est %.3f %.3f %.2fdeg | "
                   "cmd v %.3f d %.4f sent %d latched %d | drifted %d reasons 0x%x state %d dr %.1f s reacq %d | "
                   "vref %.3f hdg_err %.2fdeg qp %d bound %.2f\n",
                   t, truth.x_m, truth.y_m, truth.yaw_rad * 57.29578, truth.speed_mps, near.dist_m, m.gnss.x_m,
                   m.gnss.y_m, m.gnss.heading_rad * 57.29578, e(kX), e(kY), e(kPhi) * 57.29578, out.command(kV),
                   out.command(kDelta), out.send_commands, loop->safeStopLatched(), lr.verdict.drifted,
                   lr.verdict.reasons, static_cast<int>(loop->lmpc().supervisor().robust().state()),
                   lr.verdict.dead_reckon_time_s, lr.verdict.reacquire_progress, lr.mpc.v_ref_mps,
                   lr.mpc.heading_err_rad * 57.29578, static_cast<int>(lr.mpc.status),
                   loop->lmpc().supervisor().robust().positionBound_m());
    }
    dist_m += truth.speed_mps * kT_s;
    plant->step(sim::Command{speed, steer}, kT_s);
  }
  const long rss_end_kb = rssKb("VmRSS:");
  const long hwm_kb = rssKb("VmHWM:");
  const app::FaultCounters& fc = loop->counters();
  std::sort(lat_abs.begin(), lat_abs.end());
  const double lat_p99 = lat_abs.empty() ? 0 : lat_abs[static_cast<std::size_t>(0.99 * (lat_abs.size() - 1))];

  std::printf("lmpc_longrun: simulated %.0f s (%d steps), seed %llu, path %d points (%.1f km), driven %.1f km\n",
              opt.duration_s, steps, static_cast<unsigned long long>(opt.seed), points, path->length_m() / 1000,
              dist_m / 1000);
  std::printf("faults: %d drift items, %d bus frame faults, GNSS outages %d short + %d long, odometry outages %d\n",
              drift_items, bus_faults, outages_gnss, outages_gnss_long, outages_odo);
  std::printf("loop: %d commanded steps, %u safe stops, %d restarts, %u gnss timeouts, %u odometry timeouts, "
              "%u bad crc, %u counter repeated, %u counter jumps, %u qp fallbacks, %u limit clamps, %u non-finite\n",
              commanded, fc.safe_stops, restarts, fc.gnss_timeouts, fc.odometry_timeouts, fc.bad_crc,
              fc.counter_repeated, fc.counter_jump, fc.qp_fallbacks, fc.limit_clamps, fc.non_finite_commands);
  std::printf("restarts from the pose carried through the stop %u, steps with the fix refused after them before the "
              "first accepted one %u\n", fc.restarts_carried, fc.restart_fixes_refused);
  char cause_line[512];
  causes.format(cause_line, sizeof cause_line);
  std::printf("safe stops by cause: %s\n", cause_line);
  const app::GateCounts& gate = loop->transmitGate().counts();
  std::printf("transmit gate: %u frames passed, refused: unknown id %u, length %u, crc %u, counter %u, envelope %u, "
              "rate %u\n", gate.by_verdict[0], gate.by_verdict[1], gate.by_verdict[2], gate.by_verdict[3],
              gate.by_verdict[4], gate.by_verdict[5], gate.by_verdict[6]);
  static_assert(app::kGateVerdicts == 7, "one count per verdict above");
  std::printf("route: %s, %.1f m, progress %.1f m (%d laps)\n",
              opt.route.empty() ? "random open path" : opt.route.c_str(), road.length_m(), progress.progress_m(),
              progress.laps());
  std::printf("safe stops with a drift item active (now or 3 s before) %d, during an outage %d, within 20 s of a "
              "restart %d\n", stops_in_drift, stops_in_outage, stops_after_restart);
  std::printf("tracking (truth against the road, driving): lateral max %.3f m, rms %.3f m, p99 %.3f m\n", max_lat_m,
              lat_samples > 0 ? std::sqrt(sum_lat2 / lat_samples) : 0.0, lat_p99);
  std::printf("standing still off the road (> 0.5 m, not latched, speed command 0): %d times, %.1f s, "
              "up to %.3f m\n", stuck_runs, stuck_steps * kT_s, stuck_worst_m);
  std::printf("memory: VmRSS after setup %ld kB, after first window %ld kB, end %ld kB, VmHWM %ld kB\n", rss_start_kb,
              rss_after_first_kb, rss_end_kb, hwm_kb);
  std::printf("step time, first %.0f s: median %.1f us, mean %.1f us, p99 %.1f us, max %.1f us\n", opt.window_s,
              first.quantile(0.5), first.mean(), first.quantile(0.99), first.max());
  std::printf("step time, last %.0f s: median %.1f us, mean %.1f us, p99 %.1f us, max %.1f us\n", opt.window_s,
              last.quantile(0.5), last.mean(), last.quantile(0.99), last.max());
  std::printf("step time growth (last / first): median %.3f, p99 %.3f\n",
              first.quantile(0.5) > 0 ? last.quantile(0.5) / first.quantile(0.5) : 0.0,
              first.quantile(0.99) > 0 ? last.quantile(0.99) / first.quantile(0.99) : 0.0);
  std::printf("limit violations: %d\n", violations);
  bool ok = violations == 0;
  if (!(max_lat_m <= opt.max_lateral_m)) {
    std::printf("FAIL: the car left its path by %.3f m (limit %.3f m, --max-lateral-m)\n", max_lat_m, opt.max_lateral_m);
    ok = false;
  }
  if (rss_after_first_kb >= 0 && rss_end_kb - rss_after_first_kb > opt.max_rss_growth_kb) {
    std::printf("FAIL: RSS grew by %ld kB after the first window (limit %ld kB)\n", rss_end_kb - rss_after_first_kb,
                opt.max_rss_growth_kb);
    ok = false;
  }
  std::printf("%s\n", ok ? "PASS" : "FAIL");
  return ok ? 0 : 1;
}
