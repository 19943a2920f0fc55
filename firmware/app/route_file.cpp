#include "app/route_file.hpp"

#include <algorithm>
#include <array>
#include <climits>
#include <cmath>
#include <cstring>

#include "app/decimal_number.hpp"

namespace lmpc::app {

namespace {

struct Span {
  const char* p = nullptr;
  std::size_t n = 0;
};

bool isBlank(char c) { return c == ' ' || c == '\t'; }
bool isDigit(char c) { return c >= '0' && c <= '9'; }
char lower(char c) { return c >= 'A' && c <= 'Z' ? static_cast<char>(c - 'A' + 'a') : c; }
bool has(Span s, char c) { return s.n > 0 && std::memchr(s.p, c, s.n) != nullptr; }

Span trim(Span s, bool quotes) {
  auto cut = [quotes](char c) { return isBlank(c) || (quotes && (c == '"' || c == '\'')); };
  while (s.n > 0 && cut(s.p[0])) ++s.p, --s.n;
  while (s.n > 0 && cut(s.p[s.n - 1])) --s.n;
  return s;
}

bool equalsNoCase(Span s, const char* word) {
  std::size_t i = 0;
  for (; i < s.n && word[i] != '\0'; ++i)
    if (lower(s.p[i]) != word[i]) return false;
  return i == s.n && word[i] == '\0';
}

// The fields of a line: split at every `sep`, or at runs of blanks for ' '; each trimmed.
class Fields {
 public:
  Fields(Span line, char sep) : rest_(line), sep_(sep) {}
  bool next(Span& field) {
    if (sep_ == ' ') {
      rest_ = trim(rest_, false);
      if (rest_.n == 0) return false;
      std::size_t i = 0;
      while (i < rest_.n && !isBlank(rest_.p[i])) ++i;
      field = {rest_.p, i};
      rest_ = {rest_.p + i, rest_.n - i};
      return true;
    }
    if (done_) return false;
    const void* at = rest_.n > 0 ? std::memchr(rest_.p, sep_, rest_.n) : nullptr;
    const std::size_t i = at != nullptr ? static_cast<std::size_t>(static_cast<const char*>(at) - rest_.p) : rest_.n;
    field = trim({rest_.p, i}, false);
    done_ = at == nullptr;
    if (!done_) rest_ = {rest_.p + i + 1, rest_.n - i - 1};
    return true;
  }

