// Reference route in a fixed-capacity buffer, sampled at a uniform arc-length spacing by the
// route conditioner (control/route_conditioning.hpp): position, heading, curvature and the
// speed profile per sample; interpolation between samples; nearest point with a bounded search
// window. An open route ends at its end points (the projection never extends it); a closed one
// (a lap) wraps around: arc length, projection and sampling continue across the seam.
#pragma once

#include <cstdint>

#include "control/scalar.hpp"

namespace lmpc {

enum class PathStatus : std::uint8_t {
  Ok = 0,
  TooFewPoints,       // fewer than 3 distinct points
  OverCapacity,       // more points than the compile-time capacity
  NonFinite,          // NaN or infinity in a coordinate or a speed
  CurvatureTooTight,  // a radius the steering cannot drive: R < wheelbase / tan(max steering)
  BadSpeed,           // a speed outside [0, 80] m/s, or an invalid profile option
  BadOptions,         // conditioning options out of range (spacing, limits, wheelbase)
  NotLoaded,
  Count
};

constexpr const char* toString(PathStatus s) {
  switch (s) {
    case PathStatus::Ok: return "ok";
    case PathStatus::TooFewPoints: return "too few distinct points (need >= 3)";
    case PathStatus::OverCapacity: return "more points than the route capacity";
    case PathStatus::NonFinite: return "non-finite coordinate or speed";
    case PathStatus::CurvatureTooTight: return "a curve tighter than the steering can drive";
    case PathStatus::BadSpeed: return "speed outside [0, 80] m/s";
    case PathStatus::BadOptions: return "route options out of range";
    case PathStatus::NotLoaded: return "route not loaded";
    case PathStatus::Count: break;
  }
  return "unknown";
}

struct PathSample {
  Scalar x_m = 0, y_m = 0;
  Scalar heading_rad = 0;
  Scalar curvature_1pm = 0;
  Scalar steer_rad = 0;  // atan(L kappa): the steering that keeps a kinematic car on the path
  Scalar s_m = 0;        // arc length (closed routes: in [0, length))
  Scalar speed_mps = 0;  // the route's speed profile here
};

struct PathProjection {
  Scalar s_m = 0;          // arc length of the nearest point (closed routes: in [0, length))
  Scalar lateral_m = 0;    // signed distance, positive to the left of the path direction
  int segment = 0;         // index of the segment's first sample (-1: no candidate)
};

template <int KnotCapacity>
class RouteConditioner;

template <int Capacity>
class ReferencePath {
  static_assert(Capacity >= 3, "a path needs at least 3 points");

 public:
  static constexpr int kCapacity = Capacity;

  int size() const { return n_; }
  bool loaded() const { return n_ >= 3; }
  bool closed() const { return closed_; }
  Scalar spacing_m() const { return ds_; }
  // Open: from the first to the last sample. Closed: once around, back to the first sample.
  Scalar length_m() const { return n_ < 3 ? Scalar(0) : ds_ * static_cast<Scalar>(closed_ ? n_ : n_ - 1); }
  void clear() { n_ = 0; }

  // Samples conditioned elsewhere (RouteConditioner on a bigger machine, a recorded route): n
  // samples spacing_m apart along the route, heading and curvature at each, the speed profile.
  // Refused (and the path left empty) for n outside [3, Capacity], a spacing that is not
  // positive, or a non-finite or negative value.
  PathStatus assign(const Scalar* x_m, const Scalar* y_m, const Scalar* heading_rad, const Scalar* kappa_1pm,
                    const Scalar* v_mps, int n, Scalar spacing_m, bool closed, Scalar wheelbase_m) {
    n_ = 0;
    if (n > Capacity) return PathStatus::OverCapacity;
    if (n < 3) return PathStatus::TooFewPoints;
    if (!(spacing_m > 0) || !(wheelbase_m > 0) || !std::isfinite(spacing_m * wheelbase_m)) return PathStatus::BadOptions;
    for (int i = 0; i < n; ++i) {
      if (!std::isfinite(x_m[i]) || !std::isfinite(y_m[i]) || !std::isfinite(heading_rad[i]) ||
          !std::isfinite(kappa_1pm[i]) || !std::isfinite(v_mps[i]))
        return PathStatus::NonFinite;
      if (v_mps[i] < 0 || v_mps[i] > 80) return PathStatus::BadSpeed;
      x_[i] = x_m[i];
      y_[i] = y_m[i];
      heading_[i] = heading_rad[i];
      tx_[i] = std::cos(heading_rad[i]);
      ty_[i] = std::sin(heading_rad[i]);
      kappa_[i] = kappa_1pm[i];
      v_[i] = v_mps[i];
    }
    ds_ = spacing_m;
    closed_ = closed;
    wheelbase_m_ = wheelbase_m;
    n_ = n;
    return PathStatus::Ok;
  }

