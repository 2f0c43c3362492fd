// The run tools of the smart-taxi CLI (eval, solve, play, runs) on a small trained run: their
// outputs parse, their figures agree with the library, bad input gets one line and a non-zero
// exit status, and eval/play leave the run folder as it was.
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "smarttaxi/agents/evaluate.hpp"
#include "smarttaxi/agents/planning.hpp"
#include "smarttaxi/agents/presets.hpp"
#include "smarttaxi/assess.hpp"
#include "smarttaxi/atomic_file.hpp"
#include "smarttaxi/binfile.hpp"
#include "smarttaxi/env.hpp"
#include "smarttaxi/run_config_read.hpp"
#include "support/cli.hpp"
#include "support/csv.hpp"

namespace smarttaxi::test {
namespace {

namespace fs = std::filesystem;

/// Runs `smart-taxi <args>` (shell words, quoted where needed) with stdin from /dev/null, so
/// stdout is never a terminal (no delay, no colour unless asked).
CliResult run_cli(const std::string& args, const fs::path& scratch) {
  return run_cli_redirected(args, "/dev/null", (scratch / "stdout").string(), (scratch / "stderr").string());
}

std::vector<std::string> lines_of(const std::string& text) {
  std::vector<std::string> out;
  std::size_t pos = 0;
  while (pos < text.size()) {
    const std::size_t nl = text.find('\n', pos);
    out.push_back(text.substr(pos, nl - pos));
    if (nl == std::string::npos) break;
    pos = nl + 1;
  }
  return out;
}

/// Every file of a folder with its bytes and modification time.
std::map<std::string, std::pair<std::string, fs::file_time_type>> snapshot(const fs::path& dir) {
  std::map<std::string, std::pair<std::string, fs::file_time_type>> m;
  for (const auto& e : fs::directory_iterator(dir)) {
    m[e.path().filename().string()] = {read_file_bytes(e.path().string()), fs::last_write_time(e.path())};
  }
  return m;
}

/// One 50-episode training run (deterministic Taxi-v3) shared by the tests of this file.
class ToolTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    const char* tmp = std::getenv("TMPDIR");
    std::string templ = std::string(tmp && *tmp ? tmp : "/tmp") + "/smarttaxi-tool-test-XXXXXX";
    ASSERT_NE(mkdtemp(templ.data()), nullptr);
    root_ = new fs::path(templ);
    const CliResult r = run_cli("train --episodes 50 --seed 3 --start-order env --no-plots -q --out '" + run_dir().string() + "' --db '" +
                                    db().string() + "'",
                                *root_);
    ASSERT_EQ(r.status, 0) << r.err;
  }
  static void TearDownTestSuite() {
    std::error_code ec;
    fs::remove_all(*root_, ec);
    delete root_;
    root_ = nullptr;
  }
  static fs::path run_dir() { return *root_ / "run"; }
  static fs::path db() { return *root_ / "store.db"; }
  static fs::path scratch() { return *root_; }
  static std::string q(const fs::path& p) { return "'" + p.string() + "'"; }

  /// The run's config and its greedy policy as the library computes it from q_table.bin.
  static RunConfig config() {
    RunConfig c;
    load_toml(c, (run_dir() / "config.toml").string());
    return c;
  }
  static Policy library_policy(const RunConfig& c, const TaxiEnv& env) {
    QTable table(env.num_states(), kNumActions);
    table.values() = decode_qtable_binary(read_file(run_dir() / "q_table.bin"), "q_table.bin", c.env_id(),
                                          env.num_states(), kNumActions);
    return greedy_policy(table, taxi_masks(env.model(), c.agent.exploit));
  }

  /// A copy of the run whose q_table.bin holds Q* (value iteration): an optimal greedy policy.
  static fs::path solved_run() {
    const fs::path dir = *root_ / "solved";
    fs::create_directories(dir);
    fs::copy_file(run_dir() / "config.toml", dir / "config.toml", fs::copy_options::overwrite_existing);
    const TaxiEnv env(config().taxi);
    const PlanningResult p = value_iteration(env.mdp());
    write_file_atomic(dir / "q_table.bin", encode_qtable_binary(config().env_id(), 500, 6, p.q.values()));
    return dir;
  }

  static fs::path* root_;
};

fs::path* ToolTest::root_ = nullptr;

// ---- eval ----------------------------------------------------------------------------------

