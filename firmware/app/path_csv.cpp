#include "app/path_csv.hpp"

#include <cerrno>
#include <cstdio>
#include <cstdlib>
#include <cstring>

namespace lmpc::app {

const char* toString(CsvStatus s) {
  switch (s) {
    case CsvStatus::Ok: return "ok";
    case CsvStatus::CannotOpen: return "cannot open file";
    case CsvStatus::BadLine: return "line is not 'x_m,y_m' with two finite numbers";
    case CsvStatus::TooManyPoints: return "more points than the path capacity";
    case CsvStatus::PathRejected: return "path rejected";
  }
  return "unknown";
}

namespace {

// Parses "x,y[,...]" (spaces allowed around the numbers). False for anything else.
bool parsePoint(const char* line, double& x, double& y) {
  char* end = nullptr;
  x = std::strtod(line, &end);
  if (end == line) return false;
  while (*end == ' ' || *end == '\t') ++end;
  if (*end != ',' && *end != ';') return false;
  const char* p = end + 1;
  y = std::strtod(p, &end);
  if (end == p) return false;
  while (*end == ' ' || *end == '\t' || *end == '\r' || *end == '\n') ++end;
  return (*end == '\0' || *end == ',' || *end == ';') && std::isfinite(x) && std::isfinite(y);
}

bool blank(const char* s) {
  for (; *s != '\0'; ++s)
    if (*s != ' ' && *s != '\t' && *s != '\r' && *s != '\n') return false;
  return true;
}

}  // namespace

CsvResult readPathCsv(const char* file, Scalar* x_m, Scalar* y_m, int capacity) {
  CsvResult r;
  std::FILE* f = std::fopen(file, "r");
  if (f == nullptr) {
    r.status = CsvStatus::CannotOpen;
    r.os_error = errno;
    return r;
  }
  char line[256];
  int lineno = 0;
  bool header_allowed = true;
  for (;;) {
    std::memset(line, 0, sizeof line);  // so that memchr below sees only this read
    if (std::fgets(line, sizeof line, f) == nullptr) break;
    ++lineno;
    // A line longer than the buffer would come back in pieces, its tail taken as another point.
    if (std::memchr(line, '\n', sizeof line - 1) == nullptr && !std::feof(f)) {
      r.status = CsvStatus::BadLine;
      r.line = lineno;
      break;
    }
    const char* s = line;
    while (*s == ' ' || *s == '\t') ++s;
    if (*s == '#' || blank(s)) continue;
    double x = 0, y = 0;
    if (!parsePoint(s, x, y)) {
      if (header_allowed) {  // e.g. "x_m,y_m"
        header_allowed = false;
        continue;
      }
      r.status = CsvStatus::BadLine;
      r.line = lineno;
      break;
    }
    header_allowed = false;
    if (r.points >= capacity) {
      r.status = CsvStatus::TooManyPoints;
      r.line = lineno;
      break;
    }
    x_m[r.points] = static_cast<Scalar>(x);
    y_m[r.points] = static_cast<Scalar>(y);
    ++r.points;
  }
  std::fclose(f);
  return r;
}

}  // namespace lmpc::app
