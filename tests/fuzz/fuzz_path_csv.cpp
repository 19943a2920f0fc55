// Route file loader: text -> readRouteFile (through a memfd, so that the reader opens a real
// file) and parseRouteText -> the route conditioner, then the conditioned path's queries.
// Properties: the file reader and the text parser agree exactly; both agree with an
// independent reading of the documented rules (docs/routes.md: line records classified by
// regular expressions, a three-phase state machine, fields cut by std::sregex_token_iterator,
// numbers by std::strtod; status, line, point count, speed column, coordinates to 1e-12);
// a loaded path has a finite length and answers every query with finite values.
#include <sys/mman.h>
#include <unistd.h>

#include <algorithm>
#include <cctype>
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

// ---- The oracle: docs/routes.md read again, in another shape than the parser. The text is
// first cut into line records, each classified on its own by regular expressions (no state);
// then a three-phase machine (Preamble -> Named -> Points) walks the records; fields are cut
// with std::sregex_token_iterator and numbers read with std::strtod. It shares no code with
// firmware/app/route_file.cpp and decimal_number.cpp.
struct Oracle {
  RouteFileStatus status = RouteFileStatus::Ok;
  int line = 0;
  int points = 0;
  bool has_speed = false;
  bool undecided = false;  // a value within rounding of a bound: either verdict is right
  std::vector<double> x, y, v;
};

// Anchored patterns of the page's grammar.
const std::regex kDecimal("[+-]?[0-9]+(\\.[0-9]+)?([eE][+-]?[0-9]+)?");
const std::regex kDecimalComma("[+-]?[0-9]+,[0-9]+([eE][+-]?[0-9]+)?");
const std::regex kNanInf("[+-]?(nan|inf|infinity)", std::regex::icase);
const std::regex kIdentifier("[A-Za-z_][A-Za-z0-9_]*");
const std::regex kEdgeBlanks("^[ \t]+|[ \t]+$");
const std::regex kEdgeBlanksQuotes("^[ \t\"']+|[ \t\"']+$");
const std::regex kBlankRun("[^ \t]+");

enum class Kind { Blank, Comment, Text, TooLong, HasNul };

struct Record {
  int number = 0;
  Kind kind = Kind::Blank;
  std::string body;  // blanks trimmed (Comment: after the '#')
};

std::vector<Record> records(std::string text) {
  if (text.rfind("\xEF\xBB\xBF", 0) == 0) text = text.substr(3);
  std::vector<Record> out;
  std::size_t at = 0;
  int number = 0;
  while (at < text.size()) {
    const std::size_t nl = std::min(text.find('\n', at), text.size());
    std::string raw = text.substr(at, nl - at);
    at = nl + 1;
    Record r;
    r.number = ++number;
    if (!raw.empty() && raw[raw.size() - 1] == '\r') raw.erase(raw.size() - 1);
    const std::string body = std::regex_replace(raw, kEdgeBlanks, "");
    if (raw.size() > 255) r.kind = Kind::TooLong;
    else if (raw.find('\0') != std::string::npos) r.kind = Kind::HasNul;
    else if (body.empty()) r.kind = Kind::Blank;
    else if (body[0] == '#') r.kind = Kind::Comment, r.body = std::regex_replace(body.substr(1), kEdgeBlanks, "");
    else r.kind = Kind::Text, r.body = body;
    out.push_back(r);
  }
  return out;
}

// The separator rule of the page, on one line: ';' beats tab beats ','; none of them: blanks.
char separatorFor(const std::string& line) {
  if (line.find(';') != std::string::npos) return ';';
  if (line.find('\t') != std::string::npos) return '\t';
  if (line.find(',') != std::string::npos) return ',';
  return ' ';
}

std::vector<std::string> cut(const std::string& line, char sep) {
  std::vector<std::string> fields;
  if (sep == ' ') {
    for (std::sregex_iterator it(line.begin(), line.end(), kBlankRun), end; it != end; ++it) fields.push_back(it->str());
    return fields;
  }
  // Split at every separator, empty fields kept (the token iterator drops a trailing empty one).
  const std::regex at(std::string(1, sep));
  for (std::sregex_token_iterator it(line.begin(), line.end(), at, -1), end; it != end; ++it)
    fields.push_back(std::regex_replace(it->str(), kEdgeBlanks, ""));
  if (!line.empty() && line.back() == sep) fields.push_back("");
  if (line.empty()) fields.push_back("");
  return fields;
}

