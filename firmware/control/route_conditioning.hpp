// Route conditioning at load time (not in the control step): raw points as a map tool exports
// them -> a smooth curve -> uniform arc-length samples with heading, curvature and a speed
// profile (docs/routes.md). The same road given densely (rounded to cm), at 1 m, 5 m or 10 m
// spacing gives the same reference:
//  1. consecutive points closer than 1 mm are dropped; a lap is detected when the gap from the
//     last point to the first is at most 1.5 median spacings;
//  2. knots: the points themselves when they are at least `smoothing_m` apart; denser input is
//     averaged over windows of `smoothing_m` of its own arc length (rounding noise averages
//     out; the average's inward shift, smoothing^2 / 24R on a radius R, 1.5 cm at 11 m, is
//     taken back by one step of the second difference);
//  3. an interpolating cubic spline through the knots (parabolic run-out at the ends of an open
//     route, periodic on a lap), parameterised by chord length;
//  4. samples every ~spacing_m of the spline's own arc length; heading and curvature from its
//     derivatives, never from three raw points;
//  5. the speed profile (constant, curvature-limited or from the file), then forward and
//     backward passes for the acceleration and deceleration limits; an open route ends at 0
//     (unless stop_at_end is off).
// Memory: the conditioner's scratch is sized by KnotCapacity at compile time (10 arrays of
// KnotCapacity + 1 scalars); nothing else.
#pragma once

#include <algorithm>
#include <cstdint>

#include "control/reference_path.hpp"

namespace lmpc {

enum class ClosedMode : std::uint8_t { Auto = 0, Closed = 1, Open = 2 };
enum class SpeedProfile : std::uint8_t { Constant = 0, Curvature = 1, File = 2 };

constexpr const char* toString(ClosedMode m) {
  return m == ClosedMode::Auto ? "auto" : (m == ClosedMode::Closed ? "yes" : "no");
}
constexpr const char* toString(SpeedProfile p) {
  return p == SpeedProfile::Constant ? "const" : (p == SpeedProfile::Curvature ? "curvature" : "file");
}

struct RouteOptions {
  ClosedMode closed = ClosedMode::Auto;
  SpeedProfile profile = SpeedProfile::Constant;
  Scalar cruise_mps = 30;  // Constant: the speed; Curvature: the cap on straights; File: unused
  Scalar lat_accel_max_mps2 = 4;  // Curvature: v <= sqrt(a_lat / |kappa|)
  Scalar accel_max_mps2 = static_cast<Scalar>(0.5);
  Scalar decel_max_mps2 = static_cast<Scalar>(0.5);
  bool stop_at_end = true;  // open routes: the speed ramps to 0 at the last point
  Scalar wheelbase_m = static_cast<Scalar>(2.6);
  Scalar steer_max_rad = degToRad(25);  // tighter curves than wheelbase / tan(this) are refused
  Scalar spacing_m = static_cast<Scalar>(0.5);  // target sample spacing (longer routes: coarser)
  Scalar smoothing_m = 2;  // knot spacing for dense input (0: the points are the knots)
};

struct RouteInput {
  const Scalar* x_m = nullptr;
  const Scalar* y_m = nullptr;
  const Scalar* v_mps = nullptr;  // may be null unless the profile is File
  int n = 0;
};

struct RouteReport {
  PathStatus status = PathStatus::NotLoaded;
  int index = -1;              // input point of a NonFinite / BadSpeed / OverCapacity refusal
  int points_in = 0;           // points given
  int duplicates_dropped = 0;  // consecutive points closer than 1 mm
  int knots = 0;
  int samples = 0;
  bool closed = false;
  Scalar median_spacing_m = 0, closing_gap_m = 0;
  Scalar length_m = 0, spacing_m = 0;
  Scalar max_curvature_1pm = 0;  // signed, the largest |kappa|, and where
  Scalar max_curvature_s_m = 0, max_curvature_x_m = 0, max_curvature_y_m = 0;
  Scalar curvature_limit_1pm = 0;  // tan(steer_max) / wheelbase
  Scalar speed_min_mps = 0, speed_max_mps = 0;
};

// The options of a route for a car with this wheelbase and steering limit (the curvature check).
inline RouteOptions makeRouteOptions(ClosedMode closed, SpeedProfile profile, Scalar cruise_mps,
                                     Scalar lat_accel_max_mps2, Scalar accel_max_mps2, Scalar decel_max_mps2,
                                     Scalar wheelbase_m, Scalar steer_max_rad) {
  RouteOptions o;
  o.closed = closed;
  o.profile = profile;
  o.cruise_mps = cruise_mps;
  o.lat_accel_max_mps2 = lat_accel_max_mps2;
  o.accel_max_mps2 = accel_max_mps2;
  o.decel_max_mps2 = decel_max_mps2;
  o.wheelbase_m = wheelbase_m;
  o.steer_max_rad = steer_max_rad;
  return o;
}

inline bool routeOptionsValid(const RouteOptions& o) {
  auto in = [](Scalar v, Scalar lo, Scalar hi) { return std::isfinite(v) && v >= lo && v <= hi; };
  return in(o.cruise_mps, 0, 80) && in(o.lat_accel_max_mps2, static_cast<Scalar>(0.1), 20) &&
         in(o.accel_max_mps2, static_cast<Scalar>(0.01), 10) && in(o.decel_max_mps2, static_cast<Scalar>(0.01), 10) &&
         in(o.wheelbase_m, static_cast<Scalar>(0.5), 10) && in(o.steer_max_rad, static_cast<Scalar>(0.01), static_cast<Scalar>(1.2)) &&
         in(o.spacing_m, static_cast<Scalar>(0.05), 10) && in(o.smoothing_m, 0, 20);
}

template <int KnotCapacity>
class RouteConditioner {
  static_assert(KnotCapacity >= 4, "a route needs at least 4 knots of scratch");

