// Fuzz target: a run summary as the store keeps it (the runs table's summary_json), read by
// `report --group`, `sweep` and `compare` when they reuse finished runs
// (batch_result_from_summary). A summary read is read back the same after it is written again
// from the result (unless it holds an infinite number: JSON cannot write one).
#include <cmath>

#include <nlohmann/json.hpp>

#include "fuzz_common.hpp"
#include "smarttaxi/batch.hpp"

namespace {

bool same(double a, double b) { return (std::isnan(a) && std::isnan(b)) || a == b; }

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace smarttaxi;
  BatchResult r;
  try {
    r = batch_result_from_summary(std::string(fuzz::as_text(data, size)));
  } catch (const Error& e) {
    fuzz::check_message(e);
    return 0;
  }
  fuzz::require(r.done && r.skipped, "a stored summary is a finished run, not run again");
  fuzz::require(r.curve.empty(), "a stored summary holds no learning curve");
  const bool trips = !std::isnan(r.net_per_trip);
  // JSON has no inf (1e400 reads as one, and is written as null): such a summary is not written back.
  for (double x : {r.exact_return, r.optimum, r.mean_return, r.last100_mean_return, r.net_income, r.train_seconds,
                   trips ? r.net_per_trip : 0.0}) {
    if (!std::isfinite(x)) return 0;
  }
  const nlohmann::json j = {
      {"exact_evaluation", {{"greedy_mean_return", r.exact_return}, {"optimal_mean_return", r.optimum}, {"optimal", r.optimal}}},
      {"first_optimal_episode", r.first_optimal_episode},
      {"steps_to_optimal", r.steps_to_optimal},
      {"mean_return", r.mean_return},
      {"last100_mean_return", r.last100_mean_return},
      {"total_steps", r.total_steps},
      {"income", {{"net", r.net_income}, {"trips", trips ? 1 : 0}, {"net_per_trip", trips ? r.net_per_trip : 0.0}}},
      {"train_seconds", r.train_seconds}};
  const BatchResult b = batch_result_from_summary(j.dump());
  fuzz::require(same(b.exact_return, r.exact_return) && same(b.optimum, r.optimum) && b.optimal == r.optimal &&
                    b.first_optimal_episode == r.first_optimal_episode && b.steps_to_optimal == r.steps_to_optimal &&
                    same(b.mean_return, r.mean_return) && same(b.last100_mean_return, r.last100_mean_return) &&
                    b.total_steps == r.total_steps && same(b.net_income, r.net_income) &&
                    same(b.net_per_trip, r.net_per_trip) && same(b.train_seconds, r.train_seconds),
                "a summary written back from its result reads back equal");
  return 0;
}
