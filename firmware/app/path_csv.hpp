// Reference path from a CSV file, for the ECU program's start-up (the loop gets a loaded path).
// Format: one point per line, "x_m,y_m" (further columns ignored); blank lines, lines starting
// with '#' and one non-numeric header line are skipped.
#pragma once

#include <cstddef>

#include "control/reference_path.hpp"

namespace lmpc::app {

enum class CsvStatus { Ok, CannotOpen, BadLine, TooManyPoints, PathRejected };

struct CsvResult {
  CsvStatus status = CsvStatus::Ok;
  int line = 0;             // 1-based line of a BadLine
  int points = 0;
  int os_error = 0;         // errno of a CannotOpen
  PathStatus path = PathStatus::NotLoaded;  // ReferencePath::load's verdict for PathRejected
};

const char* toString(CsvStatus s);

// Reads up to capacity points of `file` into x_m/y_m.
CsvResult readPathCsv(const char* file, Scalar* x_m, Scalar* y_m, int capacity);

// Reads file and loads it into path (x_m/y_m: scratch of at least Capacity points each).
template <int Capacity>
CsvResult loadPathCsv(const char* file, ReferencePath<Capacity>& path, Scalar wheelbase_m, Scalar* x_m,
                      Scalar* y_m) {
  CsvResult r = readPathCsv(file, x_m, y_m, Capacity);
  if (r.status != CsvStatus::Ok) return r;
  r.path = path.load(x_m, y_m, r.points, wheelbase_m);
  if (r.path != PathStatus::Ok) r.status = CsvStatus::PathRejected;
  return r;
}

}  // namespace lmpc::app
