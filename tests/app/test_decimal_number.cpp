// Strict decimal reader of the route files: syntax, words, overflow, and values against the C
// library's correctly rounded std::strtod (used here only on strings of the strict syntax).
#include <gtest/gtest.h>

#include <cfloat>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <random>
#include <string>

#include "app/decimal_number.hpp"

namespace lmpc::app {
namespace {

DecimalRead read(const std::string& s, char point = '.') { return readDecimal(s.data(), s.size(), point); }

std::int64_t orderedBits(double d) {
  std::int64_t b;
  std::memcpy(&b, &d, sizeof b);
  return b < 0 ? INT64_MIN - b : b;  // monotonic in d, so a difference counts ulps
}

std::int64_t ulps(double a, double b) {
  const std::int64_t d = orderedBits(a) - orderedBits(b);
  return d < 0 ? -d : d;
}

TEST(AppDecimalNumber, GivenTheStrictSyntax_WhenRead_ThenNumbers) {
  struct Case {
    const char* text;
    double value;
  } cases[] = {{"0", 0},       {"-0", -0.0},       {"+7", 7},          {"123.456", 123.456}, {"1e-3", 1e-3},
               {"1E3", 1e3},   {"-2.5e+2", -250},  {"007.50", 7.5},    {"0.1", 0.1},         {"1e0", 1},
               {"1e-400", 0},  {"0e99999", 0},     {"4.9e-324", 4.9e-324}};
  for (const Case& c : cases) {
    const DecimalRead r = read(c.text);
    ASSERT_EQ(r.kind, DecimalKind::Number) << c.text;
    EXPECT_EQ(r.value, c.value) << c.text;
    EXPECT_EQ(std::signbit(r.value), std::signbit(c.value)) << c.text;
  }
  EXPECT_EQ(read("1,5", ',').value, 1.5);
  EXPECT_EQ(read("1,5").kind, DecimalKind::Syntax);
}

TEST(AppDecimalNumber, GivenAnythingElse_WhenRead_ThenSyntaxOrWord) {
  for (const char* s : {"", "+", "-", ".", ".5", "5.", "1e", "1e+", "e5", "0x1p3", "1 ", " 1", "1.2.3", "--1", "1f",
                        "nanx", "in", "infinit", "１"})
    EXPECT_EQ(read(s).kind, DecimalKind::Syntax) << s;
  for (const char* s : {"nan", "NaN", "-nan", "inf", "+INF", "Infinity", "-infinity"})
    EXPECT_EQ(read(s).kind, DecimalKind::Word) << s;
  for (const char* s : {"1e309", "-1.8e308", "1e100000000000", "99999999999999999999e290"})
    EXPECT_EQ(read(s).kind, DecimalKind::Overflow) << s;
  EXPECT_EQ(read("1.7976931348623157e308").value, DBL_MAX);
}

TEST(AppDecimalNumber, GivenShortDecimals_WhenRead_ThenExactlyTheNearestDouble) {
  // Up to 15 significant digits and |exponent| <= 22: one rounding, so equal to strtod.
  std::mt19937_64 rng(7);
  char buf[64];
  for (int k = 0; k < 200000; ++k) {
    const long long digits = static_cast<long long>(rng() % 1000000000000000ULL);
    const int exp10 = static_cast<int>(rng() % 45) - 22;
    std::snprintf(buf, sizeof buf, "%lldE%d", digits, exp10);
    const DecimalRead r = read(buf);
    ASSERT_EQ(r.kind, DecimalKind::Number) << buf;
    ASSERT_EQ(r.value, std::strtod(buf, nullptr)) << buf;
  }
}

TEST(AppDecimalNumber, GivenPrintedDoubles_WhenRead_ThenWithinOneUlpOfStrtod) {
  std::mt19937_64 rng(11);
  std::uniform_real_distribution<double> unit(-1, 1);
  char buf[400];  // %.6f of 1e308 has 316 characters
  int exact = 0, total = 0;
  for (int k = 0; k < 100000; ++k) {
    double d;
    if (k % 2 == 0) {
      d = unit(rng) * std::pow(10.0, static_cast<int>(rng() % 600) - 300);  // any magnitude
    } else {
      const std::uint64_t bits = rng();
      std::memcpy(&d, &bits, sizeof d);
      if (!std::isfinite(d)) continue;
    }
    for (const char* fmt : {"%.17g", "%.15g", "%.6f", "%.3e"}) {
      std::snprintf(buf, sizeof buf, fmt, d);
      const DecimalRead r = read(buf);
      ASSERT_EQ(r.kind, DecimalKind::Number) << buf;
      const double want = std::strtod(buf, nullptr);
      ASSERT_LE(ulps(r.value, want), 1) << buf;
      exact += r.value == want;
      ++total;
    }
  }
  EXPECT_GT(exact, total * 0.99);  // off by one only in rare double-rounding cases
  // %.17g round-trips the double that was printed, to within that ulp.
  for (double d : {123.456, 1e-3, 0.1, 2.0 / 3.0, 6378137.0 * M_PI, 1e-300, 1.7976931348623157e308}) {
    std::snprintf(buf, sizeof buf, "%.17g", d);
    EXPECT_LE(ulps(read(buf).value, d), 1) << buf;
  }
}

TEST(AppDecimalNumber, GivenDoublesPrintedWith17Digits_WhenRead_ThenTheSameDoubles) {
  // A printed double is far from a rounding midpoint, so the long double path rounds it right.
  if (LDBL_MANT_DIG < 64) GTEST_SKIP() << "long double is double here: within an ulp only";
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> metres(-2e4, 2e4);
  char buf[64];
  for (int k = 0; k < 200000; ++k) {
    double d = metres(rng);
    if (k % 2 == 1) {
      const std::uint64_t bits = rng();
      std::memcpy(&d, &bits, sizeof d);
      if (!std::isfinite(d)) continue;
    }
    std::snprintf(buf, sizeof buf, "%.17g", d);
    ASSERT_EQ(read(buf).value, d) << buf;
  }
}

TEST(AppDecimalNumber, GivenManyDigits_WhenRead_ThenDigitsBeyond19DroppedNotMisplaced) {
  EXPECT_NEAR(read("123456789012345678901234567890").value, 1.2345678901234568e29, 1e14);
  EXPECT_NEAR(read("0.000000000000000000000000000001234567890123456789012345").value, 1.2345678901234568e-30, 1e-45);
  EXPECT_EQ(read(std::string(200, '0') + "1.5").value, 1.5);
  EXPECT_EQ(read("1." + std::string(200, '0') + "1").value, 1.0);
}

}  // namespace
}  // namespace lmpc::app