  // The samples themselves (tools, tests, the route summary).
  Scalar x(int i) const { return x_[i]; }
  Scalar y(int i) const { return y_[i]; }
  Scalar heading(int i) const { return heading_[i]; }
  Scalar curvature(int i) const { return kappa_[i]; }
  Scalar speed(int i) const { return v_[i]; }

  // Arc length on the route: wrapped into [0, length) on a lap, clamped to [0, length] on an
  // open route (beyond its ends the route holds its end sample).
  Scalar normalize(Scalar s_m) const {
    const Scalar len = length_m();
    if (closed_) {
      Scalar w = std::fmod(s_m, len);
      if (w < 0) w += len;
      return w < len ? w : Scalar(0);
    }
    return clamp(s_m, Scalar(0), len);
  }

  // Interpolated sample at arc length s: position by cubic Hermite through the end samples'
  // positions and headings (exact to O(ds^4) on a smooth road), heading, curvature and speed
  // linearly. An open route's horizon may reach past its ends only where the profile does not
  // stop there: it continues straight along the end heading at the end speed, curvature 0.
  PathSample sampleAt(Scalar s_m) const {
    PathSample out;
    if (n_ < 3 || !std::isfinite(s_m)) return out;
    if (!closed_ && (s_m < 0 || s_m > length_m())) {
      const int e = s_m < 0 ? 0 : n_ - 1;
      const Scalar d = s_m < 0 ? s_m : s_m - length_m();
      out.x_m = x_[e] + d * tx_[e];
      out.y_m = y_[e] + d * ty_[e];
      out.heading_rad = heading_[e];
      out.speed_mps = v_[e];
      out.s_m = s_m < 0 ? Scalar(0) : length_m();
      out.steer_rad = 0;
      return out;
    }
    const Scalar s = normalize(s_m);
    int i = static_cast<int>(s / ds_);
    const int last_seg = closed_ ? n_ - 1 : n_ - 2;
    if (i > last_seg) i = last_seg;
    if (i < 0) i = 0;
    const int j = next(i);
    const Scalar t = clamp((s - ds_ * static_cast<Scalar>(i)) / ds_, Scalar(0), Scalar(1));
    const Scalar t2 = t * t, t3 = t2 * t;
    const Scalar h00 = 2 * t3 - 3 * t2 + 1, h10 = t3 - 2 * t2 + t, h01 = -2 * t3 + 3 * t2, h11 = t3 - t2;
    out.x_m = h00 * x_[i] + h01 * x_[j] + ds_ * (h10 * tx_[i] + h11 * tx_[j]);
    out.y_m = h00 * y_[i] + h01 * y_[j] + ds_ * (h10 * ty_[i] + h11 * ty_[j]);
    out.heading_rad = wrapAngle(heading_[i] + t * wrapAngle(heading_[j] - heading_[i]));
    out.curvature_1pm = kappa_[i] + t * (kappa_[j] - kappa_[i]);
    out.speed_mps = v_[i] + t * (v_[j] - v_[i]);
    out.s_m = s;
    out.steer_rad = std::atan(wheelbase_m_ * out.curvature_1pm);
    return out;
  }

