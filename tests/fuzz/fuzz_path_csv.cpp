// Route file loader: text -> readRouteFile (through a memfd, so that the reader opens a real
// file) and parseRouteText -> the route conditioner, then the conditioned path's queries.
// Properties: the file reader and the text parser agree exactly; both agree with an
// independent reading of the documented rules (docs/routes.md) written with std::string,
// std::regex and std::strtod (status, line, point count, speed column, coordinates to 1e-12);
// a loaded path has a finite length and answers every query with finite values.
#include <sys/mman.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cfloat>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <memory>
#include <regex>
#include <string>
#include <vector>

#include "app/route_file.hpp"
#include "control/reference_path.hpp"
#include "control/route_conditioning.hpp"
#include "fuzz_input.hpp"

namespace lmpc::fuzz {
namespace {

using app::RouteFileStatus;

constexpr int kCapacity = 64;  // small, so that TooManyPoints is reachable
using RoutePath = ReferencePath<4096>;  // the conditioned samples
using Conditioner = RouteConditioner<kCapacity>;

// ---- The oracle: the rules of docs/routes.md read again, line by line on std::string.
struct Oracle {
  RouteFileStatus status = RouteFileStatus::Ok;
  int line = 0;
  int points = 0;
  bool has_speed = false;
  bool undecided = false;  // a value within rounding of a bound: either verdict is right
  std::vector<double> x, y, v;
};

const std::regex& numberSyntax() {
  static const std::regex re("[+-]?[0-9]+(\\.[0-9]+)?([eE][+-]?[0-9]+)?");
  return re;
}
const std::regex& commaSyntax() {
  static const std::regex re("[+-]?[0-9]+,[0-9]+([eE][+-]?[0-9]+)?");
  return re;
}
const std::regex& wordSyntax() {
  static const std::regex re("[+-]?(nan|inf|infinity)", std::regex::icase);
  return re;
}
const std::regex& nameSyntax() {
  static const std::regex re("[A-Za-z_][A-Za-z0-9_]*");
  return re;
}

std::string strip(const std::string& s, const char* set) {
  const std::size_t a = s.find_first_not_of(set);
  if (a == std::string::npos) return "";
  return s.substr(a, s.find_last_not_of(set) - a + 1);
}

std::vector<std::string> split(const std::string& line, char sep) {
  std::vector<std::string> out;
  if (sep == ' ') {
    std::size_t at = line.find_first_not_of(" \t");
    while (at != std::string::npos) {
      const std::size_t end = line.find_first_of(" \t", at);
      out.push_back(line.substr(at, end == std::string::npos ? std::string::npos : end - at));
      at = end == std::string::npos ? end : line.find_first_not_of(" \t", end);
    }
    return out;
  }
  std::size_t from = 0;
  for (;;) {
    const std::size_t at = line.find(sep, from);
    out.push_back(strip(line.substr(from, at == std::string::npos ? std::string::npos : at - from), " \t"));
    if (at == std::string::npos) return out;
    from = at + 1;
  }
}

char separator(const std::string& line) {
  for (char c : {';', '\t', ','})
    if (line.find(c) != std::string::npos) return c;
  return ' ';
}

std::string lowered(std::string s) {
  for (char& c : s)
    if (c >= 'A' && c <= 'Z') c = static_cast<char>(c + 32);
  return s;
}

// 0 x, 1 y, 2 v, -1 another name.
int role(const std::string& raw) {
  const std::string n = lowered(strip(raw, " \t\"'"));
  if (n == "x" || n == "x_m") return 0;
  if (n == "y" || n == "y_m") return 1;
  if (n == "v" || n == "v_mps" || n == "speed" || n == "speed_mps") return 2;
  return -1;
}

struct Reader {
  Oracle e;
  bool header = false;
  char sep = 0;
  int col[3] = {0, 1, -1};
  int lineno = 0;

