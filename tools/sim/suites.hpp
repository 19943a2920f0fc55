// Named scenario sets of SCENARIOS.md and the drift shapes beyond the paper.
#pragma once

#include <string>
#include <vector>

#include "sim/runner.hpp"

namespace lmpc::sim {

bool isSuite(const std::string& name);
// `base` carries the options that apply to every run (period, window, linearization, duration).
std::vector<RunSpec> suiteSpecs(const std::string& name, const RunSpec& base);

}  // namespace lmpc::sim
