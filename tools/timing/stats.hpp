// Order statistics of per-step samples, nearest-rank.
#pragma once

#include <vector>

namespace lmpc::timing {

struct Quantiles {
  double p50 = 0, p99 = 0, p999 = 0, max = 0;
  int count = 0;
};

Quantiles quantiles(std::vector<double> samples);

}  // namespace lmpc::timing
