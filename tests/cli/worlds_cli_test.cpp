// Worlds through the run config (issue 15, docs/worlds.md): --map in train, eval, play, compare,
// sweep and report through the one training path; config.toml and the store keep the world, so
// a run's config reproduces it (a file map by its text, the file gone); impossible worlds and
// what does not apply to them are one line each, before anything is written.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <string>

#include "support/cli.hpp"
#include "support/csv.hpp"
#include "support/image.hpp"
#include "support/scratch.hpp"

namespace smarttaxi::test {
namespace {

namespace fs = std::filesystem;

class WorldsCliTest : public ::testing::Test {
 protected:
  CliResult run(const std::string& args) const {
    return run_cli_redirected(args, "/dev/null", (dir_ / "stdout").string(), (dir_ / "stderr").string());
  }
  std::string db() const { return " --db '" + (dir_ / "store.db").string() + "'"; }
  std::string path(const std::string& name) const { return (dir_ / name).string(); }
  std::string write(const std::string& name, const std::string& text) const {
    std::ofstream(dir_ / name, std::ios::binary) << text;
    return path(name);
  }
  ScratchDir scratch_{"smarttaxi-worlds-cli"};
  const fs::path& dir_ = scratch_.path();
};

// Lines of a file ('\n' counted).
std::size_t lines_of(const std::string& file) { return count_lines(read_file_bytes(file)); }

TEST_F(WorldsCliTest, Taxi10x10TrainsEvaluatesPlaysAndItsConfigReproducesTheRun) {
  const std::string run_dir = path("r10");
  const CliResult t = run("train --map taxi10x10 --algo dyna-q --episodes 40 --max-steps 20 --seed 3 --no-plots -q --out '" + run_dir +
                          "'" + db());
  ASSERT_EQ(t.status, 0) << t.err;
  // The exact evaluation is over the 10x10 world's starts: 100 cells x 8 origins x 7 destinations.
  // (--max-steps 20: short episodes, so that play draws few frames.)
  EXPECT_NE(t.out.find("over 5600 starts"), std::string::npos) << t.out;
  EXPECT_NE(t.out.find("on taxi10x10-v3"), std::string::npos) << t.out;
  const std::string config = read_file_bytes(run_dir + "/config.toml");
  EXPECT_NE(config.find("map = \"taxi10x10\""), std::string::npos) << config;
  EXPECT_NE(config.find("passengers = 1"), std::string::npos) << config;
  // One row per state of the world (100 cells x 9 passenger places x 8 destinations), and a header.
  EXPECT_EQ(lines_of(run_dir + "/q_table.csv"), 7201U);
  EXPECT_EQ(lines_of(run_dir + "/policy.csv"), 7201U);
  const std::string summary = read_file_bytes(run_dir + "/summary.json");
  EXPECT_NE(summary.find("\"map\": \"taxi10x10\""), std::string::npos) << summary;

  const CliResult e = run("eval '" + run_dir + "'");
  ASSERT_EQ(e.status, 0) << e.err;
  EXPECT_NE(e.out.find("over 5600 starts"), std::string::npos) << e.out;
  // The optimum within the run's 20-step limit, which the 10x10's longer tours exceed (the
  // infinite-horizon optimum, docs/worlds.md's -1.6361, is out of reach there; it was the figure
  // before, and no policy could be optimal from those starts).
  EXPECT_NE(e.out.find("within the 20-step limit"), std::string::npos) << e.out;
  EXPECT_EQ(e.out.find("-1.6361"), std::string::npos) << e.out;

  // Pictures sized to the map: bigger than the 5x5 world's 560 x 520.
  const CliResult p = run("play '" + run_dir + "' --quiet --png '" + path("frames") + "'");
  ASSERT_EQ(p.status, 0) << p.err;
  const Rgb frame = read_png(path("frames") + "/frame_000.png");
  EXPECT_GT(frame.width, 560);
  EXPECT_GT(frame.height, 520);
  const CliResult ansi = run("play '" + run_dir + "' --delay 0 --color never");
  ASSERT_EQ(ansi.status, 0) << ansi.err;
  EXPECT_NE(ansi.out.find("+-------------------+"), std::string::npos) << "the 10x10 border (21 wide): " << ansi.out;

  // The config alone reproduces the run: the same Q-table, bit for bit.
  const CliResult again = run("train --config '" + run_dir + "/config.toml' --no-plots -q --no-db --out '" + path("again") + "'");
  ASSERT_EQ(again.status, 0) << again.err;
  EXPECT_EQ(read_file_bytes(path("again") + "/q_table.csv"), read_file_bytes(run_dir + "/q_table.csv"));

  // The store keeps the world with the run.
  const CliResult runs = run("runs" + db());
  ASSERT_EQ(runs.status, 0) << runs.err;
  EXPECT_NE(runs.out.find("taxi10x10-v3"), std::string::npos) << runs.out;
}

TEST_F(WorldsCliTest, AFileMapIsKeptByItsTextSoTheRunOutlivesTheFile) {
  // 3 x 4 cells, stands A, B, C: 12 cells x 4 places x 3 destinations = 144 states.
  const std::string map = write("small.txt",
                                "+-------+\n"
                                "|A: : :B|\n"
                                "| : | : |\n"
                                "|C: : : |\n"
                                "+-------+\n");
  const std::string run_dir = path("rs");
  const CliResult t = run("train --map '" + map + "' --algo q-learning --episodes 300 --seed 1 --no-plots -q --no-db --out '" +
                          run_dir + "'");
  ASSERT_EQ(t.status, 0) << t.err;
  EXPECT_EQ(lines_of(run_dir + "/q_table.csv"), 145U);
  EXPECT_NE(t.out.find("over 72 starts"), std::string::npos) << "12 cells x 3 origins x 2 destinations: " << t.out;
  const std::string config = read_file_bytes(run_dir + "/config.toml");
  EXPECT_EQ(config.find("small.txt"), std::string::npos) << "the text, not the path: " << config;
  EXPECT_NE(config.find("|A: : :B|\\n"), std::string::npos) << config;
  fs::remove(map);
  const CliResult e = run("eval '" + run_dir + "'");
  ASSERT_EQ(e.status, 0) << e.err;
  EXPECT_NE(e.out.find("over 72 starts"), std::string::npos) << e.out;
}

TEST_F(WorldsCliTest, CompareSweepAndReportRunOnTheMap) {
  const CliResult c = run("compare --map taxi10x10 --algos q-learning,dyna-q --seeds 2 --episodes 5 --no-plots -q -j 1 "
                          "--name w10 --out '" + path("cmp") + "'" + db());
  ASSERT_EQ(c.status, 0) << c.err;
  EXPECT_NE(c.out.find("taxi10x10-v3"), std::string::npos) << c.out;
  for (const auto& entry : fs::recursive_directory_iterator(path("cmp"))) {
    if (entry.path().filename() == "q_table.csv") {
      EXPECT_EQ(lines_of(entry.path().string()), 7201U) << entry.path();
    }
  }
  const CliResult s = run("sweep --map taxi10x10 --algo q-learning --alpha 0.5,1 --seeds 1 --episodes 5 --no-plots -q -j 1 "
                          "--name s10 --out '" + path("sw") + "'" + db());
  ASSERT_EQ(s.status, 0) << s.err;
  EXPECT_NE(s.out.find("taxi10x10-v3"), std::string::npos) << s.out;
  const CliResult r = run("report --group w10 --no-plots --out '" + path("rep") + "'" + db());
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_NE(r.out.find("taxi10x10-v3"), std::string::npos) << r.out;
}

TEST_F(WorldsCliTest, ImpossibleWorldsAndWhatDoesNotApplyAreOneLineEach) {
  const std::string out = " --no-plots -q --out '" + path("out") + "'" + db();
  auto refused = [&](const std::string& args, const std::string& said) {
    SCOPED_TRACE(args);
    const CliResult r = run(args + out);
    expect_one_line_error(r, said);
    EXPECT_EQ(r.status, 1);
  };
  refused("train --map " + path("nosuch.txt"), "no such file");
  refused("train --map /dev/zero", "map file '/dev/zero' is larger than 1 MiB");  // read up to the bound, not to its end
  refused("train --map " + write("none.txt", "+---+\n| : |\n+---+\n"), "map has 0 stand(s)");
  refused("train --map " + write("one.txt", "+---+\n|A: |\n+---+\n"), "map has 1 stand(s) (letters A-Z): a world needs at least 2");
  refused("train --map " + write("walled.txt", "+-----+\n|A: |B|\n+-----+\n"),
          "stand 'B' at (0, 2) is walled off: no road leads there from stand 'A'");
  refused("train --map " + write("bad.txt", "+---+\n|A;B|\n+---+\n"), "map line 2, column 3");
  refused("train --map city:0x5:2:1", "ROWS '0' must be an integer 1..64");
  refused("train --passengers 5", "--passengers: must be a whole number in [1, 4]");
  refused("train --passengers 2", "passengers = 2: runs (train, eval, play, compare, sweep) take worlds with one passenger");
  refused("train --weather --map taxi10x10", "the weather env is built on taxi5x5 with one passenger");
  refused("train --map city:64x64:26:1", "has 2875392 states");  // 4096 cells x 27 x 26: past the 2^20 a table holds
  // ... which solve computes on the fly: the run config's table bound is not solve's (it refused
  // every world of one passenger past 2^20 states, pointing to solve itself; helper 32).
  {
    const CliResult s = run("solve --map city:40x40:26:1 -q --threads 1 --json");
    ASSERT_EQ(s.status, 0) << s.err;
    EXPECT_NE(s.out.find("\"states\": 1123200"), std::string::npos) << s.out;  // 1600 cells x 27 x 26
    // The same world from a config file: solved on the fly too (it took the table path and was
    // refused, pointing to solve; helper 45).
    const CliResult f = run("solve -q --threads 1 --json --config " + write("big.toml", "[env]\nmap = \"city:40x40:26:1\"\n"));
    ASSERT_EQ(f.status, 0) << f.err;
    EXPECT_EQ(f.out.substr(f.out.find("\"mean\""), 30), s.out.substr(s.out.find("\"mean\""), 30));
  }
  refused("compare --algos sarsa --seeds 1 --episodes 5 --map " + path("nosuch.txt"), "no such file");
  refused("sweep --alpha 0.5,1 --seeds 1 --episodes 5 --map " + path("one.txt"), "map has 1 stand(s)");
  // A config file's map is checked as the flag's, naming the file and the key.
  const std::string cfg = write("bad.toml", "[env]\nmap = \"" + path("one.txt") + "\"\n");
  refused("train --config " + cfg, "bad.toml: env.map");
  // A config file of several passengers is a world solve takes (as --passengers; it was refused
  // with the runs' message pointing back to solve), and a run still refuses (helper 44).
  const std::string two = write("two.toml", "[env]\nmap = \"city:4x4:3:1\"\npassengers = 2\n");
  {
    const CliResult by_file = run("solve --config " + two + " -q --threads 1 --json");
    const CliResult by_flags = run("solve --map city:4x4:3:1 --passengers 2 -q --threads 1 --json");
    ASSERT_EQ(by_file.status, 0) << by_file.err;
    ASSERT_EQ(by_flags.status, 0) << by_flags.err;
    auto mean = [](const std::string& json) { return json.substr(json.find("\"mean\""), 30); };
    EXPECT_EQ(mean(by_file.out), mean(by_flags.out));
    EXPECT_NE(by_file.out.find("\"passengers\": 2"), std::string::npos) << by_file.out;
  }
  refused("train --config " + two, "two.toml: passengers = 2: runs (train, eval, play, compare, sweep) take worlds");
  EXPECT_FALSE(fs::exists(path("out")));
  EXPECT_FALSE(fs::exists(path("store.db")));
}

TEST_F(WorldsCliTest, RolloutRenderAndTableTakeTheMap) {
  const std::string in = write("commands", "reset 0\n0\n");
  const CliResult r = run_cli_redirected("rollout --map taxi10x10", in, path("stdout"), path("stderr"));
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_EQ(count_lines(r.out), 3U) << r.out;  // header, the reset, one step
  const CliResult table = run("table --map taxi10x10");
  ASSERT_EQ(table.status, 0) << table.err;
  EXPECT_EQ(count_lines(table.out), 1U + 7200U * 6U) << "deterministic: one entry per (state, action), and a header";
  const CliResult text = run("render --map taxi10x10 --state 7199 --color never");
  ASSERT_EQ(text.status, 0) << text.err;
  EXPECT_EQ(text.out.substr(0, text.out.find('\n')), "+-------------------+");
  expect_one_line_error(run("render --map taxi10x10 --state 7200"), "out of range");
  expect_one_line_error(run("rollout --map taxi10x10 --weather"), "--map taxi10x10 does not apply with --weather");
  expect_one_line_error(run("table --map " + write("one.txt", "+---+\n|A: |\n+---+\n")), "map has 1 stand(s)");
}

}  // namespace
}  // namespace smarttaxi::test