TEST_F(ToolTest, TrainSummaryCountsTheStepsToTheOptimumAndKeepsTheStartOrder) {
  // Dyna-Q gets there within 200 episodes; the start order is written to config.toml.
  const fs::path dir = scratch() / "shuffled";
  const CliResult r = run_cli("train --algo dyna-q --episodes 200 --seed 5 --start-order shuffled --no-plots -q --out " +
                                  q(dir) + " --db " + q(scratch() / "shuffled.db"),
                              scratch());
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_NE(read_file(dir / "config.toml").find("start_order = \"shuffled\""), std::string::npos);
  const nlohmann::json summary = nlohmann::json::parse(read_file(dir / "summary.json"));
  const auto first = summary.at("first_optimal_episode").get<std::int64_t>();
  ASSERT_GE(first, 0);
  // steps_to_optimal = the steps of episodes 0..first in metrics.csv (column "steps").
  std::ifstream csv(dir / "metrics.csv");
  std::string line;
  std::getline(csv, line);
  const std::vector<std::string_view> head = split_csv_line(line);
  ASSERT_GE(head.size(), 3U);
  ASSERT_EQ(head[2], "steps");
  std::int64_t steps = 0;
  for (std::int64_t e = 0; e <= first && std::getline(csv, line); ++e) {
    steps += std::stoll(std::string(split_csv_line(line)[2]));
  }
  EXPECT_EQ(summary.at("steps_to_optimal").get<std::int64_t>(), steps);
  EXPECT_GT(steps, first);
  EXPECT_EQ(summary.at("episodes_to_optimal").get<std::int64_t>(), first + 1);
  // The printed summary counts the same way: episodes trained, and the metrics.csv row.
  const std::string said = "after " + std::to_string(first + 1) + " episodes (episode " + std::to_string(first) +
                           " in metrics.csv)";
  EXPECT_NE(r.out.find(said), std::string::npos) << r.out;
}

TEST_F(ToolTest, SummaryHasNoNetIncomePerTripWithoutTrips) {
  // One step per episode never delivers a passenger: no trips, so no per-trip figure (not 0).
  const fs::path dir = scratch() / "no-trips";
  const CliResult r = run_cli("train --episodes 3 --step-cap 1 --no-plots -q --no-db --out " + q(dir), scratch());
  ASSERT_EQ(r.status, 0) << r.err;
  const nlohmann::json income = nlohmann::json::parse(read_file(dir / "summary.json")).at("income");
  EXPECT_EQ(income.at("trips").get<int>(), 0);
  EXPECT_TRUE(income.at("net_per_trip").is_null()) << income.dump();
  EXPECT_NE(r.out.find("- per trip"), std::string::npos) << r.out;
}

// metrics.csv's column `start` (the next to last, before greedy_exact), as integers (the header checked).
std::vector<std::uint32_t> metrics_starts(const fs::path& metrics) {
  std::ifstream csv(metrics);
  std::string line;
  std::getline(csv, line);
  const std::vector<std::string_view> head = split_csv_line(line);
  EXPECT_EQ(head[head.size() - 2], "start");
  EXPECT_EQ(head.back(), "greedy_exact");
  std::vector<std::uint32_t> out;
  while (std::getline(csv, line)) {
    const std::vector<std::string_view> row = split_csv_line(line);
    out.push_back(static_cast<std::uint32_t>(std::stoul(std::string(row[row.size() - 2]))));
  }
  return out;
}

TEST_F(ToolTest, MetricsStartColumnIsTheResetStateAndFollowsTheShuffledOrder) {
  // Gymnasium's order: episode 0 starts where reset(seed) puts the taxi; every start is one of the 300.
  const RunConfig c = config();
  TaxiEnv env(c.taxi);
  const std::vector<std::uint32_t> valid = env.mdp().start_states();
  const std::vector<std::uint32_t> starts = metrics_starts(run_dir() / "metrics.csv");
  ASSERT_EQ(starts.size(), 50U);
  EXPECT_EQ(starts[0], env.reset(Seed(c.train.env_seed)).obs);
  for (std::uint32_t s : starts) EXPECT_TRUE(std::find(valid.begin(), valid.end(), s) != valid.end()) << s;
  // Shuffled: the first 200 episodes start in 200 different start states.
  const fs::path dir = scratch() / "shuffled-starts";
  const CliResult r = run_cli("train --episodes 200 --seed 8 --start-order shuffled --no-plots -q --out " + q(dir) +
                                  " --db " + q(scratch() / "shuffled-starts.db"),
                              scratch());
  ASSERT_EQ(r.status, 0) << r.err;
  std::vector<std::uint32_t> shuffled = metrics_starts(dir / "metrics.csv");
  ASSERT_EQ(shuffled.size(), 200U);
  std::sort(shuffled.begin(), shuffled.end());
  EXPECT_TRUE(std::adjacent_find(shuffled.begin(), shuffled.end()) == shuffled.end());
  for (std::uint32_t s : shuffled) EXPECT_TRUE(std::binary_search(valid.begin(), valid.end(), s)) << s;
}

