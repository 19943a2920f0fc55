// The road as the route file gives it, for the SIL's metrics only: the distance of the TRUE
// reference point from the file's own polyline (segments only, never extended past an open
// route's ends, wrapping on a lap, the global nearest segment). It shares nothing with the
// controller: no projection, no progress hint, no conditioned path. A controller that locks
// onto the wrong part of a route shows up here as metres of road error.
#pragma once

#include <cstddef>
#include <vector>

namespace lmpc::sim {

class RoadMetric {
 public:
  // closed: the segment from the last point back to the first belongs to the road.
  RoadMetric(std::vector<double> x_m, std::vector<double> y_m, bool closed);

  // The harness's own reading of "a lap": the gap from the last point to the first is at most
  // 1.5 median spacings.
  static bool looksClosed(const std::vector<double>& x_m, const std::vector<double>& y_m);

  struct Nearest {
    double dist_m = 0;      // >= 0
    double lat_m = 0;       // signed, positive to the left of the road's direction
    double s_m = 0;         // arc length along the polyline, [0, length)
    double heading_rad = 0; // direction of the road there (chord over +-2.5 m)
  };
  Nearest nearest(double x_m, double y_m) const;

  double length_m() const { return length_m_; }
  bool closed() const { return closed_; }
  std::size_t points() const { return x_.size(); }
  double x(std::size_t i) const { return x_[i]; }
  double y(std::size_t i) const { return y_[i]; }

 private:
  void pointAt(double s_m, double& x_m, double& y_m) const;

  std::vector<double> x_, y_, s_;  // s_: arc length at each point (+ the closing point)
  bool closed_ = false;
  double length_m_ = 0;
};

// Arc length driven along a road, from successive nearest points: a step that crosses a lap's
// seam counts as the short way round; laps are whole turns of progress.
class RoadProgress {
 public:
  explicit RoadProgress(const RoadMetric& road) : road_(road) {}
  void update(double s_m);
  double progress_m() const { return progress_m_; }
  int laps() const;

 private:
  const RoadMetric& road_;
  bool have_ = false;
  double last_s_m_ = 0, start_s_m_ = 0, progress_m_ = 0;
};

}  // namespace lmpc::sim
