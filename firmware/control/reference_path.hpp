// Reference path in a fixed-capacity buffer: arc length, heading, curvature, reference
// steering atan(L kappa), nearest point with a bounded search window.
#pragma once

#include <cstdint>

#include "control/scalar.hpp"

namespace lmpc {

enum class PathStatus : std::uint8_t {
  Ok = 0,
  TooFewPoints,    // fewer than 3 points: no curvature
  OverCapacity,    // more points than the compile-time capacity
  NonFinite,       // NaN or infinity in a coordinate
  DuplicatePoint,  // two consecutive points closer than kMinSpacing_m
  NotLoaded,
};

constexpr const char* toString(PathStatus s) {
  switch (s) {
    case PathStatus::Ok: return "ok";
    case PathStatus::TooFewPoints: return "too few points (need >= 3)";
    case PathStatus::OverCapacity: return "more points than the path capacity";
    case PathStatus::NonFinite: return "non-finite coordinate";
    case PathStatus::DuplicatePoint: return "duplicate consecutive point";
    case PathStatus::NotLoaded: return "path not loaded";
  }
  return "unknown";
}

struct PathSample {
  Scalar x_m = 0, y_m = 0;
  Scalar heading_rad = 0;
  Scalar curvature_1pm = 0;
  Scalar steer_rad = 0;  // atan(L kappa): the steering that keeps a kinematic car on the path
  Scalar s_m = 0;
};

struct PathProjection {
  Scalar s_m = 0;          // arc length of the nearest point
  Scalar lateral_m = 0;    // signed distance, positive to the left of the path direction
  int segment = 0;         // index of the segment's first point
};

template <int Capacity>
class ReferencePath {
  static_assert(Capacity >= 3, "a path needs at least 3 points");

 public:
  static constexpr int kCapacity = Capacity;
  static constexpr Scalar kMinSpacing_m = static_cast<Scalar>(1e-3);

  // Loads a polyline; on any error the previous path is discarded and size() is 0.
  PathStatus load(const Scalar* x_m, const Scalar* y_m, int n, Scalar wheelbase_m) {
    n_ = 0;
    if (n > Capacity) return PathStatus::OverCapacity;
    if (n < 3) return PathStatus::TooFewPoints;
    for (int i = 0; i < n; ++i) {
      if (!std::isfinite(x_m[i]) || !std::isfinite(y_m[i])) return PathStatus::NonFinite;
    }
    for (int i = 0; i < n; ++i) {
      x_[i] = x_m[i];
      y_[i] = y_m[i];
      if (i == 0) {
        s_[0] = 0;
        continue;
      }
      const Scalar ds = std::hypot(x_[i] - x_[i - 1], y_[i] - y_[i - 1]);
      if (!(ds >= kMinSpacing_m)) return PathStatus::DuplicatePoint;
      s_[i] = s_[i - 1] + ds;
      // A segment short against the arc length before it can vanish in the sum (1 mm at 16 km
      // in float), or the sum overflow; sampleAt() would then divide by a zero-length segment.
      if (!std::isfinite(s_[i])) return PathStatus::NonFinite;
      if (!(s_[i] > s_[i - 1])) return PathStatus::DuplicatePoint;
    }
    // Heading from central differences; curvature from the circle through three points.
    for (int i = 0; i < n; ++i) {
      const int a = i == 0 ? 0 : i - 1;
      const int b = i == n - 1 ? n - 1 : i + 1;
      heading_[i] = std::atan2(y_[b] - y_[a], x_[b] - x_[a]);
      const int c0 = i == 0 ? 0 : (i == n - 1 ? n - 3 : i - 1);
      kappa_[i] = circleCurvature(c0);
      if (!std::isfinite(kappa_[i])) return PathStatus::NonFinite;  // products overflow near 1e150 m
    }
    wheelbase_m_ = wheelbase_m;
    n_ = n;
    return PathStatus::Ok;
  }

  int size() const { return n_; }
  bool loaded() const { return n_ >= 3; }
  Scalar length_m() const { return n_ > 0 ? s_[n_ - 1] : 0; }