TEST_F(ToolTest, EvalJsonAgreesWithTheLibraryAndTheTrainingSummary) {
  const CliResult r = run_cli("eval " + q(run_dir()) + " --json --episodes 200 --seed 11", scratch());
  ASSERT_EQ(r.status, 0) << r.err;
  const nlohmann::json j = nlohmann::json::parse(r.out);
  const RunConfig c = config();
  const TaxiEnv env(c.taxi);
  const Policy pi = library_policy(c, env);
  const Assessment a = assess_policy(c, env.mdp(), pi, 0);
  const nlohmann::json& ex = j.at("exact_evaluation");
  EXPECT_TRUE(ex.at("deterministic_env").get<bool>());
  EXPECT_DOUBLE_EQ(ex.at("greedy_mean_return").get<double>(), a.exact_return);
  EXPECT_DOUBLE_EQ(ex.at("optimal_mean_return").get<double>(), a.optimum);
  EXPECT_NEAR(ex.at("optimal_mean_return").get<double>(), 7.93, 1e-9);
  EXPECT_EQ(ex.at("optimal_starts").get<std::uint32_t>(), a.num_optimal);
  EXPECT_EQ(ex.at("starts").get<int>(), 300);
  // The policy eval rebuilds from q_table.bin is the one the trained session acted on.
  const nlohmann::json summary = nlohmann::json::parse(read_file(run_dir() / "summary.json"));
  EXPECT_DOUBLE_EQ(ex.at("greedy_mean_return").get<double>(),
                   summary.at("exact_evaluation").at("greedy_mean_return").get<double>());
  EXPECT_EQ(ex.at("optimal_starts"), summary.at("exact_evaluation").at("optimal_starts"));

  // Sampled: the library's sampler with the same seed and count.
  TaxiEnv sampler(c.taxi);
  const SampledEstimate est = sample_return(sampler, pi, 200, Seed(11));
  const nlohmann::json& s = j.at("sampled");
  EXPECT_EQ(s.at("episodes").get<int>(), 200);
  EXPECT_DOUBLE_EQ(s.at("mean_return").get<double>(), est.mean);
  EXPECT_DOUBLE_EQ(s.at("ci95_half_width").get<double>(), est.half_width);

  // Income of those episodes: net = fares - cost; steps are those of the sampled episodes.
  const nlohmann::json& inc = j.at("income");
  EXPECT_NEAR(inc.at("net").get<double>(), inc.at("fare").get<double>() - inc.at("cost").get<double>(), 1e-9);
  EXPECT_LE(inc.at("trips").get<int>(), 200);
  EXPECT_GT(inc.at("steps").get<int>(), 0);
  EXPECT_LE(inc.at("steps").get<int>(), 200 * 200);
}

TEST_F(ToolTest, EvalOfAnOptimalQTableReportsTheOptimum) {
  const CliResult r = run_cli("eval " + q(solved_run()) + " --json --episodes 300", scratch());
  ASSERT_EQ(r.status, 0) << r.err;
  const nlohmann::json j = nlohmann::json::parse(r.out);
  const nlohmann::json& ex = j.at("exact_evaluation");
  EXPECT_TRUE(ex.at("optimal").get<bool>());
  EXPECT_EQ(ex.at("optimal_starts").get<int>(), 300);
  EXPECT_NEAR(ex.at("greedy_mean_return").get<double>(), 7.93, 1e-9);
  EXPECT_NEAR(ex.at("gap").get<double>(), 0.0, 1e-9);
  // Every sampled episode of the optimal policy delivers its passenger: one paid trip each.
  EXPECT_EQ(j.at("income").at("trips").get<int>(), 300);
  EXPECT_EQ(j.at("income").at("unpaid_trips").get<int>(), 0);
  EXPECT_GT(j.at("income").at("fare").get<double>(), 300 * 3.0);  // at least the flag drop per trip
}

