// writeRouteCsv(): a generated route as the CSV a map tool would export.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>

#include "sim/routes_gen.hpp"

namespace lmpc::sim {

namespace {
constexpr double kMinSpacing_m = 0.01;

// Fixed-point with `decimals` digits; never "-0.000", which some readers reject.
void appendNumber(std::string& out, double v, int decimals) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.*f", decimals, v);
  const char* p = buf;
  if (buf[0] == '-') {
    bool zero = true;
    for (const char* c = buf + 1; *c != '\0'; ++c) zero = zero && (*c == '0' || *c == '.');
    if (zero) p = buf + 1;
  }
  out += p;
}

bool checkExport(const RouteGeometry& g, const RouteExport& e, std::string& error) {
  const double max_spacing_m = g.length_m / (g.closed ? 3.0 : 1.0);
  if (!(std::isfinite(e.spacing_m) && e.spacing_m >= kMinSpacing_m && e.spacing_m <= max_spacing_m))
    error = "spacing_m must be in [" + std::to_string(kMinSpacing_m) + ", " +
            std::to_string(max_spacing_m) + "] m for " + g.name;
  else if (e.decimals < 0 || e.decimals > 9)
    error = "decimals must be 0-9";
  else if (e.separator != ',' && e.separator != ';' && e.separator != '\t' && e.separator != ' ')
    error = "separator must be ',', ';', tab or space";
  else if (!std::isfinite(e.speed_mps) || !std::isfinite(e.offset_x_m) ||
           !std::isfinite(e.offset_y_m))
    error = "speed_mps and offsets must be finite";
  else if (e.header.find_first_of("\r\n") != std::string::npos)
    error = "header must be one line";
  else if (g.s_m.size() < 2)
    error = "route " + g.name + " has no samples";
  else
    return true;
  return false;
}
}  // namespace

std::string routeCsvColumns(const RouteExport& e) {
  std::string s = "x_m";
  s += e.separator;
  s += "y_m";
  if (e.speed_column) (s += e.separator) += "v_mps";
  if (e.extra_column) (s += e.separator) += "z_m";
  return s;
}

bool writeRouteCsv(const RouteGeometry& g, const RouteExport& e, const std::string& file,
                   std::string& error) {
  if (!checkExport(g, e, error)) return false;
  const char* eol = e.crlf ? "\r\n" : "\n";
  const long n = std::max(1L, std::lround(g.length_m / e.spacing_m));
  const double spacing_m = g.length_m / static_cast<double>(n);
  std::string text;
  if (e.bom) text += "\xEF\xBB\xBF";
  if (!e.header.empty()) (text += e.header) += eol;
  for (long k = 0; k < (g.closed ? n : n + 1); ++k) {
    const RoutePoint p = sampleRoute(g, static_cast<double>(k) * spacing_m);
    appendNumber(text, p.x_m + e.offset_x_m, e.decimals);
    text += e.separator;
    appendNumber(text, p.y_m + e.offset_y_m, e.decimals);
    if (e.speed_column) {
      text += e.separator;
      appendNumber(text, e.speed_mps, e.decimals);
    }
    if (e.extra_column) {
      text += e.separator;
      appendNumber(text, 0.0, e.decimals);
    }
    text += eol;
  }
  std::ofstream out(file, std::ios::binary | std::ios::trunc);
  out.write(text.data(), static_cast<std::streamsize>(text.size()));
  out.close();
  if (!out) {
    error = "cannot write '" + file + "'";
    return false;
  }
  return true;
}

}  // namespace lmpc::sim
