// Fuzz target: a run folder as `smart-taxi report RUN` reads it (read_report_row: summary.json
// and metrics.csv). The input is split at its first NUL byte: summary.json before it, metrics.csv
// after it (no NUL byte: no metrics.csv). A folder read is read back the same after it is written
// again from the row (the summary's keys and the return column, numbers in round-trip form)
// unless the summary holds an infinite number (1e400: JSON cannot write one).
#include <cmath>
#include <fstream>
#include <sstream>

#include <nlohmann/json.hpp>

#include <fmt/format.h>

#include "fuzz_common.hpp"
#include "report_folder.hpp"
#include "smarttaxi/format.hpp"

namespace {

namespace fs = std::filesystem;

const fs::path& run_dir() {
  static const fs::path p = smarttaxi::fuzz::work_dir("report-run-fuzz") / "run";
  return p;
}

void write(const fs::path& p, std::string_view bytes) {
  std::ofstream f(p, std::ios::binary | std::ios::trunc);
  f.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
}

bool same(double a, double b) { return (std::isnan(a) && std::isnan(b)) || a == b; }

// The data lines of a metrics file as read_returns splits it (std::getline, after the header).
std::size_t data_lines(std::string_view csv) {
  std::istringstream in{std::string(csv)};
  std::string line;
  std::size_t n = 0;
  std::getline(in, line);
  while (std::getline(in, line)) ++n;
  return n;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace smarttaxi;
  const std::string_view in = fuzz::as_text(data, size);
  const fs::path& dir = run_dir();
  fs::create_directories(dir);
  std::error_code ec;
  fs::remove(dir / "metrics.csv", ec);
  const auto nul = in.find('\0');
  write(dir / "summary.json", in.substr(0, nul));
  if (nul != std::string_view::npos) write(dir / "metrics.csv", in.substr(nul + 1));
  cli::ReportRow row;
  try {
    row = cli::read_report_row(dir);
  } catch (const Error& e) {
    fuzz::check_message(e);
    return 0;
  }
  fuzz::require(nul != std::string_view::npos, "a folder without metrics.csv is refused");
  fuzz::require(row.name == "run", "the row is named after its folder");
  fuzz::require(row.returns.size() == data_lines(in.substr(nul + 1)), "one return per data line of metrics.csv");
  // Written back from the row, the folder reads back the same (JSON has no inf: 1e400 reads as
  // one, and is written as null).
  for (double x : {row.mean, row.last100, row.greedy, row.optimum, row.gap, row.net}) {
    if (!std::isfinite(x)) return 0;
  }
  nlohmann::json s = {{"algo", row.algo}, {"env", row.env}, {"episodes", row.episodes}, {"mean_return", row.mean},
                      {"last100_mean_return", row.last100}, {"income", {{"net", row.net}}},
                      {"exact_evaluation", {{"greedy_mean_return", row.greedy}, {"optimal_mean_return", row.optimum},
                                            {"gap", row.gap}, {"optimal", row.optimal}}}};
  std::string csv = "episode,return,steps\n";
  for (std::size_t i = 0; i < row.returns.size(); ++i) csv += fmt::format("{},{},0\n", i + 1, python_float_repr(row.returns[i]));
  write(dir / "summary.json", s.dump());
  write(dir / "metrics.csv", csv);
  const cli::ReportRow again = cli::read_report_row(dir);
  bool eq = again.algo == row.algo && again.env == row.env && again.episodes == row.episodes && same(again.mean, row.mean) &&
            same(again.last100, row.last100) && same(again.greedy, row.greedy) && same(again.optimum, row.optimum) &&
            same(again.gap, row.gap) && again.optimal == row.optimal && same(again.net, row.net) &&
            again.returns.size() == row.returns.size();
  for (std::size_t i = 0; eq && i < row.returns.size(); ++i) eq = same(again.returns[i], row.returns[i]);
  fuzz::require(eq, "a row written back as summary.json and metrics.csv reads back equal");
  return 0;
}
