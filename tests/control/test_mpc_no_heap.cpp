// Counts every heap allocation of the process across 1,000 MPC steps after initialization.
#include <gtest/gtest.h>

#include <atomic>
#include <cstdlib>
#include <new>
#include <vector>

#include "control/ltv_mpc.hpp"
#include "path_util.hpp"

namespace {
std::atomic<long> g_allocations{0};
std::atomic<bool> g_counting{false};
}  // namespace

extern "C" void* __libc_malloc(size_t);
extern "C" void* malloc(size_t n) {
  if (g_counting.load(std::memory_order_relaxed)) g_allocations.fetch_add(1, std::memory_order_relaxed);
  return __libc_malloc(n);
}
void* operator new(size_t n) {
  if (g_counting.load(std::memory_order_relaxed)) g_allocations.fetch_add(1, std::memory_order_relaxed);
  void* p = __libc_malloc(n ? n : 1);
  if (!p) std::abort();
  return p;
}
void* operator new[](size_t n) { return operator new(n); }
void operator delete(void* p) noexcept { std::free(p); }
void operator delete[](void* p) noexcept { std::free(p); }
void operator delete(void* p, size_t) noexcept { std::free(p); }
void operator delete[](void* p, size_t) noexcept { std::free(p); }

using namespace lmpc;

TEST(MpcHeap, ThousandStepsAllocateNothing) {
  using Path = ReferencePath<2048>;
  std::vector<Scalar> x, y;
  for (Scalar px = -10; px <= 1200; px += 1) {
    x.push_back(px);
    y.push_back(4 * std::sin(2 * kPi * px / 80));
  }
  static Path path;  // test fixture storage, not firmware
  ASSERT_EQ(test::loadPath(path, x.data(), y.data(), static_cast<int>(x.size()), 2.6), PathStatus::Ok);
  static LtvMpc<PaperDims> mpc;
  const KinematicBicycle m{2.6};
  const Scalar v = 40 / Scalar(3.6);
  State chi(0, 0, std::atan(4 * 2 * kPi / 80));
  Input u(v, 0);
  g_allocations = 0;
  g_counting = true;
  int solved = 0;
  for (int k = 0; k < 1000; ++k) {
    State meas = chi;
    if (k % 100 >= 50 && k % 100 < 60) { meas(kX) += 10; meas(kY) += 10; }  // drift: active bounds
    const MpcStepResult& r = mpc.step(path, meas, u, v);
    solved += r.status == QpStatus::Solved;
    u = r.u;
    chi = m.rk4Step(chi, u, PaperDims::kPeriod_s);
  }
  g_counting = false;
  EXPECT_EQ(g_allocations.load(), 0);
  EXPECT_GT(solved, 900);
}