 public:
  RouteConditioner() = default;
  RouteConditioner(const RouteConditioner&) = delete;  // its pointers name its own arrays
  RouteConditioner& operator=(const RouteConditioner&) = delete;

  static constexpr int kCapacity = KnotCapacity;
  static constexpr Scalar kMinSpacing_m = static_cast<Scalar>(1e-3);
  static constexpr Scalar kClosedGapFactor = static_cast<Scalar>(1.5);
  // File speeds inside a route are at least this: a 0 would park the reference there for ever.
  static constexpr Scalar kMinInteriorSpeed_mps = static_cast<Scalar>(0.5);

  // On any refusal `out` is left empty (size() 0) and the report names the cause.
  template <int Cap>
  RouteReport condition(const RouteInput& in, const RouteOptions& o, ReferencePath<Cap>& out) {
    RouteReport r;
    out.clear();
    r.points_in = in.n;
    if (!routeOptionsValid(o) || in.x_m == nullptr || in.y_m == nullptr ||
        (o.profile == SpeedProfile::File && in.v_mps == nullptr)) {
      r.status = PathStatus::BadOptions;
      return r;
    }
    r.curvature_limit_1pm = std::tan(o.steer_max_rad) / o.wheelbase_m;
    if (!readPoints(in, o, r)) return r;
    if (!makeKnots(o, r)) return r;
    solveSpline();
    arcLengths();
    sample(o, r, out);
    if (r.status != PathStatus::Ok) return r;
    speedProfile(o, out);
    r.speed_min_mps = out.v_[0];
    r.speed_max_mps = out.v_[0];
    for (int j = 1; j < out.n_; ++j) {
      r.speed_min_mps = std::min(r.speed_min_mps, out.v_[j]);
      r.speed_max_mps = std::max(r.speed_max_mps, out.v_[j]);
    }
    return r;
  }

 private:
  static constexpr int K = KnotCapacity + 1;  // + the closing knot of a lap

