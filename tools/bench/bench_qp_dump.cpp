// QpSolver on closed-loop QP dumps (`lmpc_sim --suite qp --dump-qp FILE`, docs/qp.md): every
// record of the file is re-solved warm (the solver's own shifted active set, as LtvMpc::step
// does: reset at a run's step 0, shift by kNu before every other step) and cold, each timed on
// a copy of the solver state it starts from (minimum of kRepeats solves), and the factorization
// of its H alone. A run is a sequence of records starting at step 0 (run i of the suite's
// --json output). Registered only when LMPC_QP_DUMP names a dump:
//   LMPC_QP_DUMP=FILE lmpc_bench --benchmark_filter=QpDump
// Per run: median warm and cold time and iterations on stderr; counters: medians over all QPs,
// the fixed cost (cold QPs that end with no active constraint and no iteration), the factorization
// and the worst per-run warm/cold ratio of the medians.
#include <benchmark/benchmark.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <memory>
#include <string>
#include <vector>

#include "control/qp_solver.hpp"

namespace {

constexpr int kN = 30, kM = 30;
using Problem = lmpc::QpProblem<kN, kM>;
using Solver = lmpc::QpSolver<kN, kM, 100>;  // LtvMpc's cap
constexpr int kRepeats = 5;
constexpr int kShift = 2;  // kNu: one horizon step of [speed, steering] increments

struct Record {
  int step = 0;
  Problem p;
};

// Numbers of the array after "key": in the dump's order (matrices row by row).
bool readArray(const std::string& line, const char* key, lmpc::Scalar* out, int count) {
  const std::string k = std::string("\"") + key + "\":";
  size_t pos = line.find(k);
  if (pos == std::string::npos) return false;
  pos += k.size();
  const char* s = line.c_str() + pos;
  int depth = 0, n = 0;
  while (*s) {
    if (*s == '[') {
      ++depth, ++s;
    } else if (*s == ']') {
      ++s;
      if (--depth == 0) break;
    } else if (*s == ',' || *s == ' ') {
      ++s;
    } else {
      char* end = nullptr;
      const double v = std::strtod(s, &end);
      if (end == s || n >= count) return false;
      out[n++] = static_cast<lmpc::Scalar>(v);
      s = end;
    }
  }
  return n == count;
}

bool parse(const std::string& line, Record& r) {
  const size_t at = line.find("\"step\":");
  if (at == std::string::npos) return false;
  r.step = std::atoi(line.c_str() + at + 7);
  Eigen::Matrix<lmpc::Scalar, kN, kN, Eigen::RowMajor> h;
  Eigen::Matrix<lmpc::Scalar, kM, kN, Eigen::RowMajor> a;
  if (!readArray(line, "H", h.data(), kN * kN) || !readArray(line, "A", a.data(), kM * kN)) return false;
  r.p.H = h;
  r.p.A = a;
  return readArray(line, "f", r.p.f.data(), kN) && readArray(line, "lbA", r.p.lbA.data(), kM) &&
         readArray(line, "ubA", r.p.ubA.data(), kM) && readArray(line, "lb", r.p.lb.data(), kN) &&
         readArray(line, "ub", r.p.ub.data(), kN);
}

std::vector<std::vector<Record>> load(const char* file) {
  std::vector<std::vector<Record>> runs;
  std::ifstream in(file);
  std::string line;
  while (std::getline(in, line)) {
    Record r;
    if (line.empty() || !parse(line, r)) continue;
    if (r.step == 0 || runs.empty()) runs.emplace_back();
    runs.back().push_back(r);
  }
  return runs;
}

double median(std::vector<double> v) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  return v[(v.size() - 1) / 2];
}

using Clock = std::chrono::steady_clock;

// Minimum over kRepeats solves of p from the state `from`; `out` is left as after one solve.
double timeSolve(const Solver& from, const Problem& p, Solver& out) {
  double best = 1e300;
  for (int r = 0; r < kRepeats; ++r) {
    out = from;
    const auto t0 = Clock::now();
    out.solve(p);
    const auto t1 = Clock::now();
    benchmark::DoNotOptimize(out.x().data());
    best = std::min(best, std::chrono::duration<double, std::micro>(t1 - t0).count());
  }
  return best;
}

