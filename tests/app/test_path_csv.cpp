// CSV path loader of the ECU program: header, comments, bad lines with their number, capacity.
#include <gtest/gtest.h>

#include <cstdio>
#include <string>

#include "app/path_csv.hpp"

namespace lmpc::app {
namespace {

std::string writeTemp(const char* name, const char* text) {
  const std::string p = std::string(::testing::TempDir()) + name;
  std::FILE* f = std::fopen(p.c_str(), "w");
  std::fputs(text, f);
  std::fclose(f);
  return p;
}

TEST(AppPathCsv, LoadsHeaderCommentsAndExtraColumns) {
  const std::string p = writeTemp("ok.csv", "x_m,y_m\n# comment\n0,0\n1.5, 0.25,extra\n\n3,1\n");
  ReferencePath<8> path;
  Scalar xs[8], ys[8];
  const CsvResult r = loadPathCsv(p.c_str(), path, 2.6, xs, ys);
  ASSERT_EQ(r.status, CsvStatus::Ok);
  EXPECT_EQ(r.points, 3);
  EXPECT_EQ(path.size(), 3);
  EXPECT_DOUBLE_EQ(ys[1], 0.25);
}

TEST(AppPathCsv, ReportsEachFailure) {
  ReferencePath<4> path;
  Scalar xs[4], ys[4];
  EXPECT_EQ(loadPathCsv("/nonexistent/p.csv", path, 2.6, xs, ys).status, CsvStatus::CannotOpen);
  const CsvResult bad = loadPathCsv(writeTemp("bad.csv", "0,0\n1,x\n").c_str(), path, 2.6, xs, ys);
  EXPECT_EQ(bad.status, CsvStatus::BadLine);
  EXPECT_EQ(bad.line, 2);
  EXPECT_EQ(loadPathCsv(writeTemp("nan.csv", "0,0\n1,nan\n2,0\n").c_str(), path, 2.6, xs, ys).status,
            CsvStatus::BadLine);
  EXPECT_EQ(loadPathCsv(writeTemp("big.csv", "0,0\n1,0\n2,0\n3,0\n4,0\n").c_str(), path, 2.6, xs, ys).status,
            CsvStatus::TooManyPoints);
  const CsvResult dup = loadPathCsv(writeTemp("dup.csv", "0,0\n0,0\n1,0\n").c_str(), path, 2.6, xs, ys);
  EXPECT_EQ(dup.status, CsvStatus::PathRejected);
  EXPECT_EQ(dup.path, PathStatus::DuplicatePoint);
}

}  // namespace
}  // namespace lmpc::app
