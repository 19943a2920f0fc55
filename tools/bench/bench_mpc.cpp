// The whole MPC step (reference sampling, linearization, condensing, QP, projection) and the
// QP alone, on a closed loop of the controller's own (identified) model along the sine at 50 km/h with the
// paper's +10 m drift for 1 s in every 10 s (so bounds become active). Per-step wall time is
// reported as median / p99 / max counters, with the phases condense (step - QP), factorize and
// iterations (QP - factorize) as medians.   lmpc_bench --benchmark_filter=Mpc
#include <benchmark/benchmark.h>

#include <algorithm>
#include <chrono>
#include <memory>
#include <vector>

#include "control/ltv_mpc.hpp"
#include "control/route_conditioning.hpp"

namespace {

using Mpc = lmpc::LtvMpc<lmpc::PaperDims>;
using Path = lmpc::ReferencePath<4096>;

// The car of the bench is the controller's identified model itself (as the plain kinematic car
// was for the lag-free model): steering and yaw rate behind first-order lags, understeer in the
// effective wheelbase, rear-axle slip; RK4 in 10 sub-steps over the period with the command held
// (one RK4 step of 0.1 s would be unstable for a 35 ms lag).
struct LaggedCar {
  lmpc::ModelCorrection c;
  double wheelbase_m = 2.6;
  double x = 0, y = 0, phi = 0, delta = 0, r = 0;
  void step(const lmpc::Input& u, double dt) {
    const double v = static_cast<double>(u(lmpc::kV)), cmd = static_cast<double>(u(lmpc::kDelta));
    const double l = static_cast<double>(c.wheelbaseAt(static_cast<lmpc::Scalar>(wheelbase_m), u(lmpc::kV)));
    const double tau = static_cast<double>(c.steer_lag_s), tau_r = static_cast<double>(c.yaw_lag_s);
    const double k_beta = static_cast<double>(c.slip_gain_s2pm);
    auto f = [&](const double* z, double* d) {
      const double r_ss = v * std::tan(z[3]) / l, beta = -k_beta * v * z[4];
      d[0] = v * std::cos(z[2] + beta);
      d[1] = v * std::sin(z[2] + beta);
      d[2] = z[4];
      d[3] = (cmd - z[3]) / tau;
      d[4] = (r_ss - z[4]) / tau_r;
    };
    double z[5] = {x, y, phi, delta, r}, k1[5], k2[5], k3[5], k4[5], t[5];
    const double h = dt / 10;
    for (int n = 0; n < 10; ++n) {
      f(z, k1);
      for (int i = 0; i < 5; ++i) t[i] = z[i] + h / 2 * k1[i];
      f(t, k2);
      for (int i = 0; i < 5; ++i) t[i] = z[i] + h / 2 * k2[i];
      f(t, k3);
      for (int i = 0; i < 5; ++i) t[i] = z[i] + h * k3[i];
      f(t, k4);
      for (int i = 0; i < 5; ++i) z[i] += h / 6 * (k1[i] + 2 * k2[i] + 2 * k3[i] + k4[i]);
    }
    x = z[0], y = z[1], phi = z[2], delta = z[3], r = z[4];
  }
};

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
  auto cond = std::make_unique<lmpc::RouteConditioner<4096>>();
  lmpc::loadRoute(*p, *cond, x.data(), y.data(), static_cast<int>(x.size()), 2.6);
  return p;
}