double timeFactorize(const Problem& p) {
  static lmpc::ActiveSetFactor<kN> f;
  double best = 1e300;
  for (int r = 0; r < kRepeats; ++r) {
    const auto t0 = Clock::now();
    const bool ok = f.factorize(p.H);
    const auto t1 = Clock::now();
    benchmark::DoNotOptimize(ok);
    benchmark::DoNotOptimize(f.j().data());
    best = std::min(best, std::chrono::duration<double, std::micro>(t1 - t0).count());
  }
  return best;
}

void BM_QpDump(benchmark::State& state, const char* file) {
  const auto runs = load(file);
  auto warm = std::make_unique<Solver>(), cold = std::make_unique<Solver>(), scratch = std::make_unique<Solver>();
  std::vector<double> all_warm, all_cold, fixed, fact, warm_iters, cold_iters;
  double worst_ratio = 0;
  int worst_run = -1, mismatches = 0;
  for (auto _ : state) {
    all_warm.clear(), all_cold.clear(), fixed.clear(), fact.clear(), warm_iters.clear(), cold_iters.clear();
    worst_ratio = 0, mismatches = 0;
    std::fprintf(stderr, "run  qps  warm_med_us  cold_med_us  ratio  warm_iter  cold_iter  (mean iterations)\n");
    for (size_t i = 0; i < runs.size(); ++i) {
      std::vector<double> tw, tc;
      double iw = 0, ic = 0;
      for (const Record& r : runs[i]) {
        if (r.step == 0) warm->resetWarmStart();
        else warm->shiftWarmStart(kShift);
        cold->resetWarmStart();
        tw.push_back(timeSolve(*warm, r.p, *scratch));
        const lmpc::QpStatus sw = warm->solve(r.p);
        tc.push_back(timeSolve(*cold, r.p, *scratch));
        const lmpc::QpStatus sc = cold->solve(r.p);
        fact.push_back(timeFactorize(r.p));
        iw += warm->iterations(), ic += cold->iterations();
        warm_iters.push_back(warm->iterations()), cold_iters.push_back(cold->iterations());
        if (sc == lmpc::QpStatus::Solved && cold->iterations() == 0) fixed.push_back(tc.back());
        if (sw != sc || (sw == lmpc::QpStatus::Solved &&
                         (warm->x() - cold->x()).cwiseAbs().maxCoeff() > 1e-6 * (1 + cold->x().cwiseAbs().maxCoeff())))
          ++mismatches;
      }
      const double mw = median(tw), mc = median(tc), ratio = mw / mc;
      if (ratio > worst_ratio) worst_ratio = ratio, worst_run = static_cast<int>(i);
      std::fprintf(stderr, "%3zu  %3zu  %11.3f  %11.3f  %5.3f  %9.2f  %9.2f\n", i, runs[i].size(), mw, mc, ratio,
                   iw / static_cast<double>(runs[i].size()), ic / static_cast<double>(runs[i].size()));
      all_warm.insert(all_warm.end(), tw.begin(), tw.end());
      all_cold.insert(all_cold.end(), tc.begin(), tc.end());
    }
  }
  state.counters["qps"] = static_cast<double>(all_warm.size());
  state.counters["warm_median_us"] = median(all_warm);
  state.counters["cold_median_us"] = median(all_cold);
  state.counters["fixed_median_us"] = median(fixed);  // cold, no constraint active, no iteration
  state.counters["fixed_qps"] = static_cast<double>(fixed.size());
  state.counters["factorize_median_us"] = median(fact);
  state.counters["warm_iter_median"] = median(warm_iters);
  state.counters["cold_iter_median"] = median(cold_iters);
  state.counters["worst_run_ratio"] = worst_ratio;  // max over runs of median warm / median cold
  state.counters["worst_run"] = worst_run;
  state.counters["warm_cold_mismatch"] = mismatches;  // status or x differ beyond 1e-6 relative
}

const bool registered = [] {
  const char* file = std::getenv("LMPC_QP_DUMP");
  if (file && *file)
    benchmark::RegisterBenchmark("BM_QpDump", BM_QpDump, file)->Iterations(1)->Unit(benchmark::kMicrosecond);
  return true;
}();

}  // namespace