  // Interpolated sample at arc length s; beyond the ends the path is extended straight.
  PathSample sampleAt(Scalar s_m) const {
    PathSample out;
    if (n_ < 3) return out;
    const int i = segmentAt(s_m);
    const Scalar ds = s_[i + 1] - s_[i];
    const Scalar t = (s_m - s_[i]) / ds;
    if (t < 0 || t > 1) {  // straight extension along the end heading
      const int e = t < 0 ? 0 : n_ - 1;
      const Scalar d = s_m - s_[e];
      out.heading_rad = heading_[e];
      out.x_m = x_[e] + d * std::cos(heading_[e]);
      out.y_m = y_[e] + d * std::sin(heading_[e]);
      out.curvature_1pm = 0;
    } else {
      out.x_m = x_[i] + t * (x_[i + 1] - x_[i]);
      out.y_m = y_[i] + t * (y_[i + 1] - y_[i]);
      out.heading_rad = wrapAngle(heading_[i] + t * wrapAngle(heading_[i + 1] - heading_[i]));
      out.curvature_1pm = kappa_[i] + t * (kappa_[i + 1] - kappa_[i]);
    }
    out.s_m = s_m;
    out.steer_rad = std::atan(wheelbase_m_ * out.curvature_1pm);
    return out;
  }

  // Nearest point, searching `window` segments either side of `hint_segment`. With a direction
  // (dir_x, dir_y) != 0 only segments running within 90 deg of it are candidates (none: no
  // projection, segment -1).
  PathProjection project(Scalar x_m, Scalar y_m, int hint_segment, int window, Scalar dir_x = 0,
                         Scalar dir_y = 0) const {
    PathProjection best;
    if (n_ < 3) return best;
    int lo = hint_segment - window;
    int hi = hint_segment + window;
    if (lo < 0) lo = 0;
    if (hi > n_ - 2) hi = n_ - 2;
    if (lo > hi) lo = hi;
    Scalar best_d2 = -1;
    const bool directed = dir_x != 0 || dir_y != 0;
    if (directed) best.segment = -1;
    for (int i = lo; i <= hi; ++i) {
      const Scalar ex = x_[i + 1] - x_[i], ey = y_[i + 1] - y_[i];
      if (directed && !(ex * dir_x + ey * dir_y > 0)) continue;
      const Scalar len2 = ex * ex + ey * ey;
      Scalar t = ((x_m - x_[i]) * ex + (y_m - y_[i]) * ey) / len2;
      // The end segments extend straight, so a car past the ends still projects sensibly.
      const Scalar t_lo = i == 0 ? -1e9 : 0, t_hi = i == n_ - 2 ? 1e9 : 1;
      t = clamp(t, t_lo, t_hi);
      const Scalar px = x_[i] + t * ex, py = y_[i] + t * ey;
      const Scalar d2 = (x_m - px) * (x_m - px) + (y_m - py) * (y_m - py);
      if (best_d2 < 0 || d2 < best_d2) {
        best_d2 = d2;
        best.segment = i;
        best.s_m = s_[i] + t * std::sqrt(len2);
        const Scalar cross = ex * (y_m - py) - ey * (x_m - px);
        best.lateral_m = (cross >= 0 ? 1 : -1) * std::sqrt(d2);
      }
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
  // Segment [i, i+1] that holds s (clamped to the first/last segment), by bisection.
  int segmentAt(Scalar s_m) const {
    int lo = 0, hi = n_ - 2;
    while (lo < hi) {  // at most log2(Capacity) iterations
      const int mid = (lo + hi + 1) / 2;
      if (s_[mid] <= s_m) lo = mid; else hi = mid - 1;
    }
    return lo;
  }

  Scalar circleCurvature(int i) const {
    const Scalar ax = x_[i + 1] - x_[i], ay = y_[i + 1] - y_[i];
    const Scalar bx = x_[i + 2] - x_[i + 1], by = y_[i + 2] - y_[i + 1];
    const Scalar cx = x_[i + 2] - x_[i], cy = y_[i + 2] - y_[i];
    const Scalar denom = std::hypot(ax, ay) * std::hypot(bx, by) * std::hypot(cx, cy);
    return denom > 0 ? 2 * (ax * by - ay * bx) / denom : 0;
  }

  Scalar x_[Capacity] = {}, y_[Capacity] = {}, s_[Capacity] = {};
  Scalar heading_[Capacity] = {}, kappa_[Capacity] = {};
  Scalar wheelbase_m_ = 0;
  int n_ = 0;
};

}  // namespace lmpc
