#include "timing/stats.hpp"

#include <algorithm>
#include <cmath>

namespace lmpc::timing {

namespace {
// Nearest rank: the smallest sample with at least q of all samples at or below it.
double rank(const std::vector<double>& sorted, double q) {
  const size_t n = sorted.size();
  size_t i = static_cast<size_t>(std::ceil(q * static_cast<double>(n)));
  i = std::min(std::max<size_t>(i, 1), n);
  return sorted[i - 1];
}
}  // namespace

Quantiles quantiles(std::vector<double> samples) {
  Quantiles q;
  if (samples.empty()) return q;
  std::sort(samples.begin(), samples.end());
  q.count = static_cast<int>(samples.size());
  q.p50 = rank(samples, 0.5);
  q.p99 = rank(samples, 0.99);
  q.p999 = rank(samples, 0.999);
  q.max = samples.back();
  return q;
}

}  // namespace lmpc::timing
