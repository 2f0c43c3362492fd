// The smart-taxi CLI as scripts drive it: run the built binary through /bin/sh with standard
// input from a temporary file, and compare its output with the Gymnasium data byte for byte.
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <algorithm>
#include <map>
#include <set>
#include <ostream>
#include <string>
#include <vector>

#include "support/cli.hpp"
#include "support/scratch.hpp"
#include "support/csv.hpp"

namespace smarttaxi::test {
namespace {

/// A temporary directory, removed with everything in it at scope exit.
class TempDir {
 public:
  TempDir() {
    const char* tmp = std::getenv("TMPDIR");
    std::string templ = std::string(tmp && *tmp ? tmp : "/tmp") + "/smarttaxi-cli-test-XXXXXX";
    if (mkdtemp(templ.data()) == nullptr) throw std::runtime_error("mkdtemp failed");
    path_ = templ;
  }
  ~TempDir() {
    std::error_code ec;
    std::filesystem::remove_all(path_, ec);
  }
  TempDir(const TempDir&) = delete;
  TempDir& operator=(const TempDir&) = delete;
  std::string file(const char* name) const { return path_ + "/" + name; }

 private:
  std::string path_;
};

/// Runs `smart-taxi <args>` (args are shell words, already quoted where needed).
CliResult run_cli(const std::string& args, const std::string& input = "") {
  const TempDir dir;
  {
    std::ofstream in(dir.file("stdin"), std::ios::binary);
    in << input;
  }
  return run_cli_redirected(args, dir.file("stdin"), dir.file("stdout"), dir.file("stderr"));
}

const std::string kRolloutHeaderLine = "t,action,obs,reward,terminated,truncated,prob,action_mask\n";

/// The rollout input and expected output for the trajectory rows selected by `keep`.
template <typename Keep>
std::pair<std::string, std::string> rollout_script(const CsvFile& file, Keep keep) {
  std::string input, expected = kRolloutHeaderLine;
  for (const CsvRow& r : file) {
    if (!keep(r)) continue;
    if (r[4] == "0") {
      input += r[3] == "0" ? "reset " + r.str(2) + "\n" : "reset\n";
    } else {
      input += r.str(5) + "\n";
    }
    // The row from `t` on: drop variant,policy,seed,episode.
    std::size_t pos = 0;
    for (int k = 0; k < 4; ++k) pos = r.line.find(',', pos) + 1;
    expected += r.line.substr(pos);
    expected += '\n';
  }
  return {input, expected};
}

const char* variant_flags(const std::string& variant) {
  if (variant == "default") return "";
  if (variant == "rainy") return " --rainy";
  if (variant == "fickle") return " --fickle";
  return " --rainy --fickle";
}

TEST(CliRollout, OneRainyFickleChainSeedReplayedByteExact) {
  const CsvFile file(gymnasium_data("trajectories.csv"), kTrajectoryHeader);
  const auto [input, expected] = rollout_script(
      file, [](const CsvRow& r) { return r[0] == "rainy_fickle" && r[1] == "greedy80_chain" && r[2] == "7"; });
  ASSERT_EQ(count_lines(input), count_lines(expected) - 1);
  ASSERT_GT(count_lines(input), 20U);
  ASSERT_NE(input.find("reset\n"), std::string::npos) << "the slice includes unseeded resets";
  const CliResult r = run_cli("rollout --rainy --fickle", input);
  EXPECT_EQ(r.status, 0) << r.err;
  EXPECT_EQ(r.err, "");
  EXPECT_EQ(r.out, expected);
}

struct ReplayCase {
  const char* name;
  const char* file;
  const char* version_flag;
};

void PrintTo(const ReplayCase& c, std::ostream* os) { *os << c.name; }

class CliReplayTest : public ::testing::TestWithParam<ReplayCase> {};

// Every trajectory row of both files, one CLI process per variant (seeds in sequence).
TEST_P(CliReplayTest, EveryVariantByteExact) {
  const ReplayCase& c = GetParam();
  const CsvFile file(gymnasium_data(c.file), kTrajectoryHeader);
  std::size_t rows = 0;
  for (const std::string variant : {"default", "rainy", "fickle", "rainy_fickle"}) {
    const auto [input, expected] = rollout_script(file, [&](const CsvRow& r) { return r[0] == variant; });
    rows += count_lines(input);
    const CliResult r = run_cli(std::string("rollout ") + c.version_flag + variant_flags(variant), input);
    EXPECT_EQ(r.status, 0) << variant << ": " << r.err;
    EXPECT_TRUE(r.out == expected) << variant << ": output differs from " << c.file;
  }
  EXPECT_EQ(rows, file.size());
}

INSTANTIATE_TEST_SUITE_P(Gymnasium, CliReplayTest,
                         ::testing::Values(ReplayCase{"v3", "trajectories.csv", "--version v3"},
                                           ReplayCase{"v4", "taxi_v4/trajectories.csv", "--version v4"}),
                         [](const auto& p) { return std::string(p.param.name); });

TEST(CliRollout, MalformedLineStopsWithItsLineNumberAndKeepsEarlierRows) {
  const std::string prefix = "reset 0\n1\n\n2\n";  // the blank line 3 is skipped but counted
  const CliResult good = run_cli("rollout", prefix);
  ASSERT_EQ(good.status, 0) << good.err;
  ASSERT_EQ(count_lines(good.out), 4U);  // header + 3 rows
  for (const std::string bad : {"7", "-1", "6", "100", "reset -1", "reset abc", "reset 1.5", "reset 1 2", "foo",
                                "1 2", "resetx", "4.0"}) {
    SCOPED_TRACE("bad line '" + bad + "'");
    const CliResult r = run_cli("rollout", prefix + bad + "\n3\n");
    expect_one_line_error(r, "line 5");
    EXPECT_EQ(r.out, good.out) << "rows before the error are complete";
    const CsvFile parsed(r.out, "stdout", kRolloutHeader);
    EXPECT_EQ(parsed.size(), 3U);
  }
  // A line of a megabyte was echoed whole into the one-line error; a control character split it.
  for (const std::string& bad : {std::string(1'000'000, 'x'), "reset " + std::string(1'000'000, '7'), std::string("1\x01")}) {
    const CliResult r = run_cli("rollout", prefix + bad + "\n");
    expect_one_line_error(r, "line 5");
    EXPECT_LT(r.err.size(), 200U) << r.err.substr(0, 300);
  }
}

TEST(CliErrors, StartOrderIsCheckedBeforeAnythingIsWritten) {
  // The folders do not exist: the start order is refused before the tool gets to them.
  const std::string where = " --out /nonexistent-smart-taxi/r --db /nonexistent-smart-taxi/db";
  expect_one_line_error(run_cli("train --weather --start-order shuffled" + where), "works only on the taxi env");
  expect_one_line_error(run_cli("train --start-order sideways" + where), "sideways");
  expect_one_line_error(run_cli("bench learning --start-order sideways"), "sideways");
}

TEST(CliErrors, AFailedWriteToStandardOutputIsAnError) {
  // /dev/full fails every write with ENOSPC, as a full disk behind `> FILE` does: the output is
  // not whole, so the status must not be 0 (stderr alone is captured: /dev/full reads as zeros).
  if (access("/dev/full", W_OK) != 0) GTEST_SKIP() << "no /dev/full";
  const TempDir dir;
  for (const std::string args : {"table", "solve --json", "render --state 328", "fare --cells 3"}) {
    const std::string cmd =
        "'" + std::string(SMARTTAXI_CLI) + "' " + args + " < /dev/null > /dev/full 2> '" + dir.file("err") + "'";
    const int raw = std::system(cmd.c_str());
    CliResult r;
    r.status = raw != -1 && WIFEXITED(raw) ? WEXITSTATUS(raw) : -1;
    r.err = read_file_bytes(dir.file("err"));
    SCOPED_TRACE(args);
    expect_one_line_error(r, "cannot write to standard output");
  }
  // The same commands with a working stdout succeed.
  EXPECT_EQ(run_cli("table").status, 0);
  EXPECT_EQ(run_cli("fare --cells 3").status, 0);
}

TEST(CliErrors, TrainDoesNotWriteIntoAFolderOfOtherFiles) {
  // A user's folder with a metrics.csv of their own: train refuses it and leaves the file as it
  // was; an empty folder is taken.
  const TempDir dir;
  const std::filesystem::path mine = dir.file("mine");
  std::filesystem::create_directories(mine);
  { std::ofstream(mine / "metrics.csv") << "my,own,data\n"; }
  expect_one_line_error(run_cli("train --episodes 5 --no-db --no-plots -q --out '" + mine.string() + "'"),
                        "holds other files and no run (no config.toml)");
  EXPECT_EQ(read_file_bytes(mine / "metrics.csv"), "my,own,data\n");
  EXPECT_FALSE(std::filesystem::exists(mine / "config.toml"));
  // What a train killed before its config.toml was in place leaves: its lock and the config's
  // temporary file. The same command again takes the folder.
  const std::filesystem::path empty = dir.file("empty");
  std::filesystem::create_directories(empty);
  { std::ofstream(empty / ".lock") << ""; }
  { std::ofstream(empty / ".config.toml.tmp-123-0000abcd") << "[env]\n"; }
  const CliResult r = run_cli("train --episodes 5 --no-db --no-plots -q --out '" + empty.string() + "'");
  EXPECT_EQ(r.status, 0) << r.err;
  EXPECT_TRUE(std::filesystem::exists(empty / "config.toml"));
}

TEST(CliErrors, CountsAndSeedsAreCheckedAsTheFlagTheUserTyped) {
  const std::string where = " --no-db --out /nonexistent-smart-taxi/r";
  expect_one_line_error(run_cli("train --max-steps -1" + where), "--max-steps: must be a whole number in [1, 10^6]");
  expect_one_line_error(run_cli("train --step-cap -2" + where), "--step-cap: must be a whole number in [0, 10^6]");
  expect_one_line_error(run_cli("train --episodes 0" + where), "--episodes: must be a whole number in [1, 10^9]");
  expect_one_line_error(run_cli("train --seed -1" + where), "--seed: must be a whole number in [0, 2^63)");
  // --time-limit was the time limit's second name: --max-steps is the time limit everywhere now.
  expect_one_line_error(run_cli("train --time-limit 50" + where), "--time-limit");
  expect_one_line_error(run_cli("eval /nonexistent-smart-taxi/r --seed -1"), "--seed: must be a whole number in [0, 2^63)");
  // Empty values that named nothing were taken: a fresh run, an empty table.
  expect_one_line_error(run_cli("train --resume ''"), "--resume: names no run");
  expect_one_line_error(run_cli("bench learning --algos ''"), "--algos is empty");
  // '' named nothing: --db '' was SQLite's temporary store (runs reported stored, then gone) or
  // an internal error; --out '' the current folder.
  for (const char* cmd : {"train --db ''", "compare --db ''", "sweep --db ''", "runs --db ''", "train --out ''",
                          "compare --out ''", "solve --out ''", "solve --q-out ''", "train --config ''"}) {
    expect_one_line_error(run_cli(cmd), "names nothing (an empty value)");
  }
  expect_one_line_error(run_cli("solve --out /nonexistent-smart-taxi/p.csv --q-out /nonexistent-smart-taxi/./p.csv"), "--out and --q-out name the same file");
  // A fixed weather never changes: --weather-change beside it was accepted and ignored (helper 47).
  expect_one_line_error(run_cli("rollout --weather-fixed sunny --weather-change step"),
                        "--weather-change step has nothing to change with --weather-fixed sunny");
  // A training cut at or past the time limit cuts nothing: said (it was accepted, helper 47); the
  // paper preset's own cap under a shorter --max-steps is not the user's, and is taken.
  expect_one_line_error(run_cli("train --step-cap 300 --no-db --out /nonexistent-smart-taxi/r"),
                        "the step cap 300 (--step-cap, step_cap) is not below the time limit of 200 steps");
  expect_one_line_error(run_cli("compare --step-cap 50 --max-steps 50 --algos sarsa" + where), "is not below the time limit");
  {
    const ScratchDir scratch("smarttaxi-cli-stepcap");
    const CliResult paper = run_cli("train --preset paper --max-steps 20 --episodes 2 --no-db --no-plots -q --out " +
                                    (scratch.path() / "r").string());
    EXPECT_EQ(paper.status, 0) << paper.err;
    // A run trained before the check, with a cap at the limit, is still read (eval) (helper 48).
    const std::filesystem::path r2 = scratch.path() / "r2";
    ASSERT_EQ(run_cli("train --episodes 2 --no-db --no-plots -q --out " + r2.string()).status, 0);
    std::ifstream in(r2 / "config.toml");
    std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    const std::size_t at = text.find("\nstep_cap = 0 ");
    ASSERT_NE(at, std::string::npos) << text;
    text.replace(at, std::string("\nstep_cap = 0 ").size(), "\nstep_cap = 200 ");
    std::ofstream(r2 / "config.toml") << text;
    const CliResult old = run_cli("eval " + r2.string());
    EXPECT_EQ(old.status, 0) << old.err;
  }
  // Seeds that wrapped past 2^63: a refused config in mid-batch, or silently wrapped.
  expect_one_line_error(run_cli("compare --seeds 2 --seed 9223372036854775807" + where), "go past 2^63 - 1");
  expect_one_line_error(run_cli("bench learning --seed-offset 9223372036854775000"), "go past 2^63 - 1");
  expect_one_line_error(run_cli("bench deep --seed-offset 9223372036854775807"), "go past 2^63 - 1");
  // An internal error (std::stoi), and an --alpha of -1 or NaN taken as the preset's.
  expect_one_line_error(run_cli("bench learning --algos dyna-q-n99999999999999999999"), "must be in [0, 10^5]");
  for (const char* a : {"-1", "nan", "0", "1.5"}) {
    expect_one_line_error(run_cli(std::string("bench weather --alpha ") + a), "--alpha: must be a number in (0, 1]");
  }
  // A sweep list given twice dropped the first (every other flag refuses a second value), in the
  // tool's words rather than CLI11's ("At Most 1 required but received 2").
  expect_one_line_error(run_cli("sweep --alpha 0.1 --alpha 0.2" + where), "--alpha: given 2 times (once at most)");
  expect_one_line_error(run_cli("train --episodes 3 --episodes 4" + where), "--episodes: given 2 times (once at most)");
  // Flags that cancel each other or need another were taken silently.
  expect_one_line_error(run_cli("train --db x --no-db --out /nonexistent-smart-taxi/r"), "--db excludes --no-db");
  expect_one_line_error(run_cli("sweep --sweep-seed 5" + where), "--sweep-seed requires --random");
  // A parameter of another algorithm was kept in config.toml and changed nothing (sweep refused it).
  expect_one_line_error(run_cli("train --planning-steps 5" + where), "--planning-steps: sarsa does not read planning_steps");
  expect_one_line_error(run_cli("train --algo random --alpha 0.5" + where), "--alpha: random does not read alpha");
  expect_one_line_error(run_cli("compare --algos sarsa,q-learning --planning-steps 5" + where),
                        "--planning-steps: none of sarsa, q-learning reads planning_steps");
  // Taxi options with the weather env were kept in config.toml and changed nothing.
  for (const char* flags : {"--version v4", "--version v4 --rainy-probability 0.5", "--rainy-probability 0.5"}) {
    expect_one_line_error(run_cli(std::string("train --weather ") + flags + where), "are Taxi options");
    expect_one_line_error(run_cli(std::string("solve --weather ") + flags), "are Taxi options");
  }
  // An empty item of a list was dropped: "a,,b" ran a and b, as if the user meant two.
  expect_one_line_error(run_cli("bench learning --algos sarsa,,q-learning"), "--algos: an empty item in \"sarsa,,q-learning\"");
  expect_one_line_error(run_cli("compare --algos sarsa, --no-db"), "--algos: an empty item in \"sarsa,\"");
  expect_one_line_error(run_cli("sweep --alpha 0.1,,0.5 --no-db"), "--alpha: an empty item in \"0.1,,0.5\"");
  expect_one_line_error(run_cli("bench deep --agents ,dqn"), "--agents: an empty item");
  expect_one_line_error(run_cli("bench worlds --worlds taxi5x5/1,"), "--worlds: an empty item");
  // A compare or sweep run's name as `runs` lists it (GROUP/NAME) has no folder: say where it is.
  expect_one_line_error(run_cli("eval nosuchgroup-smart-taxi/sarsa-seed0"), "a compare or sweep run is in the store only");
}

TEST(CliErrors, EpsilonMinNeedsADecayingEpsilon) {
  // The tuned SARSA's epsilon is constant (0): a floor would be silently unused.
  const std::string where = " --episodes 5 --no-db --out /nonexistent-smart-taxi/r";
  expect_one_line_error(run_cli("train --algo sarsa --epsilon-min 0.01" + where), "add --epsilon-decay");
  expect_one_line_error(run_cli("train --epsilon-min 2 --epsilon-decay 0.99" + where), "--epsilon-min: must be a number in [0, 1]");
  expect_one_line_error(run_cli("train --epsilon 0.5 --epsilon-decay 0.99 --epsilon-min 0.7" + where), "above its start");
}

TEST(CliErrors, AParseErrorPointsToTheHelpOfTheCommandBeingParsed) {
  expect_one_line_error(run_cli("train --no-such-flag"), "(see 'smart-taxi train --help')");
  expect_one_line_error(run_cli("bench weather --no-such-flag"), "(see 'smart-taxi bench weather --help')");
  expect_one_line_error(run_cli("sweep --seeds x"), "(see 'smart-taxi sweep --help')");
  expect_one_line_error(run_cli(""), "(see 'smart-taxi --help')");
}

TEST(CliRollout, StepBeforeResetIsAnError) {
  const CliResult r = run_cli("rollout", "3\n");
  expect_one_line_error(r, "line 1");
  EXPECT_EQ(r.out, kRolloutHeaderLine);
}

TEST(CliRollout, BigSeedsAndUnseededResetsAndCrLf) {
  // A seed above 2^128 is accepted; CRLF line ends and surrounding blanks are tolerated.
  const CliResult r = run_cli("rollout", "reset 340282366920938463463374607431768211457\r\n  2 \r\nreset\n5\n");
  EXPECT_EQ(r.status, 0) << r.err;
  const CsvFile parsed(r.out, "stdout", kRolloutHeader);
  ASSERT_EQ(parsed.size(), 4U);
  EXPECT_EQ(parsed[0][0], "0");
  EXPECT_EQ(parsed[1][0], "1");
  EXPECT_EQ(parsed[2][0], "0");
  EXPECT_EQ(parsed[3][0], "1");
}

TEST(CliRollout, TimeLimitFlag) {
  std::string input = "reset 3\n";
  for (int i = 0; i < 5; ++i) input += "5\n";  // Dropoff without a passenger: never terminates
  const CliResult r = run_cli("rollout --max-steps 3", input);
  ASSERT_EQ(r.status, 0) << r.err;
  const CsvFile parsed(r.out, "stdout", kRolloutHeader);
  ASSERT_EQ(parsed.size(), 6U);
  const char* truncated[] = {"0", "0", "0", "1", "1", "1"};
  for (std::size_t i = 0; i < 6; ++i) EXPECT_EQ(parsed[i][5], truncated[i]) << i;
  expect_one_line_error(run_cli("rollout --max-steps -1", "reset 0\n"));
}

TEST(CliRollout, V4OnlyProbabilitiesAndRanges) {
  expect_one_line_error(run_cli("rollout --fickle --fickle-probability 0.5", "reset 0\n"), "v4");
  expect_one_line_error(run_cli("rollout --version v4 --fickle --fickle-probability -0.1", "reset 0\n"));
  expect_one_line_error(run_cli("rollout --version v4 --rainy --rainy-probability nan", "reset 0\n"));
  const CliResult ok = run_cli("rollout --version v4 --rainy --rainy-probability 1 --fickle-probability 0", "reset 0\n2\n");
  EXPECT_EQ(ok.status, 0) << ok.err;
}

struct AnsiFile {
  std::string name;
  std::string state;
  std::string action;  // empty: none
};

std::vector<AnsiFile> ansi_files() {
  std::vector<AnsiFile> out;
  for (const auto& e : std::filesystem::directory_iterator(gymnasium_data("ansi"))) {
    const std::string name = e.path().filename().string();
    const std::size_t us = name.find("_a");
    AnsiFile f{name, name.substr(1, us - 1), name.substr(us + 2, name.size() - 4 - us - 2)};
    if (f.action == "none") f.action.clear();
    out.push_back(f);
  }
  return out;
}

// Process start-up is slow on this machine (~15 ms), so the CLI renders a sample of the files
// (every eighth, plus the first file of each last action); tests/conformance/ansi_test.cpp
// checks all 80 through the library.
TEST(CliRender, ColorAlwaysEqualsAnsiFiles) {
  auto files = ansi_files();
  ASSERT_EQ(files.size(), 80U);
  std::sort(files.begin(), files.end(), [](const AnsiFile& a, const AnsiFile& b) { return a.name < b.name; });
  std::set<std::string> actions;
  int checked = 0;
  for (std::size_t i = 0; i < files.size(); ++i) {
    const AnsiFile& f = files[i];
    if (!actions.insert(f.action).second && i % 8 != 0) continue;
    ++checked;
    const std::string args =
        "render --state " + f.state + (f.action.empty() ? "" : " --last-action " + f.action) + " --color always";
    const CliResult r = run_cli(args);
    EXPECT_EQ(r.status, 0) << args << ": " << r.err;
    EXPECT_EQ(r.out, read_file_bytes(gymnasium_data("ansi/" + f.name))) << args;
  }
  EXPECT_EQ(actions.size(), 7U) << "none and 0..5";
  EXPECT_GE(checked, 12);
}

TEST(CliRender, ColorNeverAndAutoOffATerminalAreThePlainText) {
  for (const AnsiFile& f : ansi_files()) {
    if (f.state != "410" && f.state != "0" && f.state != "16") continue;
    const std::string base = "render --state " + f.state + (f.action.empty() ? "" : " --last-action " + f.action);
    const std::string plain = strip_ansi(read_file_bytes(gymnasium_data("ansi/" + f.name)));
    EXPECT_EQ(run_cli(base + " --color never").out, plain) << base;
    EXPECT_EQ(run_cli(base).out, plain) << base << " (stdout is a file: auto = no colour)";
  }
}

TEST(CliRender, BadStateOrActionFailsWithOneLine) {
  expect_one_line_error(run_cli("render --state 500"), "500");
  expect_one_line_error(run_cli("render --state -1"), "-1");
  // As typed, not clamped to 2^63 - 1 in the message.
  expect_one_line_error(run_cli("render --state 99999999999999999999999"), "got '99999999999999999999999'");
  expect_one_line_error(run_cli("render --state abc"));
  expect_one_line_error(run_cli("render --state 1 --last-action 6"));
  expect_one_line_error(run_cli("render --state 1 --color sometimes"));
  expect_one_line_error(run_cli("render"));  // --state is required
  EXPECT_EQ(run_cli("render --state 499 --last-action 5").status, 0);
}

TEST(CliTable, EqualsEveryPFile) {
  const std::pair<const char*, const char*> cases[] = {
      {"table", "P_default.csv"},
      {"table --rainy", "P_rainy.csv"},
      {"table --version v4", "taxi_v4/P_default.csv"},
      {"table --rainy --version v4", "taxi_v4/P_rainy.csv"},
  };
  for (const auto& [args, file] : cases) {
    const CliResult r = run_cli(args);
    EXPECT_EQ(r.status, 0) << args << ": " << r.err;
    EXPECT_TRUE(r.out == read_file_bytes(gymnasium_data(file))) << args << " differs from " << file;
  }
}

// --reward gym (the default) is Gymnasium's table whatever --config holds; income prices it. A
// tariff flag or --config made the table the income one, --reward gym included.
TEST(CliTable, RewardModeChoosesTheTable) {
  const std::string gym = read_file_bytes(gymnasium_data("P_default.csv"));
  for (const char* args : {"table --reward gym", "table --config /dev/null", "table --reward gym --config /dev/null"}) {
    const CliResult r = run_cli(args);
    EXPECT_EQ(r.status, 0) << args << ": " << r.err;
    EXPECT_TRUE(r.out == gym) << args << " is not Gymnasium's table";
  }
  const CliResult income = run_cli("table --reward income --flag-drop 2.50");
  ASSERT_EQ(income.status, 0) << income.err;
  EXPECT_NE(income.out.find("\n0,0,1.0,100,-0.05,0\n"), std::string::npos);  // a move costs $0.05
  expect_one_line_error(run_cli("table --flag-drop 2.50"), "only with --reward income");
  expect_one_line_error(run_cli("table --reward gym --tip-share 0"), "only with --reward income");
}

// A run's config.toml given to rollout or table: they read its [fare] and [weather] only, so the
// run's env (weather, income) was silently plain Taxi with Gymnasium's rewards. Refused, naming
// the flags; with them it runs.
TEST(CliTable, ARunsConfigNamingAnotherEnvIsRefused) {
  const ScratchDir scratch("smarttaxi-cli-runconfig");
  const std::string run = (scratch.path() / "r").string();
  ASSERT_EQ(run_cli("train --weather --reward income --episodes 2 --no-db --no-plots -q --out " + run).status, 0);
  const std::string config = " --config " + run + "/config.toml";
  expect_one_line_error(run_cli("table" + config), "give --weather --reward income for its env");
  expect_one_line_error(run_cli("rollout --weather" + config, "reset 1\n1\n"), "give --reward income for its env");
  EXPECT_EQ(run_cli("rollout --weather --reward income" + config, "reset 1\n1\n").status, 0);
}

// The same for the map, v4's probabilities and rollout's time limit and fickle passenger; table
// (no --fickle, no time limit: its P is the same) took no fickle run's config.toml at all, asking
// for a --fickle it does not have.
TEST(CliTable, ARunsConfigOfAnotherMapProbabilityOrTimeLimitIsRefused) {
  const ScratchDir scratch("smarttaxi-cli-runconfig2");
  const std::string map = (scratch.path() / "map").string(), v4 = (scratch.path() / "v4").string();
  const std::string fickle = (scratch.path() / "fickle").string();
  const std::string quiet = " --episodes 2 --no-db --no-plots -q --out ";
  ASSERT_EQ(run_cli("train --map taxi10x10" + quiet + map).status, 0);
  ASSERT_EQ(run_cli("train --version v4 --rainy --rainy-probability 0.9 --fickle --fickle-probability 0.5 --max-steps 100" +
                    quiet + v4).status, 0);
  ASSERT_EQ(run_cli("train --fickle" + quiet + fickle).status, 0);
  const std::string m = " --config " + map + "/config.toml", f = " --config " + fickle + "/config.toml";
  const std::string p = " --config " + v4 + "/config.toml --version v4 --rainy";
  expect_one_line_error(run_cli("table" + m), "give --map taxi10x10 for its env");
  expect_one_line_error(run_cli("rollout" + m, "reset 1\n"), "give --map taxi10x10 for its env");
  EXPECT_EQ(run_cli("rollout --map taxi10x10" + m, "reset 1\n1\n").status, 0);
  expect_one_line_error(run_cli("table" + p), "give --rainy-probability 0.9 for its env");
  EXPECT_EQ(run_cli("table --rainy-probability 0.9" + p).status, 0);
  expect_one_line_error(run_cli("rollout --rainy-probability 0.9" + p, "reset 1\n"),
                        "give --fickle --fickle-probability 0.5 --max-steps 100 for its env");
  EXPECT_EQ(run_cli("rollout --rainy-probability 0.9 --fickle --fickle-probability 0.5 --max-steps 100" + p, "reset 1\n1\n")
                .status,
            0);
  EXPECT_EQ(run_cli("table" + f).status, 0);
  expect_one_line_error(run_cli("rollout" + f, "reset 1\n"), "give --fickle for its env");
  // The weather env's time limit too (rollout builds it with --max-steps; it ran to 200).
  const std::string weather = (scratch.path() / "weather").string();
  ASSERT_EQ(run_cli("train --weather --max-steps 50" + quiet + weather).status, 0);
  const std::string w = " --weather --config " + weather + "/config.toml";
  expect_one_line_error(run_cli("rollout" + w, "reset 1\n"), "give --max-steps 50 for its env");
  EXPECT_EQ(run_cli("rollout --max-steps 50" + w, "reset 1\n1\n").status, 0);
}

TEST(CliTable, RainyProbabilityRules) {
  expect_one_line_error(run_cli("table --rainy-probability 0.7"), "v4");  // v3 has no such argument
  expect_one_line_error(run_cli("table --rainy --rainy-probability 0.7"), "v4");
  expect_one_line_error(run_cli("table --rainy-probability 1.5 --version v4"), "1.5");
  expect_one_line_error(run_cli("table --rainy-probability -0.5 --version v4"));
  expect_one_line_error(run_cli("table --version v5"));
  const CliResult r = run_cli("table --rainy --version v4 --rainy-probability 0.6");
  ASSERT_EQ(r.status, 0) << r.err;
  const CsvFile parsed(r.out, "stdout", kPTableHeader);
  EXPECT_EQ(parsed.size(), 7000U);
  EXPECT_EQ(parsed[0][2], "0.6");
  EXPECT_EQ(parsed[1][2], "0.2");
}

TEST(Cli, UnknownFlagsAndCommandsFail) {
  expect_one_line_error(run_cli("table --foo"));
  expect_one_line_error(run_cli("rollout --bogus", "reset 0\n"));
  expect_one_line_error(run_cli("render --state 1 --colour always"));
  expect_one_line_error(run_cli("frobnicate"));
  expect_one_line_error(run_cli(""));  // a subcommand is required
}

TEST(Cli, HelpOfEveryCommandExitsZeroWithAnExample) {
  for (const char* args : {"--help", "rollout --help", "render --help", "table --help"}) {
    const CliResult r = run_cli(args);
    EXPECT_EQ(r.status, 0) << args;
    EXPECT_NE(r.out.find("Example"), std::string::npos) << args;
    EXPECT_EQ(r.err, "") << args;
  }
  const CliResult r = run_cli("rollout --help");
  for (const char* flag : {"--version", "--rainy", "--fickle", "--rainy-probability", "--fickle-probability",
                           "--max-steps"}) {
    EXPECT_NE(r.out.find(flag), std::string::npos) << flag;
  }
  const CliResult t = run_cli("render --help");
  for (const char* flag : {"--state", "--last-action", "--color"}) EXPECT_NE(t.out.find(flag), std::string::npos) << flag;
}

}  // namespace
}  // namespace smarttaxi::test
