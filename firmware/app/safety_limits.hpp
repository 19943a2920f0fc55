// Safety layer between the MPC and the bus, as data (panda style): a const limit struct and a
// pure function that makes a command safe. Every command that reaches the encoder went through
// limitCommand(), whatever the controller produced.
#pragma once

#include <cstdint>

#include "control/bicycle.hpp"
#include "control/mpc_config.hpp"
#include "control/scalar.hpp"

namespace lmpc::app {

// The MPC's own envelope (eq. 36 and the increment bounds as rates, MpcConfig's defaults) is
// where these numbers are written; the safety layer takes them from there.
inline constexpr MpcConfig kMpcEnvelope{};

struct SafetyLimits {
  // Absolute envelope (eq. 36), the same as MpcConfig's defaults: the MPC never needs a clamp.
  Scalar steer_max_rad = kMpcEnvelope.steer_max_rad;
  Scalar speed_min_mps = kMpcEnvelope.speed_min_mps;
  Scalar speed_max_mps = kMpcEnvelope.speed_max_mps;
  // Rate envelope. Speed may fall faster than it may rise: the safe-stop ramp must fit in it
  // (productMpcConfig() brakes at this rate too; limitsValid() holds it inside).
  Scalar steer_rate_max_rps = kMpcEnvelope.steer_rate_max_rps;
  Scalar accel_max_mps2 = kMpcEnvelope.accel_max_mps2;
  Scalar decel_max_mps2 = 2;
  // Safe stop: speed ramps to zero at this deceleration; steering keeps tracking.
  Scalar safe_stop_decel_mps2 = 2;
  // Consecutive QP fallbacks (shifted previous plan) before the step counts as failed.
  int max_consecutive_fallbacks = 3;
  // Step time above this is an overrun; 0 means "the control period".
  std::uint32_t step_budget_us = 0;
  // A gap between two step() times above this (0: the odometry timeout) is a forward time jump.
  std::uint64_t max_step_gap_us = 0;
};

inline constexpr SafetyLimits kDefaultSafetyLimits{};

// The limits must be at least as tight as the codec's signal ranges and consistent in themselves;
// and the MPC's own bounds must lie inside them, or the safety layer would fight the controller.
// (decel_max_mps2 > 0 follows from 0 < safe_stop_decel_mps2 <= decel_max_mps2.)
inline bool limitsValid(const SafetyLimits& l, const MpcConfig& mpc) {
  const bool self = l.steer_max_rad > 0 && l.steer_max_rad <= 1 && l.speed_min_mps >= -20 &&
                    l.speed_min_mps <= 0 && l.speed_max_mps > 0 && l.speed_max_mps <= 80 &&
                    l.steer_rate_max_rps > 0 && l.accel_max_mps2 > 0 &&
                    l.safe_stop_decel_mps2 > 0 && l.safe_stop_decel_mps2 <= l.decel_max_mps2 &&
                    l.max_consecutive_fallbacks >= 1;
  const bool mpc_inside = mpc.steer_max_rad <= l.steer_max_rad && mpc.speed_min_mps >= l.speed_min_mps &&
                          mpc.speed_max_mps <= l.speed_max_mps && mpc.steer_rate_max_rps <= l.steer_rate_max_rps &&
                          mpc.accel_max_mps2 <= l.accel_max_mps2 && mpc.decel_max_mps2 <= l.decel_max_mps2;
  return self && mpc_inside;
}

struct LimitResult {
  Input u = Input::Zero();
  bool non_finite = false;  // a component was NaN/Inf and the last safe value was held
  bool clamped = false;     // a finite component was moved by more than kClampReportTol
};

// Changes below this are round-off of a command that met the bound, not a clamp to report.
inline constexpr Scalar kClampReportTol = static_cast<Scalar>(1e-9);

// want: the command the controller asks for; last: the last command sent (always safe).
inline LimitResult limitCommand(const SafetyLimits& l, const Input& want, const Input& last, Scalar period_s) {
  LimitResult r;
  const Scalar lo[kNu] = {
      std::fmax(l.speed_min_mps, last(kV) - l.decel_max_mps2 * period_s),
      std::fmax(-l.steer_max_rad, last(kDelta) - l.steer_rate_max_rps * period_s)};
  const Scalar hi[kNu] = {
      std::fmin(l.speed_max_mps, last(kV) + l.accel_max_mps2 * period_s),
      std::fmin(l.steer_max_rad, last(kDelta) + l.steer_rate_max_rps * period_s)};
  for (int i = 0; i < kNu; ++i) {
    if (!std::isfinite(want(i))) {
      r.non_finite = true;
      r.u(i) = clamp(last(i), lo[i], hi[i]);  // last is safe; the clamp only guards a bad `last`
      continue;
    }
    // Rate window first, absolute envelope last: the result is always inside the envelope.
    r.u(i) = clamp(want(i), lo[i], hi[i]);
    if (std::fabs(r.u(i) - want(i)) > kClampReportTol) r.clamped = true;
  }
  const Scalar abs_max[kNu] = {l.speed_max_mps, l.steer_max_rad};
  const Scalar abs_min[kNu] = {l.speed_min_mps, -l.steer_max_rad};
  for (int i = 0; i < kNu; ++i) {
    if (!std::isfinite(r.u(i))) r.u(i) = i == kV ? l.speed_min_mps : 0;
    r.u(i) = clamp(r.u(i), abs_min[i], abs_max[i]);
  }
  return r;
}

// Speed of the safe-stop ramp one period after `last_speed`.
inline Scalar safeStopSpeed(const SafetyLimits& l, Scalar last_speed_mps, Scalar period_s) {
  const Scalar v = last_speed_mps - l.safe_stop_decel_mps2 * period_s;
  // Round-off of repeated subtraction must not leave a crawl of 1e-15 m/s for one more period.
  return v > kClampReportTol ? v : Scalar(0);  // limitsValid(): speed_min_mps <= 0 allows 0
}

}  // namespace lmpc::app
