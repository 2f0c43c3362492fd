// `smart-taxi eval` of a weather run rebuilds the greedy policy with the masks the run trained
// with (weather_masks.hpp): its exact figure is the training summary's, in both views.
#include <gtest/gtest.h>

#include <string>

#include <nlohmann/json.hpp>

#include "support/cli.hpp"
#include "support/csv.hpp"
#include "support/scratch.hpp"

namespace smarttaxi::test {
namespace {

TEST(WeatherEvalCli, EvalOfAWeatherRunUsesTheTrainingMasks) {
  const ScratchDir dir("smarttaxi-weather-eval");
  for (const char* view : {"--weather", "--weather-blind"}) {
    const std::string run = (dir.path() / (std::string("run") + view)).string();
    const std::string out = (dir.path() / "stdout").string(), err = (dir.path() / "stderr").string();
    // Q-learning's tuned preset explores and exploits with gym masks.
    const CliResult t = run_cli_redirected(std::string("train ") + view +
                                               " --algo q-learning --episodes 300 --seed 2 --no-db -q --no-plots "
                                               "--checkpoint-every 0 --out '" + run + "'",
                                           "/dev/null", out, err);
    ASSERT_EQ(t.status, 0) << t.err;
    const CliResult e = run_cli_redirected("eval '" + run + "' --json --episodes 50", "/dev/null", out, err);
    ASSERT_EQ(e.status, 0) << e.err;
    const nlohmann::json j = nlohmann::json::parse(e.out);
    const nlohmann::json summary = nlohmann::json::parse(read_file_bytes(run + "/summary.json"));
    EXPECT_EQ(j.at("exact_evaluation").at("greedy_mean_return").get<double>(),
              summary.at("exact_evaluation").at("greedy_mean_return").get<double>())
        << view;
  }
}

}  // namespace
}  // namespace smarttaxi::test
