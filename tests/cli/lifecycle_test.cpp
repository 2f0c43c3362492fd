// A run's life in the CLI where a user's mistake must not leave a trap: a bad --db leaves no
// half-made run folder, --resume refuses --out, a directory given as --config is refused, and a
// run folder whose config.toml is cut short is refused instead of read as defaults.
#include <gtest/gtest.h>

#include <cstdlib>
#include <filesystem>
#include <string>

#include "smarttaxi/atomic_file.hpp"
#include "support/cli.hpp"
#include "support/scratch.hpp"

namespace smarttaxi::test {
namespace {

namespace fs = std::filesystem;

class LifecycleTest : public ::testing::Test {
 protected:
  CliResult run(const std::string& args) {
    return run_cli_redirected(args, "/dev/null", (root_ / "stdout").string(), (root_ / "stderr").string());
  }
  static std::string q(const fs::path& p) { return "'" + p.string() + "'"; }
  /// A finished 30-episode run in `dir`.
  void train(const fs::path& dir) {
    const CliResult r = run("train --episodes 30 --seed 2 --no-plots -q --out " + q(dir) + " --db " + q(root_ / "s.db"));
    ASSERT_EQ(r.status, 0) << r.err;
  }
  ScratchDir scratch_{"smarttaxi-life-test"};
  const fs::path& root_ = scratch_.path();
};

TEST_F(LifecycleTest, ABadDbLeavesNoRunFolderAndTheRetrySucceeds) {
  const fs::path dir = root_ / "run";
  // A folder is not a store: refused before anything is written.
  const CliResult bad = run("train --episodes 10 --no-plots -q --db " + q(root_) + " --out " + q(dir));
  expect_one_line_error(bad, "cannot open the store");
  EXPECT_FALSE(fs::exists(dir / "config.toml"));
  EXPECT_FALSE(fs::exists(dir));
  const CliResult good = run("train --episodes 10 --no-plots -q --db " + q(root_ / "s.db") + " --out " + q(dir));
  EXPECT_EQ(good.status, 0) << good.err;
  EXPECT_TRUE(fs::exists(dir / "summary.json"));
}

TEST_F(LifecycleTest, ABadConfigLeavesNoRunFolder) {
  // Income rewards exist on the weather env only: the session refuses it before the folder is made.
  const fs::path dir = root_ / "run";
  const CliResult r = run("train --episodes 10 --reward income --no-plots -q --no-db --out " + q(dir));
  expect_one_line_error(r);
  EXPECT_FALSE(fs::exists(dir));
}

TEST_F(LifecycleTest, ResumeRefusesOut) {
  const fs::path dir = root_ / "run";
  const CliResult first = run("train --episodes 10 --no-plots -q --no-db --out " + q(dir));
  ASSERT_EQ(first.status, 0) << first.err;
  fs::remove(dir / "summary.json");  // as if killed before the end
  const CliResult r = run("train --resume " + q(dir) + " --out " + q(root_ / "other") + " --no-db -q --no-plots");
  expect_one_line_error(r, "--out");
  EXPECT_FALSE(fs::exists(root_ / "other"));
  EXPECT_FALSE(fs::exists(dir / "summary.json"));
}

TEST_F(LifecycleTest, ADirectoryAsConfigIsRefusedByTrainAndSolve) {
  const std::string want = "config file '" + root_.string() + "' is a directory";
  const CliResult t = run("train --episodes 10 --no-plots -q --no-db --config " + q(root_) + " --out " + q(root_ / "run"));
  expect_one_line_error(t, want);
  EXPECT_FALSE(fs::exists(root_ / "run"));
  const CliResult s = run("solve --config " + q(root_));
  expect_one_line_error(s, want);
  EXPECT_TRUE(s.out.empty()) << s.out;
}

TEST_F(LifecycleTest, ARunFolderWithACutShortConfigIsRefusedByEvalPlayAndResume) {
  const fs::path dir = root_ / "run";
  train(dir);
  ASSERT_EQ(run("eval " + q(dir)).status, 0);
  const std::string full = read_file(dir / "config.toml");
  const fs::path cut = root_ / "cut";
  fs::copy(dir, cut);
  // Cut inside [env] (the review's `head -c 300`): [agent] is the first table missing.
  write_file_atomic(cut / "config.toml", full.substr(0, 300));
  const std::string file = (cut / "config.toml").string();
  const CliResult e = run("eval " + q(cut));
  expect_one_line_error(e, file + ": no [agent] table");
  EXPECT_TRUE(e.out.empty()) << e.out;
  expect_one_line_error(run("play " + q(cut)), file + ": no [agent] table");
  fs::remove(cut / "summary.json");
  expect_one_line_error(run("train --resume " + q(cut) + " --no-db -q --no-plots"), file + ": no [agent] table");
  EXPECT_FALSE(fs::exists(cut / "summary.json"));
  // Cut just before the last table: [weather] is named.
  const std::size_t at = full.find("[weather]");
  ASSERT_NE(at, std::string::npos);
  write_file_atomic(cut / "config.toml", full.substr(0, at));
  expect_one_line_error(run("eval " + q(cut)), file + ": no [weather] table");
  // A --config file need not be complete: the same cut file still works as --config.
  const CliResult c = run("train --config " + q(cut / "config.toml") + " --episodes 5 --no-plots -q --no-db --out " +
                          q(root_ / "from-cut"));
  EXPECT_EQ(c.status, 0) << c.err;
}

}  // namespace
}  // namespace smarttaxi::test