  // Step 1: the raw points (deduplicated) into rx_, ry_, rv_, their chord arc length into rs_.
  bool readPoints(const RouteInput& in, const RouteOptions& o, RouteReport& r) {
    if (in.n > KnotCapacity) {
      r.status = PathStatus::OverCapacity;
      r.index = in.n;
      return false;
    }
    m_ = 0;
    for (int i = 0; i < in.n; ++i) {
      const Scalar x = in.x_m[i], y = in.y_m[i];
      const Scalar v = in.v_mps != nullptr ? in.v_mps[i] : o.cruise_mps;
      if (!std::isfinite(x) || !std::isfinite(y) || !std::isfinite(v)) {
        r.status = PathStatus::NonFinite;
        r.index = i;
        return false;
      }
      if (in.v_mps != nullptr && (v < 0 || v > 80)) {
        r.status = PathStatus::BadSpeed;
        r.index = i;
        return false;
      }
      if (m_ > 0 && std::hypot(x - rx_[m_ - 1], y - ry_[m_ - 1]) < kMinSpacing_m) {
        ++r.duplicates_dropped;
        continue;
      }
      rx_[m_] = x;
      ry_[m_] = y;
      rv_[m_] = v;
      rs_[m_] = m_ == 0 ? Scalar(0) : rs_[m_ - 1] + std::hypot(x - rx_[m_ - 1], y - ry_[m_ - 1]);
      if (!std::isfinite(rs_[m_])) {
        r.status = PathStatus::NonFinite;
        r.index = i;
        return false;
      }
      ++m_;
    }
    if (m_ < 3) {
      r.status = PathStatus::TooFewPoints;
      return false;
    }
    for (int i = 0; i + 1 < m_; ++i) h_[i] = rs_[i + 1] - rs_[i];  // scratch for the median
    std::nth_element(h_, h_ + (m_ - 1) / 2, h_ + (m_ - 1));
    r.median_spacing_m = h_[(m_ - 1) / 2];
    r.closing_gap_m = std::hypot(rx_[m_ - 1] - rx_[0], ry_[m_ - 1] - ry_[0]);
    closed_ = o.closed == ClosedMode::Closed ||
              (o.closed == ClosedMode::Auto && r.closing_gap_m <= kClosedGapFactor * r.median_spacing_m);
    if (closed_ && r.closing_gap_m < kMinSpacing_m) {  // the file repeats its first point at the end
      --m_;
      ++r.duplicates_dropped;
      r.closing_gap_m = std::hypot(rx_[m_ - 1] - rx_[0], ry_[m_ - 1] - ry_[0]);
    }
    if (m_ < (closed_ ? 4 : 3)) {
      r.status = PathStatus::TooFewPoints;
      return false;
    }
    // A lap's closing segment: the first point again, one chord after the last.
    rx_[m_] = rx_[0];
    ry_[m_] = ry_[0];
    rv_[m_] = rv_[0];
    rs_[m_] = rs_[m_ - 1] + r.closing_gap_m;
    raw_len_ = closed_ ? rs_[m_] : rs_[m_ - 1];
    r.closed = closed_;
    return true;
  }

  // Step 2: knots px_, py_, pv_ (nk_ of them).
  bool makeKnots(const RouteOptions& o, RouteReport& r) {
    const Scalar h = o.smoothing_m;
    if (h <= 0 || r.median_spacing_m >= h) {
      nk_ = m_;
      for (int i = 0; i < m_; ++i) {
        px_[i] = rx_[i];
        py_[i] = ry_[i];
        pv_[i] = rv_[i];
      }
    } else {
      prefixIntegrals();
      int count = static_cast<int>(std::lround(raw_len_ / h));
      nk_ = closed_ ? std::max(count, 4) : std::max(count, 2) + 1;
      if (nk_ > KnotCapacity) nk_ = KnotCapacity;
      const Scalar step = raw_len_ / static_cast<Scalar>(closed_ ? nk_ : nk_ - 1);
      for (int k = 0; k < nk_; ++k) {
        const Scalar s = step * static_cast<Scalar>(k);
        Scalar w = step / 2;  // half window; an open route keeps its exact end points
        if (!closed_) w = std::min(w, std::min(s, raw_len_ - s));
        if (w > kMinSpacing_m) {
          Scalar ax, ay, bx, by;
          prefixAt(s - w, ax, ay);
          prefixAt(s + w, bx, by);
          px_[k] = (bx - ax) / (2 * w);
          py_[k] = (by - ay) / (2 * w);
        } else {
          pointAt(s, px_[k], py_[k]);
        }
        Scalar vx, vy;
        pv_[k] = pointAt(s, vx, vy);
      }
      // A window average of a curve lies h^2/24 p'' inside it; one step of the opposite second
      // difference takes that back to O(h^4) (the window is the knot step, so the factor is
      // 1/24 and noise is hardly amplified). Kept in h_ first: each correction reads the
      // uncorrected neighbours.
      const int first = closed_ ? 0 : 1, last = closed_ ? nk_ - 1 : nk_ - 2;
      for (int pass = 0; pass < 2; ++pass) {
        Scalar* p = pass == 0 ? px_ : py_;
        for (int k = first; k <= last; ++k) {
          const int a = k == 0 ? nk_ - 1 : k - 1, b = k + 1 < nk_ ? k + 1 : 0;
          h_[k] = p[k] - (p[a] - 2 * p[k] + p[b]) / 24;
        }
        for (int k = first; k <= last; ++k) p[k] = h_[k];
      }
    }
    for (int k = 1; k < nk_; ++k) {
      if (std::hypot(px_[k] - px_[k - 1], py_[k] - py_[k - 1]) < kMinSpacing_m) {
        r.status = PathStatus::TooFewPoints;  // averaging collapsed the route (shorter than the window)
        return false;
      }
    }
    r.knots = nk_;
    // Chords between knots: h_[k] from knot k to k + 1 (a lap: h_[nk-1] closes it).
    const int segs = closed_ ? nk_ : nk_ - 1;
    for (int k = 0; k < segs; ++k) {
      const int j = k + 1 < nk_ ? k + 1 : 0;
      h_[k] = std::hypot(px_[j] - px_[k], py_[j] - py_[k]);
    }
    return true;
  }

