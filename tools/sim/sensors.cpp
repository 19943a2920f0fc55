#include "sim/sensors.hpp"

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <sstream>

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

OdometryLieParse parseOdometryLie(const std::string& spec) {
  OdometryLieParse res;
  if (spec == "none") {
    res.ok = true;
    return res;
  }
  std::stringstream items(spec);
  std::string item;
  while (std::getline(items, item, ',')) {
    std::vector<std::string> f;
    std::stringstream fields(item);
    std::string x;
    while (std::getline(fields, x, ':')) f.push_back(x);
    OdometryLie lie;
    if (f.size() != 3) {
      res.error = "odometry lie '" + item + "': expected KIND:T0:VALUE";
      res.lies.clear();
      return res;
    }
    if (f[0] == "speed-scale") lie.kind = OdometryLieKind::SpeedScale;
    else if (f[0] == "speed") lie.kind = OdometryLieKind::SpeedStuck;
    else if (f[0] == "yaw") lie.kind = OdometryLieKind::YawStuck;
    else if (f[0] == "steer") lie.kind = OdometryLieKind::SteerStuck;
    else {
      res.error = "odometry lie '" + item + "': unknown kind '" + f[0] + "' (speed-scale, speed, yaw, steer)";
      res.lies.clear();
      return res;
    }
    char* end = nullptr;
    lie.t0_s = std::strtod(f[1].c_str(), &end);
    const bool t_ok = !f[1].empty() && *end == '\0' && std::isfinite(lie.t0_s) && lie.t0_s >= 0;
    lie.value = std::strtod(f[2].c_str(), &end);
    const bool v_ok = !f[2].empty() && *end == '\0' && std::isfinite(lie.value);
    if (!t_ok || !v_ok) {
      res.error = "odometry lie '" + item + "': T0 must be a number >= 0 and VALUE a finite number";
      res.lies.clear();
      return res;
    }
    res.lies.push_back(lie);
  }
  if (res.lies.empty()) {
    res.error = "empty odometry lie spec (use 'none')";
    return res;
  }
  res.ok = true;
  return res;
}

void applyOdometryLies(const std::vector<OdometryLie>& lies, double t_s, Odometry& odo) {
  for (const OdometryLie& l : lies) {
    if (t_s < l.t0_s) continue;
    switch (l.kind) {
      case OdometryLieKind::SpeedScale: odo.wheel_speed_mps *= l.value; break;
      case OdometryLieKind::SpeedStuck: odo.wheel_speed_mps = l.value; break;
      case OdometryLieKind::YawStuck: odo.yaw_rate_rps = l.value; break;
      case OdometryLieKind::SteerStuck: odo.steer_rad = l.value; break;
    }
  }
}

bool odometryLieVisible(const OdometryLie& lie, double t_s, const Odometry& truth) {
  if (t_s < lie.t0_s) return false;
  Odometry o = truth;
  applyOdometryLies({lie}, t_s, o);
  return std::abs(o.wheel_speed_mps - truth.wheel_speed_mps) > 1.0 || std::abs(o.yaw_rate_rps - truth.yaw_rate_rps) > 0.1 ||
         std::abs(o.steer_rad - truth.steer_rad) > 0.1;
}

}  // namespace lmpc::sim
