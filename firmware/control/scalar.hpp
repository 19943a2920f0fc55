// Scalar type and small numeric helpers shared by the whole control core.
#pragma once

#include <cmath>
#include <cstdint>

#ifndef LMPC_SCALAR
#define LMPC_SCALAR double
#endif

namespace lmpc {

// One alias for every floating-point quantity; a float build targets single-precision FPUs.
using Scalar = LMPC_SCALAR;

constexpr Scalar kPi = static_cast<Scalar>(3.14159265358979323846);

constexpr Scalar degToRad(Scalar deg) { return deg * kPi / static_cast<Scalar>(180); }
constexpr Scalar radToDeg(Scalar rad) { return rad * static_cast<Scalar>(180) / kPi; }

// Wraps an angle to (-pi, pi]; bounded work for any finite input, and no fmod in the common
// case of an angle already in range or one turn off (the condensing loop calls it per step).
inline Scalar wrapAngle(Scalar a_rad) {
  if (!std::isfinite(a_rad) || (a_rad <= kPi && a_rad > -kPi)) return a_rad;
  const Scalar two_pi = 2 * kPi;
  if (std::abs(a_rad) > 4 * kPi) a_rad = std::fmod(a_rad, two_pi);
  for (int i = 0; i < 3 && a_rad > kPi; ++i) a_rad -= two_pi;
  for (int i = 0; i < 3 && a_rad <= -kPi; ++i) a_rad += two_pi;
  return a_rad;
}

inline bool allFinite(const Scalar* v, int n) {
  for (int i = 0; i < n; ++i)
    if (!std::isfinite(v[i])) return false;
  return true;
}

inline Scalar clamp(Scalar v, Scalar lo, Scalar hi) { return v < lo ? lo : (v > hi ? hi : v); }

}  // namespace lmpc
