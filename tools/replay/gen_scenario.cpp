// Writes firmware/m7/scenario.hpp: a path and the inputs of a kinematic closed loop of
// Lmpc<PaperDims> (RK4 plant, seeded GNSS noise, a 2 m multipath jump, an odometry gap).
// Host tool; the replay on every target feeds these recorded inputs to the same controller.
// Usage: lmpc-replay-gen OUT.hpp
#include <cmath>
#include <cstdio>
#include <cstdint>
#include <vector>

#include "control/lmpc.hpp"
#include "control/reference_path.hpp"
#include "control/route_conditioning.hpp"

namespace {

using namespace lmpc;

constexpr double kSpacing_m = 0.5;
constexpr double kSpeedRef_mps = 5.0;
constexpr int kSteps = 160;
constexpr int kJumpFirst = 70, kJumpLast = 89;     // GNSS multipath: +2 m in x and y
constexpr int kOdoGapFirst = 120, kOdoGapLast = 124;  // odometry frames missing
constexpr double kGnssSigma_m = 0.02, kGnssHeadingSigma_rad = 0.0017;  // SupervisorParams defaults

// Straight 15 m, left arc R = 20 m over 90 deg, right arc R = 30 m over 45 deg, straight 30 m.
void buildPath(std::vector<double>& x, std::vector<double>& y) {
  double px = 0, py = 0, heading = 0;
  auto emit = [&] { x.push_back(px); y.push_back(py); };
  auto straight = [&](double len) {
    const int n = static_cast<int>(std::lround(len / kSpacing_m));
    for (int i = 0; i < n; ++i) {
      px += kSpacing_m * std::cos(heading);
      py += kSpacing_m * std::sin(heading);
      emit();
    }
  };
  auto arc = [&](double radius, double angle) {  // angle > 0: left turn
    const int n = static_cast<int>(std::lround(radius * std::fabs(angle) / kSpacing_m));
    const double dphi = angle / n;
    for (int i = 0; i < n; ++i) {
      const double chord = 2 * radius * std::sin(std::fabs(dphi) / 2);
      heading += dphi / 2;
      px += chord * std::cos(heading);
      py += chord * std::sin(heading);
      heading += dphi / 2;
      emit();
    }
  };
  emit();
  straight(15);
  arc(20, kPi / 2);
  arc(30, -kPi / 4);
  straight(30);
}

// Deterministic normal samples (xorshift64 + Box-Muller), identical on every build machine.
class Noise {
 public:
  double normal() {
    const double u1 = (static_cast<double>(next() >> 11) + 1) / 9007199254740993.0;
    const double u2 = static_cast<double>(next() >> 11) / 9007199254740992.0;
    return std::sqrt(-2 * std::log(u1)) * std::cos(2 * kPi * u2);
  }

 private:
  std::uint64_t next() {
    s_ ^= s_ << 13;
    s_ ^= s_ >> 7;
    s_ ^= s_ << 17;
    return s_;
  }
  std::uint64_t s_ = 0x2545F4914F6CDD1DULL;
};

struct Sample {
  double meas[3];
  double odo_speed_mps, odo_yaw_rate_rps;
  bool odo_valid;
  double u_prev[2];
};

void printArray(std::FILE* f, const char* name, const std::vector<double>& v) {
  std::fprintf(f, "inline constexpr Scalar %s[kPathPoints] = {\n", name);
  for (std::size_t i = 0; i < v.size(); ++i) std::fprintf(f, "    Scalar(%a),%s", v[i], (i % 4 == 3) ? "\n" : "");
  std::fprintf(f, "\n};\n");
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 2) {
    std::fprintf(stderr, "usage: %s OUT.hpp\n", argv[0]);
    return 2;
  }
  std::vector<double> px, py;
  buildPath(px, py);
  const MpcConfig cfg;
  const int n = static_cast<int>(px.size());
  static ReferencePath<4096> path;  // host tool: size is no concern here
  static RouteConditioner<4096> conditioner;
  // A 100 m piece of a longer road: its end is not a stop (the replay measures the control step
  // in motion; stops at route ends are the SIL's routes suite).
  RouteOptions route;
  route.stop_at_end = false;
  if (loadRoute(path, conditioner, px.data(), py.data(), n, cfg.wheelbase_m, route).status != PathStatus::Ok) {
    std::fprintf(stderr, "path load failed\n");
    return 1;
  }

