// Path loader: CSV text -> readPathCsv/loadPathCsv -> ReferencePath::load, then the loaded
// path's queries. The text goes through a memfd so that the loader opens a real file.
// Properties: the loader agrees with an independent line-by-line reading of the same rules
// (status, point count, coordinates); a loaded path has a finite length and answers every
// query with finite values.
#include <sys/mman.h>
#include <unistd.h>

#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <memory>
#include <string>
#include <vector>

#include "app/path_csv.hpp"
#include "fuzz_input.hpp"

namespace lmpc::fuzz {
namespace {

constexpr int kCapacity = 64;  // small, so that TooManyPoints is reachable
using CsvPath = ReferencePath<kCapacity>;

// The documented format, read independently: whole lines, '#' comments and blank lines skipped,
// one non-numeric header line allowed before the first point, "x,y" or "x;y" then anything
// after a further separator; a line of 255 characters or more is a bad line.
struct Expected {
  app::CsvStatus status = app::CsvStatus::Ok;
  int points = 0;
  int line = 0;
  std::vector<double> x, y;
};

bool isBlank(const std::string& s) { return s.find_first_not_of(" \t\r\n") == std::string::npos; }

bool point(const std::string& line, double& x, double& y) {
  const char* s = line.c_str();
  char* end = nullptr;
  x = std::strtod(s, &end);
  if (end == s) return false;
  while (*end == ' ' || *end == '\t') ++end;
  if (*end != ',' && *end != ';') return false;
  const char* p = end + 1;
  y = std::strtod(p, &end);
  if (end == p) return false;
  while (*end == ' ' || *end == '\t' || *end == '\r' || *end == '\n') ++end;
  return (*end == '\0' || *end == ',' || *end == ';') && std::isfinite(x) && std::isfinite(y);
}

Expected expected(const std::uint8_t* data, std::size_t size) {
  Expected e;
  bool header_allowed = true;
  std::size_t pos = 0;
  int lineno = 0;
  while (pos < size) {
    std::size_t nl = pos;
    while (nl < size && data[nl] != '\n') ++nl;
    std::string line(reinterpret_cast<const char*>(data) + pos, nl - pos);
    pos = nl + 1;
    ++lineno;
    if (line.size() >= 255) {  // longer than the loader's line buffer: rejected, not split
      e.status = app::CsvStatus::BadLine;
      e.line = lineno;
      return e;
    }
    line = line.substr(0, line.find('\0'));  // a C string ends at its first NUL
    const std::size_t first = line.find_first_not_of(" \t");
    const std::string s = first == std::string::npos ? std::string() : line.substr(first);
    if ((!s.empty() && s[0] == '#') || isBlank(s)) continue;
    double x = 0, y = 0;
    if (!point(s, x, y)) {
      if (header_allowed) {
        header_allowed = false;
        continue;
      }
      e.status = app::CsvStatus::BadLine;
      e.line = lineno;
      return e;
    }
    header_allowed = false;
    if (e.points >= kCapacity) {
      e.status = app::CsvStatus::TooManyPoints;
      e.line = lineno;
      return e;
    }
    e.x.push_back(x);
    e.y.push_back(y);
    ++e.points;
  }
  return e;
}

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

  const auto path = std::make_unique<CsvPath>();
  Scalar x[kCapacity], y[kCapacity];
  const app::CsvResult r = app::loadPathCsv(name, *path, static_cast<Scalar>(2.6), x, y);
  const Expected e = expected(data, size);
  FUZZ_CHECK(r.status != app::CsvStatus::CannotOpen);
  if (e.status != app::CsvStatus::Ok) {
    FUZZ_CHECK(r.status == e.status && r.line == e.line);
    FUZZ_CHECK(!path->loaded());
    return 0;
  }
  FUZZ_CHECK(r.status == app::CsvStatus::Ok || r.status == app::CsvStatus::PathRejected);
  FUZZ_CHECK(r.points == e.points);
  for (int i = 0; i < r.points; ++i)
    FUZZ_CHECK(x[i] == static_cast<Scalar>(e.x[i]) && y[i] == static_cast<Scalar>(e.y[i]));
  if (r.status == app::CsvStatus::PathRejected) {
    FUZZ_CHECK(r.path != PathStatus::Ok && !path->loaded());
    return 0;
  }
  FUZZ_CHECK(path->loaded() && path->size() == r.points);
  FUZZ_CHECK(std::isfinite(path->length_m()) && path->length_m() > 0);
  // Queries at the ends, inside, and beyond: the path is extended straight at both ends.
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
  for (int i = 0; i < r.points; ++i) moderate = moderate && std::abs(x[i]) <= 1e6 && std::abs(y[i]) <= 1e6;
  for (int i = 0; moderate && i < r.points; i += 7) {
    const PathProjection pr = path->projectGlobal(x[i] + 1, y[i] - 1);
    FUZZ_CHECK(std::isfinite(pr.s_m) && std::isfinite(pr.lateral_m));
    FUZZ_CHECK(pr.segment >= 0 && pr.segment <= path->size() - 2);
  }
  return 0;
}
