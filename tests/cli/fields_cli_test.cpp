// The field table (config_fields.hpp) on the command line: every flag of the table exists in
// train, compare and sweep with the table's help, every count and size is bounded as typed (one
// line naming the flag and the bound, exit status 1, nothing written), and --max-steps is the
// env's time limit in every command.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <limits>
#include <string>
#include <vector>

#include <fmt/format.h>

#include "smarttaxi/config_fields.hpp"
#include "support/cli.hpp"
#include "support/csv.hpp"
#include "support/scratch.hpp"

namespace smarttaxi::test {
namespace {

namespace fs = std::filesystem;

class FieldsCliTest : public ::testing::Test {
 protected:
  CliResult run(const std::string& args, const std::string& stdin_file = "/dev/null") const {
    return run_cli_redirected(args, stdin_file, (dir_ / "stdout").string(), (dir_ / "stderr").string());
  }
  std::string where() const { return " --db '" + (dir_ / "store.db").string() + "' --out '" + (dir_ / "out").string() + "'"; }
  void expect_nothing_written() const {
    EXPECT_FALSE(fs::exists(dir_ / "store.db"));
    EXPECT_FALSE(fs::exists(dir_ / "out"));
  }
  ScratchDir scratch_{"smarttaxi-fields-cli"};
  const fs::path& dir_ = scratch_.path();
};

const std::vector<std::string> kMetricsHeader = {"episode", "return",  "steps", "penalties", "success", "truncated",
                                                 "epsilon", "alpha",   "fare",  "income",    "weather", "start",
                                                 "greedy_exact"};

// A refused command: one line naming the flag and its bound, exit status 1 (README).
void expect_refused(const CliResult& r, const std::string& must_contain) {
  expect_one_line_error(r, must_contain);
  EXPECT_EQ(r.status, 1) << r.err;
}

// A value just outside the flag's bounds, as typed.
std::string outside(const ConfigField& f) {
  if (f.flag_type() == FieldType::integer) {
    if (f.bounds.ihi < std::numeric_limits<std::int64_t>::max()) return std::to_string(f.bounds.ihi + 1);
    return std::to_string(f.bounds.ilo - 1);
  }
  return fmt::format("{}", f.bounds.hi + std::max(1.0, std::abs(f.bounds.hi)));
}

TEST_F(FieldsCliTest, EveryFlagOfTheTableIsInTrainCompareAndSweepWithTheTablesHelp) {
  const CliResult train = run("train --help");
  const CliResult compare = run("compare --help");
  const CliResult sweep = run("sweep --help");
  ASSERT_EQ(train.status, 0);
  ASSERT_EQ(compare.status, 0);
  ASSERT_EQ(sweep.status, 0);
  for (const ConfigField& f : config_fields()) {
    if (*f.flag == '\0') continue;
    const std::string flag = f.flag;
    SCOPED_TRACE(flag);
    const std::string line = flag + " ";
    EXPECT_NE(train.out.find(line), std::string::npos);
    EXPECT_NE(train.out.find(f.help), std::string::npos) << "train --help has the table's help";
    if (flag != "--algo") {
      EXPECT_NE(compare.out.find(line), std::string::npos);
      EXPECT_NE(compare.out.find(f.help), std::string::npos);
    }
    EXPECT_NE(sweep.out.find(line), std::string::npos);
    if (*f.sweep_param != '\0') {
      EXPECT_NE(sweep.out.find("Values to sweep, comma-separated: " + std::string(f.help)), std::string::npos);
    } else {
      EXPECT_NE(sweep.out.find(f.help), std::string::npos);
    }
  }
  EXPECT_EQ(train.out.find("--time-limit"), std::string::npos) << "--max-steps is the time limit's one name";
}

TEST_F(FieldsCliTest, EveryBoundedFlagRefusesAValueOutsideItsBoundsAsTyped) {
  for (const ConfigField& f : config_fields()) {
    if (*f.flag == '\0') continue;
    const FieldType t = f.flag_type();
    if (t != FieldType::integer && t != FieldType::number) continue;
    const std::string arg = std::string(f.flag) + " " + outside(f);
    SCOPED_TRACE(arg);
    const std::string kind = t == FieldType::integer ? "whole number" : "number";
    const std::string said = fmt::format("{}: must be a {} in {}", f.flag, kind, f.bounds.text);
    expect_refused(run("train " + arg + " --no-db --out '" + (dir_ / "out").string() + "'"), said);
    if (*f.sweep_param != '\0') {
      expect_refused(run("sweep --seeds 1 --episodes 5 " + arg + where()), said);
    } else if (std::string(f.flag) != "--algo") {
      expect_refused(run("compare --seeds 1 --episodes 5 " + arg + where()), said);
    }
  }
  expect_nothing_written();
}

TEST_F(FieldsCliTest, CountsBeyond64BitsAndJunkAreRefusedNotSaturated) {
  const std::string out = " --no-db --out '" + (dir_ / "out").string() + "'";
  expect_refused(run("train --episodes 99999999999999999999" + out),
                 "--episodes: must be a whole number in [1, 10^9], got '99999999999999999999'");
  expect_refused(run("train --episodes 1e3" + out), "--episodes: must be a whole number");
  expect_refused(run("train --initial-q 1e308" + out), "--initial-q: must be a number in [-10^6, 10^6], got '1e308'");
  expect_refused(run("train --seed 9223372036854775808" + out), "--seed: must be a whole number in [0, 2^63)");
  expect_refused(run("train --planning-steps 100001" + out), "--planning-steps: must be a whole number in [0, 10^5]");
  expect_refused(run("train --max-steps 1000001" + out), "--max-steps: must be a whole number in [1, 10^6]");
  expect_refused(run("train --version v5" + out), "--version: must be v3 or v4, got 'v5'");
  expect_nothing_written();
}

TEST_F(FieldsCliTest, BatchCountsAreBounded) {
  const std::string w = " --episodes 5" + where();
  expect_refused(run("compare --seeds 10001" + w), "--seeds: must be a whole number in [1, 10^4]");
  expect_refused(run("compare --seeds 0" + w), "--seeds: must be a whole number in [1, 10^4]");
  expect_refused(run("compare --jobs 5000" + w), "--jobs: must be a whole number in [0, 1024]");
  expect_refused(run("sweep --alpha 0.1 --seeds 10001" + w), "--seeds: must be a whole number in [1, 10^4]");
  expect_refused(run("sweep --alpha 0.1 --random 1000001" + w), "--random: must be a whole number in [0, 10^6]");
  expect_refused(run("sweep --alpha 0.1 --random 1000000 --seeds 2" + w), "more than the 10^6 runs");
  // A sweep list's values are checked as the flag's (bounds and whole numbers).
  expect_refused(run("sweep --algo dyna-q --planning-steps 5,1.5" + w),
                 "--planning-steps: must be a whole number in [0, 10^5], got '1.5'");
  expect_refused(run("sweep --initial-q 0,2e6" + w), "--initial-q: must be a number in [-10^6, 10^6], got '2e6'");
  expect_refused(run("sweep --alpha 0.1,0" + w), "--alpha: must be a number in (0, 1], got '0'");
  expect_refused(run("bench learning --seeds 0"), "--seeds: must be a whole number in [1, 10^4]");
  expect_refused(run("bench weather --episodes 99999999999999999999"), "--episodes: must be a whole number in [1, 10^9]");
  expect_refused(run("bench weather --max-steps 1000001"), "--max-steps: must be a whole number in [1, 10^6]");
  expect_refused(run("bench weather --max-steps 0"), "--max-steps: must be a whole number in [1, 10^6], got '0'");
  // A run has a time limit (without one, a looping greedy policy never ended eval, play or the
  // sampled evaluation of train).
  for (const char* cmd : {"train --max-steps 0", "compare --max-steps 0", "sweep --max-steps 0"}) {
    expect_refused(run(std::string(cmd) + w), "--max-steps: must be a whole number in [1, 10^6], got '0'");
  }
  expect_nothing_written();
}

TEST_F(FieldsCliTest, EvalPlayAndFareCountsAreBounded) {
  expect_refused(run("eval /nonexistent-smart-taxi/r --episodes 1000000001"), "--episodes: must be a whole number in [1, 10^9]");
  expect_refused(run("eval /nonexistent-smart-taxi/r --episodes 99999999999999999999"), "--episodes: must be a whole number");
  expect_refused(run("play /nonexistent-smart-taxi/r --episodes 1000001"), "--episodes: must be a whole number in [1, 10^6]");
  expect_refused(run("fare --cells 99999999999"), "--cells: must be a whole number in [0, 10^6], got '99999999999'");
  expect_refused(run("fare --cells -1"), "--cells: must be a whole number in [0, 10^6]");
  expect_refused(run("fare --cells 3 --steps 10000001"), "--steps: must be a whole number in [1, 10^7]");
  const CliResult ok = run("fare --cells 1000000");
  EXPECT_EQ(ok.status, 0) << ok.err;
}

TEST_F(FieldsCliTest, SweepNotesAnEpsilonDecayWithoutEffectOnlyWithoutEpsilonValues) {
  // The tuned SARSA starts with epsilon 0: decaying it changes nothing unless --epsilon is swept too.
  const std::string flags = " --seeds 1 --episodes 2 --no-db --no-plots -q -j 1 --out '" + (dir_ / "s").string() + "'";
  const CliResult a = run("sweep --epsilon-decay 0.9,0.99" + flags);
  ASSERT_EQ(a.status, 0) << a.err;
  EXPECT_NE(a.err.find("--epsilon-decay has no effect"), std::string::npos) << a.err;
  const CliResult b = run("sweep --epsilon 0.1,0.2 --epsilon-decay 0.9,0.99" + flags);
  ASSERT_EQ(b.status, 0) << b.err;
  EXPECT_EQ(b.err.find("has no effect"), std::string::npos) << b.err;
}

TEST_F(FieldsCliTest, UsageErrorsExitWithStatusOne) {
  expect_refused(run("train --no-such-flag"), "--no-such-flag");
  expect_refused(run("rollout --max-steps x"), "--max-steps: must be a whole number in [1, 10^6]");
  expect_refused(run("frobnicate"), "");
}

TEST_F(FieldsCliTest, MaxStepsIsTheTimeLimitInTrainAsInRollout) {
  // train --max-steps 7: config.toml's time limit is 7 (the training cut stays 0), and no
  // training episode is longer than 7 steps; --step-cap 3 cuts training episodes at 3 and
  // leaves the time limit at 200.
  const fs::path a = dir_ / "a";
  const CliResult r = run("train --episodes 20 --max-steps 7 --no-plots -q --no-db --out '" + a.string() + "'");
  ASSERT_EQ(r.status, 0) << r.err;
  const std::string config = read_file_bytes((a / "config.toml").string());
  EXPECT_NE(config.find("\nmax_episode_steps = 7  #"), std::string::npos) << config;
  EXPECT_NE(config.find("\nstep_cap = 0  #"), std::string::npos) << config;
  const CsvFile metrics((a / "metrics.csv").string(), kMetricsHeader);
  ASSERT_EQ(metrics.size(), 20U);
  for (const CsvRow& row : metrics) EXPECT_LE(std::stoi(row.str(2)), 7);
  const fs::path b = dir_ / "b";
  const CliResult s = run("train --episodes 20 --step-cap 3 --no-plots -q --no-db --out '" + b.string() + "'");
  ASSERT_EQ(s.status, 0) << s.err;
  const std::string config_b = read_file_bytes((b / "config.toml").string());
  EXPECT_NE(config_b.find("\nmax_episode_steps = 200  #"), std::string::npos) << config_b;
  EXPECT_NE(config_b.find("\nstep_cap = 3  #"), std::string::npos) << config_b;
  const CsvFile metrics_b((b / "metrics.csv").string(), kMetricsHeader);
  for (const CsvRow& row : metrics_b) EXPECT_LE(std::stoi(row.str(2)), 3);
}

}  // namespace
}  // namespace smarttaxi::test