 private:
  Span rest_;
  char sep_;
  bool done_ = false;
};

Span fieldAt(Span line, char sep, int index) {
  Fields fields(line, sep);
  Span f;
  for (int i = 0; fields.next(f); ++i)
    if (i == index) return f;
  return {};
}

DecimalRead readNumber(Span s, char point) { return readDecimal(s.p, s.n, point); }

bool isDecimalComma(Span s) {
  if (!has(s, ',')) return false;
  const DecimalKind k = readNumber(s, ',').kind;
  return k == DecimalKind::Number || k == DecimalKind::Overflow;
}

char separatorOf(Span line) {
  if (has(line, ';')) return ';';
  if (has(line, '\t')) return '\t';
  if (has(line, ',')) return ',';
  return ' ';
}

// "1,5 2,5": blank-separated tokens that are all decimal-comma numbers, not x,y pairs.
bool decimalCommaTokens(Span line) {
  Fields tokens(line, ' ');
  Span t;
  int n = 0;
  for (; tokens.next(t); ++n)
    if (!isDecimalComma(t)) return false;
  return n >= 2;
}

bool looksNumeric(Span first) {
  if (first.n == 0) return false;
  const char c = first.p[0];
  return isDigit(c) || c == '+' || c == '-' || c == '.' || readNumber(first, '.').kind == DecimalKind::Word;
}

// Column roles of a header name: 0 x, 1 y, 2 v, -1 none.
int roleOf(Span name) {
  if (equalsNoCase(name, "x") || equalsNoCase(name, "x_m")) return 0;
  if (equalsNoCase(name, "y") || equalsNoCase(name, "y_m")) return 1;
  if (equalsNoCase(name, "v") || equalsNoCase(name, "v_mps") || equalsNoCase(name, "speed") ||
      equalsNoCase(name, "speed_mps"))
    return 2;
  return -1;
}

bool isName(Span s) {
  if (s.n == 0 || isDigit(s.p[0])) return false;
  for (std::size_t i = 0; i < s.n; ++i) {
    const char c = lower(s.p[i]);
    if (!(isDigit(c) || (c >= 'a' && c <= 'z') || c == '_')) return false;
  }
  return true;
}

constexpr int kMedianSamples = 257;

// Median segment length of the stored points (docs: every segment, or 257 taken evenly).
double medianStep(const Scalar* x, const Scalar* y, int n) {
  std::array<double, kMedianSamples> d{};
  const int segments = n - 1;
  const int m = std::min(segments, kMedianSamples);
  for (int k = 0; k < m; ++k) {
    const int i = segments <= kMedianSamples
                      ? k
                      : static_cast<int>(static_cast<long long>(k) * (segments - 1) / (kMedianSamples - 1));
    d[k] = std::hypot(static_cast<double>(x[i + 1]) - static_cast<double>(x[i]),
                      static_cast<double>(y[i + 1]) - static_cast<double>(y[i]));
  }
  std::nth_element(d.begin(), d.begin() + m / 2, d.begin() + m);
  return d[m / 2];
}

}  // namespace

bool RouteParser::refuse(RouteFileStatus s, int column, const char* text, std::size_t len) {
  r_.status = s;
  r_.line = line_;
  r_.column = column;
  r_.points = count_;
  constexpr std::size_t kKeep = sizeof r_.field - 1;
  const std::size_t n = std::min(len, kKeep);
  for (std::size_t i = 0; i < n; ++i) {
    const unsigned char c = static_cast<unsigned char>(text[i]);
    r_.field[i] = c < 0x20 || c == 0x7f ? '?' : static_cast<char>(c);  // the message stays one line
  }
  if (len > kKeep) std::memcpy(r_.field + kKeep - 3, "...", 3);
  r_.field[n] = '\0';
  refused_ = true;
  return false;
}

bool RouteParser::feedLine(const char* line, std::size_t len) {
  if (refused_) return false;
  if (line_ < INT_MAX) ++line_;
  Span s{line, line != nullptr ? len : 0};
  if (line_ == 1 && s.n >= 3 && std::memcmp(s.p, "\xEF\xBB\xBF", 3) == 0) s = {s.p + 3, s.n - 3};
  if (s.n > 0 && s.p[s.n - 1] == '\r') --s.n;
  if (s.n > static_cast<std::size_t>(kRouteLineMax)) return refuse(RouteFileStatus::LineTooLong, 0, "", 0);
  if (has(s, '\0')) return refuse(RouteFileStatus::BadLine, 0, "", 0);
  const Span t = trim(s, false);
  if (t.n == 0) return true;
  if (t.p[0] == '#') return header_ || sep_ != 0 || takeHashLine(t.p + 1, t.n - 1);
  if (sep_ == 0) {  // before the first point: a header, or the line that fixes the layout
    const char sep = separatorOf(t);
    if (sep == ',' && decimalCommaTokens(t)) {
      const Span first = fieldAt(t, ' ', 0);
      return refuse(RouteFileStatus::DecimalComma, 1, first.p, first.n);
    }
    if (!header_ && !looksNumeric(fieldAt(t, sep, 0))) return takeHeader(t.p, t.n, sep);
    sep_ = sep;
    if (!header_) {
      Fields fields(t, sep);
      Span f;
      int n = 0;
      while (n < 3 && fields.next(f)) ++n;
      col_v_ = n >= 3 ? 2 : -1;
    }
    r_.has_speed = col_v_ >= 0;
  }
  return takePoint(t.p, t.n);
}

bool RouteParser::takeHashLine(const char* text, std::size_t len) {
  const Span rest = trim({text, len}, false);
  const char sep = separatorOf(rest);
  Fields fields(rest, sep);
  Span f;
  int n = 0;
  bool x = false, y = false;
  for (; fields.next(f); ++n) {
    const Span name = trim(f, true);
    if (!isName(name)) return true;  // a comment
    x = x || roleOf(name) == 0;
    y = y || roleOf(name) == 1;
  }
  return n < 2 || !x || !y || takeHeader(rest.p, rest.n, sep);
}

bool RouteParser::takeHeader(const char* text, std::size_t len, char sep) {
  header_ = true;
  const Span line{text, len};
  int named[3] = {-1, -1, -1};
  Fields fields(line, sep);
  Span f;
  for (int i = 0; fields.next(f); ++i) {
    const Span name = trim(f, true);
    const int role = roleOf(name);
    if (role < 0) continue;
    if (named[role] >= 0) return refuse(RouteFileStatus::BadHeader, i + 1, name.p, name.n);
    named[role] = i;
  }
  col_x_ = named[0] >= 0 ? named[0] : 0;
  col_y_ = named[1] >= 0 ? named[1] : 1;
  col_v_ = named[2];
  int clash = -1;
  if (col_x_ == col_y_) clash = col_x_;
  if (col_v_ >= 0 && (col_v_ == col_x_ || col_v_ == col_y_)) clash = col_v_;
  if (clash >= 0) {
    const Span name = trim(fieldAt(line, sep, clash), true);
    return refuse(RouteFileStatus::BadHeader, clash + 1, name.p, name.n);
  }
  return true;
}

bool RouteParser::takePoint(const char* text, std::size_t len) {
  Span fx, fy, fv;
  Fields fields({text, len}, sep_);
  Span f;
  int n = 0;
  for (; fields.next(f); ++n) {
    if (n == col_x_) fx = f;
    if (n == col_y_) fy = f;
    if (n == col_v_) fv = f;
  }
  r_.fields = n;
  double x = 0, y = 0, v = 0;
  if (!readCoordinate(fx.p, fx.n, col_x_, n, x) || !readCoordinate(fy.p, fy.n, col_y_, n, y)) return false;
  if (col_v_ >= 0 && !readSpeed(fv.p, fv.n, col_v_, n, v)) return false;
  if (count_ < out_.capacity) {
    out_.x_m[count_] = static_cast<Scalar>(x);
    out_.y_m[count_] = static_cast<Scalar>(y);
    if (out_.v_mps != nullptr && col_v_ >= 0) out_.v_mps[count_] = static_cast<Scalar>(v);
  }
  if (count_ < INT_MAX) ++count_;
  small_ = small_ && std::fabs(x) <= 180 && std::fabs(y) <= 180;
  return true;
}

bool RouteParser::readCoordinate(const char* text, std::size_t len, int column, int fields, double& value) {
  if (column >= fields) return refuse(RouteFileStatus::BadLine, column + 1, "", 0);
  const Span f{text, len};
  const DecimalRead num = readNumber(f, '.');
  switch (num.kind) {
    case DecimalKind::Number:
      value = num.value;
      if (std::isfinite(static_cast<Scalar>(value))) return true;
      return refuse(RouteFileStatus::NonFinite, column + 1, text, len);
    case DecimalKind::Overflow:
    case DecimalKind::Word: return refuse(RouteFileStatus::NonFinite, column + 1, text, len);
    case DecimalKind::Syntax: break;
  }
  return refuse(isDecimalComma(f) ? RouteFileStatus::DecimalComma : RouteFileStatus::BadLine, column + 1, text, len);
}

bool RouteParser::readSpeed(const char* text, std::size_t len, int column, int fields, double& value) {
  if (column >= fields) return refuse(RouteFileStatus::BadLine, column + 1, "", 0);
  const Span f{text, len};
  const DecimalRead num = readNumber(f, '.');
  if (num.kind == DecimalKind::Syntax)
    return refuse(isDecimalComma(f) ? RouteFileStatus::DecimalComma : RouteFileStatus::BadLine, column + 1, text, len);
  value = num.value;
  if (num.kind == DecimalKind::Number && value >= 0 && value <= kRouteSpeedMax_mps) return true;
  return refuse(RouteFileStatus::BadSpeed, column + 1, text, len);
}

RouteFileResult RouteParser::finish() {
  if (refused_) return r_;
  r_.points = count_;
  const int capacity = std::max(out_.capacity, 0);
  if (count_ > capacity) {
    r_.status = RouteFileStatus::TooManyPoints;
    r_.limit = capacity;
  } else if (count_ < kRouteMinPoints) {
    r_.status = RouteFileStatus::TooFewPoints;
  } else if (small_ && medianStep(out_.x_m, out_.y_m, count_) < 0.01) {
    r_.status = RouteFileStatus::LooksLikeDegrees;
  }
  return r_;
}

RouteFileResult parseRouteText(const char* text, std::size_t len, RoutePointsView out) {
  RouteParser parser(out);
  if (text == nullptr) len = 0;
  std::size_t start = 0;
  while (start < len) {
    const void* nl = std::memchr(text + start, '\n', len - start);
    const std::size_t end = nl != nullptr ? static_cast<std::size_t>(static_cast<const char*>(nl) - text) : len;
    if (!parser.feedLine(text + start, end - start)) break;
    start = end + 1;
  }
  return parser.finish();
}

}  // namespace lmpc::app
