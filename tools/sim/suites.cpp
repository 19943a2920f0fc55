#include "sim/suites.hpp"

#include "sim/faults.hpp"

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
}  // namespace

bool isSuite(const std::string& name) {
  return name == "paper" || name == "noise" || name == "drifts" || name == "core" || name == "qp" ||
         name == "faults";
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
