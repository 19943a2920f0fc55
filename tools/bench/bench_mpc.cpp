// The whole MPC step (reference sampling, linearization, condensing, QP, projection) and the
// QP alone, on a closed loop of the controller's own model along the sine at 50 km/h with the
// paper's +10 m drift for 1 s in every 10 s (so bounds become active). Per-step wall time is
// reported as median / p99 / max counters.   lmpc_bench --benchmark_filter=Mpc
#include <benchmark/benchmark.h>

#include <algorithm>
#include <chrono>
#include <memory>
#include <vector>

#include "control/ltv_mpc.hpp"

namespace {

using Mpc = lmpc::LtvMpc<lmpc::PaperDims>;
using Path = lmpc::ReferencePath<4096>;

double quantile(std::vector<double> v, double q) {
  std::sort(v.begin(), v.end());
  return v[static_cast<size_t>(q * static_cast<double>(v.size() - 1))];
}

std::unique_ptr<Path> sine() {
  std::vector<lmpc::Scalar> x, y;
  for (double px = -10; px <= 1500; px += 0.5) {
    x.push_back(px);
    y.push_back(4 * std::sin(2 * lmpc::kPi * px / 80));
  }
  auto p = std::make_unique<Path>();
  p->load(x.data(), y.data(), static_cast<int>(x.size()), 2.6);
  return p;
}

void BM_MpcStep(benchmark::State& state) {
  const auto path = sine();
  auto mpc = std::make_unique<Mpc>(lmpc::productMpcConfig());
  auto qp_copy = std::make_unique<Mpc::Solver>();
  const lmpc::KinematicBicycle car{2.6};
  const double v = 50 / 3.6;
  // The product's identified model (order of plant (2)), so the lag states are in the step.
  lmpc::ModelCorrection corr;
  corr.slip_gain_s2pm = lmpc::Scalar(0.006);
  corr.understeer_s2pm = lmpc::Scalar(0.0035);
  corr.steer_lag_s = lmpc::Scalar(0.05);
  corr.yaw_lag_s = lmpc::Scalar(0.035);
  lmpc::State chi(0, 0, std::atan(4 * 2 * lmpc::kPi / 80));
  lmpc::Input u(v, 0);
  std::vector<double> step_us, qp_us;
  int k = 0;
  for (auto _ : state) {
    if (k % 900 == 0) {  // stay on the path buffer: restart the drive
      mpc->reset();
      chi = lmpc::State(0, 0, std::atan(4 * 2 * lmpc::kPi / 80));
      u = lmpc::Input(v, 0);
    }
    lmpc::State meas = chi;
    if (k % 100 >= 50 && k % 100 < 60) {
      meas(lmpc::kX) += 10;
      meas(lmpc::kY) += 10;
    }
    *qp_copy = mpc->solver();  // the warm start the step will see, for timing the QP alone
    const auto t0 = std::chrono::steady_clock::now();
    const lmpc::MpcStepResult& r = mpc->step(*path, meas, u, v, corr, u(lmpc::kDelta), car.yawRate(u));
    const auto t1 = std::chrono::steady_clock::now();
    benchmark::DoNotOptimize(r.u.data());
    qp_copy->shiftWarmStart(lmpc::kNu);
    const auto t2 = std::chrono::steady_clock::now();
    qp_copy->solve(mpc->problem());
    const auto t3 = std::chrono::steady_clock::now();
    benchmark::DoNotOptimize(qp_copy->x().data());
    step_us.push_back(std::chrono::duration<double, std::micro>(t1 - t0).count());
    qp_us.push_back(std::chrono::duration<double, std::micro>(t3 - t2).count());
    u = r.u;
    chi = car.rk4Step(chi, u, lmpc::PaperDims::kPeriod_s);
    ++k;
  }
  state.counters["step_median_us"] = quantile(step_us, 0.5);
  state.counters["step_p99_us"] = quantile(step_us, 0.99);
  state.counters["step_max_us"] = quantile(step_us, 1.0);
  state.counters["qp_median_us"] = quantile(qp_us, 0.5);
  state.counters["qp_p99_us"] = quantile(qp_us, 0.99);
  state.counters["qp_max_us"] = quantile(qp_us, 1.0);
  state.counters["bytes"] = sizeof(Mpc);
}

}  // namespace

BENCHMARK(BM_MpcStep)->Iterations(9000)->Unit(benchmark::kMicrosecond);