  // Integral of the raw polyline over arc length from 0 to each vertex (trapezoid: exact).
  void prefixIntegrals() {
    ix_[0] = iy_[0] = 0;
    const int last = closed_ ? m_ : m_ - 1;
    for (int i = 0; i < last; ++i) {
      const Scalar d = rs_[i + 1] - rs_[i];
      ix_[i + 1] = ix_[i] + d * (rx_[i] + rx_[i + 1]) / 2;
      iy_[i + 1] = iy_[i] + d * (ry_[i] + ry_[i + 1]) / 2;
    }
  }

  // Raw segment holding s in [0, raw_len_] (bisection).
  int rawSegment(Scalar s) const {
    int lo = 0, hi = (closed_ ? m_ : m_ - 1) - 1;
    while (lo < hi) {
      const int mid = (lo + hi + 1) / 2;
      if (rs_[mid] <= s) lo = mid; else hi = mid - 1;
    }
    return lo;
  }

  // The raw polyline at arc length s (clamped to it): position, and the speed column's value.
  Scalar pointAt(Scalar s, Scalar& x, Scalar& y) const {
    s = clamp(s, Scalar(0), raw_len_);
    const int i = rawSegment(s);
    const Scalar d = rs_[i + 1] - rs_[i];
    const Scalar t = d > 0 ? (s - rs_[i]) / d : Scalar(0);
    x = rx_[i] + t * (rx_[i + 1] - rx_[i]);
    y = ry_[i] + t * (ry_[i + 1] - ry_[i]);
    return rv_[i] + t * (rv_[i + 1] - rv_[i]);
  }

  // Integral of the polyline from 0 to s; on a lap s may lie a window outside [0, length).
  void prefixAt(Scalar s, Scalar& ix, Scalar& iy) const {
    Scalar base_x = 0, base_y = 0;
    if (closed_) {
      if (s < 0) {
        s += raw_len_;
        base_x = -ix_[m_];
        base_y = -iy_[m_];
      } else if (s > raw_len_) {
        s -= raw_len_;
        base_x = ix_[m_];
        base_y = iy_[m_];
      }
    }
    s = clamp(s, Scalar(0), raw_len_);
    const int i = rawSegment(s);
    const Scalar d = s - rs_[i];
    Scalar x, y;
    pointAt(s, x, y);
    ix = base_x + ix_[i] + d * (rx_[i] + x) / 2;
    iy = base_y + iy_[i] + d * (ry_[i] + y) / 2;
  }