TEST_F(ToolTest, EvalTableShowsTheExactFiguresAndTheIncome) {
  const CliResult r = run_cli("eval " + q(run_dir()) + " --episodes 50", scratch());
  ASSERT_EQ(r.status, 0) << r.err;
  const nlohmann::json summary = nlohmann::json::parse(read_file(run_dir() / "summary.json"));
  char exact[64];
  std::snprintf(exact, sizeof exact, "%.4f mean return over 300 starts",
                summary.at("exact_evaluation").at("greedy_mean_return").get<double>());
  EXPECT_NE(r.out.find(exact), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("optimum (value iteration)    7.9300"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("income: fares"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("(95% CI, 50 episodes)"), std::string::npos) << r.out;
}

TEST_F(ToolTest, EvalAndPlayLeaveTheRunFolderAsItWas) {
  const auto before = snapshot(run_dir());
  ASSERT_TRUE(before.count("q_table.bin"));
  ASSERT_EQ(run_cli("eval " + q(run_dir()) + " --episodes 20", scratch()).status, 0);
  ASSERT_EQ(run_cli("eval " + q(run_dir()) + " --episodes 20 --json", scratch()).status, 0);
  ASSERT_EQ(run_cli("play " + q(run_dir()) + " --episodes 2 --color always", scratch()).status, 0);
  EXPECT_EQ(snapshot(run_dir()), before);
}

TEST_F(ToolTest, EvalRefusesAMissingRunACorruptOrForeignQTableAndBadFlags) {
  expect_one_line_error(run_cli("eval " + q(scratch() / "no-such-run"), scratch()), "no run");

  // A copy of the run with one flipped byte in q_table.bin.
  const fs::path bad = scratch() / "flipped";
  fs::create_directories(bad);
  fs::copy_file(run_dir() / "config.toml", bad / "config.toml", fs::copy_options::overwrite_existing);
  std::string bytes = read_file(run_dir() / "q_table.bin");
  bytes[bytes.size() / 2] = static_cast<char>(bytes[bytes.size() / 2] ^ 0x10);
  write_file_atomic(bad / "q_table.bin", bytes);
  expect_one_line_error(run_cli("eval " + q(bad), scratch()), "corrupt");
  expect_one_line_error(run_cli("play " + q(bad), scratch()), "corrupt");

  // A valid Q-table, but for another environment.
  const fs::path foreign = scratch() / "foreign";
  fs::create_directories(foreign);
  fs::copy_file(run_dir() / "config.toml", foreign / "config.toml", fs::copy_options::overwrite_existing);
  write_file_atomic(foreign / "q_table.bin", encode_qtable_binary("taxi-v4", 500, 6, std::vector<double>(3000, 0.0)));
  expect_one_line_error(run_cli("eval " + q(foreign), scratch()), "taxi-v4");

  // A run folder without a Q-table (killed before it finished).
  const fs::path unfinished = scratch() / "unfinished";
  fs::create_directories(unfinished);
  fs::copy_file(run_dir() / "config.toml", unfinished / "config.toml", fs::copy_options::overwrite_existing);
  expect_one_line_error(run_cli("eval " + q(unfinished), scratch()), "no q_table.bin");

  expect_one_line_error(run_cli("eval " + q(run_dir()) + " --episodes 0", scratch()), "--episodes");
  expect_one_line_error(run_cli("eval " + q(run_dir()) + " --no-such-flag", scratch()), "--no-such-flag");
  expect_one_line_error(run_cli("eval", scratch()), "RUN");
}

// ---- solve ---------------------------------------------------------------------------------

TEST_F(ToolTest, SolveFindsTheKnownOptimumOfTaxiV3) {
  const CliResult r = run_cli("solve --json", scratch());
  ASSERT_EQ(r.status, 0) << r.err;
  const nlohmann::json j = nlohmann::json::parse(r.out);
  EXPECT_NEAR(j.at("mean").get<double>(), 7.93, 1e-9);  // TAXI_SEMANTICS.md
  EXPECT_EQ(j.at("min").get<double>(), 3.0);
  EXPECT_EQ(j.at("max").get<double>(), 15.0);
  EXPECT_EQ(j.at("start_states").get<int>(), 300);
  EXPECT_TRUE(j.at("converged").get<bool>());
  EXPECT_EQ(j.at("env").get<std::string>(), "taxi-v3");

  const CliResult pi = run_cli("solve --json --algo policy-iteration", scratch());
  ASSERT_EQ(pi.status, 0) << pi.err;
  EXPECT_NEAR(nlohmann::json::parse(pi.out).at("mean").get<double>(), 7.93, 1e-9);

  const CliResult text = run_cli("solve", scratch());
  ASSERT_EQ(text.status, 0) << text.err;
  EXPECT_NE(text.out.find("7.9300"), std::string::npos) << text.out;
  EXPECT_NE(text.out.find("3.0000 / 15.0000"), std::string::npos) << text.out;
}

// Below gamma 1, solve says what the discount costs: the discounted optimum's greedy policy,
// rolled out undiscounted, against the undiscounted optimum.
TEST_F(ToolTest, SolveWithADiscountReportsItsGreedyPolicyUndiscounted) {
  const CliResult t = run_cli("solve --json --gamma 0.99", scratch());
  ASSERT_EQ(t.status, 0) << t.err;
  const nlohmann::json tj = nlohmann::json::parse(t.out);
  EXPECT_LT(tj.at("mean").get<double>(), 7.0);  // discounted
  EXPECT_NEAR(tj.at("greedy_undiscounted").at("mean_return").get<double>(), 7.93, 1e-9);  // one passenger: no cost
  EXPECT_NEAR(tj.at("greedy_undiscounted").at("optimal_mean").get<double>(), 7.93, 1e-9);
  const CliResult g0 = run_cli("solve --json --gamma 0", scratch());
  ASSERT_EQ(g0.status, 0) << g0.err;
  EXPECT_NEAR(nlohmann::json::parse(g0.out).at("greedy_undiscounted").at("mean_return").get<double>(), -200.0, 1e-9);  // loops
  EXPECT_EQ(nlohmann::json::parse(run_cli("solve --json", scratch()).out).count("greedy_undiscounted"), 0U);

  const CliResult w = run_cli("solve --json -q --map taxi10x10 --passengers 2 --gamma 0.99 --eval-starts 3000", scratch());
  ASSERT_EQ(w.status, 0) << w.err;
  const nlohmann::json wj = nlohmann::json::parse(w.out);
  EXPECT_EQ(wj.at("gamma").get<double>(), 0.99);
  EXPECT_EQ(wj.at("values").get<std::string>(), "float64");
  const nlohmann::json& g = wj.at("greedy_undiscounted");
  EXPECT_EQ(g.at("starts").get<int>(), 3000);
  EXPECT_FALSE(g.at("exact").get<bool>());
  EXPECT_LT(g.at("mean_return").get<double>(), g.at("optimal_mean").get<double>());  // the discount costs steps
  EXPECT_LT(g.at("optimal_starts").get<int>(), 3000);
  const CliResult text = run_cli("solve -q --map taxi10x10 --gamma 0.99", scratch());
  ASSERT_EQ(text.status, 0) << text.err;
  EXPECT_NE(text.out.find("greedy exactly optimal from    5600 of 5600 starts"), std::string::npos) << text.out;
  expect_one_line_error(run_cli("solve --map taxi10x10 --gamma 0.99 --eval-starts 0", scratch()), "--eval-starts");
}

// On a map whose optimal tours are longer than the 200-step time limit (2 x 64, stands at the
// ends), the rollouts compared with the optimum (which has no time limit) run to twice the
// longest optimal tour: cut at 200, the greedy policy had read above the optimum (fraction 1.0076).
TEST_F(ToolTest, SolveWithADiscountDoesNotCutToursTheOptimumTakes) {
  const fs::path map = scratch() / "corridor.txt";
  {
    std::ofstream out(map);
    out << '+' << std::string(127, '-') << "+\n";
    for (const char* ends : {"AB", "CD"}) {
      out << '|' << ends[0];
      for (int c = 1; c < 63; ++c) out << ": ";
      out << ':' << ends[1] << "|\n";
    }
    out << '+' << std::string(127, '-') << "+\n";
  }
  const CliResult r = run_cli("solve --json -q --map " + q(map) + " --passengers 2 --gamma 0.99 --eval-starts 2000", scratch());
  ASSERT_EQ(r.status, 0) << r.err;
  const nlohmann::json j = nlohmann::json::parse(r.out);
  const nlohmann::json& g = j.at("greedy_undiscounted");
  EXPECT_GT(g.at("rollout_limit").get<int>(), 200);
  EXPECT_EQ(g.at("cut").get<int>(), 0);
  EXPECT_LE(g.at("mean_return").get<double>(), g.at("optimal_mean").get<double>());
  EXPECT_LE(g.at("fraction").get<double>(), 1.0);
  fs::remove(map);
}

TEST_F(ToolTest, SolveUsesTrainsEnvFlags) {
  // The rainy optima of docs/agents.md (infinite horizon, undiscounted).
  const CliResult v4 = run_cli("solve --json --version v4 --rainy", scratch());
  ASSERT_EQ(v4.status, 0) << v4.err;
  EXPECT_NEAR(nlohmann::json::parse(v4.out).at("mean").get<double>(), 3.9546, 5e-5);
  EXPECT_EQ(nlohmann::json::parse(v4.out).at("env").get<std::string>(), "taxi-v4-rainy");
  const CliResult v3 = run_cli("solve --json --rainy", scratch());
  ASSERT_EQ(v3.status, 0) << v3.err;
  EXPECT_NEAR(nlohmann::json::parse(v3.out).at("mean").get<double>(), 4.4349, 5e-5);
  // A run's config.toml selects its env.
  const CliResult cfg = run_cli("solve --json --config " + q(run_dir() / "config.toml"), scratch());
  ASSERT_EQ(cfg.status, 0) << cfg.err;
  EXPECT_NEAR(nlohmann::json::parse(cfg.out).at("mean").get<double>(), 7.93, 1e-9);
}

TEST_F(ToolTest, SolveWritesThePolicyAndQStarAsTheLibraryComputesThem) {
  const fs::path pol = scratch() / "policy.csv";
  const fs::path qf = scratch() / "q_star.csv";
  const CliResult r = run_cli("solve --out " + q(pol) + " --q-out " + q(qf), scratch());
  ASSERT_EQ(r.status, 0) << r.err;
  const TaxiEnv env;
  const PlanningResult p = value_iteration(env.mdp());
  const std::vector<std::string> rows = lines_of(read_file(pol));
  ASSERT_EQ(rows.size(), 501U);
  EXPECT_EQ(rows[0], "s,action,v,row,col,passenger,destination");
  for (std::uint32_t s = 0; s < 500; ++s) {
    const auto f = split_csv_line(rows[s + 1]);
    ASSERT_EQ(f.size(), 7U) << rows[s + 1];
    const TaxiState t = env.model().decode(s);
    EXPECT_EQ(parse_int(f[0]), s);
    EXPECT_EQ(parse_int(f[1]), p.policy[s]) << "state " << s;
    EXPECT_EQ(parse_double(f[2]), p.v[s]) << "state " << s;
    EXPECT_EQ(parse_int(f[3]), t.row);
    EXPECT_EQ(parse_int(f[4]), t.col);
    EXPECT_EQ(parse_int(f[5]), t.pass);
    EXPECT_EQ(parse_int(f[6]), t.dest);
  }
  // State 328 = (3, 1, 2, 0) as in Gymnasium's docs.
  EXPECT_EQ(rows[329].substr(0, 4), "328,");
  EXPECT_NE(rows[329].find(",3,1,2,0"), std::string::npos) << rows[329];
  EXPECT_EQ(decode_qtable_csv(read_file(qf), "q_star.csv", 500, 6), p.q.values());
}

TEST_F(ToolTest, SolveOnTheWeatherEnvWritesTheWeatherColumn) {
  const fs::path pol = scratch() / "policy_weather.csv";
  const CliResult r = run_cli("solve --weather --out " + q(pol), scratch());
  ASSERT_EQ(r.status, 0) << r.err;
  const std::vector<std::string> rows = lines_of(read_file(pol));
  ASSERT_EQ(rows.size(), 1501U);
  EXPECT_EQ(rows[0], "s,action,v,row,col,passenger,destination,weather");
  EXPECT_EQ(split_csv_line(rows[1]).back(), "sunny");
  EXPECT_EQ(split_csv_line(rows[501]).back(), "rainy");
  EXPECT_EQ(split_csv_line(rows[1500]).back(), "snowy");
  EXPECT_EQ(split_csv_line(rows[1000 + 328 + 1])[3], "3");  // state 1328: snowy, taxi state 328 (row 3)
}

TEST_F(ToolTest, SolveRefusesBadInputAndLeavesAnExistingFileAlone) {
  expect_one_line_error(run_cli("solve --algo sarsa", scratch()), "--algo");
  expect_one_line_error(run_cli("solve --gamma 1.5", scratch()), "--gamma");
  expect_one_line_error(run_cli("solve --alpha 0.1", scratch()), "--alpha");  // not a solve flag
  expect_one_line_error(run_cli("solve --weather --rainy", scratch()), "--rainy");
  expect_one_line_error(run_cli("solve --out " + q(scratch() / "no-such-dir" / "p.csv"), scratch()), "p.csv");
  // A bad run after a good one leaves the good file whole.
  const fs::path pol = scratch() / "kept.csv";
  ASSERT_EQ(run_cli("solve --out " + q(pol), scratch()).status, 0);
  const std::string good = read_file(pol);
  expect_one_line_error(run_cli("solve --out " + q(pol) + " --config " + q(scratch() / "missing.toml"), scratch()),
                        "missing.toml");
  EXPECT_EQ(read_file(pol), good);
}

// ---- play ----------------------------------------------------------------------------------

TEST_F(ToolTest, PlayDrivesTheGreedyPolicyAsTheLibraryDoes) {
  const CliResult r = run_cli("play " + q(run_dir()) + " --episodes 2 --seed 5 --color never", scratch());
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_EQ(r.out.find('\x1b'), std::string::npos) << "no colour codes with --color never";
  // The library's episodes: first reset seeded, the second continues the generator.
  const RunConfig c = config();
  TaxiEnv env(c.taxi);
  const Policy pi = library_policy(c, env);
  std::vector<std::string> expected;
  for (int ep = 0; ep < 2; ++ep) {
    std::uint32_t s = ep == 0 ? env.reset(Seed(5)).obs : env.reset().obs;
    double ret = 0;
    int steps = 0;
    for (;;) {
      const StepResult x = env.step(static_cast<int>(pi[s]));
      ret += x.reward;
      ++steps;
      s = x.obs;
      if (x.terminated || x.truncated) break;
    }
    expected.push_back("episode " + std::to_string(ep + 1) + ": return " + std::to_string(static_cast<int>(ret)) +
                       " in " + std::to_string(steps) + " steps");
  }
  std::vector<std::string> got;
  int status_lines = 0;
  for (const std::string& line : lines_of(r.out)) {
    if (line.rfind("episode ", 0) == 0 && line.find(": return ") != std::string::npos) got.push_back(line);
    if (line.rfind("episode ", 0) == 0 && line.find("  step ") != std::string::npos) ++status_lines;
  }
  ASSERT_EQ(got.size(), 2U) << r.out;
  for (int i = 0; i < 2; ++i) EXPECT_EQ(got[static_cast<std::size_t>(i)].rfind(expected[static_cast<std::size_t>(i)], 0), 0U) << got[static_cast<std::size_t>(i)];
  EXPECT_GT(status_lines, 2);  // one per frame: the reset and every step
}

TEST_F(ToolTest, PlayColourAlwaysUsesGymnasiumsEscapeCodes) {
  const CliResult r = run_cli("play " + q(run_dir()) + " --color always --seed 1", scratch());
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_NE(r.out.find("\x1b[43m"), std::string::npos);  // the empty taxi's yellow background
}

TEST_F(ToolTest, PlayWritesAGifAndOnePngPerFrame) {
  // The run's config with Q* from value iteration: episodes are short (few frames to draw).
  const fs::path solved = solved_run();
  const RunConfig c = config();
  TaxiEnv env(c.taxi);
  const Policy pi = value_iteration(env.mdp()).policy;
  const int seed = 2;
  std::uint32_t s = env.reset(Seed(seed)).obs;
  std::size_t frames = 1;  // the reset and each step
  for (;;) {
    const StepResult x = env.step(static_cast<int>(pi[s]));
    ++frames;
    s = x.obs;
    if (x.terminated || x.truncated) break;
  }
  ASSERT_LE(frames, 19U);
  const fs::path gif = scratch() / "episode.gif";
  const fs::path png = scratch() / "frames";
  // The frames of an earlier, longer episode in the folder: those past this one's last go.
  fs::create_directories(png);
  for (int i = 0; i < 40; ++i) {
    std::string name = "frame_" + std::to_string(1000 + i).substr(1) + ".png";  // frame_000.png ...
    std::ofstream(png / name) << "old";
  }
  const CliResult r = run_cli("play " + q(solved) + " --quiet --seed " + std::to_string(seed) + " --gif " + q(gif) +
                                  " --png " + q(png),
                              scratch());
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_NE(r.out.find("delivered"), std::string::npos) << r.out;
  ASSERT_TRUE(fs::exists(gif));
  EXPECT_EQ(read_file(gif).substr(0, 6), "GIF89a");
  std::size_t pngs = 0;
  for (const auto& e : fs::directory_iterator(png)) {
    ++pngs;
    EXPECT_EQ(read_file(e.path()).substr(0, 8), "\x89PNG\r\n\x1a\n") << e.path();
  }
  EXPECT_EQ(pngs, frames);
  EXPECT_TRUE(fs::exists(png / "frame_000.png"));
}

TEST_F(ToolTest, PlayRefusesBadFlags) {
  expect_one_line_error(run_cli("play " + q(run_dir()) + " --episodes 0", scratch()), "--episodes");
  expect_one_line_error(run_cli("play " + q(run_dir()) + " --color pink", scratch()), "--color");
  expect_one_line_error(run_cli("play " + q(scratch() / "no-such-run"), scratch()), "no run");
  // A GIF into a missing folder is refused before any episode is played.
  const CliResult gif = run_cli("play " + q(run_dir()) + " --quiet --gif /nonexistent-smart-taxi/x.gif", scratch());
  expect_one_line_error(gif, "/nonexistent-smart-taxi does not exist");
  EXPECT_EQ(gif.out, "") << "nothing played";
  // Under a file: said as such (it read "the folder ... does not exist").
  expect_one_line_error(run_cli("play " + q(run_dir()) + " --quiet --gif " + q(run_dir() / "config.toml" / "x.gif"), scratch()),
                        "config.toml is a file, not a folder");
  // A folder as the GIF's name, too (it played, then failed to write).
  const CliResult folder = run_cli("play " + q(run_dir()) + " --quiet --gif " + q(scratch()), scratch());
  expect_one_line_error(folder, "is a folder (give the GIF's file name");
  EXPECT_EQ(folder.out, "") << "nothing played";
}

// A picture, a solved policy or a batch's files over a run's files, or mixed into its folder
// (play --gif RUN/q_table.bin wrote a GIF over the Q table and exited 0): refused, the run's
// files left as they were. --gif replaces only an earlier GIF or an empty file. A new file in a
// run's folder, and a folder whose config.toml is the user's own (no run beside it), are fine
// (helper 48).
TEST_F(ToolTest, OutputsIntoARunFolderAreRefusedAndTheRunKept) {
  const std::string q_before = read_file(run_dir() / "q_table.bin");
  const std::string config_before = read_file(run_dir() / "config.toml");
  const CliResult gif = run_cli("play " + q(run_dir()) + " --quiet --gif " + q(run_dir() / "q_table.bin"), scratch());
  expect_one_line_error(gif, "the file exists and is not a GIF");
  EXPECT_EQ(gif.out, "") << "nothing played";
  expect_one_line_error(run_cli("play " + q(run_dir()) + " --quiet --png " + q(run_dir()), scratch()), "holds a run");
  expect_one_line_error(run_cli("solve -q --out " + q(run_dir() / "config.toml"), scratch()), "--out");
  expect_one_line_error(run_cli("solve -q --q-out " + q(run_dir() / "q_table.csv"), scratch()), "holds a run");
  expect_one_line_error(run_cli("compare --algos sarsa --seeds 1 --episodes 2 --no-db --no-plots -q --out " + q(run_dir()),
                                scratch()),
                        "holds a run");
  EXPECT_FALSE(fs::exists(run_dir() / "results.csv"));
  EXPECT_EQ(read_file(run_dir() / "q_table.bin"), q_before);
  EXPECT_EQ(read_file(run_dir() / "config.toml"), config_before);
  const fs::path notes = scratch() / "notes.txt";
  std::ofstream(notes) << "my notes\n";
  expect_one_line_error(run_cli("play " + q(run_dir()) + " --quiet --gif " + q(notes), scratch()), "is not a GIF");
  EXPECT_EQ(read_file(notes), "my notes\n");
  fs::remove(notes);
  // A new file beside the run, and a folder of the user's own config.toml: written.
  const CliResult beside = run_cli("solve -q --out " + q(run_dir() / "optimal.csv"), scratch());
  EXPECT_EQ(beside.status, 0) << beside.err;
  fs::remove(run_dir() / "optimal.csv");
  const fs::path proj = scratch() / "proj";
  fs::create_directories(proj);
  std::ofstream(proj / "config.toml") << "[agent]\nalgo = \"q-learning\"\n";
  std::ofstream(proj / "policy.csv") << "old\n";
  const CliResult own = run_cli("solve -q --out " + q(proj / "policy.csv"), scratch());
  EXPECT_EQ(own.status, 0) << own.err;
  const fs::path empty = scratch() / "empty.gif";
  std::ofstream(empty).close();
  const CliResult placeholder = run_cli("play " + q(run_dir()) + " --quiet --gif " + q(empty), scratch());
  EXPECT_EQ(placeholder.status, 0) << placeholder.err;
  EXPECT_EQ(read_file(empty).substr(0, 4), "GIF8");
  fs::remove_all(proj);
  fs::remove(empty);
}

// ---- runs ----------------------------------------------------------------------------------

TEST_F(ToolTest, RunsListsTheStoredRunAsCsvAndTable) {
  const CliResult r = run_cli("runs --csv --db " + q(db()), scratch());
  ASSERT_EQ(r.status, 0) << r.err;
  const std::vector<std::string> rows = lines_of(r.out);
  ASSERT_EQ(rows.size(), 2U) << r.out;
  EXPECT_EQ(rows[0],
            "name,kind,group,label,algo,env,seed,status,episodes,exact_return,optimum,optimal,wall_seconds,started_at,"
            "finished_at,folder");
  const auto f = split_csv_line(rows[1]);
  ASSERT_EQ(f.size(), 16U) << rows[1];
  const nlohmann::json summary = nlohmann::json::parse(read_file(run_dir() / "summary.json"));
  EXPECT_EQ(f[1], "train");
  EXPECT_EQ(f[4], "sarsa");
  EXPECT_EQ(f[5], "taxi-v3");
  EXPECT_EQ(f[6], "3");
  EXPECT_EQ(f[7], "finished");
  EXPECT_EQ(f[8], "50");
  EXPECT_EQ(parse_double(f[9]), summary.at("exact_evaluation").at("greedy_mean_return").get<double>());
  EXPECT_NEAR(parse_double(f[10]), 7.93, 1e-9);
  EXPECT_EQ(fs::path(std::string(f[15])), fs::absolute(run_dir()));

  const CliResult t = run_cli("runs --db " + q(db()), scratch());
  ASSERT_EQ(t.status, 0) << t.err;
  EXPECT_NE(t.out.find("taxi-v3"), std::string::npos) << t.out;
  EXPECT_NE(t.out.find("1 run in"), std::string::npos) << t.out;

  const CliResult g = run_cli("runs --csv --group no-such-group --db " + q(db()), scratch());
  ASSERT_EQ(g.status, 0) << g.err;
  EXPECT_EQ(count_lines(g.out), 1U) << g.out;
}

TEST_F(ToolTest, RunsRefusesAMissingOrCorruptStore) {
  const fs::path missing = scratch() / "missing.db";
  expect_one_line_error(run_cli("runs --db " + q(missing), scratch()), "no store at");
  EXPECT_FALSE(fs::exists(missing)) << "runs must not create a store";
  const fs::path junk = scratch() / "junk.db";
  write_file_atomic(junk, std::string(4096, 'x'));
  expect_one_line_error(run_cli("runs --db " + q(junk), scratch()), "junk.db");
}

TEST_F(ToolTest, EveryToolHasHelpWithAnExample) {
  for (const char* cmd : {"eval", "solve", "play", "runs"}) {
    const CliResult r = run_cli(std::string(cmd) + " --help", scratch());
    EXPECT_EQ(r.status, 0) << cmd;
    EXPECT_NE(r.out.find("Example"), std::string::npos) << cmd;
    EXPECT_NE(r.out.find(std::string("smart-taxi ") + cmd), std::string::npos) << cmd;
  }
}

}  // namespace
}  // namespace smarttaxi::test
