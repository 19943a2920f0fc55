// Supervisor + MPC step: Lmpc<PaperDims> on a fixed path fed with arbitrary measurements,
// odometry, previous inputs and reference speeds, including NaN, infinities and huge values,
// mixed with plausible drives along the path so that the tracking states are reached too.
// Properties, every step: the command is finite, inside the MPC's absolute bounds and, when
// the previous input was a valid one, inside the increment bounds of that previous input.
#include <cstddef>
#include <cstdint>
#include <memory>

#include "control/lmpc.hpp"
#include "fuzz_input.hpp"
#include "fuzz_path.hpp"

namespace lmpc::fuzz {
namespace {

using Controller = Lmpc<PaperDims>;
constexpr double kT_s = static_cast<double>(PaperDims::kPeriod_s);

bool inside(const MpcConfig& c, const Input& u) {
  return std::isfinite(u(kV)) && std::isfinite(u(kDelta)) && u(kV) >= c.speed_min_mps && u(kV) <= c.speed_max_mps &&
         std::fabs(u(kDelta)) <= c.steer_max_rad;
}

}  // namespace
}  // namespace lmpc::fuzz

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace lmpc;
  using namespace lmpc::fuzz;
  FuzzInput in(data, size);
  const std::uint8_t mode = in.u8();
  MpcConfig mpc = (mode & 1) ? productMpcConfig() : MpcConfig{};
  if (mode & 2) mpc.linearization = Linearization::SinglePoint;
  SupervisorParams sup;
  if (mode & 4) sup.mode = SupervisorMode::Paper;
  if (mode & 8) sup.prediction = PredictionModel::Linearized;
  AdaptationParams adapt;
  adapt.enabled = (mode & 16) == 0;
  const auto ctrl = std::make_unique<Controller>(mpc, sup, adapt);
  const FuzzPath& path = fuzzPath();

  double x = 0, v = 8;  // the plausible drive: along the path at about v
  Input u_prev(v, 0);
  if (in.u8() & 1) ctrl->reset(State(0, 0, 0));
  for (int k = 0; k < 20 && !in.empty(); ++k) {
    const std::uint8_t sel = in.u8();
    State meas;
    x += v * kT_s;
    const double y = fuzzPathY(x), phi = std::atan2(fuzzPathY(x + 0.5) - fuzzPathY(x - 0.5), 1.0);
    if (sel & 1) {  // arbitrary
      meas = State(in.scaled(0.05), in.scaled(0.05), in.scaled(1e-3));
    } else {        // near the truth, offset by the fuzzer (drift, noise)
      meas = State(x + static_cast<std::int8_t>(in.u8()) * 0.05, y + static_cast<std::int8_t>(in.u8()) * 0.05,
                   phi + static_cast<std::int8_t>(in.u8()) * 2e-3);
    }
    Odometry odo;
    odo.valid = (sel & 2) == 0;
    if (sel & 4) {
      odo.wheel_speed_mps = in.scaled(1e-3);
      odo.yaw_rate_rps = in.scaled(1e-4);
    } else {
      odo.wheel_speed_mps = u_prev(kV);
      odo.yaw_rate_rps = u_prev(kV) * std::tan(u_prev(kDelta)) / mpc.wheelbase_m;
    }
    if (sel & 8) u_prev = Input(in.scaled(1e-3), in.scaled(1e-5));  // whatever was applied
    Scalar v_ref = 30 / 3.6;
    if (sel & 16) v_ref = in.scaled(1e-3);
    const std::uint8_t op = in.u8();
    if (op == 0) ctrl->reset(meas);

    const LmpcStepResult& r = ctrl->step(path, meas, odo, u_prev, v_ref);
    const Input u = r.mpc.u;
    FUZZ_CHECK(inside(mpc, u));
    if (inside(mpc, u_prev)) {
      FUZZ_CHECK(u(kV) - u_prev(kV) <= mpc.accel_max_mps2 * kT_s + 1e-9);
      FUZZ_CHECK(u_prev(kV) - u(kV) <= mpc.decel_max_mps2 * kT_s + 1e-9);
      FUZZ_CHECK(std::fabs(u(kDelta) - u_prev(kDelta)) <= mpc.steer_rate_max_rps * kT_s + 1e-9);
    }
    FUZZ_CHECK(r.mpc.iterations >= 0 && r.mpc.iterations <= ctrl->mpc().solver().maxIterations());
    if (r.mpc.status == QpStatus::InvalidProblem || r.mpc.status == QpStatus::NumericalFailure ||
        r.mpc.status == QpStatus::Infeasible)
      FUZZ_CHECK(r.mpc.fallback);
    u_prev = u;
    v = std::isfinite(u(kV)) ? u(kV) : 0;
  }
  return 0;
}
