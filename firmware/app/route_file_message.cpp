// Status names and the one-line messages of the route file loader.
#include <cstring>

#include "app/route_file.hpp"

namespace lmpc::app {

namespace {

// Appends to a fixed buffer, cutting at its end; no printf, so the bare-metal image needs none.
class Text {
 public:
  Text(char* buf, std::size_t size) : buf_(buf), size_(size) {
    if (size_ > 0) buf_[0] = '\0';
  }
  Text& operator<<(const char* s) {
    for (; s != nullptr && *s != '\0'; ++s) put(*s);
    return *this;
  }
  Text& operator<<(int v) {
    char digits[12];
    int n = 0;
    unsigned long long u = v < 0 ? 0ULL - static_cast<unsigned long long>(v) : static_cast<unsigned long long>(v);
    do {
      digits[n++] = static_cast<char>('0' + u % 10);
      u /= 10;
    } while (u != 0);
    if (v < 0) put('-');
    while (n > 0) put(digits[--n]);
    return *this;
  }

 private:
  void put(char c) {
    if (n_ + 1 >= size_) return;
    buf_[n_++] = c;
    buf_[n_] = '\0';
  }
  char* buf_;
  std::size_t size_;
  std::size_t n_ = 0;
};

}  // namespace

const char* toString(RouteFileStatus s) {
  switch (s) {
    case RouteFileStatus::Ok: return "ok";
    case RouteFileStatus::CannotOpen: return "cannot open";
    case RouteFileStatus::LineTooLong: return "line too long";
    case RouteFileStatus::BadLine: return "bad line";
    case RouteFileStatus::BadHeader: return "bad header";
    case RouteFileStatus::DecimalComma: return "decimal comma";
    case RouteFileStatus::NonFinite: return "non-finite coordinate";
    case RouteFileStatus::BadSpeed: return "speed out of range";
    case RouteFileStatus::TooManyPoints: return "too many points";
    case RouteFileStatus::TooFewPoints: return "too few points";
    case RouteFileStatus::LooksLikeDegrees: return "looks like degrees";
    case RouteFileStatus::Count: break;
  }
  return "unknown";
}

void formatRouteError(const RouteFileResult& r, const char* file, char* buf, std::size_t size) {
  Text t(buf, size);
  t << (file != nullptr ? file : "route");
  if (r.line > 0) t << ":" << r.line;
  t << ": ";
  switch (r.status) {
    case RouteFileStatus::Ok:
      t << r.points << " points" << (r.has_speed ? " with speeds" : "");
      break;
    case RouteFileStatus::CannotOpen:
      t << "cannot open or read (" << std::strerror(r.os_error) << ")";
      break;
    case RouteFileStatus::LineTooLong:
      t << "line longer than " << kRouteLineMax << " characters (one point per line: x, y[, v])";
      break;
    case RouteFileStatus::BadLine:
      if (r.column == 0) t << "NUL byte in the line (is this a text file?)";
      else if (r.column > r.fields) t << "no column " << r.column << " (the line has " << r.fields << ")";
      else if (r.field[0] == '\0') t << "column " << r.column << " is empty (expected a number)";
      else
        t << "'" << r.field << "' in column " << r.column
          << " is not a number (x, y in metres; a header only once, before the first point)";
      break;
    case RouteFileStatus::BadHeader:
      t << "header column " << r.column << " ('" << r.field << "') has two meanings (name each of x/x_m, "
        << "y/y_m, v/v_mps/speed/speed_mps once; x, y default to columns 1, 2)";
      break;
    case RouteFileStatus::DecimalComma:
      t << "decimal comma in '" << r.field << "' (use '.' for decimals; separators are , ; tab or space)";
      break;
    case RouteFileStatus::NonFinite:
      t << "'" << r.field << "' in column " << r.column << " is not a finite number (x, y in metres)";
      break;
    case RouteFileStatus::BadSpeed:
      t << "speed '" << r.field << "' in column " << r.column << " is outside 0.."
        << static_cast<int>(kRouteSpeedMax_mps) << " m/s (speeds in m/s; without a header column 3 is the speed)";
      break;
    case RouteFileStatus::TooManyPoints:
      t << r.points << " points, more than the capacity of " << r.limit;
      break;
    case RouteFileStatus::TooFewPoints:
      t << r.points << " points; a route needs at least " << kRouteMinPoints;
      break;
    case RouteFileStatus::LooksLikeDegrees:
      t << "coordinates look like degrees (latitude/longitude); give x, y in metres in a local frame";
      break;
    case RouteFileStatus::Count:
      t << "unknown status";
      break;
  }
}

}  // namespace lmpc::app
