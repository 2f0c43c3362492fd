// compare and sweep as a user drives them: bad input refused with one line before any run
// trains (nothing written), the default group name usable by report --group, and the table.
#include <fmt/format.h>
#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <cstdlib>
#include <filesystem>
#include <sstream>
#include <string>
#include <vector>

#include "smarttaxi/atomic_file.hpp"
#include "smarttaxi/run_lock.hpp"
#include "smarttaxi/store.hpp"
#include "support/cli.hpp"
#include "support/csv.hpp"
#include "support/scratch.hpp"

namespace smarttaxi::test {
namespace {

namespace fs = std::filesystem;

/// A scratch folder per test, removed at the end.
class BatchCliTest : public ::testing::Test {
 protected:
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
  ScratchDir scratch_{"smarttaxi-batch-cli"};
  const fs::path& dir_ = scratch_.path();
};

std::vector<std::string> lines_of(const std::string& text) {
  std::vector<std::string> out;
  std::istringstream in(text);
  std::string line;
  while (std::getline(in, line)) out.push_back(line);
  return out;
}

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

TEST_F(BatchCliTest, ABatchNameIsOneFolderNameUnderRuns) {
  // --name names runs/<name>: '../../x' wrote outside runs/.
  const std::string flags = " --seeds 1 --episodes 10 -q" + where();
  for (const char* bad : {"../../escaped", "a/b", "..", "."}) {
    expect_one_line_error(run(std::string("compare --name ") + bad + flags), "is not a name: no '/'");
    expect_one_line_error(run(std::string("sweep --alpha 0.1,0.5 --name ") + bad + flags), "is not a name");
  }
  // A line break split results.csv's rows and the runs table: refused, named on one line.
  expect_one_line_error(run("compare --name \"$(printf 'nl\\nx')\"" + flags), "\"nl\\nx\" is not a name");
  expect_one_line_error(run("merge --name a/b"), "is not a name");
  expect_nothing_written();
}

// A name with a comma is a name (a folder may have one) and is quoted in the CSV files, as
// pandas reads them back (results.csv wrote it bare: pandas split the name column in two).
TEST_F(BatchCliTest, ANameWithACommaIsQuotedInResultsCsv) {
  const CliResult r = run("sweep --algo sarsa --epsilon 0.1,0.2 --seeds 1 --episodes 10 -q --no-plots --name 'a,b'" + where());
  ASSERT_EQ(r.status, 0) << r.err;
  const std::string csv = read_file_bytes((dir_ / "out" / "results.csv").string());
  EXPECT_NE(csv.find("\n\"a,b/p0000-seed0\",epsilon=0.1,sarsa,"), std::string::npos) << csv;
}

// --random draws distinct points: a point drawn twice was the same runs counted as two seeds
// ("seeds 2" with --seeds 1), and a one-value list made N copies of one point.
TEST_F(BatchCliTest, RandomPointsAreDistinct) {
  const std::string flags = " --algo dyna-q --seeds 1 --episodes 3 -q --no-plots" + where();
  const CliResult r = run("sweep --random 4 --planning-steps 0,3" + flags);
  ASSERT_EQ(r.status, 0) << r.err;
  const std::string points = read_file_bytes((dir_ / "out" / "points.csv").string());
  for (const char* p : {"planning-steps=0,1,", "planning-steps=1,1,", "planning-steps=2,1,", "planning-steps=3,1,"}) {
    EXPECT_NE(points.find(std::string("\n") + p), std::string::npos) << p << "\n" << points;  // each once, 1 seed
  }
  // A whole-number axis is written as integers in results.csv (pandas: int64), not 3.0.
  const std::string results = read_file_bytes((dir_ / "out" / "results.csv").string());
  EXPECT_NE(results.find(",agent_seed,planning-steps,exact_return,"), std::string::npos) << results;
  for (const char* p : {"planning-steps=0,dyna-q,taxi-v3,0,0,0,", "planning-steps=3,dyna-q,taxi-v3,0,0,3,"}) {
    EXPECT_NE(results.find(p), std::string::npos) << p << "\n" << results;
  }
  expect_one_line_error(run("sweep --random 5 --planning-steps 0,3" + flags), "hold only 4 distinct points");
  expect_one_line_error(run("sweep --random 5 --alpha 0.1" + flags), "--alpha gives one value");
}

// One --name is one study: a sweep of the same points with another budget, or a sweep under a
// compare's name, was added to the group and pooled with its runs in the report.
TEST_F(BatchCliTest, AGroupsRunsOfOneLabelDifferOnlyInTheirSeeds) {
  const std::string at = where();
  ASSERT_EQ(run("sweep --algo sarsa --alpha 0.1,0.5 --seeds 2 --episodes 10 -q --no-plots --name s" + at).status, 0);
  EXPECT_EQ(run("sweep --algo sarsa --alpha 0.1,0.5 --seeds 3 --episodes 10 -q --no-plots --name s" + at).status, 0);  // more seeds: fine
  expect_one_line_error(run("sweep --algo sarsa --alpha 0.1,0.5 --seeds 2 --seed 7 --episodes 20 -q --no-plots --name s" + at),
                        "with other settings than this sweep's");
  ASSERT_EQ(run("compare --algos sarsa --seeds 1 --episodes 10 -q --no-plots --name c" + at).status, 0);
  expect_one_line_error(run("sweep --algo sarsa --alpha 0.1,0.5 --seeds 1 --episodes 10 -q --no-plots --name c" + at),
                        "holds the runs of a compare");
}

// compare, sweep and report replaced a user's results.csv (points.csv, report.csv) in an
// existing --out; train refused such a folder already. Their own files from an earlier run are
// written again.
TEST_F(BatchCliTest, ABatchDoesNotReplaceAUsersFileOfTheSameName) {
  fs::create_directories(dir_ / "out");
  write_file_atomic(dir_ / "out" / "results.csv", "important\n");
  const std::string flags = " --seeds 1 --episodes 3 -q --no-plots" + where();
  expect_one_line_error(run("compare --algos sarsa" + flags), "holds a results.csv this tool did not write");
  expect_one_line_error(run("sweep --alpha 0.1,0.5" + flags), "holds a results.csv this tool did not write");
  EXPECT_EQ(read_file_bytes((dir_ / "out" / "results.csv").string()), "important\n");
  fs::remove(dir_ / "out" / "results.csv");
  ASSERT_EQ(run("compare --algos sarsa" + flags).status, 0);
  EXPECT_EQ(run("compare --algos sarsa" + flags).status, 0);  // its own files: written again
}

// merge checked --expect-runs' --name after merging into the store, and merged the shards of two
// shardings (0/2, 1/2 and 0/3) as one sweep.
TEST_F(BatchCliTest, MergeRefusesBeforeWritingAndOneShardingAtATime) {
  expect_one_line_error(run("merge --expect-runs 2 --db '" + db().string() + "' '" + (dir_ / "x.db").string() + "'"),
                        "--expect-runs needs --name");
  EXPECT_FALSE(fs::exists(db()));
  fs::create_directories(dir_ / "sw" / "shards");
  for (const char* f : {"shard-0-of-2.db", "shard-1-of-2.db", "shard-0-of-3.db"}) {
    write_file_atomic(dir_ / "sw" / "shards" / f, "");
  }
  expect_one_line_error(run("merge --name sw --out '" + (dir_ / "sw").string() + "' --db '" + db().string() + "'"),
                        "holds shard stores of 2 and 3 shards");
  EXPECT_FALSE(fs::exists(db()));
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
  // Where no heatmap is drawn, --heatmap is refused rather than ignored.
  expect_one_line_error(run("sweep" + flags + " --heatmap alpha,gamma --random 3"), "a random search (--random) has none");
  expect_one_line_error(run("sweep" + flags + " --heatmap alpha,gamma --shard 0/2"), "a sharded sweep draws no heatmap");
  expect_one_line_error(run("sweep" + flags + " --heatmap alpha,gamma --no-plots"), "--no-plots draws none");
  expect_one_line_error(run("sweep" + flags + " --top 0"), "--top: must be a whole number in [1, 10^6], got '0'");
  expect_one_line_error(run("sweep" + flags + " --top -1"), "--top: must be a whole number in [1, 10^6]");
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

// A second compare of the same --name with fewer runs rewrites the folder's files with its own
// runs while the store's group keeps the first's too: the last line says so, and how many of
// the runs are new (it said "stored 2 runs" of runs that were all there already; helper 46).
TEST_F(BatchCliTest, ACompareOfAnEarlierNameSaysWhatTheGroupAndItsFilesHold) {
  const std::string at = " --episodes 5 --no-plots -q -j 1 --name again --db '" + db().string() + "' --out '" +
                         (dir_ / "again").string() + "'";
  const CliResult first = run("compare --algos sarsa,q-learning --seeds 1" + at);
  ASSERT_EQ(first.status, 0) << first.err;
  EXPECT_EQ(lines_of(first.out).back(), "stored 2 new runs in " + db().string() + " (group 'again')");
  const CliResult second = run("compare --algos sarsa --seeds 1" + at);
  ASSERT_EQ(second.status, 0) << second.err;
  EXPECT_EQ(lines_of(second.out).back(),
            "stored 0 new runs in " + db().string() + " (group 'again'; 1 run there already); it holds 2 runs: " +
                (dir_ / "again").string() + "/ has this command's 1, 'smart-taxi report --group again' all 2");
  EXPECT_EQ(lines_of(read_file(dir_ / "again" / "results.csv")).size(), 2U) << "the header and this command's run";
}

// A folder that held another command's tables and plots: the files this command does not write
// are removed, not left beside its own (report --out mix of a compare group kept a sweep's
// heatmap.png and points.csv; helper 46).
TEST_F(BatchCliTest, AnEarlierCommandsFilesAreNotLeftBesideThisOnes) {
  const std::string out = " --no-db -q -j 1 --out '" + (dir_ / "mix").string() + "'";
  ASSERT_EQ(run("compare --algos sarsa --seeds 1 --episodes 5 --no-plots --name mix" + out).status, 0);
  ASSERT_TRUE(fs::exists(dir_ / "mix" / "summary.csv"));
  const CliResult sweep =
      run("sweep --algo sarsa --alpha 0.1,0.5 --seeds 1 --episodes 5 --no-plots --name mix2" + out);
  ASSERT_EQ(sweep.status, 0) << sweep.err;
  EXPECT_NE(sweep.out.find("(removed summary.csv of an earlier command)"), std::string::npos) << sweep.out;
  EXPECT_FALSE(fs::exists(dir_ / "mix" / "summary.csv"));
  EXPECT_TRUE(fs::exists(dir_ / "mix" / "points.csv"));
  const CliResult again = run("compare --algos sarsa --seeds 1 --episodes 5 --no-plots --name mix" + out);
  EXPECT_NE(again.out.find("(removed points.csv of an earlier command)"), std::string::npos) << again.out;
}

// Batches with generated names started in the same second took one name: the second compare
// joined the first's group and wrote its results.csv over the first's (helper 33). Each gets
// its own now (NAME, NAME-2, ...). And a --name with ':' is the folder's name as given: sweep
// wrote runs/q-z while merge and report looked in runs/q:z.
TEST_F(BatchCliTest, BatchesStartedInOneSecondGetTheirOwnNamesAndANameIsItsFolder) {
  const fs::path cwd = fs::current_path();
  fs::current_path(dir_);
  std::vector<std::string> groups;
  for (const char* algo : {"sarsa", "q-learning", "expected-sarsa"}) {
    const CliResult r = run(std::string("compare --algos ") + algo + " --seeds 1 --episodes 5 --no-plots -q -j 1 --db store.db");
    ASSERT_EQ(r.status, 0) << r.err;
    const std::string prefix = "compare '";
    ASSERT_EQ(r.out.rfind(prefix, 0), 0U) << r.out;
    groups.push_back(r.out.substr(prefix.size(), r.out.find('\'', prefix.size()) - prefix.size()));
  }
  std::vector<CliResult> shards;
  for (int i = 0; i < 2; ++i) {
    shards.push_back(run(fmt::format("sweep --algo sarsa --alpha 0.1,0.5 --seeds 1 --episodes 5 --name q:z --shard {}/2 -q "
                                     "--no-plots --db store.db",
                                     i)));
  }
  const CliResult merged = run("merge --name q:z --db store.db");
  fs::current_path(cwd);
  for (const CliResult& r : shards) EXPECT_EQ(r.status, 0) << r.err;
  EXPECT_EQ(merged.status, 0) << merged.err;
  EXPECT_TRUE(fs::is_directory(dir_ / "runs" / "q:z" / "shards"));
  ASSERT_EQ(groups.size(), 3U);
  std::sort(groups.begin(), groups.end());
  EXPECT_EQ(std::unique(groups.begin(), groups.end()), groups.end()) << "one name for two batches";
  Store store(db());
  for (const std::string& g : groups) {
    EXPECT_EQ(store.list_runs(g).size(), 1U) << g;
    EXPECT_TRUE(fs::exists(dir_ / "runs" / g / "results.csv")) << g;
  }
  EXPECT_EQ(store.list_runs("q:z").size(), 2U);
}

// One batch at a time writes a group of a store: two sweeps of one --name in two --out folders
// ran side by side and mixed their runs in the group (a 200,000-episode run among 300,000-episode
// ones; helper 33). The test holds the group's lock as a running batch would.
TEST_F(BatchCliTest, ABatchIsRefusedWhileAnotherWritesItsGroup) {
  fs::create_directories(dir_ / "store.db.groups");
  const FolderLock held(dir_ / "store.db.groups", "smart-taxi sweep --name s4 (the test)", "s4.lock");
  for (const std::string& cmd : {std::string("sweep --alpha 0.1,0.5 --seeds 1 --episodes 5 --name s4 -q --no-plots"),
                                 std::string("compare --algos sarsa --seeds 1 --episodes 5 --name s4 -q --no-plots")}) {
    SCOPED_TRACE(cmd);
    const CliResult r = run(cmd + where());
    expect_one_line_error(r, "the group 's4' of the store");
    EXPECT_NE(r.err.find("(the test)"), std::string::npos) << r.err;
    EXPECT_FALSE(fs::exists(dir_ / "out")) << "its folder is not left behind";
  }
  // Another name is not held.
  const CliResult other = run("compare --algos sarsa --seeds 1 --episodes 5 --name s5 -q --no-plots" + where());
  EXPECT_EQ(other.status, 0) << other.err;
  // A lock released is emptied: its file no longer names a holder long gone (helper 46).
  EXPECT_EQ(read_file(dir_ / "store.db.groups" / "s5.lock"), "");
  EXPECT_EQ(read_file(dir_ / "out" / ".lock"), "");
  EXPECT_NE(read_file(dir_ / "store.db.groups" / "s4.lock").find("(the test)"), std::string::npos) << "still held";
}

TEST_F(BatchCliTest, TableWithoutTripsFewSeedsAndWideCells) {
  // One step per episode: no passenger is ever delivered, and the greedy policy is far from the
  // optimum (cells like "-200.0000 [-200.0000, -200.0000]", wider than a fixed column).
  const CliResult r = run("compare --algos sarsa,q-learning --seeds 2 --episodes 2 --step-cap 1 --no-plots -q -j 1 --no-db --out '" +
                          (dir_ / "out").string() + "'");
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_NE(r.out.find("2 algorithms x 2 seeds x 2 episodes"), std::string::npos) << r.out;
  EXPECT_EQ(r.out.find("already in the store"), std::string::npos) << "--no-db: no store to skip runs from";
  // Two seeds: the interval is the range, not a 95% CI.
  EXPECT_NE(r.out.find("[min, max] (fewer than 6 seeds: the range, not a 95% CI)"), std::string::npos) << r.out;
  EXPECT_EQ(r.out.find("95% CI of the median]"), std::string::npos) << r.out;
  const auto lines = lines_of(r.out);
  std::size_t h = 0;
  while (h < lines.size() && lines[h].find("exact return (greedy)") == std::string::npos) ++h;
  ASSERT_LT(h + 2, lines.size()) << r.out;
  const std::string& header = lines[h];
  for (const char* col : {"episodes to exact optimum", "env steps to exact optimum", "net income per trip ($)"}) {
    const std::size_t at = header.find(col);
    ASSERT_NE(at, std::string::npos) << col;
    for (std::size_t row = h + 1; row <= h + 2; ++row) {
      const std::string& line = lines[row];
      ASSERT_GT(line.size(), at) << line;
      EXPECT_EQ(line.substr(at - 2, 2), "  ") << "column '" << col << "' is shifted in: " << line << "\n" << header;
      EXPECT_NE(line[at], ' ') << "column '" << col << "' is shifted in: " << line << "\n" << header;
    }
  }
  for (std::size_t row = h + 1; row <= h + 2; ++row) {
    const std::string& line = lines[row];
    EXPECT_EQ(line.substr(line.size() - 2), " -") << "no trips: no income per trip: " << line;
  }
  const std::string results = read_file_bytes((dir_ / "out" / "results.csv").string());
  const auto rows = lines_of(results);
  ASSERT_EQ(rows.size(), 5U) << results;
  for (std::size_t i = 1; i < rows.size(); ++i) {
    // ...,net_income,net_per_trip,train_seconds: the next-to-last field is empty.
    const std::string& row = rows[i];
    const std::size_t last = row.rfind(',');
    ASSERT_NE(last, std::string::npos);
    EXPECT_EQ(row[last - 1], ',') << "net_per_trip must be empty without trips: " << row;
  }
}

}  // namespace
}  // namespace smarttaxi::test
