// A measured pose moved forward over its age to the control step's instant (docs/integration.md,
// "Timing contract"): rigid-body motion at a constant speed and yaw rate, in closed form.
#pragma once

#include <cmath>

#include "control/bicycle.hpp"
#include "control/scalar.hpp"

namespace lmpc {

// Ages below this are used as they are: a CAN frame of 8 data bytes takes about 250 us on a
// 500 kbit/s bus, so no receive stamp places a measurement more finely than that (at 30 m/s,
// 7.5 mm along the track and a lateral share of that times the heading error).
inline constexpr Scalar kMinPropagationAge_s = static_cast<Scalar>(250e-6);

// sin(u) / u, with its series near 0 (exact to rounding for |u| < 1e-3).
inline Scalar sincOf(Scalar u) {
  if (std::fabs(u) < static_cast<Scalar>(1e-3)) return 1 - u * u / 6;
  return std::sin(u) / u;
}

// The pose of a body point point_m ahead of the rear axle (the GNSS antenna) after age_s, when
// the rear axle moves at speed_mps along the heading and the body turns at yaw_rate_rps, both
// constant: the rear axle runs along the chord of its arc, the point keeps its place on the body.
// Exact for that motion (no sideslip); a non-finite speed or yaw rate returns the pose unchanged,
// as does an age below kMinPropagationAge_s or a non-positive one.
inline State propagatePose(const State& pose_at_point, Scalar point_m, Scalar speed_mps, Scalar yaw_rate_rps,
                           Scalar age_s) {
  if (!(age_s >= kMinPropagationAge_s) || !std::isfinite(speed_mps) || !std::isfinite(yaw_rate_rps)) {
    return pose_at_point;
  }
  const State r0 = rearAxleFromPoint(pose_at_point, point_m);
  const Scalar turn = yaw_rate_rps * age_s;
  const Scalar chord = speed_mps * age_s * sincOf(turn / 2);  // chord of the rear axle's arc
  const Scalar mid = r0(kPhi) + turn / 2;
  const State r1(r0(kX) + chord * std::cos(mid), r0(kY) + chord * std::sin(mid), wrapAngle(r0(kPhi) + turn));
  return pointFromRearAxle(r1, point_m);
}

}  // namespace lmpc
