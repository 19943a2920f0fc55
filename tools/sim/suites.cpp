#include "sim/suites.hpp"

#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>

#include "sim/faults.hpp"
#include "sim/routes_gen.hpp"

namespace lmpc::sim {

namespace {
const char* kPaths[] = {"dlc", "sine"};
const double kSpeeds_kmh[] = {30, 40, 50};
constexpr int kNoiseSeeds = 20;

// Drift shapes beyond the paper; the step is the paper's own.
const char* kDriftShapes[] = {
    "step:5:6:10:10",
    "ramp:4:7:0.5:0.5",
    "walk:4:7:0.05",
    "outlier:4:7:0.2:5",
    "heading:5:6:20",
};
constexpr int kRouteSeeds = 20;

// Odometry lies of issue 14 (item 3), from T0 = 3 s with valid frames: wheel speed 2x and 0,
// yaw rate stuck at 0 and at 0.3 rad/s, road-wheel angle sensor stuck at 0.2 rad.
const char* kOdometryLies[] = {
    "speed-scale:3:2", "speed-scale:3:0", "yaw:3:0", "yaw:3:0.3", "steer:3:0.2",
};

// A generated route as a map tool would export it, into dir; "" on failure (reported).
std::string exportRoute(const std::string& dir, const std::string& name, const std::string& variant,
                        const RouteExport& e) {
  RouteGeometry g;
  std::string error;
  const std::string file = dir + "/" + name + "-" + variant + ".csv";
  if (!makeGeneratedRoute(name, g, error) || !writeRouteCsv(g, e, file, error)) {
    std::fprintf(stderr, "tools/sil: --suite routes: %s\n", error.c_str());
    return "";
  }
  return file;
}

std::string routeDir(const RunSpec& base) {
  if (!base.route_dir.empty()) {
    const std::string cmd = "mkdir -p '" + base.route_dir + "'";
    return std::system(cmd.c_str()) == 0 ? base.route_dir : "";
  }
  const char* tmp = std::getenv("TMPDIR");
  std::string t = std::string(tmp != nullptr && *tmp != '\0' ? tmp : "/tmp") + "/lmpc-routes-XXXXXX";
  return mkdtemp(t.data()) != nullptr ? t : "";
}

// docs/routes.md: closed circuits for two laps, an open section that must end at a standstill,
// and one road at every spacing and file shape map tools produce.
std::vector<RunSpec> routeSuite(const RunSpec& base) {
  std::vector<RunSpec> out;
  const std::string dir = routeDir(base);
  if (dir.empty()) return out;
  if (base.route_dir.empty()) std::fprintf(stderr, "tools/sil: --suite routes: route files in %s\n", dir.c_str());
  RunSpec s = base;
  s.controller = ControllerKind::Lmpc;
  s.plant = PlantKind::Dynamic;
  s.drift = "none";
  s.noise = true;
  s.speed_kmh = 60;
  s.speed_profile = SpeedProfile::Curvature;
  s.lat_accel_max_mps2 = 4;
  const int seeds = base.seeds > 0 ? base.seeds : kRouteSeeds;
  RouteExport e;
  e.spacing_m = 5;
  // The ground truth of each road: the generated geometry, unrounded, every 0.1 m (a lap: 0.5 m
  // to stay inside the loader's capacity; its chords lie 2.6 mm inside a 12 m hairpin).
  RouteExport truth;
  truth.spacing_m = 0.5;
  truth.decimals = 6;
  for (const char* lap : {"circuit-a", "circuit-b", "circuit-c"}) {
    const std::string f = exportRoute(dir, lap, "5m", e), road = exportRoute(dir, lap, "truth", truth);
    if (f.empty() || road.empty()) return {};
    for (int seed = 1; seed <= seeds; ++seed) {
      s.group = std::string("lap ") + lap;
      s.path = f;
      s.road_path = road;
      s.laps = 2;
      s.duration_s = 3000;
      s.seed = static_cast<std::uint64_t>(seed);
      out.push_back(s);
    }
  }
  s.laps = 0;
  s.duration_s = 400;
  truth.spacing_m = 0.1;
  for (const char* section : {"section-a", "section-b"}) {
    const std::string f = exportRoute(dir, section, "5m", e), road = exportRoute(dir, section, "truth", truth);
    if (f.empty() || road.empty()) return {};
    for (int seed = 1; seed <= std::min(seeds, 5); ++seed) {
      s.group = std::string("end ") + section;
      s.path = f;
      s.road_path = road;
      s.seed = static_cast<std::uint64_t>(seed);
      out.push_back(s);
    }
  }
  // One road, many files: dense and rounded to cm, 1 m, 5 m, 10 m, BOM + CRLF, 4 columns.
  struct Variant { const char* name; RouteExport e; };
  std::vector<Variant> variants;
  RouteExport v;
  v.spacing_m = 0.1, v.decimals = 2;
  variants.push_back({"0.1m-cm", v});
  v = RouteExport{}, v.spacing_m = 1;
  variants.push_back({"1m", v});
  v = RouteExport{}, v.spacing_m = 5;
  variants.push_back({"5m", v});
  v = RouteExport{}, v.spacing_m = 10;
  variants.push_back({"10m", v});
  v = RouteExport{}, v.spacing_m = 5, v.bom = true, v.crlf = true;
  variants.push_back({"5m-bom-crlf", v});
  v = RouteExport{}, v.spacing_m = 5, v.header = "# x_m,y_m,v_mps,z_m", v.speed_column = true, v.speed_mps = 15,
  v.extra_column = true;
  variants.push_back({"5m-4col", v});
  s.seed = 1;
  s.road_path = exportRoute(dir, "section-a", "truth", truth);
  for (const Variant& var : variants) {
    const std::string f = exportRoute(dir, "section-a", var.name, var.e);
    if (f.empty() || s.road_path.empty()) return {};
    s.group = "spacing section-a";
    s.path = f;
    out.push_back(s);
  }
  return out;
}

// docs/results.md "Envelope": the tightest corner of each generated road at 3, 5 and 7 m/s^2
// (constant speed sqrt(a R_min)), clean and under every drift shape pointed inward, outward and
// along the track at that corner, starting 0.5 s before the car reaches it.
struct EnvelopeRoute {
  const char* name;
  double laps;  // 0: open, ends at a standstill; 1: one lap of a closed circuit
};
constexpr EnvelopeRoute kEnvelopeRoutes[] = {
    {"envelope-hairpin", 0}, {"envelope-chicane", 0}, {"envelope-sweeper", 0}, {"circuit-b", 1}};
constexpr double kEnvelopeAccels_mps2[] = {3, 5, 7};
constexpr int kEnvelopeSeeds = 10;

struct EnvelopeCase {
  std::string name;   // e.g. "ramp0.1-outward"
  std::string drift;  // drift SPEC in the world frame
};

std::string fmt(double v) {
  char b[32];
  std::snprintf(b, sizeof b, "%.4g", v);
  return b;
}

// Every drift shape at the corner: t0_s when it starts, (dx, dy) unit vectors of the
// directions inward, outward and along the track there.
std::vector<EnvelopeCase> envelopeCases(double t0_s, const double dir[3][2]) {
  static const char* const kDirs[3] = {"inward", "outward", "along"};
  std::vector<EnvelopeCase> c;
  c.push_back({"clean", "none"});
  const std::string t0 = fmt(t0_s);
  for (int d = 0; d < 3; ++d) {
    const double ux = dir[d][0], uy = dir[d][1];
    c.push_back({std::string("step3m-") + kDirs[d],
                 "step:" + t0 + ":" + fmt(t0_s + 1) + ":" + fmt(3 * ux) + ":" + fmt(3 * uy)});
    for (double rate : {0.1, 0.3, 1.0}) {  // until 1.5 m off: past the 1.0 m a miss is counted at
      c.push_back({"ramp" + fmt(rate) + "-" + kDirs[d], "ramp:" + t0 + ":" + fmt(t0_s + 1.5 / rate) + ":" +
                                                            fmt(rate * ux) + ":" + fmt(rate * uy)});
    }
  }
  c.push_back({"walk0.05", "walk:" + t0 + ":" + fmt(t0_s + 3) + ":0.05"});
  c.push_back({"outlier", "outlier:" + t0 + ":" + fmt(t0_s + 3) + ":0.2:5"});
  c.push_back({"heading15", "heading:" + t0 + ":" + fmt(t0_s + 3) + ":15"});
  c.push_back({"heading-15", "heading:" + t0 + ":" + fmt(t0_s + 3) + ":-15"});
  return c;
}

std::vector<RunSpec> envelopeSuite(const RunSpec& base) {
  std::vector<RunSpec> out;
  const std::string dir = routeDir(base);
  if (dir.empty()) return out;
  if (base.route_dir.empty()) std::fprintf(stderr, "tools/sil: --suite envelope: route files in %s\n", dir.c_str());
  RunSpec s = base;
  s.controller = ControllerKind::Lmpc;
  s.plant = PlantKind::Dynamic;
  s.noise = true;
  s.speed_profile = SpeedProfile::Constant;
  const int seeds = base.seeds > 0 ? base.seeds : kEnvelopeSeeds;
  RouteExport e;
  e.spacing_m = 5;
  RouteExport truth;
  truth.decimals = 6;
  for (const EnvelopeRoute& r : kEnvelopeRoutes) {
    RouteGeometry g;
    std::string error;
    if (!makeGeneratedRoute(r.name, g, error)) {
      std::fprintf(stderr, "tools/sil: --suite envelope: %s\n", error.c_str());
      return {};
    }
    truth.spacing_m = g.closed ? 0.5 : 0.1;  // a lap: inside the loader's capacity
    const std::string f = exportRoute(dir, r.name, "5m", e), road = exportRoute(dir, r.name, "truth", truth);
    if (f.empty() || road.empty()) return {};
    const RoutePoint p = sampleRoute(g, g.s_tightest_m);
    const double side = p.kappa_1pm >= 0 ? 1.0 : -1.0;  // inward normal: to the left in a left turn
    const double nx = -std::sin(p.heading_rad) * side, ny = std::cos(p.heading_rad) * side;
    const double dirs[3][2] = {{nx, ny}, {-nx, -ny}, {std::cos(p.heading_rad), std::sin(p.heading_rad)}};
    for (double a : kEnvelopeAccels_mps2) {
      const double v_mps = std::sqrt(a * g.min_radius_m);
      const double t_corner_s = g.s_tightest_m / v_mps;
      for (const EnvelopeCase& c : envelopeCases(t_corner_s - 0.5, dirs)) {
        for (int seed = 1; seed <= seeds; ++seed) {
          s.group = std::string(r.name) + " a=" + fmt(a) + " " + c.name;
          s.path = f;
          s.road_path = road;
          s.speed_kmh = v_mps * 3.6;
          s.laps = r.laps;
          s.duration_s = r.laps > 0 ? 1.05 * g.length_m / v_mps : g.length_m / v_mps + 30;
          s.drift = c.drift;
          s.seed = static_cast<std::uint64_t>(seed);
          out.push_back(s);
        }
      }
    }
  }
  return out;
}

// docs/results.md "Speed changes": an arc and a lane change with the curve 40 m ahead, driven
// from rest and through speed changes that fall on the curve, by cars whose speed loops lag by
// 0.4 and 0.8 s, with sensor noise. The route files carry the speed (x, y, v) as a planner's do.
struct SpeedCase {
  const char* name;
  double start_kmh, v0_kmh, v1_kmh;  // start speed, the profile's speed before and after the change
};
constexpr SpeedCase kSpeedCases[] = {
    {"standstill", 0, 30, 30}, {"30-50", 30, 30, 50}, {"30-60", 30, 30, 60}, {"50-30", 50, 50, 30}};
constexpr double kSpeedPlantLags_s[] = {0.4, 0.8};
constexpr int kSpeedSeeds = 3;
constexpr double kCurveStart_m = 40;
constexpr double kPiD = 3.14159265358979323846;

// Straight to x = 0, then the shape; points every 0.5 m; the speed steps from v0 to v1 at the curve.
bool writeSpeedRoute(const std::string& file, bool arc, double v0_mps, double v1_mps, double spacing_m, int decimals) {
  std::FILE* f = std::fopen(file.c_str(), "w");
  if (f == nullptr) return false;
  std::fprintf(f, "x_m,y_m,v_mps\n");
  const double radius = 60, sweep = 120 * kPiD / 180, lane = 3.5, change = 50;
  const double end_m = arc ? kCurveStart_m + radius * sweep + 120 : kCurveStart_m + change + 200;
  for (double s = 0; s <= end_m + 1e-9; s += spacing_m) {
    const double d = s - kCurveStart_m;
    double x = d, y = 0;
    if (arc && d > 0) {
      const double th = std::min(d / radius, sweep);
      x = radius * std::sin(th), y = radius * (1 - std::cos(th));
      if (d > radius * sweep) {
        x += (d - radius * sweep) * std::cos(sweep);
        y += (d - radius * sweep) * std::sin(sweep);
      }
    } else if (!arc && d > 0) {
      y = d < change ? lane * (1 - std::cos(kPiD * d / change)) / 2 : lane;  // x is arc length enough
    }
    std::fprintf(f, "%.*f,%.*f,%.3f\n", decimals, x, decimals, y, d < 0 ? v0_mps : v1_mps);
  }
  return std::fclose(f) == 0;
}

std::vector<RunSpec> speedSuite(const RunSpec& base) {
  std::vector<RunSpec> out;
  const std::string dir = routeDir(base);
  if (dir.empty()) return out;
  if (base.route_dir.empty()) std::fprintf(stderr, "tools/sil: --suite speed: route files in %s\n", dir.c_str());
  RunSpec s = base;
  s.controller = ControllerKind::Lmpc;
  s.plant = PlantKind::Dynamic;
  s.ref_point = RefPoint::Cg;
  s.drift = "none";
  s.noise = true;
  s.speed_profile = SpeedProfile::File;
  s.speed_kmh = 108;  // the cruise cap: the file's speeds rule
  s.decel_max_mps2 = 2;
  const int seeds = base.seeds > 0 ? base.seeds : kSpeedSeeds;
  for (bool arc : {true, false}) {
    for (const SpeedCase& c : kSpeedCases) {
      const std::string stem = dir + "/speed-" + (arc ? "arc-" : "lane-") + c.name;
      const std::string f = stem + ".csv", road = stem + "-truth.csv";
      if (!writeSpeedRoute(f, arc, c.v0_kmh / 3.6, c.v1_kmh / 3.6, 0.5, 3) ||
          !writeSpeedRoute(road, arc, c.v0_kmh / 3.6, c.v1_kmh / 3.6, 0.1, 6)) {
        std::fprintf(stderr, "tools/sil: --suite speed: cannot write %s\n", f.c_str());
        return {};
      }
      for (double lag : kSpeedPlantLags_s) {
        for (int seed = 1; seed <= seeds; ++seed) {
          s.group = std::string(arc ? "arc " : "lane ") + c.name + " lag " + fmt(lag);
          s.path = f;
          s.road_path = road;
          s.start_speed_kmh = c.start_kmh;
          s.plant_speed_lag_s = lag;
          s.duration_s = 60;
          s.seed = static_cast<std::uint64_t>(seed);
          out.push_back(s);
        }
      }
    }
  }
  return out;
}

}  // namespace

bool isSuite(const std::string& name) {
  return name == "paper" || name == "noise" || name == "drifts" || name == "odolies" || name == "core" ||
         name == "qp" || name == "faults" || name == "routes" || name == "envelope" || name == "speed";
}

std::vector<RunSpec> suiteSpecs(const std::string& name, const RunSpec& base) {
  std::vector<RunSpec> out;
  RunSpec s = base;
  s.noise = false;
  if (name == "paper") {  // Tables 3 and 4: every controller under the paper's drift
    s.drift = "step:5:6:10:10";
    s.plant = PlantKind::Dynamic;
    for (const char* p : kPaths)
      for (ControllerKind c : {ControllerKind::Mpc, ControllerKind::Lmpc, ControllerKind::LmpcPaper})
        for (double v : kSpeeds_kmh) {
          s.path = p;
          s.controller = c;
          s.speed_kmh = v;
          out.push_back(s);
        }
  } else if (name == "noise") {  // false alarms: GNSS and odometry noise, no drift
    s.drift = "none";
    s.noise = true;
    s.plant = PlantKind::Dynamic;
    for (const char* p : kPaths)
      for (ControllerKind c : {ControllerKind::Lmpc, ControllerKind::LmpcPaper})
        for (double v : kSpeeds_kmh)
          for (int seed = 1; seed <= kNoiseSeeds; ++seed) {
            s.path = p;
            s.controller = c;
            s.speed_kmh = v;
            s.seed = static_cast<std::uint64_t>(seed);
            out.push_back(s);
          }
  } else if (name == "drifts") {  // every drift shape, both LMPC modes and the plain MPC
    s.plant = PlantKind::Dynamic;
    for (const char* d : kDriftShapes)
      for (const char* p : kPaths)
        for (ControllerKind c : {ControllerKind::Mpc, ControllerKind::Lmpc, ControllerKind::LmpcPaper})
          for (double v : kSpeeds_kmh) {
            s.drift = d;
            s.path = p;
            s.controller = c;
            s.speed_kmh = v;
            out.push_back(s);
          }
  } else if (name == "odolies") {  // odometry lying in range from T0 with good GNSS (issue 14, item 3)
    s.plant = PlantKind::Dynamic;
    s.noise = true;
    s.drift = "none";
    s.controller = ControllerKind::Lmpc;
    for (const char* lie : kOdometryLies)
      for (const char* p : kPaths)
        for (double v : {30.0, 50.0}) {
          s.odo_lie = lie;
          s.path = p;
          s.speed_kmh = v;
          out.push_back(s);
        }
  } else if (name == "qp") {  // QPs for the solver certificate: every scenario, both plants
    for (const char* d : {"none", "step:5:6:10:10"})
      for (PlantKind pk : {PlantKind::Kinematic, PlantKind::Dynamic})
        for (ControllerKind c : {ControllerKind::Mpc, ControllerKind::Lmpc})
          for (const char* p : kPaths)
            for (double v : kSpeeds_kmh) {
              s.drift = d;
              s.plant = pk;
              s.controller = c;
              s.path = p;
              s.speed_kmh = v;
              out.push_back(s);
            }
  } else if (name == "routes") {
    out = routeSuite(base);
  } else if (name == "envelope") {
    out = envelopeSuite(base);
  } else if (name == "speed") {
    out = speedSuite(base);
  } else if (name == "faults") {  // sim/faults.hpp: every injected fault over the loopback bus
    out = faultSuiteSpecs(base);
  } else if (name == "core") {  // the MPC alone on its own model, with and without drift
    s.plant = PlantKind::Kinematic;
    s.ref_point = RefPoint::RearAxle;  // the model's own point
    s.controller = ControllerKind::Mpc;
    for (const char* d : {"none", "step:5:6:10:10"})
      for (const char* p : kPaths)
        for (double v : kSpeeds_kmh) {
          s.drift = d;
          s.path = p;
          s.speed_kmh = v;
          out.push_back(s);
        }
  }
  return out;
}

}  // namespace lmpc::sim
