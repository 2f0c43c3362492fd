// `smart-taxi train --algo dqn` through the CLI: the run folder gets network.pt, `eval` reads the
// run, and a refused encoding is one clear line.
#include <filesystem>
#include <string>

#include <gtest/gtest.h>

#include "support/cli.hpp"
#include "support/scratch.hpp"

namespace smarttaxi {
namespace {

test::CliResult cli(const test::ScratchDir& d, const std::string& args) {
  const std::string p = d.path().string();
  return test::run_cli_redirected(args, "/dev/null", p + "/out.txt", p + "/err.txt");
}

TEST(DqnCli, TrainWritesTheNetworkAndEvalReadsTheRun) {
  test::ScratchDir d("smarttaxi-dqn-cli");
  const std::string run = (d.path() / "run").string();
  const std::string common = " --db '" + (d.path() / "runs.db").string() + "' --no-plots --seed 2 --param learning_starts=100 ";
  test::CliResult r = cli(d, "train --algo double-dqn --episodes 12 --checkpoint-every 5 --out '" + run + "'" + common);
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_NE(r.out.find("network.pt"), std::string::npos) << r.out;
  EXPECT_TRUE(std::filesystem::exists(d.path() / "run" / "network.pt"));
  EXPECT_TRUE(std::filesystem::exists(d.path() / "run" / "config.toml"));
  EXPECT_GT(std::filesystem::file_size(d.path() / "run" / "network.pt"), 1000u);
  r = cli(d, "eval '" + run + "'");
  EXPECT_EQ(r.status, 0) << r.err;
  EXPECT_NE(r.out.find("300"), std::string::npos) << r.out;  // the exact evaluation over the starts
}

TEST(DqnCli, IndexEncodingIsOneClearLine) {
  test::ScratchDir d("smarttaxi-dqn-cli");
  const test::CliResult r = cli(d, "train --algo dqn --episodes 2 --no-plots --param encoding=0 --out '" +
                                       (d.path() / "run").string() + "' --db '" + (d.path() / "runs.db").string() + "'");
  test::expect_one_line_error(r, "one scalar");
}

// Batched collection (envs > 1) is refused by the session before anything is written: it was
// refused at the first episode, after the progress bar, leaving a folder with .lock, config.toml
// and empty logs, and a 'failed' run in the store (helper 32).
TEST(DqnCli, BatchedCollectionThroughTheSessionIsRefusedBeforeTheRunStarts) {
  test::ScratchDir d("smarttaxi-dqn-cli");
  const test::CliResult r = cli(d, "train --algo dqn --episodes 2 --no-plots --param envs=3 --out '" +
                                       (d.path() / "run").string() + "' --db '" + (d.path() / "runs.db").string() + "'");
  test::expect_one_line_error(r, "envs > 1 (batched collection)");
  EXPECT_FALSE(std::filesystem::exists(d.path() / "run"));
  EXPECT_FALSE(std::filesystem::exists(d.path() / "runs.db"));
}

// The relative encoding (encoding=3) is defined on Taxi observations only: on the weather env it
// is one clear line.
TEST(DqnCli, RelativeEncodingOnTheWeatherEnvIsOneClearLine) {
  test::ScratchDir d("smarttaxi-dqn-cli");
  const test::CliResult r = cli(d, "train --algo dqn --weather --episodes 2 --no-plots --param encoding=3 --out '" +
                                       (d.path() / "run").string() + "' --db '" + (d.path() / "runs.db").string() + "'");
  test::expect_one_line_error(r, "relative encoding");
}

// bench deep's --gamma and --epsilon-floor reach the agents: on Taxi-v3 with a budget Q-learning
// meets within it, a discount of 0.3 (whose greedy policy is not the undiscounted optimum's from
// every start) or an epsilon that stays at 1 changes the run; a value out of range is one line.
TEST(DqnCli, BenchDeepGammaAndEpsilonFloorReachTheAgents) {
  test::ScratchDir d("smarttaxi-dqn-cli");
  const std::string base = "bench deep --worlds taxi5x5/1 --agents q-learning --seeds 1 --budget 200000 --json";
  const test::CliResult plain = cli(d, base);
  ASSERT_EQ(plain.status, 0) << plain.err;
  EXPECT_NE(plain.out.find("\"steps_to_optimal\""), std::string::npos) << plain.out;
  const test::CliResult low = cli(d, base + " --gamma 0.3");
  ASSERT_EQ(low.status, 0) << low.err;
  const test::CliResult random = cli(d, base + " --epsilon-floor 1");
  ASSERT_EQ(random.status, 0) << random.err;
  const auto steps = [](const std::string& out) {
    const std::size_t at = out.find("\"steps_to_optimal\"");
    return out.substr(at, out.find_first_of(",}", at) - at);
  };
  EXPECT_NE(steps(plain.out), steps(low.out)) << plain.out << low.out;
  EXPECT_NE(steps(plain.out), steps(random.out)) << plain.out << random.out;
  test::expect_one_line_error(cli(d, base + " --gamma 1.5"), "gamma");
  test::expect_one_line_error(cli(d, base + " --epsilon-floor x"), "--epsilon-floor: must be a number in [0, 1], got 'x'");
}

// A table world with two passengers: its optimum comes from the world's value iteration (the
// table's never settled on the unreachable all-delivered states: no output within 175 s before),
// and factored R-max reaches it exactly.
TEST(DqnCli, BenchDeepOnATableWorldWithTwoPassengersReachesItsOptimum) {
  test::ScratchDir d("smarttaxi-dqn-cli");
  const test::CliResult r = cli(d, "bench deep --worlds taxi5x5/2 --agents factored-rmax --seeds 1 --budget 20000 --json");
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_NE(r.out.find("\"world\":\"taxi5x5/2\""), std::string::npos) << r.out;
  EXPECT_EQ(r.out.find("\"steps_to_optimal\":null"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("\"steps_to_optimal\":"), std::string::npos) << r.out;
}

// bench deep shows its progress on stderr: a bar per row over seeds x budget env steps, full at the
// end although the run was exactly optimal before its budget (its share is filled); none under
// --json, whose stdout stays one JSON object a line.
TEST(DqnCli, BenchDeepShowsARowsProgressOnStderr) {
  test::ScratchDir d("smarttaxi-dqn-cli");
  const std::string base = "bench deep --worlds taxi5x5/1 --agents q-learning --seeds 2 --budget 200000";
  const test::CliResult table = cli(d, base);
  ASSERT_EQ(table.status, 0) << table.err;
  EXPECT_NE(table.err.find("q-learning on taxi5x5/1: 400000/400000 env steps (100%)"), std::string::npos) << table.err;
  EXPECT_NE(table.out.find("2/2"), std::string::npos) << table.out;  // both seeds optimal before the budget
  EXPECT_EQ(table.out.find("env steps ("), std::string::npos) << table.out;  // the bar is not on stdout
  const test::CliResult json = cli(d, base + " --json");
  ASSERT_EQ(json.status, 0) << json.err;
  EXPECT_EQ(json.err, "");
  // A map that does not exist is one line before anything is printed (not after the header).
  const test::CliResult bad = cli(d, "bench deep --worlds taxi5x5/1,nosuchmap/2 --agents q-learning --seeds 1");
  test::expect_one_line_error(bad, "map 'nosuchmap'");
  EXPECT_EQ(bad.out, "");
}

}  // namespace
}  // namespace smarttaxi
