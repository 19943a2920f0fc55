// The loop's parameter tables (safety limits, lifecycle) and the one validator of a LoopConfig:
// every table's ranges, then the rules between fields, each refusal naming what it refused
// (control/param_table.hpp; lmpc-ecu prints it and exits 2, the loop stays in Fault).
#pragma once

#include "app/safety_limits.hpp"
#include "control/param_table.hpp"

namespace lmpc::app {

// Limits of the lifecycle options (lmpc-ecu refuses values outside them; the loop goes to Fault).
inline constexpr Scalar kMaxReadyDistance_m = 10;
inline constexpr Scalar kMaxReadyHeading_rad = static_cast<Scalar>(1.5707963267948966);  // 90 deg

inline constexpr params::Entry<SafetyLimits> kSafetyLimitParams[] = {
    LMPC_PARAM(SafetyLimits, steer_max_rad, "rad", 0.01, 1, "road-wheel angle envelope of every command sent"),
    LMPC_PARAM(SafetyLimits, speed_min_mps, "m/s", -20, 0, "lowest speed command sent"),
    LMPC_PARAM(SafetyLimits, speed_max_mps, "m/s", 0.1, 80, "highest speed command sent"),
    LMPC_PARAM(SafetyLimits, steer_rate_max_rps, "rad/s", 0.01, 10, "steering rate against the last command sent"),
    LMPC_PARAM(SafetyLimits, accel_max_mps2, "m/s^2", 0.01, 10, "speed command rate, up"),
    LMPC_PARAM(SafetyLimits, decel_max_mps2, "m/s^2", 0.01, 15, "speed command rate, down"),
    LMPC_PARAM(SafetyLimits, safe_stop_decel_mps2, "m/s^2", 0.01, 15, "the safe stop's ramp"),
    LMPC_PARAM(SafetyLimits, max_consecutive_fallbacks, "-", 1, 100, "QP fallbacks in a row before a safe stop"),
    LMPC_PARAM(SafetyLimits, step_budget_us, "us", 0, 4294967295.0,
               "overrun threshold (0: the period; lmpc-ecu --lockstep: 4294967295, none)"),
    LMPC_PARAM(SafetyLimits, max_step_gap_us, "us", 0, 100e6, "longest gap between steps (0: the odometry timeout)"),
};

// LoopConfig's own fields (a template: this header comes before LoopConfig, which uses it).
template <class L>
struct LoopParams {
  static constexpr params::Entry<L> kRows[] = {
      LMPC_PARAM(L, v_ref_mps, "m/s", 0, 80, "cruise cap of the reference speed"),
      LMPC_PARAM(L, mode, "-", 0, 2, "0: lmpc, 1: lmpc-paper, 2: mpc"),
      LMPC_PARAM(L, auto_engage, "-", 0, 1, "engage without VehicleRequest (SIL, benches)"),
      LMPC_PARAM(L, ready_distance_m, "m", 1e-3, kMaxReadyDistance_m, "Ready: reference point this close to the path"),
      LMPC_PARAM(L, ready_heading_rad, "rad", 1e-3, kMaxReadyHeading_rad, "Ready: heading this close to the path's"),
      LMPC_PARAM(L, route_id, "-", 0, 255, "route id reported in ControllerDiag"),
      LMPC_PARAM(L, wait_for_route, "-", 0, 1, "start without a route: Standby until one arrives over CAN"),
      LMPC_PARAM(L, frame_epoch, "-", 0, 15, "GNSS frame epoch of the start-up route (GNSS_Heading.FrameEpoch)"),
  };
};

namespace detail {
inline params::Refusal rule(bool holds, const char* name, double value, double min, double max) {
  return holds ? params::Refusal{} : params::Refusal{"rule", name, "", value, min, max};
}
}  // namespace detail

// Ranges of every table, then the rules between fields.
template <class L>
params::Refusal validateLoopConfig(const L& c) {
  using params::check;
  params::Refusal r = check(c, LoopParams<L>::kRows, "loop");
  if (r.ok()) r = check(c.mpc, params::kMpcParams, "mpc");
  if (r.ok()) r = check(c.supervisor, params::kSupervisorParams, "supervisor");
  if (r.ok()) r = check(c.adaptation, params::kAdaptationParams, "adaptation");
  if (r.ok()) r = check(c.limits, kSafetyLimitParams, "limits");
  const MpcConfig& m = c.mpc;
  const SafetyLimits& l = c.limits;
  const auto d = [](Scalar v) { return static_cast<double>(v); };
  if (r.ok()) r = detail::rule(m.speed_min_mps < m.speed_max_mps, "mpc.speed_min_mps < mpc.speed_max_mps",
                               d(m.speed_min_mps), -20, d(m.speed_max_mps));
  if (r.ok()) r = detail::rule(c.v_ref_mps >= m.speed_min_mps && c.v_ref_mps <= m.speed_max_mps,
                               "loop.v_ref_mps inside [mpc.speed_min_mps, mpc.speed_max_mps]", d(c.v_ref_mps),
                               d(m.speed_min_mps), d(m.speed_max_mps));
  if (r.ok()) r = detail::rule(l.safe_stop_decel_mps2 <= l.decel_max_mps2, "limits.safe_stop_decel_mps2 <= limits.decel_max_mps2",
                               d(l.safe_stop_decel_mps2), 0, d(l.decel_max_mps2));
  if (r.ok()) r = detail::rule(m.steer_max_rad <= l.steer_max_rad, "mpc.steer_max_rad <= limits.steer_max_rad",
                               d(m.steer_max_rad), 0, d(l.steer_max_rad));
  if (r.ok()) r = detail::rule(m.speed_min_mps >= l.speed_min_mps && m.speed_max_mps <= l.speed_max_mps,
                               "mpc speed range inside the limits' (limits.speed_min_mps, limits.speed_max_mps)",
                               d(m.speed_max_mps), d(l.speed_min_mps), d(l.speed_max_mps));
  if (r.ok()) r = detail::rule(m.steer_rate_max_rps <= l.steer_rate_max_rps, "mpc.steer_rate_max_rps <= limits.steer_rate_max_rps",
                               d(m.steer_rate_max_rps), 0, d(l.steer_rate_max_rps));
  if (r.ok()) r = detail::rule(m.accel_max_mps2 <= l.accel_max_mps2, "mpc.accel_max_mps2 <= limits.accel_max_mps2",
                               d(m.accel_max_mps2), 0, d(l.accel_max_mps2));
  if (r.ok()) r = detail::rule(m.decel_max_mps2 <= l.decel_max_mps2, "mpc.decel_max_mps2 <= limits.decel_max_mps2",
                               d(m.decel_max_mps2), 0, d(l.decel_max_mps2));
  const AdaptationParams& a = c.adaptation;
  if (r.ok()) r = detail::rule(!a.steer_offset_stored || std::abs(a.steer_offset_stored_rad) <= a.steer_offset_max_rad,
                               "|adaptation.steer_offset_stored_rad| <= adaptation.steer_offset_max_rad",
                               d(a.steer_offset_stored_rad), -d(a.steer_offset_max_rad), d(a.steer_offset_max_rad));
  return r;
}

}  // namespace lmpc::app