  // Step 3: second derivatives mx_, my_ of x(t), y(t) at the knots (tridiagonal; cyclic on a
  // lap by Sherman-Morrison), both coordinates in one sweep.
  void solveSpline() {
    const int n = nk_;
    if (!closed_) {
      // Unknowns 1..n-2: h[i-1] M[i-1] + 2 (h[i-1] + h[i]) M[i] + h[i] M[i+1] = rhs[i], with
      // parabolic run-out ends (M[0] = M[1], M[n-1] = M[n-2]): a route that ends in a curve
      // keeps its curvature to the end (natural ends would force it to zero there).
      Scalar prev_c = 0, prev_x = 0, prev_y = 0;
      for (int i = 1; i <= n - 2; ++i) {
        const Scalar a = i > 1 ? h_[i - 1] : Scalar(0);
        const Scalar b = 2 * (h_[i - 1] + h_[i]) + (i == 1 ? h_[0] : Scalar(0)) + (i == n - 2 ? h_[n - 2] : Scalar(0));
        const Scalar c = i < n - 2 ? h_[i] : Scalar(0);
        const Scalar den = b - a * prev_c;
        cp_[i] = c / den;
        mx_[i] = (rhs(px_, i) - a * prev_x) / den;
        my_[i] = (rhs(py_, i) - a * prev_y) / den;
        prev_c = cp_[i];
        prev_x = mx_[i];
        prev_y = my_[i];
      }
      for (int i = n - 3; i >= 1; --i) {
        mx_[i] -= cp_[i] * mx_[i + 1];
        my_[i] -= cp_[i] * my_[i + 1];
      }
      mx_[0] = mx_[1];
      my_[0] = my_[1];
      mx_[n - 1] = mx_[n - 2];
      my_[n - 1] = my_[n - 2];
      return;
    }
    // Lap: row i has h[i-1] M[i-1] + 2 (h[i-1] + h[i]) M[i] + h[i] M[i+1], indices mod n.
    // Corners: A[0][n-1] = beta = h[n-1], A[n-1][0] = alpha = h[n-1]; gamma = -b0.
    const Scalar alpha = h_[n - 1], beta = h_[n - 1];
    const Scalar gamma = -2 * (h_[n - 1] + h_[0]);
    Scalar prev_c = 0, prev_x = 0, prev_y = 0, prev_z = 0;
    for (int i = 0; i < n; ++i) {
      const int im = i == 0 ? n - 1 : i - 1;
      const Scalar a = i == 0 ? Scalar(0) : h_[im];
      Scalar b = 2 * (h_[im] + h_[i]);
      if (i == 0) b -= gamma;
      if (i == n - 1) b -= alpha * beta / gamma;
      const Scalar c = i == n - 1 ? Scalar(0) : h_[i];
      const Scalar den = b - a * prev_c;
      const Scalar u = i == 0 ? gamma : (i == n - 1 ? alpha : Scalar(0));
      cp_[i] = c / den;
      mx_[i] = (rhs(px_, i) - a * prev_x) / den;
      my_[i] = (rhs(py_, i) - a * prev_y) / den;
      z_[i] = (u - a * prev_z) / den;
      prev_c = cp_[i];
      prev_x = mx_[i];
      prev_y = my_[i];
      prev_z = z_[i];
    }
    for (int i = n - 2; i >= 0; --i) {
      mx_[i] -= cp_[i] * mx_[i + 1];
      my_[i] -= cp_[i] * my_[i + 1];
      z_[i] -= cp_[i] * z_[i + 1];
    }
    const Scalar den = 1 + z_[0] + beta * z_[n - 1] / gamma;
    const Scalar fx = (mx_[0] + beta * mx_[n - 1] / gamma) / den;
    const Scalar fy = (my_[0] + beta * my_[n - 1] / gamma) / den;
    for (int i = 0; i < n; ++i) {
      mx_[i] -= fx * z_[i];
      my_[i] -= fy * z_[i];
    }
  }

  Scalar rhs(const Scalar* p, int i) const {
    const int n = nk_;
    const int im = i == 0 ? n - 1 : i - 1, ip = i + 1 < n ? i + 1 : 0;
    return 6 * ((p[ip] - p[i]) / h_[i] - (p[i] - p[im]) / h_[im]);
  }

  // The spline on knot interval k at local parameter t in [0, h_[k]]: position and derivatives.
  struct Eval { Scalar x, y, dx, dy, ddx, ddy; };
  Eval eval(int k, Scalar t) const {
    const int j = k + 1 < nk_ ? k + 1 : 0;
    const Scalar h = h_[k], u = h - t;
    Eval e;
    auto one = [&](const Scalar* p, const Scalar* m, Scalar& v, Scalar& d, Scalar& dd) {
      const Scalar ca = p[k] / h - m[k] * h / 6, cb = p[j] / h - m[j] * h / 6;
      v = m[k] * u * u * u / (6 * h) + m[j] * t * t * t / (6 * h) + ca * u + cb * t;
      d = -m[k] * u * u / (2 * h) + m[j] * t * t / (2 * h) - ca + cb;
      dd = m[k] * u / h + m[j] * t / h;
    };
    one(px_, mx_, e.x, e.dx, e.ddx);
    one(py_, my_, e.y, e.dy, e.ddy);
    return e;
  }

