#include "paths.hpp"

#include <cmath>
#include <fstream>
#include <sstream>

namespace lmpc::sim {

double dlcY(double x_m) {
  const double z1 = 2.4 / 25.0 * (x_m - 27.19) - 1.2;
  const double z2 = 2.4 / 21.95 * (x_m - 56.46) - 1.2;
  return 4.05 / 2.0 * (1.0 + std::tanh(z1)) - 5.7 / 2.0 * (1.0 + std::tanh(z2));
}

double sineY(double x_m) { return 4.0 * std::sin(2.0 * M_PI * x_m / 80.0); }

namespace {
// The analytic paths start a little behind x = 0 so the start pose projects inside the path,
// and run far beyond what 10 s at 50 km/h plus the prediction horizon need.
constexpr double kStartX_m = -10.0;
constexpr double kEndX_m = 450.0;

bool loadCsv(const std::string& file, Polyline& out, std::string& error) {
  std::ifstream in(file);
  if (!in) {
    error = "--path: cannot open '" + file + "'";
    return false;
  }
  std::string line;
  int line_no = 0;
  while (std::getline(in, line)) {
    ++line_no;
    if (line.empty() || line[0] == '#') continue;
    for (char& c : line)
      if (c == ',' || c == ';' || c == '\t') c = ' ';
    std::istringstream ss(line);
    double x = 0, y = 0;
    if (!(ss >> x >> y)) {
      if (out.x_m.empty() && line_no == 1) continue;  // header
      error = "--path: " + file + ":" + std::to_string(line_no) + ": expected two numbers x,y";
      return false;
    }
    if (!std::isfinite(x) || !std::isfinite(y)) {
      error = "--path: " + file + ":" + std::to_string(line_no) + ": non-finite coordinate";
      return false;
    }
    out.x_m.push_back(x);
    out.y_m.push_back(y);
  }
  if (out.x_m.size() < 3) {
    error = "--path: " + file + " has fewer than 3 points";
    return false;
  }
  out.name = file;
  return true;
}
}  // namespace

bool makePath(const std::string& spec, double spacing_m, Polyline& out, std::string& error) {
  out = Polyline{};
  if (spec == "dlc" || spec == "sine") {
    out.name = spec;
    for (double x = kStartX_m; x <= kEndX_m + 1e-9; x += spacing_m) {
      out.x_m.push_back(x);
      out.y_m.push_back(spec == "dlc" ? dlcY(x) : sineY(x));
    }
    return true;
  }
  return loadCsv(spec, out, error);
}

}  // namespace lmpc::sim