  bool stop(RouteFileStatus s) {
    e.status = s;
    e.line = lineno;
    return false;
  }

  bool headerFrom(const std::string& text, char header_sep) {
    header = true;
    int named[3] = {-1, -1, -1};
    const std::vector<std::string> names = split(text, header_sep);
    for (int i = 0; i < static_cast<int>(names.size()); ++i) {
      const int r = role(names[i]);
      if (r < 0) continue;
      if (named[r] >= 0) return stop(RouteFileStatus::BadHeader);
      named[r] = i;
    }
    col[0] = named[0] < 0 ? 0 : named[0];
    col[1] = named[1] < 0 ? 1 : named[1];
    col[2] = named[2];
    if (col[0] == col[1] || (col[2] >= 0 && (col[2] == col[0] || col[2] == col[1])))
      return stop(RouteFileStatus::BadHeader);
    return true;
  }

  bool hashLine(const std::string& rest_raw) {
    const std::string rest = strip(rest_raw, " \t");
    const char s = separator(rest);
    const std::vector<std::string> names = split(rest, s);
    bool has_x = false, has_y = false;
    for (const std::string& n : names) {
      if (!std::regex_match(strip(n, " \t\"'"), nameSyntax())) return true;
      has_x = has_x || role(n) == 0;
      has_y = has_y || role(n) == 1;
    }
    if (names.size() < 2 || !has_x || !has_y) return true;
    return headerFrom(rest, s);
  }

  // A number field: 0 ok, else the refusal for x/y (speed=false) or v (speed=true).
  RouteFileStatus value(const std::string& f, bool speed, double& out) {
    if (std::regex_match(f, numberSyntax())) {
      errno = 0;
      out = std::strtod(f.c_str(), nullptr);  // "C" locale: the fuzzer never sets one
      const bool overflow = errno == ERANGE && std::fabs(out) > 1;
      if (!overflow && std::fabs(out) >= DBL_MAX * (1 - 1e-15)) e.undecided = true;
      if (overflow) return speed ? RouteFileStatus::BadSpeed : RouteFileStatus::NonFinite;
      if (!speed) return RouteFileStatus::Ok;
      if (std::fabs(out - app::kRouteSpeedMax_mps) < 1e-12 || (out < 0 && out > -1e-300)) e.undecided = true;
      return out >= 0 && out <= app::kRouteSpeedMax_mps ? RouteFileStatus::Ok : RouteFileStatus::BadSpeed;
    }
    if (std::regex_match(f, wordSyntax())) return speed ? RouteFileStatus::BadSpeed : RouteFileStatus::NonFinite;
    if (std::regex_match(f, commaSyntax())) return RouteFileStatus::DecimalComma;
    return RouteFileStatus::BadLine;
  }

