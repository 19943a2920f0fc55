#include "sim/sensors.hpp"

#include <algorithm>
#include <cmath>

namespace lmpc::sim {
namespace {
constexpr double kPi = 3.14159265358979323846;
constexpr double kTwoPow53 = 9007199254740992.0;

double wrap(double a_rad) {
  a_rad = std::fmod(a_rad, 2.0 * kPi);
  if (a_rad > kPi) a_rad -= 2.0 * kPi;
  if (a_rad <= -kPi) a_rad += 2.0 * kPi;
  return a_rad;
}
}  // namespace

double uniform01(std::mt19937_64& rng) { return static_cast<double>(rng() >> 11) / kTwoPow53; }

double standardNormal(std::mt19937_64& rng) {
  // u1 in (0, 1] keeps log() finite.
  const double u1 = (static_cast<double>(rng() >> 11) + 1.0) / kTwoPow53;
  const double u2 = uniform01(rng);
  return std::sqrt(-2.0 * std::log(u1)) * std::cos(2.0 * kPi * u2);
}

SensorModel::SensorModel(const SensorNoise& noise, std::uint64_t seed) : noise_(noise), rng_(seed) {}

SensorReading SensorModel::measure(const TruePose& truth) {
  // Fixed draw order: x, y, heading, wheel speed, yaw rate.
  const double n_x = standardNormal(rng_);
  const double n_y = standardNormal(rng_);
  const double n_h = standardNormal(rng_);
  const double n_v = standardNormal(rng_);
  const double n_r = standardNormal(rng_);

  SensorReading m;
  m.gnss.x_m = truth.x_m + noise_.gnss_pos_sigma_m * n_x;
  m.gnss.y_m = truth.y_m + noise_.gnss_pos_sigma_m * n_y;
  m.gnss.heading_rad = wrap(truth.yaw_rad + noise_.gnss_heading_sigma_deg * kDegToRad * n_h);
  m.odometry.wheel_speed_mps = std::max(0.0, truth.speed_mps + noise_.wheel_speed_sigma_mps * n_v);
  m.odometry.yaw_rate_rps = truth.yaw_rate_rps + noise_.yaw_rate_sigma_dps * kDegToRad * n_r;
  m.odometry.steer_rad = truth.steer_sensor_rad;
  return m;
}

}  // namespace lmpc::sim
