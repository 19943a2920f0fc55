#include "sim/road_metric.hpp"

#include <algorithm>
#include <cmath>
#include <utility>

namespace lmpc::sim {

namespace {
constexpr double kHeadingChord_m = 2.5;
}

RoadMetric::RoadMetric(std::vector<double> x_m, std::vector<double> y_m, bool closed)
    : x_(std::move(x_m)), y_(std::move(y_m)), closed_(closed) {
  if (closed_ && !x_.empty()) {  // the closing segment ends where the road began
    x_.push_back(x_.front());
    y_.push_back(y_.front());
  }
  s_.assign(x_.size(), 0.0);
  for (std::size_t i = 1; i < x_.size(); ++i) s_[i] = s_[i - 1] + std::hypot(x_[i] - x_[i - 1], y_[i] - y_[i - 1]);
  length_m_ = s_.empty() ? 0 : s_.back();
}

bool RoadMetric::looksClosed(const std::vector<double>& x_m, const std::vector<double>& y_m) {
  const std::size_t n = x_m.size();
  if (n < 4) return false;
  std::vector<double> d;
  d.reserve(n - 1);
  for (std::size_t i = 1; i < n; ++i) {
    const double s = std::hypot(x_m[i] - x_m[i - 1], y_m[i] - y_m[i - 1]);
    if (s > 0) d.push_back(s);
  }
  if (d.empty()) return false;
  std::sort(d.begin(), d.end());
  const double median = d[(d.size() - 1) / 2];
  return std::hypot(x_m.back() - x_m.front(), y_m.back() - y_m.front()) <= 1.5 * median;
}

void RoadMetric::pointAt(double s_m, double& x_m, double& y_m) const {
  if (closed_) {
    s_m = std::fmod(s_m, length_m_);
    if (s_m < 0) s_m += length_m_;
  } else {
    s_m = std::clamp(s_m, 0.0, length_m_);
  }
  const auto it = std::upper_bound(s_.begin(), s_.end(), s_m);
  std::size_t i = it == s_.begin() ? 0 : static_cast<std::size_t>(it - s_.begin()) - 1;
  if (i + 1 >= x_.size()) i = x_.size() - 2;
  const double len = s_[i + 1] - s_[i];
  const double t = len > 0 ? std::clamp((s_m - s_[i]) / len, 0.0, 1.0) : 0.0;
  x_m = x_[i] + t * (x_[i + 1] - x_[i]);
  y_m = y_[i] + t * (y_[i + 1] - y_[i]);
}

RoadMetric::Nearest RoadMetric::nearest(double px, double py) const {
  Nearest best;
  double best_d2 = -1;
  std::size_t best_i = 0;
  double best_t = 0;
  for (std::size_t i = 0; i + 1 < x_.size(); ++i) {
    const double ex = x_[i + 1] - x_[i], ey = y_[i + 1] - y_[i];
    const double l2 = ex * ex + ey * ey;
    if (l2 <= 0) continue;
    const double t = std::clamp(((px - x_[i]) * ex + (py - y_[i]) * ey) / l2, 0.0, 1.0);
    const double qx = x_[i] + t * ex - px, qy = y_[i] + t * ey - py;
    const double d2 = qx * qx + qy * qy;
    if (best_d2 < 0 || d2 < best_d2) {
      best_d2 = d2;
      best_i = i;
      best_t = t;
    }
  }
  if (best_d2 < 0) return best;
  const std::size_t i = best_i;
  const double ex = x_[i + 1] - x_[i], ey = y_[i + 1] - y_[i];
  const double qx = x_[i] + best_t * ex, qy = y_[i] + best_t * ey;
  best.dist_m = std::sqrt(best_d2);
  const double cross = ex * (py - qy) - ey * (px - qx);
  best.lat_m = cross >= 0 ? best.dist_m : -best.dist_m;
  best.s_m = s_[i] + best_t * (s_[i + 1] - s_[i]);
  if (closed_ && best.s_m >= length_m_) best.s_m -= length_m_;
  double ax, ay, bx, by;
  pointAt(best.s_m - kHeadingChord_m, ax, ay);
  pointAt(best.s_m + kHeadingChord_m, bx, by);
  best.heading_rad = (ax == bx && ay == by) ? std::atan2(ey, ex) : std::atan2(by - ay, bx - ax);
  return best;
}

void RoadProgress::update(double s_m) {
  if (!have_) {
    have_ = true;
    start_s_m_ = last_s_m_ = s_m;
    return;
  }
  double d = s_m - last_s_m_;
  const double len = road_.length_m();
  if (road_.closed()) {  // the short way round
    if (d > len / 2) d -= len;
    if (d < -len / 2) d += len;
  }
  progress_m_ += d;
  last_s_m_ = s_m;
}

int RoadProgress::laps() const {
  if (!road_.closed() || road_.length_m() <= 0) return 0;
  return static_cast<int>(std::floor(progress_m_ / road_.length_m() + 1e-9));
}

}  // namespace lmpc::sim
