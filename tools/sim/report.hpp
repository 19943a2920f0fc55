// Output of SIL runs: the JSON document on stdout, CSV per run, human-readable tables.
#pragma once

#include <ostream>
#include <string>
#include <vector>

#include "sim/runner.hpp"

namespace lmpc::sim {

// JSON scalars: a number (null when not finite) and a quoted, escaped string.
std::string jsonNumber(double v, int precision = 17);
std::string jsonQuoted(const std::string& s);

void writeJson(std::ostream& os, const std::vector<RunResult>& runs, const std::string& suite);
bool writeCsv(const std::string& file, const RunResult& run, std::string& error);
std::string runFileStem(const RunSpec& spec);

// The paper's Tables 3 and 4 with our figures beside the paper's.
void printPaperTables(std::ostream& os, const std::vector<RunResult>& runs);
// One line per run: the metrics that matter.
void printRunLines(std::ostream& os, const std::vector<RunResult>& runs);

}  // namespace lmpc::sim
