// The run folder as `smart-taxi report` reads it (report_folder.hpp).
#include "report_folder.hpp"

#include <cstdlib>
#include <initializer_list>
#include <type_traits>

#include <nlohmann/json.hpp>

#include <fmt/format.h>

#include "smarttaxi/atomic_file.hpp"
#include "smarttaxi/error.hpp"
#include "smarttaxi/run_folder.hpp"

namespace smarttaxi::cli {

namespace fs = std::filesystem;

std::vector<double> read_returns(const fs::path& metrics, std::int64_t episodes) {
  // Every row as the tool writes it (the reader --resume checks a log with), episodes 0, 1, ...
  // in order, as many as the summary counts: a truncated or garbled file is one clear error, not
  // a shorter curve.
  std::vector<double> out;
  for_each_metrics_row(metrics, [&](const MetricsRow& m) {
    if (m.episode != static_cast<std::int64_t>(out.size())) {
      throw Error(fmt::format("{}: row {} is episode {} (expected {})", metrics.string(), out.size() + 1, m.episode,
                              out.size()));
    }
    out.push_back(m.ret);
  });
  if (static_cast<std::int64_t>(out.size()) != episodes) {
    throw Error(fmt::format("{} holds {} episodes, its summary.json {}: the file is cut short or the folder is mixed",
                            metrics.string(), out.size(), episodes));
  }
  return out;
}

namespace {

// The value at `keys` (nested objects) of a run's summary.json: a missing key or a value of the
// wrong type is one clear error naming the file and the key. A whole number must be written as
// one (nlohmann would convert 1e300 to a long: undefined behaviour).
template <class T>
T summary_value(const nlohmann::json& s, const fs::path& file, std::initializer_list<const char*> keys) {
  const nlohmann::json* j = &s;
  std::string name;
  for (const char* k : keys) {
    name += name.empty() ? std::string(k) : fmt::format(".{}", k);
    if (!j->is_object() || !j->contains(k)) throw Error(fmt::format("{} lacks the key '{}'", file.string(), name));
    j = &j->at(k);
  }
  const auto wrong = [&] { return Error(fmt::format("{}: the key '{}' has a value of the wrong type", file.string(), name)); };
  if constexpr (std::is_integral_v<T> && !std::is_same_v<T, bool>) {
    if (!j->is_number_integer()) throw wrong();
  }
  try {
    return j->get<T>();
  } catch (const nlohmann::json::exception&) {
    throw wrong();
  }
}

}  // namespace

ReportRow read_report_row(const fs::path& dir) {
  ReportRow row;
  const fs::path file = dir / "summary.json";
  nlohmann::json s;
  try {
    s = nlohmann::json::parse(read_file(file));
  } catch (const nlohmann::json::exception&) {
    throw Error(fmt::format("{}/summary.json is damaged", dir.string()));
  }
  row.name = dir.filename().string();
  row.algo = summary_value<std::string>(s, file, {"algo"});
  row.env = summary_value<std::string>(s, file, {"env"});
  row.episodes = summary_value<long>(s, file, {"episodes"});
  row.mean = summary_value<double>(s, file, {"mean_return"});
  row.last100 = summary_value<double>(s, file, {"last100_mean_return"});
  row.greedy = summary_value<double>(s, file, {"exact_evaluation", "greedy_mean_return"});
  row.optimum = summary_value<double>(s, file, {"exact_evaluation", "optimal_mean_return"});
  row.gap = summary_value<double>(s, file, {"exact_evaluation", "gap"});
  row.optimal = summary_value<bool>(s, file, {"exact_evaluation", "optimal"});
  row.net = summary_value<double>(s, file, {"income", "net"});
  row.returns = read_returns(dir / "metrics.csv", row.episodes);
  return row;
}

}  // namespace smarttaxi::cli