  Scalar speedOf(int k, Scalar t) const {  // |r'(t)|
    const Eval e = eval(k, t);
    return std::hypot(e.dx, e.dy);
  }

  // Arc length of interval k from 0 to t (5-point Gauss-Legendre).
  Scalar arc(int k, Scalar t) const {
    static constexpr Scalar kNode[5] = {static_cast<Scalar>(-0.9061798459386640), static_cast<Scalar>(-0.5384693101056831),
                                        0, static_cast<Scalar>(0.5384693101056831), static_cast<Scalar>(0.9061798459386640)};
    static constexpr Scalar kWeight[5] = {static_cast<Scalar>(0.2369268850561891), static_cast<Scalar>(0.4786286704993665),
                                          static_cast<Scalar>(0.5688888888888889), static_cast<Scalar>(0.4786286704993665),
                                          static_cast<Scalar>(0.2369268850561891)};
    Scalar sum = 0;
    for (int q = 0; q < 5; ++q) sum += kWeight[q] * speedOf(k, t / 2 * (1 + kNode[q]));
    return sum * t / 2;
  }

  // Step 4a: cumulative arc length of the spline at each knot, sk_[0..segs].
  void arcLengths() {
    const int segs = closed_ ? nk_ : nk_ - 1;
    sk_[0] = 0;
    for (int k = 0; k < segs; ++k) sk_[k + 1] = sk_[k] + arc(k, h_[k]);
    spline_len_ = sk_[segs];
  }

  // Step 4b: uniform samples of the spline's arc length into out; the curvature check.
  template <int Cap>
  void sample(const RouteOptions& o, RouteReport& r, ReferencePath<Cap>& out) {
    const Scalar len = spline_len_;
    int n = static_cast<int>(std::lround(len / o.spacing_m)) + (closed_ ? 0 : 1);
    if (n > Cap) n = Cap;
    if (n < 3) n = 3;
    const Scalar ds = len / static_cast<Scalar>(closed_ ? n : n - 1);
    const int segs = closed_ ? nk_ : nk_ - 1;
    int k = 0;
    Scalar kmax = 0;
    for (int j = 0; j < n; ++j) {
      const Scalar s = ds * static_cast<Scalar>(j);
      while (k + 1 < segs && sk_[k + 1] <= s) ++k;
      const Scalar target = s - sk_[k], seg_len = sk_[k + 1] - sk_[k];
      Scalar t = seg_len > 0 ? clamp(target / seg_len, Scalar(0), Scalar(1)) * h_[k] : Scalar(0);
      for (int it = 0; it < 4; ++it) {  // Newton on arc(t) = target
        const Scalar sp = speedOf(k, t);
        if (!(sp > 0)) break;
        t = clamp(t - (arc(k, t) - target) / sp, Scalar(0), h_[k]);
      }
      const Eval e = eval(k, t);
      const Scalar sp2 = e.dx * e.dx + e.dy * e.dy;
      const Scalar kappa = (e.dx * e.ddy - e.dy * e.ddx) / (sp2 * std::sqrt(sp2));
      out.x_[j] = e.x;
      out.y_[j] = e.y;
      out.heading_[j] = std::atan2(e.dy, e.dx);
      out.tx_[j] = std::cos(out.heading_[j]);
      out.ty_[j] = std::sin(out.heading_[j]);
      out.kappa_[j] = kappa;
      const int kn = k + 1 < nk_ ? k + 1 : 0;
      const Scalar f = h_[k] > 0 ? t / h_[k] : Scalar(0);
      out.v_[j] = pv_[k] + f * (pv_[kn] - pv_[k]);
      if (!std::isfinite(e.x) || !std::isfinite(e.y) || !std::isfinite(kappa)) {
        r.status = PathStatus::NonFinite;
        return;
      }
      if (std::abs(kappa) > kmax) {
        kmax = std::abs(kappa);
        r.max_curvature_1pm = kappa;
        r.max_curvature_s_m = s;
        r.max_curvature_x_m = e.x;
        r.max_curvature_y_m = e.y;
      }
    }
    r.samples = n;
    r.length_m = len;
    r.spacing_m = ds;
    if (kmax > r.curvature_limit_1pm) {
      r.status = PathStatus::CurvatureTooTight;
      return;
    }
    out.ds_ = ds;
    out.closed_ = closed_;
    out.wheelbase_m_ = o.wheelbase_m;
    out.n_ = n;
    r.status = PathStatus::Ok;
  }