  static Lmpc<PaperDims> ctrl{cfg};
  const KinematicBicycle plant{cfg.wheelbase_m};
  State truth(0.0, 0.5, 0.05);  // 0.5 m left of the path, slightly turned
  Input u(kSpeedRef_mps, 0.0);
  ctrl.reset(truth);
  Noise noise;
  std::vector<Sample> samples;
  for (int k = 0; k < kSteps; ++k) {
    Sample s{};
    s.meas[0] = truth(kX) + kGnssSigma_m * noise.normal();
    s.meas[1] = truth(kY) + kGnssSigma_m * noise.normal();
    s.meas[2] = wrapAngle(truth(kPhi) + kGnssHeadingSigma_rad * noise.normal());
    if (k >= kJumpFirst && k <= kJumpLast) {
      s.meas[0] += 2.0;
      s.meas[1] += 2.0;
    }
    s.odo_speed_mps = u(kV) * (1 + 0.002 * noise.normal());
    s.odo_yaw_rate_rps = plant.yawRate(u) + 0.002 * noise.normal();
    s.odo_valid = !(k >= kOdoGapFirst && k <= kOdoGapLast);
    s.u_prev[0] = u(kV);
    s.u_prev[1] = u(kDelta);
    samples.push_back(s);

    const State meas(s.meas[0], s.meas[1], s.meas[2]);
    Odometry odo;
    odo.wheel_speed_mps = s.odo_speed_mps;
    odo.yaw_rate_rps = s.odo_yaw_rate_rps;
    odo.valid = s.odo_valid;
    const LmpcStepResult& r = ctrl.step(path, meas, odo, u, kSpeedRef_mps);
    u = r.mpc.u;
    truth = plant.rk4Step(truth, u, PaperDims::kPeriod_s);
  }

  std::FILE* f = std::fopen(argv[1], "w");
  if (f == nullptr) {
    std::perror(argv[1]);
    return 1;
  }
  std::fprintf(f,
               "// Generated by tools/replay/gen_scenario.cpp (target lmpc-replay-gen); do not edit.\n"
               "// Kinematic closed loop of Lmpc<PaperDims>: %d points at %.2f m, %d steps at %.1f m/s,\n"
               "// GNSS +2 m jump at steps %d-%d, odometry missing at steps %d-%d.\n"
               "#pragma once\n\n#include \"control/scalar.hpp\"\n\nnamespace lmpc::m7::scenario {\n\n",
               n, kSpacing_m, kSteps, kSpeedRef_mps, kJumpFirst, kJumpLast, kOdoGapFirst, kOdoGapLast);
  std::fprintf(f, "inline constexpr Scalar kWheelbase_m = Scalar(%a);\n", static_cast<double>(cfg.wheelbase_m));
  std::fprintf(f, "inline constexpr Scalar kSpeedRef_mps = Scalar(%a);\n", kSpeedRef_mps);
  std::fprintf(f, "inline constexpr Scalar kStart[3] = {Scalar(%a), Scalar(%a), Scalar(%a)};\n", 0.0, 0.5, 0.05);
  // The route as conditioned here: the target takes its samples as they are.
  std::vector<double> sx, sy, sh, sk, sv;
  for (int i = 0; i < path.size(); ++i) {
    sx.push_back(path.x(i)), sy.push_back(path.y(i)), sh.push_back(path.heading(i));
    sk.push_back(path.curvature(i)), sv.push_back(path.speed(i));
  }
  std::fprintf(f, "// The route conditioned from %d raw points (RouteConditioner; its end is no stop).\n", n);
  std::fprintf(f, "inline constexpr int kPathPoints = %d;\n", path.size());
  std::fprintf(f, "inline constexpr Scalar kPathSpacing_m = Scalar(%a);\n", static_cast<double>(path.spacing_m()));
  std::fprintf(f, "inline constexpr bool kPathClosed = %s;\n", path.closed() ? "true" : "false");
  printArray(f, "kPathX_m", sx);
  printArray(f, "kPathY_m", sy);
  printArray(f, "kPathHeading_rad", sh);
  printArray(f, "kPathCurvature_1pm", sk);
  printArray(f, "kPathSpeed_mps", sv);
  std::fprintf(f,
               "\nstruct Sample {\n  Scalar meas[3];  // GNSS x_m, y_m, phi_rad\n"
               "  Scalar odo_speed_mps, odo_yaw_rate_rps;\n  bool odo_valid;\n"
               "  Scalar u_prev[2];  // v_mps, delta_rad applied over the last period\n};\n\n");
  std::fprintf(f, "inline constexpr int kSteps = %d;\ninline constexpr Sample kSamples[kSteps] = {\n", kSteps);
  for (const Sample& s : samples) {
    std::fprintf(f, "    {{Scalar(%a), Scalar(%a), Scalar(%a)}, Scalar(%a), Scalar(%a), %s, {Scalar(%a), Scalar(%a)}},\n",
                 s.meas[0], s.meas[1], s.meas[2], s.odo_speed_mps, s.odo_yaw_rate_rps, s.odo_valid ? "true" : "false",
                 s.u_prev[0], s.u_prev[1]);
  }
  std::fprintf(f, "};\n\n}  // namespace lmpc::m7::scenario\n");
  return std::fclose(f) == 0 ? 0 : 1;
}
