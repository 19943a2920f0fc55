// Route file loader (docs/routes.md): one test per rule of the format, the messages, and the
// Linux file reader.
#include <gtest/gtest.h>

#include <cerrno>
#include <cmath>
#include <cstdio>
#include <ostream>
#include <random>
#include <string>
#include <vector>

#include "app/route_file.hpp"

namespace lmpc::app {

void PrintTo(RouteFileStatus s, std::ostream* os) { *os << toString(s); }

namespace {

struct Parsed {
  RouteFileResult r;
  std::vector<Scalar> x, y, v;
};

Parsed parse(const std::string& text, int capacity = 64) {
  Parsed p;
  p.x.assign(static_cast<std::size_t>(capacity), -1);
  p.y.assign(static_cast<std::size_t>(capacity), -1);
  p.v.assign(static_cast<std::size_t>(capacity), -1);
  p.r = parseRouteText(text.data(), text.size(), {p.x.data(), p.y.data(), p.v.data(), capacity});
  return p;
}

RouteFileStatus statusOf(const std::string& text) { return parse(text).r.status; }

std::string message(const RouteFileResult& r, const char* file = "route.csv") {
  char buf[256];
  formatRouteError(r, file, buf, sizeof buf);
  return buf;
}

std::string writeTemp(const char* name, const std::string& text) {
  const std::string p = std::string(::testing::TempDir()) + name;
  std::FILE* f = std::fopen(p.c_str(), "wb");
  std::fwrite(text.data(), 1, text.size(), f);
  std::fclose(f);
  return p;
}

TEST(AppRouteFile, GivenXYLines_WhenParsed_ThenPointsInFileOrder) {
  const Parsed p = parse("0,0\n1,0.5\n2,1\n");
  ASSERT_EQ(p.r.status, RouteFileStatus::Ok);
  EXPECT_EQ(p.r.points, 3);
  EXPECT_FALSE(p.r.has_speed);
  EXPECT_EQ(p.x[1], 1);
  EXPECT_EQ(p.y[1], static_cast<Scalar>(0.5));
  EXPECT_EQ(p.x[2], 2);
}

TEST(AppRouteFile, GivenBomAndCrlf_WhenParsed_ThenFirstPointKept) {
  const Parsed p = parse("\xEF\xBB\xBF" "1.5,2\r\n3,4\r\n5,6\r\n");
  ASSERT_EQ(p.r.status, RouteFileStatus::Ok);
  EXPECT_EQ(p.r.points, 3);
  EXPECT_EQ(p.x[0], static_cast<Scalar>(1.5));
  EXPECT_EQ(p.y[2], 6);
  EXPECT_EQ(statusOf("\xEF\xBB\xBF" "x_m,y_m\r\n0,0\r\n1,0\r\n2,0\r\n"), RouteFileStatus::Ok);
  // Only at the start of the text.
  const Parsed later = parse("0,0\n\xEF\xBB\xBF" "1,0\n2,0\n");
  EXPECT_EQ(later.r.status, RouteFileStatus::BadLine);
  EXPECT_EQ(later.r.line, 2);
}

TEST(AppRouteFile, GivenNoFinalLineEnd_WhenParsed_ThenLastLineRead) {
  const Parsed p = parse("0,0\n1,0\n2,7");
  ASSERT_EQ(p.r.status, RouteFileStatus::Ok);
  EXPECT_EQ(p.y[2], 7);
}

TEST(AppRouteFile, GivenBlankAndCommentLines_WhenParsed_ThenSkippedButCounted) {
  EXPECT_EQ(statusOf("\n  \t\n# comment\n   # indented\n0,0\n\n1,0\r\n\r\n2,0\n# end"), RouteFileStatus::Ok);
  const Parsed p = parse("\n# c\n0,0\n\n1,0\nbad,0\n");
  EXPECT_EQ(p.r.status, RouteFileStatus::BadLine);
  EXPECT_EQ(p.r.line, 6);
  EXPECT_EQ(p.r.points, 2);
}

TEST(AppRouteFile, GivenHashHeaderWithFourColumns_WhenParsed_ThenSpeedFromColumn3) {
  const Parsed p = parse("# x_m,y_m,v_mps,z_m\n0,0,5,100\n1,0,6,100\n2,0,7.5,100\n");
  ASSERT_EQ(p.r.status, RouteFileStatus::Ok);
  EXPECT_TRUE(p.r.has_speed);
  EXPECT_EQ(p.v[0], 5);
  EXPECT_EQ(p.v[2], static_cast<Scalar>(7.5));
  EXPECT_EQ(p.x[2], 2);
}

TEST(AppRouteFile, GivenHashLineThatIsNotAListOfNames_WhenParsed_ThenComment) {
  // Free text, one name, or a line after the first point: comments. The plain header follows.
  const Parsed p = parse("# recorded SIL trajectory\n# x, y in metres\n# x\ny,x\n1,2\n# v,x,y\n3,4\n5,6\n");
  ASSERT_EQ(p.r.status, RouteFileStatus::Ok);
  EXPECT_EQ(p.x[0], 2);
  EXPECT_EQ(p.x[1], 4);
  // A '#' header counts as the one header: a plain one after it is a bad line.
  const Parsed twice = parse("# x y\nx,y\n0,0\n1,0\n2,0\n");
  EXPECT_EQ(twice.r.status, RouteFileStatus::BadLine);
  EXPECT_EQ(twice.r.line, 2);
}

TEST(AppRouteFile, GivenHeaderYX_WhenParsed_ThenColumnsSwapped) {
  const Parsed p = parse("y,x\n1,2\n3,4\n5,6\n");
  ASSERT_EQ(p.r.status, RouteFileStatus::Ok);
  EXPECT_EQ(p.x[0], 2);
  EXPECT_EQ(p.y[0], 1);
  EXPECT_EQ(p.x[2], 6);
}

TEST(AppRouteFile, GivenQuotedMixedCaseNames_WhenParsed_ThenMatchedCaseInsensitive) {
  const Parsed p = parse("\"Speed\" ; 'X_M' ; \"y\"\n10;1;2\n11;3;4\n12;5;6\n");
  ASSERT_EQ(p.r.status, RouteFileStatus::Ok);
  EXPECT_TRUE(p.r.has_speed);
  EXPECT_EQ(p.v[1], 11);
  EXPECT_EQ(p.x[1], 3);
  EXPECT_EQ(p.y[1], 4);
}

TEST(AppRouteFile, GivenHeaderWithoutSpeedName_WhenThirdColumn_ThenNoSpeedRead) {
  const Parsed p = parse("x_m,y_m,z_m\n0,0,500\n1,0,-3\n2,0,x\n");
  ASSERT_EQ(p.r.status, RouteFileStatus::Ok);
  EXPECT_FALSE(p.r.has_speed);
  EXPECT_EQ(p.v[0], -1);  // untouched
  // Unknown names: x and y from columns 1 and 2.
  const Parsed q = parse("east,north\n7,8\n9,10\n11,12\n");
  ASSERT_EQ(q.r.status, RouteFileStatus::Ok);
  EXPECT_EQ(q.x[0], 7);
  EXPECT_EQ(q.y[0], 8);
}

TEST(AppRouteFile, GivenNoHeader_WhenFirstLineHasThreeColumns_ThenThirdIsSpeedOnEveryLine) {
  const Parsed p = parse("0 0 1\n1 0 2 99\n2 0 3\n");
  ASSERT_EQ(p.r.status, RouteFileStatus::Ok);
  EXPECT_TRUE(p.r.has_speed);
  EXPECT_EQ(p.v[1], 2);
  const Parsed missing = parse("0,0,1\n1,0\n2,0,3\n");
  EXPECT_EQ(missing.r.status, RouteFileStatus::BadLine);
  EXPECT_EQ(missing.r.line, 2);
  EXPECT_EQ(missing.r.column, 3);
  EXPECT_EQ(missing.r.fields, 2);
  // Two columns on the first line: no speed, a third column later is an extra column.
  const Parsed none = parse("0,0\n1,0,500\n2,0\n");
  EXPECT_EQ(none.r.status, RouteFileStatus::Ok);
  EXPECT_FALSE(none.r.has_speed);
}

TEST(AppRouteFile, GivenSecondNonNumericLine_WhenParsed_ThenBadLine) {
  const Parsed after_header = parse("x,y\nfoo,bar\n0,0\n");
  EXPECT_EQ(after_header.r.status, RouteFileStatus::BadLine);
  EXPECT_EQ(after_header.r.line, 2);
  const Parsed after_point = parse("0,0\nx,y\n1,0\n2,0\n");
  EXPECT_EQ(after_point.r.status, RouteFileStatus::BadLine);
  EXPECT_EQ(after_point.r.line, 2);
  EXPECT_EQ(std::string(after_point.r.field), "x");
  EXPECT_EQ(after_point.r.column, 1);
}

TEST(AppRouteFile, GivenHeaderGivingAColumnTwoMeanings_WhenParsed_ThenBadHeader) {
  const Parsed twice = parse("x,x_m,y\n0,0,0\n");
  EXPECT_EQ(twice.r.status, RouteFileStatus::BadHeader);
  EXPECT_EQ(twice.r.line, 1);
  EXPECT_EQ(twice.r.column, 2);
  EXPECT_EQ(std::string(twice.r.field), "x_m");
  EXPECT_EQ(statusOf("y,foo\n0,0\n"), RouteFileStatus::BadHeader);    // x defaults to y's column 1
  EXPECT_EQ(statusOf("foo,speed\n0,0\n"), RouteFileStatus::BadHeader);  // v on y's default column 2
  EXPECT_EQ(statusOf("# v x y speed\n0 0 0 0\n"), RouteFileStatus::BadHeader);
}

TEST(AppRouteFile, GivenEachSeparator_WhenParsed_ThenSamePoints) {
  const char* texts[] = {
      "0;0\n1.5 ; -2 ; extra\n3;4\n",     "0\t0\n 1.5\t-2\tx\n3\t4\n", "0,0\n1.5 , -2,,\n3,4\n",
      "0 0\n   1.5    -2  x \n3 4\n",     "0 0\n1.5\t-2\n3 4\n",       // tabs are blanks in a space file
  };
  for (const char* t : texts) {
    const Parsed p = parse(t);
    ASSERT_EQ(p.r.status, RouteFileStatus::Ok) << t;
    EXPECT_EQ(p.x[1], static_cast<Scalar>(1.5)) << t;
    EXPECT_EQ(p.y[1], -2) << t;
    EXPECT_EQ(p.x[2], 3) << t;
  }
}

TEST(AppRouteFile, GivenASecondSeparator_WhenParsed_ThenBadLine) {
  const Parsed p = parse("0,0\n1;0\n2,0\n");
  EXPECT_EQ(p.r.status, RouteFileStatus::BadLine);
  EXPECT_EQ(p.r.line, 2);
  EXPECT_EQ(p.r.column, 1);  // "1;0" is one field, not a number
  EXPECT_EQ(statusOf("0;0\n1;0\n2,5;0\n"), RouteFileStatus::DecimalComma);
  EXPECT_EQ(statusOf("0;0\n1\t0\n2;0\n"), RouteFileStatus::BadLine);
}

TEST(AppRouteFile, GivenDecimalCommasInEachForm_WhenParsed_ThenDecimalCommaWithLine) {
  struct Case {
    const char* text;
    int line;
    const char* field;
  } cases[] = {
      {"x;y\n76,152;832,192\n", 2, "76,152"},
      {"# route\n1,5\t2,5\n", 2, "1,5"},
      {"1,5 2,5\n", 1, "1,5"},
      {"1 2\n3 4\n5 6,25\n", 3, "6,25"},
      {"0;0;1\n1;0;2,5\n", 2, "2,5"},  // in the speed column too
  };
  for (const Case& c : cases) {
    const Parsed p = parse(c.text);
    EXPECT_EQ(p.r.status, RouteFileStatus::DecimalComma) << c.text;
    EXPECT_EQ(p.r.line, c.line) << c.text;
    EXPECT_EQ(std::string(p.r.field), c.field) << c.text;
  }
}

TEST(AppRouteFile, GivenCommaSeparatedPairs_WhenParsed_ThenXAndY) {
  const Parsed p = parse("1.5,2.5\n1,2\n3, 4\n");
  ASSERT_EQ(p.r.status, RouteFileStatus::Ok);
  EXPECT_EQ(p.x[0], static_cast<Scalar>(1.5));
  EXPECT_EQ(p.y[0], static_cast<Scalar>(2.5));
  EXPECT_EQ(p.x[1], 1);
  EXPECT_EQ(p.y[1], 2);
  // Not every blank-separated token is a decimal-comma number: commas are separators.
  EXPECT_EQ(statusOf("1,5 2\n"), RouteFileStatus::BadLine);
}

TEST(AppRouteFile, GivenDecimalNumbers_WhenParsed_ThenTheNearestDoubles) {
  const Parsed p = parse("123.456,1e-3\n-0.5E+2,+7\n0.000123456789012345678,6.02214076e23\n");
  ASSERT_EQ(p.r.status, RouteFileStatus::Ok);
  EXPECT_EQ(p.x[0], static_cast<Scalar>(123.456));
  EXPECT_EQ(p.y[0], static_cast<Scalar>(1e-3));
  EXPECT_EQ(p.x[1], -50);
  EXPECT_EQ(p.y[1], 7);
  EXPECT_NEAR(p.x[2], 0.000123456789012345678, 1e-19);
  EXPECT_EQ(p.y[2], static_cast<Scalar>(6.02214076e23));
}

TEST(AppRouteFile, GivenTextThatIsNotANumber_WhenParsed_ThenBadLineAtThatField) {
  const char* fields[] = {"0x10", ".5", "1.", "1e", "1e+", "--1", "+-1", "1_0", "1e5.5", "nanx", "1d3", "\"1\""};
  for (const char* f : fields) {
    const Parsed p = parse(std::string("0,0\n1,") + f + "\n2,0\n");
    EXPECT_EQ(p.r.status, RouteFileStatus::BadLine) << f;
    EXPECT_EQ(p.r.line, 2) << f;
    EXPECT_EQ(p.r.column, 2) << f;
    EXPECT_EQ(std::string(p.r.field), f);
  }
  const Parsed empty = parse("0,0\n1,\n2,0\n");
  EXPECT_EQ(empty.r.status, RouteFileStatus::BadLine);
  EXPECT_EQ(empty.r.column, 2);
  EXPECT_EQ(empty.r.fields, 2);
}

TEST(AppRouteFile, GivenNanInfOrOverflow_WhenParsed_ThenNonFinite) {
  for (const char* f : {"nan", "-NaN", "inf", "+Infinity", "1e400", "-2e308"}) {
    const Parsed p = parse(std::string("0,0\n") + f + ",1\n2,0\n");
    EXPECT_EQ(p.r.status, RouteFileStatus::NonFinite) << f;
    EXPECT_EQ(p.r.line, 2) << f;
    EXPECT_EQ(p.r.column, 1) << f;
  }
  EXPECT_EQ(statusOf("nan,0\n1,0\n2,0\n"), RouteFileStatus::NonFinite);  // a first line, not a header
  EXPECT_EQ(statusOf("0,0\n1,1e-400\n2,0\n"), RouteFileStatus::Ok);       // underflow is 0
}

TEST(AppRouteFile, GivenSpeedsOutsideTheRange_WhenParsed_ThenBadSpeedWithLine) {
  for (const char* v : {"-1", "80.001", "nan", "inf", "1e400", "-1e-300"}) {
    const Parsed p = parse(std::string("0,0,1\n1,0,") + v + "\n2,0,1\n");
    EXPECT_EQ(p.r.status, RouteFileStatus::BadSpeed) << v;
    EXPECT_EQ(p.r.line, 2) << v;
    EXPECT_EQ(p.r.column, 3) << v;
  }
  const Parsed edges = parse("0,0,0\n1,0,80\n2,0,-0\n");
  ASSERT_EQ(edges.r.status, RouteFileStatus::Ok);
  EXPECT_EQ(edges.v[1], 80);
  EXPECT_EQ(statusOf("0,0,1\n1,0,x\n2,0,1\n"), RouteFileStatus::BadLine);
}

TEST(AppRouteFile, GivenNoSpeedStorage_WhenSpeedColumn_ThenCheckedButNotStored) {
  Scalar x[8], y[8];
  const std::string ok = "0,0,5\n1,0,6\n2,0,7\n";
  const RouteFileResult r = parseRouteText(ok.data(), ok.size(), {x, y, nullptr, 8});
  EXPECT_EQ(r.status, RouteFileStatus::Ok);
  EXPECT_TRUE(r.has_speed);
  const std::string bad = "0,0,5\n1,0,90\n2,0,7\n";
  const RouteFileResult b = parseRouteText(bad.data(), bad.size(), {x, y, nullptr, 8});
  EXPECT_EQ(b.status, RouteFileStatus::BadSpeed);
  EXPECT_EQ(b.line, 2);
}

std::string straightRoute(int points, double step_m) {
  std::string t = "x_m,y_m\n";
  char line[64];
  for (int i = 0; i < points; ++i) {
    std::snprintf(line, sizeof line, "%.6f,0\n", i * step_m);
    t += line;
  }
  return t;
}

TEST(AppRouteFile, GivenMorePointsThanCapacity_WhenParsed_ThenTooManyPointsCountedToTheEnd) {
  const Parsed p = parse(straightRoute(kRouteCapacity + 1, 1.0), kRouteCapacity);
  EXPECT_EQ(p.r.status, RouteFileStatus::TooManyPoints);
  EXPECT_EQ(p.r.points, 16385);
  EXPECT_EQ(p.r.limit, 16384);
  EXPECT_EQ(p.r.line, 0);
  EXPECT_EQ(p.x[kRouteCapacity - 1], kRouteCapacity - 1);  // the first capacity points are stored
  EXPECT_EQ(parse(straightRoute(kRouteCapacity, 1.0), kRouteCapacity).r.status, RouteFileStatus::Ok);
  // A bad line after the capacity is still that line's refusal.
  const Parsed late = parse("0,0\n1,0\n2,0\n3,0\n4,x\n", 3);
  EXPECT_EQ(late.r.status, RouteFileStatus::BadLine);
  EXPECT_EQ(late.r.line, 5);
}

TEST(AppRouteFile, GivenFewerThanThreePoints_WhenParsed_ThenTooFewPoints) {
  for (const char* t : {"", "\n\n", "x,y\n", "# only\n", "0,0\n1,0\n"}) {
    const Parsed p = parse(t);
    EXPECT_EQ(p.r.status, RouteFileStatus::TooFewPoints) << t;
    EXPECT_EQ(p.r.line, 0);
  }
  EXPECT_EQ(parse("0,0\n1,0\n").r.points, 2);
}

TEST(AppRouteFile, GivenLatitudeLongitudeInDegrees_WhenParsed_ThenLooksLikeDegrees) {
  for (int n : {50, 1000}) {  // every segment, and 257 of them
    std::string t = "lat,lon\n";
    char line[64];
    for (int i = 0; i < n; ++i) {
      std::snprintf(line, sizeof line, "%.7f,%.7f\n", 48.137 + 5e-5 * i, 11.575 + 2e-5 * i);
      t += line;
    }
    const Parsed p = parse(t, 1024);
    EXPECT_EQ(p.r.status, RouteFileStatus::LooksLikeDegrees) << n;
    EXPECT_EQ(p.r.line, 0);
  }
  // Metres near the origin at 1 m, and centimetre steps beyond 180 m, are routes.
  EXPECT_EQ(parse(straightRoute(100, 1.0), 128).r.status, RouteFileStatus::Ok);
  EXPECT_EQ(statusOf("200,0\n200.01,0\n200.02,0\n"), RouteFileStatus::Ok);
  EXPECT_EQ(statusOf("0,0\n0.001,0\n0.002,0\n"), RouteFileStatus::LooksLikeDegrees);
  // The median, not the mean: one long jump does not make degrees metres.
  EXPECT_EQ(statusOf("0,0\n0.001,0\n0.002,0\n100,0\n"), RouteFileStatus::LooksLikeDegrees);
}

TEST(AppRouteFile, GivenSevenKilometreLapAtOneMetre_WhenParsed_ThenAccepted) {
  constexpr int kPoints = 7000;
  const double radius_m = kPoints / (2 * M_PI);
  std::string t = "# 7 km lap\nx_m;y_m;v_mps\n";
  char line[96];
  for (int i = 0; i < kPoints; ++i) {
    const double a = 2 * M_PI * i / kPoints;
    std::snprintf(line, sizeof line, "%.4f;%.4f;%.1f\n", radius_m * std::cos(a), radius_m * std::sin(a), 13.9);
    t += line;
  }
  const Parsed p = parse(t, kRouteCapacity);
  ASSERT_EQ(p.r.status, RouteFileStatus::Ok);
  EXPECT_EQ(p.r.points, kPoints);
  EXPECT_NEAR(p.x[kPoints / 2], -radius_m, 1e-3);
  EXPECT_EQ(p.v[kPoints - 1], static_cast<Scalar>(13.9));
}

TEST(AppRouteFile, GivenLineLongerThan255Characters_WhenParsed_ThenLineTooLong) {
  const std::string pad255 = "0,0" + std::string(252, ' ');
  EXPECT_EQ(statusOf(pad255 + "\n1,0\n2,0\n"), RouteFileStatus::Ok);
  EXPECT_EQ(statusOf(pad255 + "\r\n1,0\r\n2,0\r\n"), RouteFileStatus::Ok);  // the '\r' is the line end
  EXPECT_EQ(statusOf("\xEF\xBB\xBF" + pad255 + "\n1,0\n2,0\n"), RouteFileStatus::Ok);
  const Parsed p = parse("0,0\n" + pad255 + " \n2,0\n");
  EXPECT_EQ(p.r.status, RouteFileStatus::LineTooLong);
  EXPECT_EQ(p.r.line, 2);
  EXPECT_EQ(statusOf("# " + std::string(300, 'c') + "\n0,0\n1,0\n2,0\n"), RouteFileStatus::LineTooLong);
}

TEST(AppRouteFile, GivenNulByte_WhenParsed_ThenBadLine) {
  const std::string t("0,0\n1,0\0junk\n2,0\n", 17);
  const Parsed p = parse(t);
  EXPECT_EQ(p.r.status, RouteFileStatus::BadLine);
  EXPECT_EQ(p.r.line, 2);
  EXPECT_EQ(p.r.column, 0);
  EXPECT_EQ(statusOf(std::string("# a\0b\n0,0\n1,0\n2,0\n", 18)), RouteFileStatus::BadLine);
}

TEST(AppRouteFile, GivenArbitraryBytes_WhenParsed_ThenAStatusAndNoOverrun) {
  std::mt19937 rng(12345);
  const char alphabet[] = "0123456789.,;\t -+eE#\r\nnaifxyv_\"\xEF\xBB\xBF";
  for (int k = 0; k < 3000; ++k) {
    std::string t(rng() % 400, ' ');
    for (char& c : t) c = (rng() % 8 == 0) ? static_cast<char>(rng()) : alphabet[rng() % (sizeof alphabet - 1)];
    const Parsed p = parse(t, 4);
    EXPECT_LT(static_cast<int>(p.r.status), static_cast<int>(RouteFileStatus::Count));
    EXPECT_GE(p.r.points, 0);
    EXPECT_LT(std::string(p.r.field).size(), sizeof p.r.field);
  }
}

TEST(AppRouteFile, GivenARefusal_WhenMoreLinesFed_ThenTheyAreNotRead) {
  Scalar x[4], y[4];
  RouteParser parser({x, y, nullptr, 4});
  EXPECT_TRUE(parser.feedLine("0,0", 3));
  EXPECT_FALSE(parser.feedLine("1,x", 3));
  EXPECT_FALSE(parser.feedLine("2,0", 3));
  const RouteFileResult r = parser.finish();
  EXPECT_EQ(r.status, RouteFileStatus::BadLine);
  EXPECT_EQ(r.line, 2);
  EXPECT_EQ(r.points, 1);
}

TEST(AppRouteFile, GivenEachRefusal_WhenFormatted_ThenOneLineNamingFileLineCountAndLimit) {
  EXPECT_EQ(message(parse("x;y\n0;0\n1;0\n2;0\n3;0\n4;0\n5;0\n6;0\n7;0\n8;0\n9;0\n10;0\n11;0\n12;0\n13;0\n14;0\n"
                          "76,152;832,192\n")
                        .r),
            "route.csv:17: decimal comma in '76,152' (use '.' for decimals; separators are , ; tab or space)");
  RouteFileResult many;
  many.status = RouteFileStatus::TooManyPoints;
  many.points = 20001;
  many.limit = 16384;
  EXPECT_EQ(message(many), "route.csv: 20001 points, more than the capacity of 16384");
  EXPECT_EQ(message(parse("0,0\n0.001,0\n0.002,0\n").r),
            "route.csv: coordinates look like degrees (latitude/longitude); give x, y in metres in a local frame");
  EXPECT_EQ(message(parse("0,0\n1,0\n").r), "route.csv: 2 points; a route needs at least 3");
  EXPECT_EQ(message(parse("0,0\n1,abc\n").r).rfind("route.csv:2: 'abc' in column 2 is not a number", 0), 0u);
  EXPECT_EQ(message(parse("0,0,1\n1,0\n").r), "route.csv:2: no column 3 (the line has 2)");
  EXPECT_NE(message(parse("0,0,1\n1,0,95\n").r).find("speed '95' in column 3 is outside 0..80 m/s"), std::string::npos);
  EXPECT_NE(message(parse("0,0\n1,nan\n").r).find("route.csv:2: 'nan' in column 2"), std::string::npos);
  EXPECT_NE(message(parse("x,x\n").r).find("route.csv:1: header column 2 ('x')"), std::string::npos);
  EXPECT_NE(message(parse("0,0\n" + std::string(300, '1') + "\n").r).find("route.csv:2: line longer than 255"),
            std::string::npos);
  RouteFileResult missing;
  missing.status = RouteFileStatus::CannotOpen;
  missing.os_error = ENOENT;
  EXPECT_EQ(message(missing, "/no/such.csv"), "/no/such.csv: cannot open or read (No such file or directory)");
  // Every status gives one line; a long field is cut; a short buffer is cut and terminated.
  const Parsed longfield = parse("0,0\n1," + std::string(100, 'z') + "\n");
  EXPECT_EQ(std::string(longfield.r.field), std::string(28, 'z') + "...");
  for (int s = 0; s < static_cast<int>(RouteFileStatus::Count); ++s) {
    RouteFileResult r = longfield.r;
    r.status = static_cast<RouteFileStatus>(s);
    const std::string m = message(r);
    EXPECT_EQ(m.find('\n'), std::string::npos) << m;
    EXPECT_GT(m.size(), 12u) << m;
  }
  char small[8];
  formatRouteError(many, "route.csv", small, sizeof small);
  EXPECT_EQ(std::string(small), "route.c");
}

TEST(AppRouteFile, GivenEveryStatus_WhenNamed_ThenDistinctNames) {
  std::vector<std::string> names;
  for (int s = 0; s < static_cast<int>(RouteFileStatus::Count); ++s) {
    const std::string n = toString(static_cast<RouteFileStatus>(s));
    EXPECT_NE(n, "unknown");
    for (const std::string& other : names) EXPECT_NE(n, other);
    names.push_back(n);
  }
}

TEST(AppRouteFile, GivenATempFile_WhenRead_ThenSameAsTheParsedText) {
  std::string text = "\xEF\xBB\xBF# x_m y_m v_mps\r\n";
  for (int i = 0; i < 3000; ++i) text += std::to_string(0.5 * i) + " " + std::to_string(0.01 * i) + " 3.5\r\n";
  text += "# no line end after the last point\r\n3000 30 4";
  const std::string path = writeTemp("route_ok.csv", text);
  std::vector<Scalar> x(4096), y(4096), v(4096);
  const RouteFileResult r = readRouteFile(path.c_str(), {x.data(), y.data(), v.data(), 4096});
  const Parsed p = parse(text, 4096);
  ASSERT_EQ(r.status, RouteFileStatus::Ok);
  EXPECT_EQ(r.points, 3001);
  EXPECT_EQ(r.points, p.r.points);
  EXPECT_TRUE(r.has_speed);
  for (int i = 0; i < r.points; ++i) {
    ASSERT_EQ(x[i], p.x[i]) << i;
    ASSERT_EQ(y[i], p.y[i]) << i;
    ASSERT_EQ(v[i], p.v[i]) << i;
  }
  EXPECT_EQ(v[3000], 4);
}

TEST(AppRouteFile, GivenAFileLineLongerThanTheBuffer_WhenRead_ThenLineTooLongNotSplit) {
  // Before: a 256-byte fgets buffer read "0,0,<spaces>5,7" as the points (0, 0) and (5, 7).
  for (std::size_t pad : {253u, 600u, 5000u}) {
    const std::string path = writeTemp("route_long.csv", "1,0\n0,0," + std::string(pad, ' ') + "5,7\n2,0\n3,0\n");
    Scalar x[8], y[8];
    const RouteFileResult r = readRouteFile(path.c_str(), {x, y, nullptr, 8});
    EXPECT_EQ(r.status, RouteFileStatus::LineTooLong) << pad;
    EXPECT_EQ(r.line, 2) << pad;
    EXPECT_EQ(r.points, 1) << pad;
  }
}

TEST(AppRouteFile, GivenAMissingFileOrADirectory_WhenRead_ThenCannotOpenWithErrno) {
  Scalar x[4], y[4];
  const RouteFileResult r = readRouteFile("/nonexistent/route.csv", {x, y, nullptr, 4});
  EXPECT_EQ(r.status, RouteFileStatus::CannotOpen);
  EXPECT_EQ(r.os_error, ENOENT);
  EXPECT_EQ(r.line, 0);
  const RouteFileResult d = readRouteFile(::testing::TempDir().c_str(), {x, y, nullptr, 4});
  EXPECT_EQ(d.status, RouteFileStatus::CannotOpen);
  EXPECT_EQ(d.os_error, EISDIR);
}

}  // namespace
}  // namespace lmpc::app
