#include "app/decimal_number.hpp"

#include <cmath>

namespace lmpc::app {

namespace {

constexpr double kExactPow10[] = {1e0,  1e1,  1e2,  1e3,  1e4,  1e5,  1e6,  1e7,  1e8,  1e9,  1e10, 1e11,
                                  1e12, 1e13, 1e14, 1e15, 1e16, 1e17, 1e18, 1e19, 1e20, 1e21, 1e22};
constexpr long double kPow10Squares[] = {1e1L, 1e2L, 1e4L, 1e8L, 1e16L, 1e32L, 1e64L, 1e128L, 1e256L};
constexpr int kMaxDigits = 19;  // 10^19 - 1 fits a uint64

bool isDigit(char c) { return c >= '0' && c <= '9'; }

bool isWord(const char* p, std::size_t n, const char* word) {
  std::size_t i = 0;
  for (; i < n && word[i] != '\0'; ++i) {
    const char c = p[i] >= 'A' && p[i] <= 'Z' ? static_cast<char>(p[i] - 'A' + 'a') : p[i];
    if (c != word[i]) return false;
  }
  return i == n && word[i] == '\0';
}

// 10^k for 0 <= k < 512; exact up to 10^27 where long double has a 64-bit mantissa.
long double pow10L(long k) {
  long double p = 1;
  for (int b = 0; k != 0 && b < 9; ++b, k >>= 1)
    if ((k & 1) != 0) p *= kPow10Squares[b];
  return p;
}

// digits * 10^exp10, digits of `significant` decimal digits.
double scale(std::uint64_t digits, int significant, long exp10) {
  if (digits == 0) return 0;
  if (significant + exp10 > 310) return HUGE_VAL;
  if (significant + exp10 < -330) return 0;
  if (digits <= (std::uint64_t{1} << 53) && exp10 >= -22 && exp10 <= 22) {  // both exact: one rounding
    const double d = static_cast<double>(digits);
    return exp10 < 0 ? d / kExactPow10[-exp10] : d * kExactPow10[exp10];
  }
  long double v = static_cast<long double>(digits);
  if (exp10 > 0) return static_cast<double>(v * pow10L(exp10));
  long k = -exp10;
  if (k > 300) {  // two steps, so that 10^k stays finite where long double is double
    v /= pow10L(300);
    k -= 300;
  }
  return static_cast<double>(v / pow10L(k));
}

}  // namespace

DecimalRead readDecimal(const char* p, std::size_t n, char point) {
  if (p == nullptr) n = 0;
  std::size_t i = 0;
  const bool negative = n > 0 && p[0] == '-';
  if (n > 0 && (p[0] == '+' || p[0] == '-')) ++i;
  if (isWord(p + i, n - i, "nan") || isWord(p + i, n - i, "inf") || isWord(p + i, n - i, "infinity"))
    return {DecimalKind::Word, 0};

  std::uint64_t digits = 0;
  int significant = 0;
  long exp10 = 0;  // bounded: the digits are bounded by n, the exponent is capped below
  auto take = [&](char c, bool fraction) {
    const int d = c - '0';
    if (digits == 0 && d == 0) {  // a leading zero
      if (fraction) --exp10;
    } else if (significant < kMaxDigits) {
      digits = digits * 10 + static_cast<std::uint64_t>(d);
      ++significant;
      if (fraction) --exp10;
    } else if (!fraction) {
      ++exp10;  // a dropped integer digit still counts for the magnitude
    }
  };
  std::size_t start = i;
  for (; i < n && isDigit(p[i]); ++i) take(p[i], false);
  if (i == start) return {};
  if (i < n && p[i] == point) {
    start = ++i;
    for (; i < n && isDigit(p[i]); ++i) take(p[i], true);
    if (i == start) return {};
  }
  if (i < n && (p[i] == 'e' || p[i] == 'E')) {
    ++i;
    const bool exp_negative = i < n && p[i] == '-';
    if (i < n && (p[i] == '+' || p[i] == '-')) ++i;
    start = i;
    long e = 0;
    for (; i < n && isDigit(p[i]); ++i)
      if (e < 100000) e = e * 10 + (p[i] - '0');  // far beyond any finite double
    if (i == start) return {};
    exp10 += exp_negative ? -e : e;
  }
  if (i != n) return {};
  const double v = scale(digits, significant, exp10);
  if (!std::isfinite(v)) return {DecimalKind::Overflow, 0};
  return {DecimalKind::Number, negative ? -v : v};
}

}  // namespace lmpc::app
