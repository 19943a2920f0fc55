// Generated real-shaped routes for the SIL (SCENARIOS.md "Beyond the paper";
// docs/routes-generated.md): closed circuits of 4-7 km, open sections cut from them around
// their tightest corner, and simple envelope shapes, each built from straights, clothoids and
// arcs so that the true geometry is known exactly. writeRouteCsv() exports them as map tools do.
#pragma once

#include <string>
#include <vector>

namespace lmpc::sim {

struct RouteGeometry {
  std::string name;
  bool closed = false;
  // Dense samples at uniform ds = length_m / n <= 0.05 m. Open: n + 1 samples, both ends
  // included. Closed: n samples, the last one ds before the first (no duplicate). heading_rad
  // is continuous along the route (a closed lap ends near heading_rad[0] +- 2 pi).
  std::vector<double> s_m, x_m, y_m, heading_rad, kappa_1pm;
  double length_m = 0;
  double min_radius_m = 0;   // 1 / max |kappa|
  double s_tightest_m = 0;   // arc length of max |kappa|: the middle of the tightest arc
};

// In catalogue order: circuit-a, circuit-b, circuit-c, section-a, section-b, envelope-hairpin,
// envelope-chicane, envelope-sweeper.
std::vector<std::string> generatedRouteNames();

// False with a message for an unknown name (or a catalogue entry that fails its own closure
// and radius checks, which the tests rule out).
bool makeGeneratedRoute(const std::string& name, RouteGeometry& out, std::string& error);

struct RoutePoint {
  double x_m, y_m, heading_rad, kappa_1pm;
};

// The route at arc length s_m: cubic Hermite between the dense samples (position error well
// below 1 um for the radii here). Closed routes wrap s_m; open ones clamp it to [0, length_m].
RoutePoint sampleRoute(const RouteGeometry& g, double s_m);

struct RouteExport {
  // Points every spacing_m along the arc, the spacing adjusted to L / n with
  // n = round(L / spacing_m). Closed: n points, the last one spacing before the first. Open:
  // n + 1 points, both ends included.
  double spacing_m = 5;
  int decimals = 3;               // digits after the point, 0-9 (0.01 m rounding: 2)
  bool bom = false;               // UTF-8 byte-order mark first
  bool crlf = false;              // CRLF line ends
  std::string header = "x_m,y_m"; // written as the first line if not empty; may start with "# "
  char separator = ',';           // ',', ';', '\t' or ' '
  bool speed_column = false;      // a third column v_mps = speed_mps
  double speed_mps = 10;
  bool extra_column = false;      // a further column z_m = 0 (map tools export elevation)
  double offset_x_m = 0, offset_y_m = 0;  // added to every point (a local frame elsewhere)
};

// The column names of an export joined by its separator: "x_m,y_m[,v_mps][,z_m]".
std::string routeCsvColumns(const RouteExport& e);

// False with a message naming the bad option, or the file that could not be written.
bool writeRouteCsv(const RouteGeometry& g, const RouteExport& e, const std::string& file,
                   std::string& error);

}  // namespace lmpc::sim
