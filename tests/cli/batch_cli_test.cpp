// compare and sweep as a user drives them: bad input refused with one line before any run
// trains (nothing written), and the default group name usable by report --group.
#include <gtest/gtest.h>
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <sstream>
#include <string>
#include <vector>

#include "support/cli.hpp"
#include "support/csv.hpp"

namespace smarttaxi::test {
namespace {

namespace fs = std::filesystem;

/// A scratch folder per test, removed at the end.
class BatchCliTest : public ::testing::Test {
 protected:
  void SetUp() override {
    const char* tmp = std::getenv("TMPDIR");
    std::string templ = std::string(tmp && *tmp ? tmp : "/tmp") + "/smarttaxi-batch-cli-XXXXXX";
    ASSERT_NE(mkdtemp(templ.data()), nullptr);
    dir_ = templ;
  }
  void TearDown() override {
    std::error_code ec;
    fs::remove_all(dir_, ec);
  }
  /// Runs `smart-taxi <args>` with stdin from /dev/null.
  CliResult run(const std::string& args) const {
    return run_cli_redirected(args, "/dev/null", (dir_ / "stdout").string(), (dir_ / "stderr").string());
  }
  /// --db and --out inside the scratch folder, to check nothing was written.
  std::string where() const { return " --db '" + db().string() + "' --out '" + (dir_ / "out").string() + "'"; }
  fs::path db() const { return dir_ / "store.db"; }
  void expect_nothing_written() const {
    EXPECT_FALSE(fs::exists(db())) << "refused before the store is opened";
    EXPECT_FALSE(fs::exists(dir_ / "out")) << "refused before the output folder is made";
  }
  fs::path dir_;
};

/// An environment variable set for one scope.
struct ScopedEnv {
  ScopedEnv(const char* n, const char* v) : name(n) { setenv(n, v, 1); }
  ~ScopedEnv() { unsetenv(name); }
  ScopedEnv(const ScopedEnv&) = delete;
  ScopedEnv& operator=(const ScopedEnv&) = delete;
  const char* name;
};

TEST_F(BatchCliTest, CompareRefusesAnAlgorithmListedTwice) {
  const std::string flags = " --seeds 2 --episodes 10 -q" + where();
  expect_one_line_error(run("compare --algos sarsa,sarsa" + flags), "--algos lists sarsa twice");
  expect_one_line_error(run("compare --algos sarsa,q-learning,sarsa" + flags), "--algos lists sarsa twice");
  expect_nothing_written();
}

TEST_F(BatchCliTest, SweepRefusesAValueListedTwiceComparingTheNumbers) {
  const std::string flags = " --seeds 2 --episodes 10 -q" + where();
  expect_one_line_error(run("sweep --alpha 0.1,0.1" + flags), "--alpha lists 0.1 twice");
  expect_one_line_error(run("sweep --alpha 0.1,0.10" + flags), "--alpha lists 0.1 twice");
  expect_one_line_error(run("sweep --alpha 0.1,0.5 --gamma 1,0.9,1.0" + flags), "--gamma lists 1 twice");
  expect_nothing_written();
}

TEST_F(BatchCliTest, SweepChecksHeatmapAndTopBeforeTraining) {
  const std::string flags = " --alpha 0.1,0.5 --gamma 0.9,0.99 --seeds 1 --episodes 10 -q" + where();
  expect_one_line_error(run("sweep" + flags + " --heatmap alpha,foo"), "--heatmap: 'foo' is not a swept parameter");
  expect_one_line_error(run("sweep" + flags + " --heatmap alpha"), "--heatmap takes two");
  expect_one_line_error(run("sweep" + flags + " --heatmap gamma,gamma"), "two different");
  expect_one_line_error(run("sweep" + flags + " --top 0"), "--top must be >= 1");
  expect_one_line_error(run("sweep" + flags + " --top -1"), "--top must be >= 1");
  expect_nothing_written();
}

TEST_F(BatchCliTest, SweepRefusesABadSlurmArrayTask) {
  const std::string flags = " --alpha 0.1,0.5 --seeds 1 --episodes 10 -q" + where();
  {
    ScopedEnv id("SLURM_ARRAY_TASK_ID", "x");
    ScopedEnv count("SLURM_ARRAY_TASK_COUNT", "2");
    expect_one_line_error(run("sweep" + flags), "SLURM_ARRAY_TASK_ID='x'");
  }
  {
    ScopedEnv id("SLURM_ARRAY_TASK_ID", "0");
    ScopedEnv count("SLURM_ARRAY_TASK_COUNT", "two");
    expect_one_line_error(run("sweep" + flags), "SLURM_ARRAY_TASK_COUNT='two'");
  }
  {
    ScopedEnv id("SLURM_ARRAY_TASK_ID", "-1");
    ScopedEnv count("SLURM_ARRAY_TASK_COUNT", "2");
    expect_one_line_error(run("sweep" + flags), "SLURM_ARRAY_TASK_ID='-1'");
  }
  {
    ScopedEnv id("SLURM_ARRAY_TASK_ID", "2");
    ScopedEnv count("SLURM_ARRAY_TASK_COUNT", "2");
    expect_one_line_error(run("sweep" + flags), "does not fit");
  }
  expect_nothing_written();
}

TEST_F(BatchCliTest, DefaultGroupNameIsTheFolderNameAndReportFindsIt) {
  // The default output folder is runs/<group> under the working directory.
  const fs::path cwd = fs::current_path();
  fs::current_path(dir_);
  const CliResult r = run("compare --algos sarsa --seeds 1 --episodes 5 --no-plots -q -j 1 --db store.db");
  fs::current_path(cwd);
  ASSERT_EQ(r.status, 0) << r.err;
  const std::string prefix = "compare '";
  ASSERT_EQ(r.out.rfind(prefix, 0), 0U) << r.out;
  const std::string group = r.out.substr(prefix.size(), r.out.find('\'', prefix.size()) - prefix.size());
  EXPECT_EQ(group.rfind("compare-", 0), 0U) << group;
  EXPECT_EQ(group.find(':'), std::string::npos) << group;
  EXPECT_TRUE(fs::is_directory(dir_ / "runs" / group)) << group;
  const CliResult rep = run("report --group " + group + " --no-plots --db '" + db().string() + "' --out '" +
                            (dir_ / "rep").string() + "'");
  ASSERT_EQ(rep.status, 0) << rep.err;
  EXPECT_NE(rep.out.find("group '" + group + "'"), std::string::npos) << rep.out;
}

}  // namespace
}  // namespace smarttaxi::test