// Column role of a header name: 'x', 'y', 'v' or 0.
char roleOfName(std::string name) {
  name = std::regex_replace(name, kEdgeBlanksQuotes, "");
  std::transform(name.begin(), name.end(), name.begin(), [](unsigned char c) { return std::tolower(c); });
  static const char* const kX[] = {"x", "x_m"};
  static const char* const kY[] = {"y", "y_m"};
  static const char* const kV[] = {"v", "v_mps", "speed", "speed_mps"};
  for (const char* n : kX)
    if (name == n) return 'x';
  for (const char* n : kY)
    if (name == n) return 'y';
  for (const char* n : kV)
    if (name == n) return 'v';
  return 0;
}

struct Columns {
  int x = 0, y = 1, v = -1;
};

// One field of x/y (speed false) or v: Ok and the value, or the refusal the page names.
RouteFileStatus readField(const std::string& f, bool speed, double& out, bool& undecided) {
  if (std::regex_match(f, kDecimal)) {
    errno = 0;
    out = std::strtod(f.c_str(), nullptr);  // "C" locale: the fuzzer never sets one
    const bool overflow = errno == ERANGE && std::fabs(out) > 1;
    if (overflow) return speed ? RouteFileStatus::BadSpeed : RouteFileStatus::NonFinite;
    if (std::fabs(out) >= DBL_MAX * (1 - 1e-15)) undecided = true;
    if (!speed) return RouteFileStatus::Ok;
    // strtod and the parser's reader agree to the bit on up to 15 digits without an exponent;
    // beyond, within rounding of a bound either verdict is right.
    const bool short_form = f.find_first_of("eE") == std::string::npos &&
                            std::count_if(f.begin(), f.end(), [](char c) { return c >= '0' && c <= '9'; }) <= 15;
    if (!short_form && (std::fabs(out - app::kRouteSpeedMax_mps) < 1e-12 || (out < 0 && out > -1e-300))) undecided = true;
    return out >= 0 && out <= app::kRouteSpeedMax_mps ? RouteFileStatus::Ok : RouteFileStatus::BadSpeed;
  }
  if (std::regex_match(f, kNanInf)) return speed ? RouteFileStatus::BadSpeed : RouteFileStatus::NonFinite;
  return std::regex_match(f, kDecimalComma) ? RouteFileStatus::DecimalComma : RouteFileStatus::BadLine;
}

// Header names -> columns; false: a name twice or two roles on one column (BadHeader).
bool columnsFromNames(const std::vector<std::string>& names, Columns& c) {
  int seen[3] = {-1, -1, -1};
  const std::string roles = "xyv";
  for (std::size_t i = 0; i < names.size(); ++i) {
    const char r = roleOfName(names[i]);
    if (r == 0) continue;
    int& slot = seen[roles.find(r)];
    if (slot >= 0) return false;
    slot = static_cast<int>(i);
  }
  c.x = seen[0] >= 0 ? seen[0] : 0;
  c.y = seen[1] >= 0 ? seen[1] : 1;
  c.v = seen[2];
  return c.x != c.y && (c.v < 0 || (c.v != c.x && c.v != c.y));
}

// A '#' line that is a header: two or more identifiers, an x and a y among them.
bool isHashHeader(const std::string& rest, std::vector<std::string>& names) {
  names = cut(rest, separatorFor(rest));
  if (names.size() < 2) return false;
  bool x = false, y = false;
  for (const std::string& n : names) {
    if (!std::regex_match(std::regex_replace(n, kEdgeBlanksQuotes, ""), kIdentifier)) return false;
    x = x || roleOfName(n) == 'x';
    y = y || roleOfName(n) == 'y';
  }
  return x && y;
}

bool numericStart(const std::string& field) {
  return !field.empty() && (std::isdigit(static_cast<unsigned char>(field[0])) || field[0] == '+' || field[0] == '-' ||
                            field[0] == '.' || std::regex_match(field, kNanInf));
}