void BM_MpcStep(benchmark::State& state) {
  const auto path = sine();
  auto mpc = std::make_unique<Mpc>(lmpc::productMpcConfig());
  auto qp_copy = std::make_unique<Mpc::Solver>();
  const double v = 50 / 3.6;
  // The product's identified model (order of plant (2)), so the lag states are in the step.
  lmpc::ModelCorrection corr;
  corr.slip_gain_s2pm = lmpc::Scalar(0.006);
  corr.understeer_s2pm = lmpc::Scalar(0.0035);
  corr.steer_lag_s = lmpc::Scalar(0.05);
  corr.yaw_lag_s = lmpc::Scalar(0.035);
  const double phi0 = std::atan(4 * 2 * lmpc::kPi / 80);
  LaggedCar car;
  car.c = corr;
  lmpc::Input u(v, 0);
  auto factor = std::make_unique<lmpc::ActiveSetFactor<Mpc::N>>();
  // condense = step - qp (everything of LtvMpc::step but its QP), factorize = the QP's
  // H = L L' and J = L^-T alone (on a scratch factor), iterations = qp - factorize.
  std::vector<double> step_us, qp_us, condense_us, factorize_us, iterations_us;
  double max_dev = 0;
  int iters_max = 0;
  int k = 0;
  for (auto _ : state) {
    if (k % 900 == 0) {  // stay on the path buffer: restart the drive
      mpc->reset();
      car = LaggedCar{};
      car.c = corr;
      car.phi = phi0;
      u = lmpc::Input(v, 0);
    }
    lmpc::State meas(static_cast<lmpc::Scalar>(car.x), static_cast<lmpc::Scalar>(car.y),
                     static_cast<lmpc::Scalar>(lmpc::wrapAngle(car.phi)));
    if (k % 100 >= 50 && k % 100 < 60) {
      meas(lmpc::kX) += 10;
      meas(lmpc::kY) += 10;
    }
    *qp_copy = mpc->solver();  // the warm start the step will see, for timing the QP alone
    const auto t0 = std::chrono::steady_clock::now();
    const lmpc::MpcStepResult& r = mpc->step(*path, meas, u, v, corr, static_cast<lmpc::Scalar>(car.delta),
                                             static_cast<lmpc::Scalar>(car.r));
    const auto t1 = std::chrono::steady_clock::now();
    benchmark::DoNotOptimize(r.u.data());
    qp_copy->shiftWarmStart(lmpc::kNu);
    const auto t2 = std::chrono::steady_clock::now();
    qp_copy->solve(mpc->problem());
    const auto t3 = std::chrono::steady_clock::now();
    benchmark::DoNotOptimize(qp_copy->x().data());
    const bool factor_ok = factor->factorize(mpc->problem().H);
    const auto t4 = std::chrono::steady_clock::now();
    benchmark::DoNotOptimize(factor_ok);
    benchmark::DoNotOptimize(factor->j().data());
    step_us.push_back(std::chrono::duration<double, std::micro>(t1 - t0).count());
    qp_us.push_back(std::chrono::duration<double, std::micro>(t3 - t2).count());
    condense_us.push_back(step_us.back() - qp_us.back());
    factorize_us.push_back(std::chrono::duration<double, std::micro>(t4 - t3).count());
    iterations_us.push_back(qp_us.back() - factorize_us.back());
    u = r.u;
    car.step(u, lmpc::PaperDims::kPeriod_s);
    if (k % 900 < 50)  // before the first drift of each drive: the loop tracks
      max_dev = std::max(max_dev, std::abs(car.y - 4 * std::sin(2 * lmpc::kPi * car.x / 80)));
    iters_max = std::max(iters_max, r.iterations);
    ++k;
  }
  state.counters["step_median_us"] = quantile(step_us, 0.5);
  state.counters["step_p99_us"] = quantile(step_us, 0.99);
  state.counters["step_max_us"] = quantile(step_us, 1.0);
  state.counters["qp_median_us"] = quantile(qp_us, 0.5);
  state.counters["qp_p99_us"] = quantile(qp_us, 0.99);
  state.counters["qp_max_us"] = quantile(qp_us, 1.0);
  state.counters["condense_median_us"] = quantile(condense_us, 0.5);
  state.counters["factorize_median_us"] = quantile(factorize_us, 0.5);
  state.counters["iterations_median_us"] = quantile(iterations_us, 0.5);
  state.counters["iterations_p99_us"] = quantile(iterations_us, 0.99);
  state.counters["bytes"] = sizeof(Mpc);
  state.counters["max_dev_m"] = max_dev;  // vertical distance to the sine: the loop tracks
  state.counters["qp_iter_max"] = iters_max;
}

}  // namespace

BENCHMARK(BM_MpcStep)->Iterations(9000)->Unit(benchmark::kMicrosecond);
