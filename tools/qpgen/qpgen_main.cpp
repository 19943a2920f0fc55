// Writes solved MPC-shaped QPs as JSON lines in the --dump-qp format read by tools/qp_check.py:
// receding-horizon sequences solved warm, plus independent random draws solved cold.
// Usage: lmpc_qpgen --out FILE [--count N] [--seed S]
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>

#include "control/qp_solver.hpp"
#include "tools/qpgen/random_qp.hpp"

namespace {

using lmpc::Scalar;
using Solver = lmpc::QpSolver<lmpc::qpgen::kVars, lmpc::qpgen::kRows, 200>;

template <typename Derived>
void writeVector(std::FILE* out, const char* key, const Eigen::MatrixBase<Derived>& v) {
  std::fprintf(out, "\"%s\":[", key);
  for (int i = 0; i < v.size(); ++i) std::fprintf(out, "%s%.17g", i ? "," : "", static_cast<double>(v(i)));
  std::fprintf(out, "]");
}

template <typename Derived>
void writeMatrix(std::FILE* out, const char* key, const Eigen::MatrixBase<Derived>& m) {
  std::fprintf(out, "\"%s\":[", key);
  for (int r = 0; r < m.rows(); ++r) {
    std::fprintf(out, "%s[", r ? "," : "");
    for (int c = 0; c < m.cols(); ++c) std::fprintf(out, "%s%.17g", c ? "," : "", static_cast<double>(m(r, c)));
    std::fprintf(out, "]");
  }
  std::fprintf(out, "]");
}

void writeRecord(std::FILE* out, int step, const lmpc::qpgen::MpcQp& p, const Solver& s, lmpc::QpStatus st) {
  std::fprintf(out, "{\"step\":%d,", step);
  writeMatrix(out, "H", p.H);
  std::fputc(',', out);
  writeVector(out, "f", p.f);
  std::fputc(',', out);
  writeMatrix(out, "A", p.A);
  std::fputc(',', out);
  writeVector(out, "lbA", p.lbA);
  std::fputc(',', out);
  writeVector(out, "ubA", p.ubA);
  std::fputc(',', out);
  writeVector(out, "lb", p.lb);
  std::fputc(',', out);
  writeVector(out, "ub", p.ub);
  std::fputc(',', out);
  writeVector(out, "x", s.x());
  std::fputc(',', out);
  writeVector(out, "y_bounds", s.yBounds());
  std::fputc(',', out);
  writeVector(out, "y_rows", s.yRows());
  std::fprintf(out, ",\"status\":\"%s\",\"iterations\":%d}\n", lmpc::toString(st), s.iterations());
}

}  // namespace

int main(int argc, char** argv) {
  const char* out_path = nullptr;
  int count = 1000;
  unsigned seed = 1;
  for (int i = 1; i + 1 < argc; i += 2) {
    if (!std::strcmp(argv[i], "--out")) out_path = argv[i + 1];
    else if (!std::strcmp(argv[i], "--count")) count = std::atoi(argv[i + 1]);
    else if (!std::strcmp(argv[i], "--seed")) seed = static_cast<unsigned>(std::atoi(argv[i + 1]));
  }
  if (!out_path || count <= 0) {
    std::fprintf(stderr, "usage: %s --out FILE [--count N] [--seed S]\n", argv[0]);
    return 2;
  }
  std::FILE* out = std::fopen(out_path, "w");
  if (!out) {
    std::perror(out_path);
    return 1;
  }
  Solver solver;
  int written = 0, solved = 0;
  constexpr int kSequenceLength = 50;
  for (unsigned run = 0; written < count; ++run) {
    // Even runs: one warm-started closed-loop sequence; odd runs: cold random draws.
    lmpc::qpgen::MpcSequence seq(seed * 7919u + run);
    solver.resetWarmStart();
    const int length = run % 2 == 0 ? kSequenceLength : 1;
    for (int step = 0; step < length && written < count; ++step, ++written) {
      const auto p = seq.problem();
      const lmpc::QpStatus st = solver.solve(p);
      writeRecord(out, step, p, solver, st);
      solved += st == lmpc::QpStatus::Solved;
      seq.advance(st == lmpc::QpStatus::Solved ? lmpc::Input(solver.x().head<lmpc::kNu>()) : lmpc::Input::Zero());
      solver.shiftWarmStart(lmpc::kNu);
    }
  }
  std::fclose(out);
  std::printf("lmpc_qpgen: wrote %d problems to %s, %d solved\n", written, out_path, solved);
  return 0;
}
