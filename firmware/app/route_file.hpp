// Route files: the reference path as text, one point per line (docs/routes.md, "Route files").
// The parser is pure (no files, no heap) and reads one line at a time; readRouteFile() feeds it
// from a file on Linux, parseRouteText() from text in memory.
//
// Format:
// - One point per line: x, y in metres, optional v in m/s as a further column. Extra columns
//   are ignored.
// - A UTF-8 byte-order mark at the start of the text is stripped. LF and CRLF line ends (one
//   trailing '\r' is dropped). At most 255 bytes before the line end, else LineTooLong. A line
//   with a NUL byte is BadLine.
// - Blank lines (spaces, tabs) are skipped. A line whose first non-blank character is '#' is a
//   comment, except before the first point and any header a '#' line whose remainder is two or
//   more names ([A-Za-z_][A-Za-z0-9_]*) including an x and a y name: that is the header
//   ("# x_m,y_m,v_mps,z_m").
// - Header: at most one, before the first point: the first non-blank, non-comment line that is
//   not numeric (its first field does not start with a digit, '+', '-' or '.' and is not a
//   nan/inf word), or a '#' line as above. It is split by the separator rule below applied to
//   itself; names are trimmed of blanks and quotes, case-insensitive: x, x_m; y, y_m; v, v_mps,
//   speed, speed_mps. x and y come from their named columns (columns 1 and 2 when not named),
//   the speed only from a named column. A name given twice, or two of x, y, v on one column:
//   BadHeader. Without a header: x = column 1, y = column 2, and v = column 3 when the first
//   point's line has one. Every point needs the columns of x, y (and v) or it is BadLine, so a
//   second non-numeric line is BadLine.
// - Separator: one per file, detected on the first point's line: ';' present -> ';'; else a
//   tab -> tab; else ',' present -> ',', unless the line has two or more blank-separated tokens
//   and each is a number with a decimal comma (DecimalComma); else runs of blanks. Blanks
//   around fields are trimmed.
// - Decimal commas: a field of x, y or v that is not a number but is one with ',' read as '.'
//   is DecimalComma ("76,152;832,192", "1,5\t2,5", "1,5 2,5"); "1.5,2.5" and "1,2" are (x, y).
// - Numbers: [+-]digits[.digits][(e|E)[+-]digits]. x, y: a nan/inf word or a value that
//   overflows double (or Scalar) is NonFinite; anything else that is not a number is BadLine.
//   Fields are checked in the order x, y, v; the first refusal ends the file.
// - Speed: finite and 0 <= v <= 80 m/s, else BadSpeed (nan, inf, overflow included). With
//   v_mps == nullptr the speed is checked but not stored.
// - After the last line: more points than out.capacity -> TooManyPoints (the points beyond the
//   capacity are not stored but counted to the end); fewer than 3 -> TooFewPoints; every |x|,
//   |y| <= 180 and the median segment length below 0.01 -> LooksLikeDegrees (1 cm in metres,
//   ~1 km if the numbers are degrees). The median is the middle one (index m/2 after sorting) of
//   the m segment lengths, or of 257 of them when there are more: segments k (m - 1) / 256,
//   k = 0..256, integer division.
//
// Capacity: kRouteCapacity points on every Linux target (ECU program, SIL tools). The
// bare-metal image (firmware/m7) has no file system: it takes a route already conditioned
// (ReferencePath::assign), as many samples as its RAM holds beside the controller (the replay
// image: 201 samples, 8 KiB, on a 64 KiB part; docs/targets.md).
#pragma once

#include <cstddef>
#include <cstdint>

#include "control/scalar.hpp"

namespace lmpc::app {

constexpr int kRouteCapacity = 16384;   // points: 16 km at 1 m spacing
constexpr int kRouteLineMax = 255;      // bytes before the line end
constexpr double kRouteSpeedMax_mps = 80;
constexpr int kRouteMinPoints = 3;

// Caller-owned storage of capacity points each; v_mps may be nullptr.
struct RoutePointsView {
  Scalar* x_m = nullptr;
  Scalar* y_m = nullptr;
  Scalar* v_mps = nullptr;
  int capacity = 0;
};

enum class RouteFileStatus : std::uint8_t {
  Ok,
  CannotOpen,        // the file cannot be opened or read (os_error)
  LineTooLong,       // more than kRouteLineMax bytes before the line end
  BadLine,           // not a number, a missing column, or a NUL byte
  BadHeader,         // a column name given twice, or x, y, v sharing a column
  DecimalComma,      // a number written with ',' for '.'
  NonFinite,         // nan/inf or an overflowing x or y
  BadSpeed,          // a speed outside 0..80 m/s or not finite
  TooManyPoints,     // more points than the capacity
  TooFewPoints,      // fewer than kRouteMinPoints
  LooksLikeDegrees,  // latitude/longitude, not metres
  Count,
};

const char* toString(RouteFileStatus s);

struct RouteFileResult {
  RouteFileStatus status = RouteFileStatus::Ok;
  int line = 0;          // 1-based line of the refusal (0: the whole file)
  int points = 0;        // points read (TooManyPoints: the points in the file, counted to its end)
  int limit = 0;         // the capacity, for TooManyPoints
  bool has_speed = false;  // a speed column was read
  int os_error = 0;      // errno of CannotOpen
  int column = 0;        // 1-based column of the refused field (0: the line as a whole)
  int fields = 0;        // fields on the refused line
  char field[32] = {};   // the refused field's text, cut to fit and made printable
};

// One line at a time: feedLine() for each line, then finish(). Holds no line and no heap, so
// a reader can use any line buffer longer than kRouteLineMax + 1.
class RouteParser {
 public:
  explicit RouteParser(RoutePointsView out) : out_(out) {}

  // One line without its '\n'. False once a line is refused: later lines are not read.
  bool feedLine(const char* line, std::size_t len);
  // The refusal, or the checks of the whole file after its last line.
  RouteFileResult finish();

 private:
  bool takeHeader(const char* text, std::size_t len, char sep);
  bool takeHashLine(const char* text, std::size_t len);
  bool takePoint(const char* text, std::size_t len);
  bool readCoordinate(const char* text, std::size_t len, int column, int fields, double& value);
  bool readSpeed(const char* text, std::size_t len, int column, int fields, double& value);
  bool refuse(RouteFileStatus s, int column, const char* text, std::size_t len);

  RoutePointsView out_;
  RouteFileResult r_;
  int line_ = 0;
  int count_ = 0;
  bool refused_ = false;
  bool header_ = false;
  char sep_ = 0;  // 0 until the first point fixes it; ' ' stands for runs of blanks
  int col_x_ = 0, col_y_ = 1, col_v_ = -1;  // 0-based; col_v_ < 0: no speed column
  bool small_ = true;  // every |x|, |y| <= 180 so far
};

RouteFileResult parseRouteText(const char* text, std::size_t len, RoutePointsView out);

// Linux only (route_file_linux.cpp): reads `path` line by line into out.
RouteFileResult readRouteFile(const char* path, RoutePointsView out);

// One line for a person, "FILE:LINE: what is wrong (and what to do)"; always NUL-terminated.
void formatRouteError(const RouteFileResult& r, const char* file, char* buf, std::size_t size);

}  // namespace lmpc::app
