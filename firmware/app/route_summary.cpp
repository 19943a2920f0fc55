#include "app/route_summary.hpp"

#include <cstdio>

namespace lmpc::app {

namespace {
double d(Scalar v) { return static_cast<double>(v); }
}  // namespace

void formatRouteSummary(const RouteReport& r, char* buf, std::size_t size) {
  const double k = d(r.max_curvature_1pm);
  const double radius = k != 0 ? 1.0 / (k < 0 ? -k : k) : 0.0;
  char dup[48] = "";
  if (r.duplicates_dropped > 0) std::snprintf(dup, sizeof dup, " (%d duplicate(s) dropped)", r.duplicates_dropped);
  std::snprintf(buf, size,
                "%d points%s -> %d samples every %.3f m, %.1f m, %s (gap %.2f m, median spacing %.3f m), "
                "max curvature %.4f 1/m (R %.1f m) at s %.1f m (x %.2f, y %.2f), speed %.2f..%.2f m/s",
                r.points_in, dup, r.samples, d(r.spacing_m), d(r.length_m), r.closed ? "closed" : "open",
                d(r.closing_gap_m), d(r.median_spacing_m), k, radius, d(r.max_curvature_s_m),
                d(r.max_curvature_x_m), d(r.max_curvature_y_m), d(r.speed_min_mps), d(r.speed_max_mps));
}

void formatRouteRefusal(const RouteReport& r, char* buf, std::size_t size) {
  switch (r.status) {
    case PathStatus::CurvatureTooTight: {
      const double k = d(r.max_curvature_1pm);
      std::snprintf(buf, size,
                    "curve of radius %.2f m at s %.1f m (x %.2f, y %.2f) is tighter than the steering can drive "
                    "(minimum radius %.2f m = wheelbase / tan(max steering))",
                    1.0 / (k < 0 ? -k : k), d(r.max_curvature_s_m), d(r.max_curvature_x_m), d(r.max_curvature_y_m),
                    1.0 / d(r.curvature_limit_1pm));
      return;
    }
    case PathStatus::NonFinite:
    case PathStatus::BadSpeed:
      if (r.index >= 0) {
        std::snprintf(buf, size, "point %d: %s", r.index + 1, toString(r.status));
        return;
      }
      break;
    case PathStatus::OverCapacity:
      std::snprintf(buf, size, "%d points, more than the conditioner's capacity", r.points_in);
      return;
    case PathStatus::TooFewPoints:
      std::snprintf(buf, size, "%s: %d point(s) given, %d duplicate(s) dropped", toString(r.status), r.points_in,
                    r.duplicates_dropped);
      return;
    default: break;
  }
  std::snprintf(buf, size, "%s", toString(r.status));
}

}  // namespace lmpc::app
