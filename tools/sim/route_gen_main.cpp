// lmpc_route_gen (tools/make-route): lists the generated routes, or writes one as a CSV like a
// map tool's export (docs/routes-generated.md).
// Exit status: 0 ok, 1 the file could not be written, 2 bad arguments.
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <iostream>
#include <string>

#include "sim/routes_gen.hpp"

using namespace lmpc::sim;

namespace {

const char* kUsage =
    "usage: tools/make-route --list\n"
    "       tools/make-route NAME --spacing M [--decimals D] [--bom] [--crlf]\n"
    "                        [--header TEXT|--no-header] [--separator ,|;|tab|space]\n"
    "                        [--speed-column V_MPS] [--extra-column]\n"
    "                        [--offset-x M] [--offset-y M] --out FILE\n"
    "--list: one line per route: name, closed|open, length, min radius, s of the tightest point.\n"
    "Points every M metres along the arc (adjusted to L / round(L / M)); a closed lap's last\n"
    "point lies one spacing before its first. Defaults: 3 decimals, LF, ',' and the header\n"
    "naming the columns (x_m,y_m[,v_mps][,z_m]). --extra-column adds z_m = 0.\n";

[[noreturn]] void fail(const std::string& msg) {
  std::cerr << "lmpc_route_gen: " << msg << "\n";
  std::exit(2);
}

double parseNumber(const std::string& flag, const std::string& v) {
  char* end = nullptr;
  const double d = std::strtod(v.c_str(), &end);
  if (v.empty() || *end != '\0' || !std::isfinite(d))
    fail(flag + ": expected a number, got '" + v + "'");
  return d;
}

int listRoutes() {
  for (const std::string& name : generatedRouteNames()) {
    RouteGeometry g;
    std::string error;
    if (!makeGeneratedRoute(name, g, error)) {
      std::cerr << "lmpc_route_gen: " << error << "\n";
      return 1;
    }
    std::printf("%-17s %-6s length_m=%7.1f min_radius_m=%6.2f s_tightest_m=%7.1f\n", name.c_str(),
                g.closed ? "closed" : "open", g.length_m, g.min_radius_m, g.s_tightest_m);
  }
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 2) fail("expected --list or a route name (--help)");
  const std::string first = argv[1];
  if (first == "--help" || first == "-h") {
    std::cout << kUsage;
    return 0;
  }
  if (first == "--list") {
    if (argc > 2) fail(std::string("--list: unexpected argument '") + argv[2] + "'");
    return listRoutes();
  }
  if (first.rfind("--", 0) == 0) fail(first + ": expected --list or a route name first");

  RouteExport e;
  bool header_set = false;
  bool spacing_set = false;
  std::string out;
  for (int i = 2; i < argc; ++i) {
    const std::string a = argv[i];
    auto value = [&]() -> std::string {
      if (i + 1 >= argc) fail(a + ": missing value");
      return argv[++i];
    };
    if (a == "--spacing") {
      e.spacing_m = parseNumber(a, value());
      if (!(e.spacing_m >= 0.01 && e.spacing_m <= 1000))
        fail("--spacing: must be in [0.01, 1000] m");
      spacing_set = true;
    } else if (a == "--decimals") {
      const std::string v = value();
      if (v.size() != 1 || v[0] < '0' || v[0] > '9')
        fail("--decimals: expected 0-9, got '" + v + "'");
      e.decimals = v[0] - '0';
    } else if (a == "--bom") {
      e.bom = true;
    } else if (a == "--crlf") {
      e.crlf = true;
    } else if (a == "--header") {
      e.header = value();
      if (e.header.find_first_of("\r\n") != std::string::npos) fail("--header: must be one line");
      header_set = true;
    } else if (a == "--no-header") {
      e.header.clear();
      header_set = true;
    } else if (a == "--separator") {
      const std::string v = value();
      if (v == ",") e.separator = ',';
      else if (v == ";") e.separator = ';';
      else if (v == "tab") e.separator = '\t';
      else if (v == "space") e.separator = ' ';
      else fail("--separator: expected , ; tab or space, got '" + v + "'");
    } else if (a == "--speed-column") {
      e.speed_column = true;
      e.speed_mps = parseNumber(a, value());
    } else if (a == "--extra-column") {
      e.extra_column = true;
    } else if (a == "--offset-x") {
      e.offset_x_m = parseNumber(a, value());
    } else if (a == "--offset-y") {
      e.offset_y_m = parseNumber(a, value());
    } else if (a == "--out") {
      out = value();
    } else {
      fail("unknown option '" + a + "' (--help)");
    }
  }
  if (!spacing_set) fail("--spacing: required");
  if (out.empty()) fail("--out: required");
  if (!header_set) e.header = routeCsvColumns(e);

  RouteGeometry g;
  std::string error;
  if (!makeGeneratedRoute(first, g, error)) fail(error);
  const double max_spacing_m = g.length_m / (g.closed ? 3.0 : 1.0);
  if (e.spacing_m > max_spacing_m)
    fail("--spacing: at most " + std::to_string(max_spacing_m) + " m on " + g.name);
  if (!writeRouteCsv(g, e, out, error)) {
    std::cerr << "lmpc_route_gen: " << error << "\n";
    return 1;
  }
  return 0;
}
