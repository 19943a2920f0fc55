// QpSolver on receding-horizon sequences of MPC-shaped problems (tools/qpgen/random_qp.hpp):
// warm-started (shifted active set) and cold. Per-call wall time is collected and reported as
// median / p99 / max counters, with the iteration counts.
//   lmpc_bench --benchmark_filter=Qp
#include <benchmark/benchmark.h>

#include <algorithm>
#include <chrono>
#include <memory>
#include <vector>

#include "control/qp_solver.hpp"
#include "tools/qpgen/random_qp.hpp"

namespace {

using lmpc::qpgen::MpcQp;
using Solver = lmpc::QpSolver<lmpc::qpgen::kVars, lmpc::qpgen::kRows, 200>;

constexpr int kSequences = 20;
constexpr int kSteps = 50;

// Closed-loop sequences: each problem follows from applying the previous solution.
std::vector<MpcQp> makeSequences() {
  std::vector<MpcQp> problems;
  Solver solver;
  for (int s = 0; s < kSequences; ++s) {
    lmpc::qpgen::MpcSequence seq(1000u + static_cast<unsigned>(s));
    solver.resetWarmStart();
    for (int k = 0; k < kSteps; ++k) {
      problems.push_back(seq.problem());
      const bool ok = solver.solve(problems.back()) == lmpc::QpStatus::Solved;
      seq.advance(ok ? lmpc::Input(solver.x().head<lmpc::kNu>()) : lmpc::Input::Zero());
      solver.shiftWarmStart(lmpc::kNu);
    }
  }
  return problems;
}

double quantile(std::vector<double> v, double q) {
  std::sort(v.begin(), v.end());
  return v[static_cast<size_t>(q * static_cast<double>(v.size() - 1))];
}

void solveSequences(benchmark::State& state, bool warm) {
  const std::vector<MpcQp> problems = makeSequences();
  auto solver = std::make_unique<Solver>();
  std::vector<double> time_us, iters;
  size_t i = 0;
  int failures = 0;
  for (auto _ : state) {
    const MpcQp& p = problems[i];
    if (!warm || i % kSteps == 0) solver->resetWarmStart();
    const auto t0 = std::chrono::steady_clock::now();
    const lmpc::QpStatus st = solver->solve(p);
    const auto t1 = std::chrono::steady_clock::now();
    benchmark::DoNotOptimize(solver->x().data());
    solver->shiftWarmStart(lmpc::kNu);
    failures += st != lmpc::QpStatus::Solved;
    time_us.push_back(std::chrono::duration<double, std::micro>(t1 - t0).count());
    iters.push_back(solver->iterations());
    i = (i + 1) % problems.size();
  }
  state.counters["median_us"] = quantile(time_us, 0.5);
  state.counters["p99_us"] = quantile(time_us, 0.99);
  state.counters["max_us"] = quantile(time_us, 1.0);
  state.counters["iter_median"] = quantile(iters, 0.5);
  state.counters["iter_p99"] = quantile(iters, 0.99);
  state.counters["iter_max"] = quantile(iters, 1.0);
  state.counters["failures"] = failures;
  state.counters["bytes"] = sizeof(Solver);
}

void BM_QpWarm(benchmark::State& state) { solveSequences(state, true); }
void BM_QpCold(benchmark::State& state) { solveSequences(state, false); }
// A multiple of the problem count so every problem is timed equally often.
BENCHMARK(BM_QpWarm)->Iterations(kSequences * kSteps * 10)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_QpCold)->Iterations(kSequences * kSteps * 10)->Unit(benchmark::kMicrosecond);

}  // namespace