  // Nearest point on the chords between samples, searching `window` segments either side of
  // `hint_segment` (wrapping on a lap). With a direction (dir_x, dir_y) != 0 only segments running
  // within 90 deg of it are candidates (none: segment -1). Open routes: the nearest point of the
  // first or last segment is at most its end point.
  PathProjection project(Scalar x_m, Scalar y_m, int hint_segment, int window, Scalar dir_x = 0,
                         Scalar dir_y = 0) const {
    PathProjection best;
    if (n_ < 3) return best;
    const int segs = closed_ ? n_ : n_ - 1;
    int lo = hint_segment - window, hi = hint_segment + window;
    if (hi - lo + 1 >= segs) {
      lo = 0;
      hi = segs - 1;
    } else if (!closed_) {
      if (lo < 0) lo = 0;
      if (hi > segs - 1) hi = segs - 1;
      if (lo > hi) lo = hi;
    }
    Scalar best_d2 = -1, best_t = 0, best_cross = 0;
    const bool directed = dir_x != 0 || dir_y != 0;
    if (directed) best.segment = -1;
    int i = closed_ ? wrapIndex(lo) : lo;  // segment i runs from sample i to sample j
    for (int k = lo; k <= hi; ++k) {
      const int j = i + 1 < n_ ? i + 1 : 0;  // open routes never reach their last sample here
      const Scalar ex = x_[j] - x_[i], ey = y_[j] - y_[i];
      if (!directed || ex * dir_x + ey * dir_y > 0) {
        const Scalar len2 = ex * ex + ey * ey;
        const Scalar t = clamp(((x_m - x_[i]) * ex + (y_m - y_[i]) * ey) / len2, Scalar(0), Scalar(1));
        const Scalar px = x_[i] + t * ex, py = y_[i] + t * ey;
        const Scalar d2 = (x_m - px) * (x_m - px) + (y_m - py) * (y_m - py);
        if (best_d2 < 0 || d2 < best_d2) {
          best_d2 = d2;
          best.segment = i;
          best_t = t;
          best_cross = ex * (y_m - py) - ey * (x_m - px);
        }
      }
      i = j;
    }
    if (best_d2 >= 0) {  // arc length and distance of the winner only
      best.s_m = normalize(ds_ * (static_cast<Scalar>(best.segment) + best_t));
      best.lateral_m = (best_cross >= 0 ? 1 : -1) * std::sqrt(best_d2);
    }
    return best;
  }

  PathProjection projectGlobal(Scalar x_m, Scalar y_m) const { return project(x_m, y_m, 0, n_); }

  // Nearest point among the segments that run within 90 deg of the heading: where the path
  // passes the car twice (a crossing, a road back alongside), the branch the car drives along,
  // not the one across or against it. Falls back to projectGlobal() when no segment qualifies.
  PathProjection projectGlobal(Scalar x_m, Scalar y_m, Scalar heading_rad) const {
    const PathProjection along = project(x_m, y_m, 0, n_, std::cos(heading_rad), std::sin(heading_rad));
    return along.segment >= 0 ? along : projectGlobal(x_m, y_m);
  }

 private:
  template <int>
  friend class RouteConditioner;

  int next(int i) const { return i + 1 < n_ ? i + 1 : (closed_ ? 0 : n_ - 1); }
  int wrapIndex(int k) const {
    const int m = k % n_;
    return m < 0 ? m + n_ : m;
  }

  Scalar x_[Capacity] = {}, y_[Capacity] = {};
  Scalar heading_[Capacity] = {}, kappa_[Capacity] = {}, v_[Capacity] = {};
  Scalar tx_[Capacity] = {}, ty_[Capacity] = {};  // cos, sin of the heading: no trigonometry per sample
  Scalar ds_ = 1;
  Scalar wheelbase_m_ = 0;
  bool closed_ = false;
  int n_ = 0;
};

}  // namespace lmpc
