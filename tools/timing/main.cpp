// lmpc_timing: runs the SIL scenario sets (tools/sim suites) through the phased controller of
// phase_loop.hpp and prints one JSON document: per-phase and per-step wall-time quantiles and
// the worst QP iterations against the cap. Used by tools/timing-budget (docs/timing.md).
//   lmpc_timing [--set all|check|paper|noise|drifts] [--controller-period-ms 100|20]
//               [--callgrind-dumps] [--verify]
#include <cstdio>
#include <cstdlib>
#include <iostream>
#include <string>
#include <vector>

#include "sim/suites.hpp"
#include "timing/phase_loop.hpp"
#include "timing/stats.hpp"

using namespace lmpc;

namespace {

[[noreturn]] void fail(const std::string& msg) {
  std::cerr << "lmpc_timing: " << msg << "\n";
  std::exit(2);
}

struct Options {
  std::string set = "all";
  int period_ms = 100;
  bool dumps = false;   // one callgrind dump per step (run under valgrind --tool=callgrind)
  bool verify = false;  // commands must equal tools/sim's in-process runScenario bit for bit
};

Options parse(int argc, char** argv) {
  Options o;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    auto value = [&]() -> std::string {
      if (i + 1 >= argc) fail(a + ": missing value");
      return argv[++i];
    };
    if (a == "--set") o.set = value();
    else if (a == "--controller-period-ms") o.period_ms = std::atoi(value().c_str());
    else if (a == "--callgrind-dumps") o.dumps = true;
    else if (a == "--verify") o.verify = true;
    else fail("unknown argument '" + a + "'");
  }
  if (o.set != "all" && o.set != "check" && o.set != "paper" && o.set != "noise" && o.set != "drifts")
    fail("--set: all, check, paper, noise or drifts");
  if (o.period_ms != 100 && o.period_ms != 20) fail("--controller-period-ms: 100 or 20");
  return o;
}

// "all": the paper suite, the noise suite and every drift shape (tools/sim/suites.cpp).
// "check": a short subset for CI: the paper suite, each drift shape with the product LMPC at
// 50 km/h on both paths, and two noise seeds of both LMPC modes on the dlc at 50 km/h.
std::vector<sim::RunSpec> scenarioSet(const std::string& set, const sim::RunSpec& base) {
  if (set != "all" && set != "check") return sim::suiteSpecs(set, base);
  std::vector<sim::RunSpec> out = sim::suiteSpecs("paper", base);
  auto add = [&](const std::vector<sim::RunSpec>& v, bool subset) {
    for (const sim::RunSpec& s : v) {
      if (subset) {
        if (s.speed_kmh != 50) continue;
        if (s.noise && (s.path != "dlc" || s.seed > 2)) continue;
        if (!s.noise && s.controller != sim::ControllerKind::Lmpc) continue;
      }
      out.push_back(s);
    }
  };
  add(sim::suiteSpecs("noise", base), set == "check");
  add(sim::suiteSpecs("drifts", base), set == "check");
  return out;
}

std::string label(const sim::RunSpec& s) {
  char buf[160];
  std::snprintf(buf, sizeof buf, "%s %s %.0f km/h drift %s%s seed %llu", sim::toString(s.controller), s.path.c_str(),
                s.speed_kmh, s.drift.c_str(), s.noise ? " noise" : "", static_cast<unsigned long long>(s.seed));
  return buf;
}

void printQuantiles(const char* name, const timing::Quantiles& q, bool comma) {
  std::printf("    \"%s\": {\"p50\": %.3f, \"p99\": %.3f, \"p999\": %.3f, \"max\": %.3f}%s\n", name, q.p50, q.p99,
              q.p999, q.max, comma ? "," : "");
}

}  // namespace

int main(int argc, char** argv) {
  const Options o = parse(argc, argv);
  sim::RunSpec base;
  base.period_ms = o.period_ms;
  // The harness times the controller's step (Lmpc, LtvMpc for mpc) phase by phase, so its
  // reference run (--verify) is tools/sim's controller alone (--direct), not the firmware loop,
  // whose codec rounds the commands. The whole loop is timed on the Cortex-M7 (loop replay).
  base.direct = true;
  const std::vector<sim::RunSpec> specs = scenarioSet(o.set, base);

  std::vector<double> step_us, phase_us[timing::kPhaseCount];
  int qp_max = 0, qp_cap = 0, verify_failures = 0;
  std::string qp_max_run, step_max_run;
  double step_max = -1;
  int step_max_k = 0;
  for (const sim::RunSpec& spec : specs) {
    timing::TimedRun run;
    std::string error;
    if (!timing::runTimed(spec, o.dumps, run, error)) fail(label(spec) + ": " + error);
    qp_cap = run.qp_cap;
    for (size_t k = 0; k < run.steps.size(); ++k) {
      const timing::StepTiming& t = run.steps[k];
      step_us.push_back(t.step_us);
      for (int p = 0; p < timing::kPhaseCount; ++p) phase_us[p].push_back(t.phase_us[p]);
      if (t.qp_iterations > qp_max) {
        qp_max = t.qp_iterations;
        qp_max_run = label(spec) + " step " + std::to_string(k);
      }
      if (t.step_us > step_max) {
        step_max = t.step_us;
        step_max_run = label(spec);
        step_max_k = static_cast<int>(k);
      }
    }
    if (o.verify) {
      sim::RunResult ref;
      if (!sim::runScenario(spec, ref, error)) fail(label(spec) + ": " + error);
      bool same = ref.log.size() == run.steps.size();
      for (size_t k = 0; same && k < run.steps.size(); ++k)
        same = ref.log[k].cmd_speed_mps == run.steps[k].cmd_speed_mps &&
               ref.log[k].cmd_steer_rad == run.steps[k].cmd_steer_rad &&
               ref.log[k].qp_iterations == run.steps[k].qp_iterations;
      if (!same) {
        ++verify_failures;
        std::cerr << "lmpc_timing: " << label(spec) << ": commands differ from tools/sim\n";
      }
    }
  }

  std::printf("{\n  \"set\": \"%s\",\n  \"controller_period_ms\": %d,\n  \"runs\": %zu,\n  \"steps\": %zu,\n",
              o.set.c_str(), o.period_ms, specs.size(), step_us.size());
  std::printf("  \"step_us\": {\"p50\": %.3f, \"p99\": %.3f, \"p999\": %.3f, \"max\": %.3f},\n",
              timing::quantiles(step_us).p50, timing::quantiles(step_us).p99, timing::quantiles(step_us).p999,
              timing::quantiles(step_us).max);
  std::printf("  \"step_max_at\": \"%s step %d\",\n", step_max_run.c_str(), step_max_k);
  std::printf("  \"phases_us\": {\n");
  for (int p = 0; p < timing::kPhaseCount; ++p)
    printQuantiles(timing::phaseName(p), timing::quantiles(phase_us[p]), p + 1 < timing::kPhaseCount);
  std::printf("  },\n  \"qp_iterations\": {\"max\": %d, \"cap\": %d},\n  \"qp_max_at\": \"%s\"", qp_max, qp_cap,
              qp_max_run.c_str());
  if (o.verify) std::printf(",\n  \"verify_failures\": %d", verify_failures);
  std::printf("\n}\n");
  return verify_failures == 0 ? 0 : 1;
}
