// The run folder as `smart-taxi report` reads it: summary.json and the return column of
// metrics.csv (also the fuzz target report_run's entry point).
#pragma once

#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

namespace smarttaxi::cli {

/// One row of report's table: a finished run's summary and its returns per episode.
struct ReportRow {
  std::string name, algo, env;
  long episodes = 0;
  double mean = 0, last100 = 0, greedy = 0, optimum = 0, gap = 0, net = 0;
  bool optimal = false;
  std::vector<double> returns;
};

/// The return column of a run folder's metrics.csv, which must hold `episodes` rows (episodes
/// 0, 1, ... as the tool writes them); a bad, cut or mixed file is one clear Error.
std::vector<double> read_returns(const std::filesystem::path& metrics, std::int64_t episodes);

/// The row of the run folder `dir` (its summary.json and metrics.csv): a damaged file, a missing
/// key or a value of the wrong type is one clear Error naming the file (and the key).
ReportRow read_report_row(const std::filesystem::path& dir);

}  // namespace smarttaxi::cli