bool allDecimalCommaTokens(const std::string& line) {
  const std::vector<std::string> tokens = cut(line, ' ');
  return tokens.size() >= 2 && std::all_of(tokens.begin(), tokens.end(), [](const std::string& t) {
           return std::regex_match(t, kDecimalComma);
         });
}

double medianSegment(const Oracle& e) {
  std::vector<double> d;
  const std::size_t m = e.x.size() - 1;
  for (std::size_t k = 0; k < std::min<std::size_t>(m, 257); ++k) {
    const std::size_t i = m <= 257 ? k : k * (m - 1) / 256;
    d.push_back(std::hypot(e.x[i + 1] - e.x[i], e.y[i + 1] - e.y[i]));
  }
  std::sort(d.begin(), d.end());
  return d[d.size() / 2];
}

Oracle expected(const std::uint8_t* data, std::size_t size) {
  Oracle e;
  enum class Phase { Preamble, Named, Points } phase = Phase::Preamble;
  Columns col;
  char sep = 0;
  double max_abs = 0;
  const auto refuse = [&e](RouteFileStatus s, int line) {
    e.status = s;
    e.line = line;
    return e;
  };
  for (const Record& r : records(std::string(reinterpret_cast<const char*>(data), size))) {
    switch (r.kind) {
      case Kind::TooLong: return refuse(RouteFileStatus::LineTooLong, r.number);
      case Kind::HasNul: return refuse(RouteFileStatus::BadLine, r.number);
      case Kind::Blank: continue;
      case Kind::Comment: {
        std::vector<std::string> names;
        if (phase != Phase::Preamble || !isHashHeader(r.body, names)) continue;
        if (!columnsFromNames(names, col)) return refuse(RouteFileStatus::BadHeader, r.number);
        phase = Phase::Named;
        continue;
      }
      case Kind::Text: break;
    }
    if (phase != Phase::Points) {  // the line that fixes the layout, or the header
      const char s0 = separatorFor(r.body);
      if (s0 == ',' && allDecimalCommaTokens(r.body)) return refuse(RouteFileStatus::DecimalComma, r.number);
      if (phase == Phase::Preamble && !numericStart(cut(r.body, s0)[0])) {
        if (!columnsFromNames(cut(r.body, s0), col)) return refuse(RouteFileStatus::BadHeader, r.number);
        phase = Phase::Named;
        continue;
      }
      if (phase == Phase::Preamble) col.v = cut(r.body, s0).size() >= 3 ? 2 : -1;
      sep = s0;
      phase = Phase::Points;
      e.has_speed = col.v >= 0;
    }
    const std::vector<std::string> f = cut(r.body, sep);
    double value[3] = {0, 0, 0};
    const int want[3] = {col.x, col.y, col.v};
    for (int k = 0; k < 3; ++k) {
      if (want[k] < 0) continue;
      if (want[k] >= static_cast<int>(f.size())) return refuse(RouteFileStatus::BadLine, r.number);
      const RouteFileStatus st = readField(f[static_cast<std::size_t>(want[k])], k == 2, value[k], e.undecided);
      if (st != RouteFileStatus::Ok) return refuse(st, r.number);
    }
    max_abs = std::max({max_abs, std::fabs(value[0]), std::fabs(value[1])});
    if (e.points < kCapacity) {
      e.x.push_back(value[0]);
      e.y.push_back(value[1]);
      e.v.push_back(value[2]);
    }
    ++e.points;
  }
  if (e.points > kCapacity) return refuse(RouteFileStatus::TooManyPoints, 0);
  if (e.points < 3) return refuse(RouteFileStatus::TooFewPoints, 0);
  if (max_abs <= 180) {
    const double med = medianSegment(e);
    if (std::fabs(max_abs - 180) < 1e-9 || std::fabs(med - 0.01) < 1e-11) e.undecided = true;
    if (med < 0.01) e.status = RouteFileStatus::LooksLikeDegrees;
  } else if (max_abs - 180 < 1e-9) {
    e.undecided = true;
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