  // Step 5: the speed profile with its acceleration and deceleration passes.
  template <int Cap>
  void speedProfile(const RouteOptions& o, ReferencePath<Cap>& out) const {
    const int n = out.n_;
    Scalar* v = out.v_;
    for (int j = 0; j < n; ++j) {
      switch (o.profile) {
        case SpeedProfile::Constant: v[j] = o.cruise_mps; break;
        case SpeedProfile::Curvature: {
          const Scalar k = std::abs(out.kappa_[j]);
          v[j] = k > 0 ? std::min(o.cruise_mps, std::sqrt(o.lat_accel_max_mps2 / k)) : o.cruise_mps;
          break;
        }
        case SpeedProfile::File: v[j] = std::max(v[j], kMinInteriorSpeed_mps); break;
      }
    }
    const bool stop = !closed_ && o.stop_at_end;
    if (stop) v[n - 1] = 0;
    const Scalar ds = out.ds_;
    const Scalar up = 2 * o.accel_max_mps2 * ds, down = 2 * o.decel_max_mps2 * ds;
    // A lap has no ends: two rounds carry each limit across the seam.
    const int rounds = closed_ ? 2 : 1;
    for (int round = 0; round < rounds; ++round) {
      for (int j = 1; j < n + (closed_ ? 1 : 0); ++j) {
        const int a = j - 1, b = j % n;
        v[b] = std::min(v[b], std::sqrt(v[a] * v[a] + up));
      }
    }
    for (int round = 0; round < rounds; ++round) {
      for (int j = n - 2 + (closed_ ? 1 : 0); j >= 0; --j) {
        const int a = (j + 1) % n;
        v[j] = std::min(v[j], std::sqrt(v[a] * v[a] + down));
      }
    }
    if (stop) v[n - 1] = 0;
  }

  // Knots and the chords between them (every step).
  Scalar px_[K] = {}, py_[K] = {}, pv_[K] = {}, h_[K] = {};
  // Six arrays with two lives each: the raw points (+1 for a lap's closing point) and their
  // prefix integrals while the knots are made; the spline's second derivatives, the solver's
  // scratch and the cumulative arc length once they are (the raw points are dead by then).
  Scalar a0_[K] = {}, a1_[K] = {}, a2_[K] = {}, a3_[K] = {}, a4_[K + 1] = {}, a5_[K] = {};
  Scalar* const rx_ = a0_;
  Scalar* const ry_ = a1_;
  Scalar* const rv_ = a2_;
  Scalar* const rs_ = a3_;
  Scalar* const ix_ = a4_;
  Scalar* const iy_ = a5_;
  Scalar* const mx_ = a0_;
  Scalar* const my_ = a1_;
  Scalar* const cp_ = a2_;
  Scalar* const z_ = a3_;
  Scalar* const sk_ = a4_;
  int m_ = 0, nk_ = 0;
  bool closed_ = false;
  Scalar raw_len_ = 0, spline_len_ = 0;
};

}  // namespace lmpc

namespace lmpc {

// Conditions the polyline (x, y) into path with the given options (default: constant 30 m/s
// profile under any speed cap, a lap when the ends meet), using the caller's scratch.
template <int Cap, int KnotCap>
RouteReport loadRoute(ReferencePath<Cap>& path, RouteConditioner<KnotCap>& scratch, const Scalar* x_m,
                      const Scalar* y_m, int n, Scalar wheelbase_m, RouteOptions options = RouteOptions{}) {
  options.wheelbase_m = wheelbase_m;
  RouteInput in;
  in.x_m = x_m;
  in.y_m = y_m;
  in.n = n;
  return scratch.condition(in, options, path);
}

}  // namespace lmpc
