// GNSS and odometry models for the SIL harness: truth plus white Gaussian noise
// (SCENARIOS.md "noisy" runs), reproducible from a seed.
#pragma once

#include <cstdint>
#include <random>
#include <string>
#include <vector>

#include "sim/plant.hpp"

namespace lmpc::sim {

struct SensorNoise {
  double gnss_pos_sigma_m = 0.02;        // per axis
  double gnss_heading_sigma_deg = 0.1;
  double wheel_speed_sigma_mps = 0.05;
  double yaw_rate_sigma_dps = 0.2;

  static SensorNoise off() { return {0.0, 0.0, 0.0, 0.0}; }
};

// Position and heading of the plant's reference point (PlantOptions::reference_point_m), world frame.
struct GnssMeasurement {
  double x_m = 0.0;
  double y_m = 0.0;
  double heading_rad = 0.0;  // wrapped to (-pi, pi]
};

struct Odometry {
  double wheel_speed_mps = 0.0;  // rear-axle speed, never negative (no reverse, encoders read |v|)
  double yaw_rate_rps = 0.0;
  double steer_rad = 0.0;        // the angle sensor's road-wheel angle (TruePose::steer_sensor_rad), noise-free
};

struct SensorReading {
  GnssMeasurement gnss;
  Odometry odometry;
};

// Standard normal draw by Box-Muller on raw mt19937_64 output: std::normal_distribution differs
// between standard libraries, this does not, so a seed reproduces a run on any host.
double standardNormal(std::mt19937_64& rng);
// Uniform in [0, 1) from the top 53 bits.
double uniform01(std::mt19937_64& rng);

// Odometry that lies inside its range from T0 on (issue 14, item 3), parsed from a spec:
//   "none", or comma-separated items:
//   speed-scale:T0:K   wheel speed times K (2: twice the truth, 0: reads 0)
//   speed:T0:V_MPS     wheel speed stuck at V
//   yaw:T0:R_RPS       yaw rate stuck at R
//   steer:T0:D_RAD     road-wheel angle sensor stuck at D
// The frames stay valid (E2E intact): only the values are wrong.
enum class OdometryLieKind { SpeedScale, SpeedStuck, YawStuck, SteerStuck };
struct OdometryLie {
  OdometryLieKind kind = OdometryLieKind::SpeedScale;
  double t0_s = 0;
  double value = 0;
};
struct OdometryLieParse {
  bool ok = false;
  std::string error;
  std::vector<OdometryLie> lies;
};
OdometryLieParse parseOdometryLie(const std::string& spec);
// Applies every lie active at t_s (t_s >= T0) to odo.
void applyOdometryLies(const std::vector<OdometryLie>& lies, double t_s, Odometry& odo);
// True at t_s when the item's lie is active and differs from the truth by twice the odometry
// monitor's vote margin or more (docs/supervisor.md "Odometry plausibility": 1 m/s, 0.1 rad/s;
// 0.1 rad for the steering angle): from then on the check counts its detection time.
bool odometryLieVisible(const OdometryLie& lie, double t_s, const Odometry& truth);

class SensorModel {
 public:
  SensorModel(const SensorNoise& noise, std::uint64_t seed);

  // One sample of every sensor. Always draws the same count of random numbers per call, so a
  // channel with zero sigma does not shift the noise of the others.
  SensorReading measure(const TruePose& truth);

  const SensorNoise& noise() const { return noise_; }

 private:
  SensorNoise noise_;
  std::mt19937_64 rng_;
};

}  // namespace lmpc::sim