  bool line(std::string s) {
    ++lineno;
    if (!s.empty() && s.back() == '\r') s.pop_back();
    if (s.size() > 255) return stop(RouteFileStatus::LineTooLong);
    if (s.find('\0') != std::string::npos) return stop(RouteFileStatus::BadLine);
    const std::string t = strip(s, " \t");
    if (t.empty()) return true;
    if (t[0] == '#') return header || sep != 0 || hashLine(t.substr(1));
    if (sep == 0) {
      const char s0 = separator(t);
      if (s0 == ',') {
        const std::vector<std::string> tokens = split(t, ' ');
        bool all = tokens.size() >= 2;
        for (const std::string& tok : tokens) all = all && std::regex_match(tok, commaSyntax());
        if (all) return stop(RouteFileStatus::DecimalComma);
      }
      const std::string first = split(t, s0)[0];
      const bool numeric = !first.empty() && (std::string("0123456789+-.").find(first[0]) != std::string::npos ||
                                              std::regex_match(first, wordSyntax()));
      if (!header && !numeric) return headerFrom(t, s0);
      sep = s0;
      if (!header) col[2] = split(t, sep).size() >= 3 ? 2 : -1;
      e.has_speed = col[2] >= 0;
    }
    const std::vector<std::string> f = split(t, sep);
    double xyz[3] = {0, 0, 0};
    for (int r = 0; r < 3; ++r) {
      if (col[r] < 0) continue;
      if (col[r] >= static_cast<int>(f.size())) return stop(RouteFileStatus::BadLine);
      const RouteFileStatus st = value(f[static_cast<std::size_t>(col[r])], r == 2, xyz[r]);
      if (st != RouteFileStatus::Ok) return stop(st);
    }
    if (e.points < kCapacity) {
      e.x.push_back(xyz[0]);
      e.y.push_back(xyz[1]);
      e.v.push_back(xyz[2]);
    }
    ++e.points;
    return true;
  }
};

bool looksLikeDegrees(const Oracle& e, double bound, double step) {
  for (std::size_t i = 0; i < e.x.size(); ++i)
    if (!(std::fabs(e.x[i]) <= bound && std::fabs(e.y[i]) <= bound)) return false;
  std::vector<double> d;
  const std::size_t m = e.x.size() - 1;
  const std::size_t k_max = m <= 257 ? m : 257;
  for (std::size_t k = 0; k < k_max; ++k) {
    const std::size_t i = m <= 257 ? k : k * (m - 1) / 256;
    d.push_back(std::hypot(e.x[i + 1] - e.x[i], e.y[i + 1] - e.y[i]));
  }
  std::sort(d.begin(), d.end());
  return d[d.size() / 2] < step;
}

Oracle expected(const std::uint8_t* data, std::size_t size) {
  std::string text(reinterpret_cast<const char*>(data), size);
  if (text.compare(0, 3, "\xEF\xBB\xBF") == 0) text.erase(0, 3);
  Reader rd;
  std::size_t from = 0;
  bool going = true;
  while (going && from < text.size()) {
    std::size_t nl = text.find('\n', from);
    if (nl == std::string::npos) nl = text.size();
    going = rd.line(text.substr(from, nl - from));
    from = nl + 1;
  }
  Oracle& e = rd.e;
  if (!going) return e;
  if (e.points > kCapacity) {
    e.status = RouteFileStatus::TooManyPoints;
  } else if (e.points < 3) {
    e.status = RouteFileStatus::TooFewPoints;
  } else {
    const bool lo = looksLikeDegrees(e, 180 * (1 - 1e-12), 0.01 * (1 - 1e-9));
    const bool hi = looksLikeDegrees(e, 180 * (1 + 1e-12), 0.01 * (1 + 1e-9));
    if (lo != hi) e.undecided = true;
    if (hi) e.status = RouteFileStatus::LooksLikeDegrees;
  }
  return e;
}

bool near(double a, double b) { return std::fabs(a - b) <= 1e-12 * std::max(std::fabs(a), std::fabs(b)) + 1e-300; }

struct Loaded {
  app::RouteFileResult r;
  Scalar x[kCapacity], y[kCapacity], v[kCapacity];
};

}  // namespace
}  // namespace lmpc::fuzz

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace lmpc;
  using namespace lmpc::fuzz;
  if (size > 64 * 1024) return 0;
  static int fd = -1;
  static char name[64];
  if (fd < 0) {
    fd = memfd_create("fuzz_path_csv", 0);
    FUZZ_CHECK(fd >= 0);
    std::snprintf(name, sizeof name, "/proc/self/fd/%d", fd);
  }
  FUZZ_CHECK(ftruncate(fd, 0) == 0);
  FUZZ_CHECK(pwrite(fd, data, size, 0) == static_cast<ssize_t>(size));

  const auto file = std::make_unique<Loaded>();
  const auto text = std::make_unique<Loaded>();
  file->r = app::readRouteFile(name, {file->x, file->y, file->v, kCapacity});
  text->r = app::parseRouteText(reinterpret_cast<const char*>(data), size, {text->x, text->y, text->v, kCapacity});
  const app::RouteFileResult& r = file->r;
  FUZZ_CHECK(r.status != RouteFileStatus::CannotOpen);
  FUZZ_CHECK(r.status == text->r.status && r.line == text->r.line && r.points == text->r.points &&
             r.limit == text->r.limit && r.has_speed == text->r.has_speed && r.column == text->r.column &&
             r.fields == text->r.fields && std::strcmp(r.field, text->r.field) == 0);
  const int stored = std::min(r.points, kCapacity);
  for (int i = 0; i < stored; ++i) {
    FUZZ_CHECK(file->x[i] == text->x[i] && file->y[i] == text->y[i]);
    FUZZ_CHECK(!r.has_speed || file->v[i] == text->v[i]);
  }
  char msg[256];
  app::formatRouteError(r, "fuzz.csv", msg, sizeof msg);
  FUZZ_CHECK(std::strchr(msg, '\n') == nullptr && std::strlen(msg) < sizeof msg);

  const Oracle e = expected(data, size);
  if (!e.undecided) {
    FUZZ_CHECK(r.status == e.status && r.line == e.line && r.points == e.points);
    if (r.status == RouteFileStatus::TooManyPoints) FUZZ_CHECK(r.limit == kCapacity);
    for (int i = 0; i < std::min(stored, static_cast<int>(e.x.size())); ++i) {
      FUZZ_CHECK(near(file->x[i], e.x[i]) && near(file->y[i], e.y[i]));
      FUZZ_CHECK(!e.has_speed || near(file->v[i], e.v[i]));
    }
    if (r.status == RouteFileStatus::Ok) FUZZ_CHECK(r.has_speed == e.has_speed);
  }
  if (r.status != RouteFileStatus::Ok) return 0;

  FUZZ_CHECK(r.points >= 3 && r.points <= kCapacity);
  const auto path = std::make_unique<RoutePath>();
  const auto conditioner = std::make_unique<Conditioner>();
  const PathStatus ps = loadRoute(*path, *conditioner, file->x, file->y, r.points, static_cast<Scalar>(2.6)).status;
  if (ps != PathStatus::Ok) {
    FUZZ_CHECK(!path->loaded());
    return 0;
  }
  FUZZ_CHECK(path->loaded() && path->size() >= 3 && path->size() <= RoutePath::kCapacity);
  FUZZ_CHECK(std::isfinite(path->length_m()) && path->length_m() > 0);
  // Queries at the ends, inside, and beyond (a lap wraps, an open route continues straight).
  const Scalar len = path->length_m();
  const Scalar s_query[] = {0, len / 3, len / 2, len, -len, 2 * len, static_cast<Scalar>(-1e3)};
  for (Scalar s : s_query) {
    const PathSample p = path->sampleAt(s);
    FUZZ_CHECK(std::isfinite(p.x_m) && std::isfinite(p.y_m) && std::isfinite(p.heading_rad) &&
               std::isfinite(p.curvature_1pm) && std::isfinite(p.steer_rad));
  }
  // Projections square distances: beyond ~1e150 m they overflow. A path is metres around its
  // origin (the CAN position range is +-8.4 km), so the check covers +-1e6 m.
  bool moderate = true;
  for (int i = 0; i < r.points; ++i)
    moderate = moderate && std::abs(file->x[i]) <= 1e6 && std::abs(file->y[i]) <= 1e6;
  for (int i = 0; moderate && i < r.points; i += 7) {
    const PathProjection pr = path->projectGlobal(file->x[i] + 1, file->y[i] - 1);
    FUZZ_CHECK(std::isfinite(pr.s_m) && std::isfinite(pr.lateral_m));
    FUZZ_CHECK(pr.segment >= 0 && pr.segment <= path->size() - (path->closed() ? 1 : 2));
  }
  return 0;
}
