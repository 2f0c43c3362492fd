// `smart-taxi bench learning` as a user reads it: the figures of its JSON lines against the
// library's own runs (medians over *all* seeds, a seed that did not get there counting as beyond
// the budget; --seed-offset; rainy returns within the 200-step TimeLimit).
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "smarttaxi/agents.hpp"
#include "smarttaxi/env.hpp"
#include "smarttaxi/session.hpp"

namespace smarttaxi {
namespace {

// Runs `smart-taxi bench learning <args> --json` and returns its JSON lines (exit status 0 asserted).
std::vector<nlohmann::json> bench_json(const std::string& args) {
  const std::filesystem::path out =
      std::filesystem::temp_directory_path() / ("smarttaxi-bench-test-" + std::to_string(::getpid()) + ".out");
  const std::string cmd = "'" + std::string(SMARTTAXI_CLI) + "' bench learning " + args + " --json > '" + out.string() + "'";
  const int raw = std::system(cmd.c_str());
  EXPECT_TRUE(raw != -1 && WIFEXITED(raw) && WEXITSTATUS(raw) == 0) << cmd;
  std::ifstream in(out);
  std::vector<nlohmann::json> lines;
  std::string line;
  while (std::getline(in, line)) lines.push_back(nlohmann::json::parse(line));
  std::filesystem::remove(out);
  return lines;
}

// Episodes until the tuned SARSA's greedy policy is exactly optimal (-1 if not within `budget`),
// as the benchmark measures it: env seed `seed`, agent seed 1000 + seed, a check after every episode.
std::int64_t sarsa_episodes_to_optimal(std::uint64_t seed, std::int64_t budget) {
  TaxiEnv env;
  const TabularMdp& mdp = env.mdp();
  const PlanningResult vi = value_iteration(mdp);
  const std::vector<std::uint32_t> starts = mdp.start_states();
  const Preset p = tuned_preset("sarsa");
  RunConfig c;
  c.agent = p.agent;
  c.train = p.train;
  c.train.episodes = budget;
  c.train.env_seed = seed;
  c.train.agent_seed = seed + 1000;
  const ActionMasks exploit = resolve_masks(taxi_masks(env.model(), p.agent.exploit), mdp.num_states, mdp.num_actions);
  std::int64_t first = -1;
  Policy pi(mdp.num_states);
  TrainingSession session(c);
  session.run_while(budget, [&](const EpisodeMetrics& m) {
    for (std::uint32_t s = 0; s < mdp.num_states; ++s) pi[s] = session.q().argmax(s, exploit[s]);
    if (is_exactly_optimal(mdp, pi, vi.v, starts)) {
      first = m.rec.episode + 1;
      return false;
    }
    return true;
  });
  return first;
}

TEST(BenchLearning, MediansCountTheSeedsThatDidNotGetThereAsBeyondTheBudget) {
  // Three seeds from offset 4, each trained by the library; then a budget that only the fastest two
  // meet: the median of three is the slower of those two, and the max is unknown (null).
  std::vector<std::int64_t> eps;
  for (std::uint64_t s = 4; s < 7; ++s) eps.push_back(sarsa_episodes_to_optimal(s, 5000));
  ASSERT_TRUE(std::all_of(eps.begin(), eps.end(), [](std::int64_t e) { return e > 0; }));
  std::vector<std::int64_t> sorted = eps;
  std::sort(sorted.begin(), sorted.end());
  ASSERT_LT(sorted[0], sorted[1]) << "needs three different figures";
  ASSERT_LT(sorted[1], sorted[2]) << "needs three different figures";

  const std::int64_t budget = sorted[1];  // the third seed is not optimal within it
  auto j = bench_json("--seeds 3 --seed-offset 4 --algos sarsa --no-rainy --episodes " + std::to_string(budget));
  ASSERT_EQ(j.size(), 1U);
  EXPECT_EQ(j[0]["seeds"], 3);
  EXPECT_EQ(j[0]["seeds_optimal"], 2);
  EXPECT_EQ(j[0]["episodes_to_optimal_median"].get<double>(), static_cast<double>(sorted[1]));
  EXPECT_EQ(j[0]["episodes_to_optimal_min"].get<std::int64_t>(), sorted[0]);
  EXPECT_TRUE(j[0]["episodes_to_optimal_max"].is_null());
  EXPECT_TRUE(j[0]["steps_to_optimal_max"].is_null());

  // One seed short of the budget the median needs: then the median itself is beyond the budget.
  j = bench_json("--seeds 3 --seed-offset 4 --algos sarsa --no-rainy --episodes " + std::to_string(sorted[0]));
  ASSERT_EQ(j.size(), 1U);
  EXPECT_EQ(j[0]["seeds_optimal"], 1);
  EXPECT_TRUE(j[0]["episodes_to_optimal_median"].is_null());
  EXPECT_TRUE(j[0]["steps_to_optimal_median"].is_null());

  // A budget all three meet: median, min and max are the library's figures.
  j = bench_json("--seeds 3 --seed-offset 4 --algos sarsa --no-rainy --episodes 5000");
  ASSERT_EQ(j.size(), 1U);
  EXPECT_EQ(j[0]["seeds_optimal"], 3);
  EXPECT_EQ(j[0]["episodes_to_optimal_median"].get<double>(), static_cast<double>(sorted[1]));
  EXPECT_EQ(j[0]["episodes_to_optimal_max"].get<std::int64_t>(), sorted[2]);
}

TEST(BenchLearning, RainyReturnsAreWithinTheTimeLimit) {
  // The random agent learns nothing: its greedy policy (lowest index of an all-zero table) drives
  // South forever, never delivers, and so earns exactly -1 per step of the 200-step TimeLimit. An
  // infinite-horizon evaluation of that improper policy would have no finite value.
  const auto j = bench_json("--seeds 1 --algos random --rainy-algos random");
  ASSERT_EQ(j.size(), 3U);
  for (std::size_t i = 1; i < 3; ++i) {
    EXPECT_EQ(j[i]["horizon"], 200);
    EXPECT_NEAR(j[i]["final_exact_return_median"].get<double>(), -200.0, 1e-9) << j[i].dump();
    EXPECT_EQ(j[i]["seeds_optimal"], 0);
  }
  EXPECT_EQ(j[1]["env"], "v3-rainy");
  EXPECT_EQ(j[2]["env"], "v4-rainy");
  EXPECT_NEAR(j[1]["optimum"].get<double>(), 4.4349, 5e-5);
  EXPECT_NEAR(j[2]["optimum"].get<double>(), 3.9546, 5e-5);
}

// On a world whose optimum is negative (a 1 x 20 corridor: the stands at its two ends), a seed
// at the optimum counted as below 99% of it (return >= 0.99 * optimum), and the table's % was
// return / optimum (2560% for a policy that loops). The counts follow fraction_of_optimum.
TEST(BenchLearning, SeedsAtTheOptimumOfANegativeWorldCountAsThere) {
  const std::filesystem::path map =
      std::filesystem::temp_directory_path() / ("smarttaxi-bench-corridor-" + std::to_string(::getpid()) + ".txt");
  {
    const std::string wall = "+" + std::string(39, '-') + "+\n";
    std::string row = "|A";
    for (int i = 0; i < 18; ++i) row += ": ";
    row += ":B|\n";
    std::ofstream(map) << wall << row << wall;
  }
  const auto j = bench_json("--map '" + map.string() + "' --seeds 2 --algos sarsa --rainy-algos dyna-q");
  std::filesystem::remove(map);
  ASSERT_EQ(j.size(), 3U);
  for (std::size_t i = 1; i < 3; ++i) {
    EXPECT_LT(j[i]["optimum"].get<double>(), 0) << j[i].dump();
    if (j[i]["final_fraction_of_optimum_min"].get<double>() >= 0.99) {
      EXPECT_EQ(j[i]["seeds_optimal"], j[i]["seeds"]) << j[i].dump();
    } else {
      EXPECT_LT(j[i]["seeds_optimal"].get<int>(), j[i]["seeds"].get<int>()) << j[i].dump();
    }
  }
}

}  // namespace
}  // namespace smarttaxi
