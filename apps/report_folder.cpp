// The run folder as `smart-taxi report` reads it (report_folder.hpp).
#include "report_folder.hpp"

#include <cstdlib>
#include <initializer_list>
#include <sstream>
#include <type_traits>

#include <nlohmann/json.hpp>

#include <fmt/format.h>

#include "smarttaxi/atomic_file.hpp"
#include "smarttaxi/error.hpp"

namespace smarttaxi::cli {

namespace fs = std::filesystem;

std::vector<double> read_returns(const fs::path& metrics) {
  const std::string text = read_file(metrics);
  std::vector<double> out;
  std::istringstream in(text);
  std::string line;
  std::getline(in, line);
  if (line.rfind("episode,return,", 0) != 0) throw Error(fmt::format("{} is not a metrics file (header)", metrics.string()));
  long n = 1;
  while (std::getline(in, line)) {
    ++n;
    const auto a = line.find(',');
    const auto b = a == std::string::npos ? a : line.find(',', a + 1);
    if (b == std::string::npos) throw Error(fmt::format("{}: line {} is malformed", metrics.string(), n));
    char* end = nullptr;
    const std::string field = line.substr(a + 1, b - a - 1);
    const double v = std::strtod(field.c_str(), &end);
    if (field.empty() || *end != '\0') throw Error(fmt::format("{}: line {}: return '{}' is not a number", metrics.string(), n, field));
    out.push_back(v);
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
  row.returns = read_returns(dir / "metrics.csv");
  return row;
}

}  // namespace smarttaxi::cli
