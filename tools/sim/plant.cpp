#include "sim/plant.hpp"

#include <algorithm>
#include <cmath>

namespace lmpc::sim {
namespace {

constexpr double kPi = 3.14159265358979323846;

// Below the blend band the kinematic constraints (vy = lr r, r = vx tan(delta) / L) are enforced
// by a first-order pull with this time constant, so dynamic states left over from higher speed
// decay smoothly instead of jumping; 50 ms is as fast as the steering actuator.
constexpr double kKinematicRelax_s = 0.05;

double wrap(double a_rad) {
  a_rad = std::fmod(a_rad, 2.0 * kPi);
  if (a_rad > kPi) a_rad -= 2.0 * kPi;
  if (a_rad <= -kPi) a_rad += 2.0 * kPi;
  return a_rad;
}

template <std::size_t N>
std::array<double, N> axpy(const std::array<double, N>& x, double a, const std::array<double, N>& y) {
  std::array<double, N> out{};
  for (std::size_t i = 0; i < N; ++i) out[i] = x[i] + a * y[i];
  return out;
}

// Classic RK4 with the actuator setpoint held over the step.
template <std::size_t N, typename F>
std::array<double, N> rk4(const std::array<double, N>& s, double h, F&& f) {
  const auto k1 = f(s);
  const auto k2 = f(axpy(s, h / 2, k1));
  const auto k3 = f(axpy(s, h / 2, k2));
  const auto k4 = f(axpy(s, h, k3));
  std::array<double, N> out{};
  for (std::size_t i = 0; i < N; ++i) out[i] = s[i] + h / 6 * (k1[i] + 2 * k2[i] + 2 * k3[i] + k4[i]);
  return out;
}

double lagRate(double setpoint, double actual, double tau_s, bool lags) {
  return lags ? (setpoint - actual) / tau_s : 0.0;
}

// The speed loop: a first-order lag whose acceleration the powertrain and the brakes bound.
double speedRate(double setpoint, double actual, const VehicleParams& p, bool lags) {
  return std::clamp(lagRate(setpoint, actual, p.speed_lag_s, lags), -p.brake_limit_mps2, p.drive_limit_mps2);
}

}  // namespace

PacejkaTire PacejkaTire::fromStiffness(double cornering_stiffness_npr, double mu, double fz_n, double c,
                                       double e) {
  PacejkaTire t;
  t.c = c;
  t.d_n = mu * fz_n;
  t.e = e;
  t.b_per_rad = cornering_stiffness_npr / (c * t.d_n);  // so that dF/da at 0 = B C D = C_alpha
  return t;
}

double PacejkaTire::lateralForce_n(double slip_rad) const {
  const double ba = b_per_rad * slip_rad;
  return d_n * std::sin(c * std::atan(ba - e * (ba - std::atan(ba))));
}

Plant::Plant(const VehicleParams& params, const PlantOptions& options) : params_(params), options_(options) {}

Command Plant::clampToActuators(const Command& cmd) const {
  Command out;
  out.speed_mps = std::max(0.0, cmd.speed_mps);
  out.steer_rad = std::clamp(cmd.steer_rad, -params_.steer_limit_rad, params_.steer_limit_rad);
  return out;
}

void Plant::reset(const TruePose& start) {
  time_s_ = 0.0;
  setpoint_ = clampToActuators({start.speed_mps, start.steer_rad - options_.steer_offset_rad});
  TruePose rear = start;
  rear.x_m -= options_.reference_point_m * std::cos(start.yaw_rad);
  rear.y_m -= options_.reference_point_m * std::sin(start.yaw_rad);
  doReset(rear);
}

TruePose Plant::pose() const {
  TruePose p = rearAxlePose();
  // A rigid body: same heading, yaw rate and longitudinal speed at every point of its axis.
  p.x_m += options_.reference_point_m * std::cos(p.yaw_rad);
  p.y_m += options_.reference_point_m * std::sin(p.yaw_rad);
  return p;
}

bool Plant::step(const Command& cmd, double duration_s) {
  if (!std::isfinite(duration_s) || duration_s <= 0.0) return false;
  const bool valid = std::isfinite(cmd.speed_mps) && std::isfinite(cmd.steer_rad);
  if (valid) setpoint_ = clampToActuators(cmd);
  // Equal sub-steps no longer than internal_step_s that end exactly at duration_s.
  const double n_f = std::ceil(duration_s / options_.internal_step_s - 1e-9);
  const int n = std::max(1, static_cast<int>(n_f));
  const double h_s = duration_s / n;
  for (int i = 0; i < n; ++i) advance(h_s);
  time_s_ += duration_s;
  return valid;
}

// ---- Kinematic plant -----------------------------------------------------------------------

namespace {
enum KinIndex : std::size_t { kKx, kKy, kKyaw, kKv, kKdelta };
}

KinematicPlant::KinematicPlant(const VehicleParams& params, const PlantOptions& options)
    : Plant(params, options) {
  reset(TruePose{});
}

void KinematicPlant::doReset(const TruePose& start) {
  s_ = {start.x_m, start.y_m, start.yaw_rad, setpoint_.speed_mps, setpoint_.steer_rad};
}

KinematicPlant::StateVec KinematicPlant::derivative(const StateVec& s) const {
  const bool lags = options_.actuator_lags;
  StateVec d{};
  d[kKx] = s[kKv] * std::cos(s[kKyaw]);                          // eq. 3
  d[kKy] = s[kKv] * std::sin(s[kKyaw]);                          // eq. 3
  d[kKyaw] = s[kKv] * std::tan(s[kKdelta] + options_.steer_offset_rad) / params_.wheelbase_m();  // eq. 3
  d[kKv] = speedRate(setpoint_.speed_mps, s[kKv], params_, lags);
  d[kKdelta] = lagRate(setpoint_.steer_rad, s[kKdelta], params_.steer_lag_s, lags);
  return d;
}

void KinematicPlant::advance(double h_s) {
  if (!options_.actuator_lags) {
    s_[kKv] = setpoint_.speed_mps;
    s_[kKdelta] = setpoint_.steer_rad;
  }
  s_ = rk4(s_, h_s, [this](const StateVec& s) { return derivative(s); });
  s_[kKv] = std::max(0.0, s_[kKv]);  // the lag cannot overshoot, this only guards round-off
}

TruePose KinematicPlant::rearAxlePose() const {
  TruePose p;
  p.x_m = s_[kKx];
  p.y_m = s_[kKy];
  p.yaw_rad = wrap(s_[kKyaw]);
  p.speed_mps = s_[kKv];
  p.steer_rad = s_[kKdelta] + options_.steer_offset_rad;
  p.steer_sensor_rad = s_[kKdelta];
  p.yaw_rate_rps = s_[kKv] * std::tan(p.steer_rad) / params_.wheelbase_m();
  // The rear axle has no lateral velocity, so its lateral acceleration is purely centripetal.
  p.lateral_accel_mps2 = s_[kKv] * p.yaw_rate_rps;
  p.sideslip_rad = std::atan(params_.lr_m * std::tan(p.steer_rad) / params_.wheelbase_m());
  return p;
}

// ---- Dynamic plant -------------------------------------------------------------------------

namespace {
enum DynIndex : std::size_t { kDx, kDy, kDpsi, kDvx, kDvy, kDr, kDdelta };

struct AxleSlip {
  double front_rad;
  double rear_rad;
};

// Slip angles, positive when the tire pushes the car to the left (positive force); delta is the
// actual road-wheel angle (the actuator's state plus the steering offset).
AxleSlip slipAngles(const DynamicPlant::StateVec& s, const VehicleParams& p, double steer_offset_rad) {
  return {s[kDdelta] + steer_offset_rad - std::atan2(s[kDvy] + p.lf_m * s[kDr], s[kDvx]),
          -std::atan2(s[kDvy] - p.lr_m * s[kDr], s[kDvx])};
}
}  // namespace

DynamicPlant::DynamicPlant(const VehicleParams& params, const PlantOptions& options)
    : Plant(params, options),
      front_(PacejkaTire::fromStiffness(params.cornering_stiffness_front_npr, params.mu, params.frontLoad_n(),
                                        params.pacejka_c, params.pacejka_e)),
      rear_(PacejkaTire::fromStiffness(params.cornering_stiffness_rear_npr, params.mu, params.rearLoad_n(),
                                       params.pacejka_c, params.pacejka_e)) {
  reset(TruePose{});
}

void DynamicPlant::doReset(const TruePose& start) {
  const double psi = start.yaw_rad;
  const double vx = setpoint_.speed_mps;
  // The state lives at the CG, lr ahead of the rear axle along the body x axis.
  s_ = {start.x_m + params_.lr_m * std::cos(psi),
        start.y_m + params_.lr_m * std::sin(psi),
        psi,
        vx,
        vx * std::tan(start.sideslip_rad),
        start.yaw_rate_rps,
        setpoint_.steer_rad};
}

double DynamicPlant::dynamicWeight(double vx_mps) const {
  const double span = options_.blend_high_mps - options_.blend_low_mps;
  if (span <= 0.0) return vx_mps >= options_.blend_high_mps ? 1.0 : 0.0;
  return std::clamp((vx_mps - options_.blend_low_mps) / span, 0.0, 1.0);
}

DynamicPlant::StateVec DynamicPlant::derivative(const StateVec& s) const {
  const VehicleParams& p = params_;
  const bool lags = options_.actuator_lags;
  const double vx = s[kDvx], vy = s[kDvy], r = s[kDr], psi = s[kDpsi];
  const double delta = s[kDdelta] + options_.steer_offset_rad;  // actual road-wheel angle

  StateVec d{};
  d[kDx] = vx * std::cos(psi) - vy * std::sin(psi);
  d[kDy] = vx * std::sin(psi) + vy * std::cos(psi);
  d[kDpsi] = r;
  // The speed loop is closed around vx and absorbs r*vy and the front tire's drag component.
  d[kDvx] = speedRate(setpoint_.speed_mps, vx, p, lags);
  d[kDdelta] = lagRate(setpoint_.steer_rad, s[kDdelta], p.steer_lag_s, lags);  // the actuator: the sensor's angle

  const double w = dynamicWeight(vx);
  double vy_dot = 0.0, r_dot = 0.0;
  if (w > 0.0) {
    const AxleSlip a = slipAngles(s, p, options_.steer_offset_rad);
    const double fyf = front_.lateralForce_n(a.front_rad);
    const double fyr = rear_.lateralForce_n(a.rear_rad);
    vy_dot += w * ((fyf * std::cos(delta) + fyr) / p.mass_kg - vx * r);
    r_dot += w * ((p.lf_m * fyf * std::cos(delta) - p.lr_m * fyr) / p.yaw_inertia_kgm2);
  }
  if (w < 1.0) {
    // Kinematic bicycle in CG states: rear axle without lateral slip, so vy = lr r and
    // r = vx tan(delta) / L; their time derivatives plus a pull onto the constraint.
    const double cos_d = std::cos(delta);
    const double r_kin = vx * std::tan(delta) / p.wheelbase_m();
    const double r_kin_dot = (d[kDvx] * std::tan(delta) + vx * d[kDdelta] / (cos_d * cos_d)) / p.wheelbase_m();
    const double r_dot_kin = r_kin_dot + (r_kin - r) / kKinematicRelax_s;
    const double vy_dot_kin = p.lr_m * r_kin_dot + (p.lr_m * r_kin - vy) / kKinematicRelax_s;
    vy_dot += (1.0 - w) * vy_dot_kin;
    r_dot += (1.0 - w) * r_dot_kin;
  }
  d[kDvy] = vy_dot;
  d[kDr] = r_dot;
  return d;
}

void DynamicPlant::advance(double h_s) {
  if (!options_.actuator_lags) {
    s_[kDvx] = setpoint_.speed_mps;
    s_[kDdelta] = setpoint_.steer_rad;
  }
  s_ = rk4(s_, h_s, [this](const StateVec& s) { return derivative(s); });
  s_[kDvx] = std::max(0.0, s_[kDvx]);  // no reverse; the lag cannot overshoot, this guards round-off
}

double DynamicPlant::frontForce_n() const {
  if (dynamicWeight(s_[kDvx]) <= 0.0) return 0.0;
  return front_.lateralForce_n(slipAngles(s_, params_, options_.steer_offset_rad).front_rad);
}

double DynamicPlant::rearForce_n() const {
  if (dynamicWeight(s_[kDvx]) <= 0.0) return 0.0;
  return rear_.lateralForce_n(slipAngles(s_, params_, options_.steer_offset_rad).rear_rad);
}

TruePose DynamicPlant::rearAxlePose() const {
  const double psi = s_[kDpsi], vx = s_[kDvx], vy = s_[kDvy], r = s_[kDr];
  TruePose p;
  p.x_m = s_[kDx] - params_.lr_m * std::cos(psi);
  p.y_m = s_[kDy] - params_.lr_m * std::sin(psi);
  p.yaw_rad = wrap(psi);
  p.speed_mps = vx;  // a rigid body's longitudinal velocity is the same at the CG and the rear axle
  p.yaw_rate_rps = r;
  p.steer_rad = s_[kDdelta] + options_.steer_offset_rad;
  p.steer_sensor_rad = s_[kDdelta];
  p.lateral_accel_mps2 = derivative(s_)[kDvy] + vx * r;
  p.sideslip_rad = std::atan2(vy, vx);
  return p;
}

}  // namespace lmpc::sim
