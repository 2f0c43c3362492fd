// A day of real use (issue 18): one writer per run folder and per batch (a lock the test holds
// itself, and two processes started together), run states that are true (stale, finished only
// with every file, gnuplot checked before training), a store that is checked only after a crash
// and can be listed, pruned and vacuumed, memory bounded by the agent and the world, and the
// smaller ones (unknown commands, --version, usage exit status, money per trip rounded, fixed
// weather labelled, a trailing slash, solve's precision, bench learning's rainy part).
#include <fcntl.h>
#include <poll.h>
#include <signal.h>
#include <sys/file.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <regex>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include <sqlite3.h>

#include <fmt/format.h>
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "smarttaxi/atomic_file.hpp"
#include "smarttaxi/error.hpp"
#include "smarttaxi/run_lock.hpp"
#include "smarttaxi/store.hpp"
#include "support/cli.hpp"
#include "support/process.hpp"
#include "support/scratch.hpp"

namespace smarttaxi::test {
namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

// A store record of a train run as tests make them by hand.
RunRecord train_record(const std::string& name, const std::string& algo = "sarsa", const std::string& config = "x") {
  RunRecord r;
  r.name = name;
  r.kind = "train";
  r.algo = algo;
  r.seed = "0";
  r.config_toml = config;
  return r;
}

class RealUseTest : public ::testing::Test {
 protected:
  CliResult run(const std::string& args) {
    return run_cli_redirected(args, "/dev/null", (root_ / "stdout").string(), (root_ / "stderr").string());
  }
  /// `run` with the working directory `cwd`.
  CliResult run_in(const fs::path& cwd, const std::string& args) {
    const std::string cmd = "cd " + q(cwd) + " && '" + std::string(SMARTTAXI_CLI) + "' " + args + " > " +
                            q(root_ / "stdout") + " 2> " + q(root_ / "stderr");
    const int raw = std::system(cmd.c_str());
    CliResult r;
    r.status = raw != -1 && WIFEXITED(raw) ? WEXITSTATUS(raw) : -1;
    r.out = read_file_bytes((root_ / "stdout").string());
    r.err = read_file_bytes((root_ / "stderr").string());
    return r;
  }
  /// A 30-episode train into `dir` whose store record is then set back to "running", as if
  /// killed after the folder's last file and before the store had it finished.
  RunRecord a_run_killed_before_its_record(const fs::path& dir) {
    EXPECT_EQ(run("train --episodes 30 --no-plots -q --db " + db() + " --out " + q(dir)).status, 0);
    Store s(root_ / "s.db");
    const std::vector<RunRecord> all = s.list_runs();
    EXPECT_EQ(all.size(), 1U);
    if (all.empty()) return {};
    EXPECT_EQ(all[0].status, "finished");
    EXPECT_EQ(all[0].summary_json, read_file(dir / "summary.json"));
    s.set_status(all[0].id, "running");
    return all[0];
  }
  static std::string q(const fs::path& p) { return "'" + p.string() + "'"; }
  std::string db() const { return q(root_ / "s.db"); }
  ScratchDir scratch_{"smarttaxi-real-use-test"};
  const fs::path& root_ = scratch_.path();
};

// The lock of a folder, held by the test as another smart-taxi would hold it.
class HeldLock {
 public:
  explicit HeldLock(const fs::path& dir, const std::string& file = ".lock") {
    fs::create_directories(dir);
    fd_ = ::open((dir / file).c_str(), O_RDWR | O_CREAT, 0644);
    EXPECT_GE(fd_, 0);
    EXPECT_EQ(::flock(fd_, LOCK_EX | LOCK_NB), 0);
    const std::string who = fmt::format("pid {} (smart-taxi train --out {}), since 2026-12-18T00:00:00Z\n", ::getpid(), dir.string());
    EXPECT_EQ(::ftruncate(fd_, 0), 0);
    EXPECT_EQ(::pwrite(fd_, who.data(), who.size(), 0), static_cast<ssize_t>(who.size()));
  }
  ~HeldLock() { release(); }
  void release() {
    if (fd_ >= 0) ::close(fd_);
    fd_ = -1;
  }

 private:
  int fd_ = -1;
};

// ---- one writer per run folder and per batch

TEST_F(RealUseTest, ASecondTrainInAHeldFolderIsRefusedSayingWhoHoldsIt) {
  const fs::path dir = root_ / "run";
  HeldLock held(dir);
  const CliResult r = run("train --episodes 10 --no-plots -q --db " + db() + " --out " + q(dir));
  expect_one_line_error(r, "is in use by another smart-taxi: pid " + std::to_string(::getpid()));
  EXPECT_NE(r.err.find("since 2026-12-18T00:00:00Z"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(dir / "config.toml")) << "nothing is written before the lock";
  held.release();  // as when the holder dies: the OS releases it
  const CliResult ok = run("train --episodes 10 --no-plots -q --db " + db() + " --out " + q(dir));
  EXPECT_EQ(ok.status, 0) << ok.err;
}

// runs rm of a finished run of a group that a compare or sweep is writing is refused (it was
// removed under the sweep, whose results.csv then disagreed with the store, helper 36).
TEST_F(RealUseTest, RunsRmOfARunOfAGroupBeingWrittenIsRefused) {
  ASSERT_EQ(run("sweep --algo sarsa --alpha 0.1,0.5 --seeds 1 --episodes 5 --no-plots -q --name g --db " + db() + " --out " +
                q(root_ / "g")).status,
            0);
  HeldLock held(root_ / "s.db.groups", "g.lock");  // as a sweep of group g holds it
  const CliResult r = run("runs rm g/p0000-seed0 --db " + db());
  expect_one_line_error(r, "the group 'g' of the store " + (root_ / "s.db").string() + " is being written by another smart-taxi");
  EXPECT_NE(r.err.find("wait for it to end"), std::string::npos) << r.err;
  EXPECT_EQ(Store(root_ / "s.db").list_runs("g").size(), 2U) << "nothing removed";
  held.release();
  EXPECT_EQ(run("runs rm g/p0000-seed0 --db " + db()).status, 0);
  EXPECT_EQ(Store(root_ / "s.db").list_runs("g").size(), 1U);
}

TEST_F(RealUseTest, AResumeOfAHeldRunIsRefusedAndAKilledRunsLockNeverBlocksItsResume) {
  const fs::path dir = root_ / "run";
  ASSERT_EQ(run("train --episodes 40 --checkpoint-every 10 --no-plots -q --db " + db() + " --out " + q(dir)).status, 0);
  fs::remove(dir / "summary.json");  // as if killed before the end
  {
    HeldLock held(dir);
    expect_one_line_error(run("train --resume " + q(dir) + " --db " + db() + " -q --no-plots"), "is in use by another");
  }
  // A SIGKILLed train: its lock goes with it.
  const pid_t pid = spawn_cli({"train", "--episodes", "100000000", "--no-plots", "-q", "--db", (root_ / "k.db").string(),
                               "--out", (root_ / "killed").string()},
                              root_ / "killed.log");
  const auto deadline = Clock::now() + std::chrono::seconds(60);
  // Killed once training is under way and the store holds its row (the log file appears before
  // the row is written: waiting for the file alone let the kill land before the row now and then).
  while (Clock::now() < deadline &&
         (!fs::exists(root_ / "killed" / "metrics.csv.part") ||
          run("runs --csv --db " + q(root_ / "k.db")).out.find(",running,") == std::string::npos)) {
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  EXPECT_TRUE(FolderLock::held(root_ / "killed"));
  // eval of a run still training says so (it advised --resume, which the lock refuses).
  expect_one_line_error(run("eval " + q(root_ / "killed")), "is still training");
  kill(pid, SIGKILL);
  int st = 0;
  waitpid(pid, &st, 0);
  EXPECT_FALSE(FolderLock::held(root_ / "killed"));
  expect_one_line_error(run("eval " + q(root_ / "killed")), "continue it with 'smart-taxi train --resume");
  // A folder where q_table.bin should be: named as one (it read "truncated (0 bytes)").
  fs::create_directory(root_ / "killed" / "q_table.bin");
  expect_one_line_error(run("eval " + q(root_ / "killed")), "q_table.bin': Is a directory");
  fs::remove(root_ / "killed" / "q_table.bin");
  // The store's run is "running" with its lock free: stale.
  const CliResult runs = run("runs --csv --db " + q(root_ / "k.db"));
  ASSERT_EQ(runs.status, 0) << runs.err;
  EXPECT_NE(runs.out.find(",stale,"), std::string::npos) << runs.out;
  EXPECT_EQ(runs.out.find(",running,"), std::string::npos) << runs.out;
  const CliResult stale = run("runs --status stale --db " + q(root_ / "k.db"));
  EXPECT_NE(stale.out.find("1 run in"), std::string::npos) << stale.out;
  EXPECT_EQ(run("train --resume " + q(dir) + " --db " + db() + " -q --no-plots").status, 0);
}

TEST_F(RealUseTest, TwoTrainsStartedTogetherInOneFolderLeaveOneRunAndAStoreRowOfItsOwn) {
  const fs::path dir = root_ / "run";
  const fs::path store = root_ / "s.db";
  { Store made(store); }
  const pid_t a = spawn_cli({"train", "--algo", "sarsa", "--episodes", "300", "--no-plots", "-q", "--db", store.string(),
                             "--out", dir.string()},
                            root_ / "a.log");
  const pid_t b = spawn_cli({"train", "--algo", "q-learning", "--episodes", "300", "--no-plots", "-q", "--db",
                             store.string(), "--out", dir.string()},
                            root_ / "b.log");
  int sa = 0, sb = 0;
  waitpid(a, &sa, 0);
  waitpid(b, &sb, 0);
  ASSERT_TRUE(WIFEXITED(sa) && WIFEXITED(sb));
  const std::string logs = read_file(root_ / "a.log") + read_file(root_ / "b.log");
  EXPECT_EQ((WEXITSTATUS(sa) == 0 ? 1 : 0) + (WEXITSTATUS(sb) == 0 ? 1 : 0), 1) << logs;
  EXPECT_TRUE(logs.find("is in use by another smart-taxi") != std::string::npos ||
              logs.find("already holds a run") != std::string::npos)
      << logs;
  // The store's row is the folder's run: its config, its algorithm and its summary.
  Store s(store);
  const std::vector<RunRecord> all = s.list_runs();
  ASSERT_EQ(all.size(), 1U);
  EXPECT_EQ(all[0].status, "finished");
  EXPECT_EQ(all[0].config_toml, read_file(dir / "config.toml"));
  EXPECT_EQ(all[0].summary_json, read_file(dir / "summary.json"));
  EXPECT_EQ(all[0].command_line.find(all[0].algo == "sarsa" ? "q-learning" : "sarsa"), std::string::npos)
      << all[0].command_line;
}

TEST_F(RealUseTest, ASecondCompareOfOneNameIsRefusedInOneLineNotWithAForeignKeyError) {
  const std::string args = "compare --algos sarsa --seeds 2 --episodes 20 --jobs 1 --no-plots -q --name dup --db " + db();
  {
    HeldLock held(root_ / "runs-dup");
    const CliResult r = run(args + " --out " + q(root_ / "runs-dup"));
    expect_one_line_error(r, "is in use by another smart-taxi");
    EXPECT_EQ(r.err.find("FOREIGN KEY"), std::string::npos) << r.err;
  }
  // Started together: one line or success each, never SQLite's raw error.
  const std::vector<std::string> argv = {"compare", "--algos", "sarsa,q-learning", "--seeds", "3", "--episodes", "200",
                                         "--jobs", "1", "--no-plots", "-q", "--name", "dup2", "--db",
                                         (root_ / "s.db").string(), "--out", (root_ / "dup2").string()};
  const pid_t a = spawn_cli(argv, root_ / "a.log");
  const pid_t b = spawn_cli(argv, root_ / "b.log");
  int sa = 0, sb = 0;
  waitpid(a, &sa, 0);
  waitpid(b, &sb, 0);
  const std::string logs = read_file(root_ / "a.log") + read_file(root_ / "b.log");
  EXPECT_EQ(logs.find("FOREIGN KEY"), std::string::npos) << logs;
  EXPECT_EQ(logs.find("internal error"), std::string::npos) << logs;
  // Both ended by exiting (a crash has WEXITSTATUS 0 too), at least one of them cleanly.
  ASSERT_TRUE(WIFEXITED(sa) && WIFEXITED(sb)) << logs;
  EXPECT_TRUE(WEXITSTATUS(sa) == 0 || WEXITSTATUS(sb) == 0) << logs;
  Store s(root_ / "s.db");
  const std::vector<RunRecord> runs = s.list_runs("dup2");
  ASSERT_FALSE(runs.empty()) << logs;
  for (const RunRecord& r : runs) EXPECT_EQ(r.status, "finished") << r.name;
}

// ---- run states that are true

TEST_F(RealUseTest, ABatchKilledWithItsRunsUnderWayShowsThemStaleNotRunning) {
  const fs::path store = root_ / "s.db";
  { Store made(store); }
  const pid_t pid = spawn_cli({"compare", "--algos", "dyna-q", "--planning-steps", "200", "--episodes", "100000",
                               "--seeds", "2", "--jobs", "1", "--no-plots", "-q", "--name", "k", "--db", store.string(),
                               "--out", (root_ / "k").string()},
                              root_ / "k.log");
  auto running = [&] {
    Store s(store);
    return s.list_runs("k").size();
  };
  const auto deadline = Clock::now() + std::chrono::seconds(60);
  while (Clock::now() < deadline && running() == 0) std::this_thread::sleep_for(std::chrono::milliseconds(20));
  const CliResult live = run("runs --csv --db " + db());
  EXPECT_NE(live.out.find(",running,"), std::string::npos) << live.out;
  kill(pid, SIGKILL);
  int st = 0;
  waitpid(pid, &st, 0);
  const CliResult after = run("runs --csv --db " + db());
  EXPECT_NE(after.out.find(",stale,"), std::string::npos) << after.out;
  EXPECT_EQ(after.out.find(",running,"), std::string::npos) << after.out;
}

TEST_F(RealUseTest, AMissingGnuplotIsFoundBeforeTrainingAndTheErrorNamesNoPlots) {
  const fs::path dir = root_ / "run";
  const std::string path = std::getenv("PATH") != nullptr ? std::getenv("PATH") : "";
  ::setenv("PATH", root_.c_str(), 1);  // no gnuplot there (the shell and the CLI are named by full path)
  const CliResult r = run_cli_redirected("train --episodes 10 -q --db " + db() + " --out " + q(dir), "/dev/null",
                                         (root_ / "stdout").string(), (root_ / "stderr").string());
  ::setenv("PATH", path.c_str(), 1);
  expect_one_line_error(r, "--no-plots");
  EXPECT_NE(r.err.find("gnuplot"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(dir / "config.toml"));
  EXPECT_FALSE(fs::exists(root_ / "s.db")) << "refused before the store is touched";
  // play draws its pictures with gnuplot too: refused before it plays (it played the episodes,
  // then failed, naming --no-plots, which play has not; and left the --png folder behind).
  ASSERT_EQ(run("train --episodes 10 -q --no-plots --db " + db() + " --out " + q(dir)).status, 0);
  ::setenv("PATH", root_.c_str(), 1);
  const CliResult p = run_cli_redirected("play " + q(dir) + " --episodes 1 --delay 0 --png " + q(root_ / "frames"),
                                         "/dev/null", (root_ / "stdout").string(), (root_ / "stderr").string());
  ::setenv("PATH", path.c_str(), 1);
  expect_one_line_error(p, "play without --gif and --png");
  EXPECT_TRUE(p.out.empty()) << p.out;
  EXPECT_FALSE(fs::exists(root_ / "frames"));
}

// A run started with --no-plots was resumed with plots: on a machine without gnuplot its
// --resume was refused ("add --no-plots"), and elsewhere it drew the plots it was told not to.
TEST_F(RealUseTest, AResumeOfANoPlotsRunDrawsNoneAndNeedsNoGnuplot) {
  const fs::path dir = root_ / "run";
  ASSERT_EQ(run("train --episodes 40 -q --no-plots --no-db --out " + q(dir)).status, 0);
  fs::remove(dir / "summary.json");  // as if killed before its last file: the resume finishes it
  const std::string path = std::getenv("PATH") != nullptr ? std::getenv("PATH") : "";
  ::setenv("PATH", root_.c_str(), 1);  // no gnuplot there
  const CliResult r = run_cli_redirected("train --resume " + q(dir) + " -q", "/dev/null", (root_ / "stdout").string(),
                                         (root_ / "stderr").string());
  ::setenv("PATH", path.c_str(), 1);
  EXPECT_EQ(r.status, 0) << r.err;
  EXPECT_TRUE(fs::exists(dir / "summary.json"));
  EXPECT_FALSE(fs::exists(dir / "learning_curve.png"));
  // A run with plots still needs gnuplot to resume.
  const fs::path with = root_ / "with";
  ASSERT_EQ(run("train --episodes 40 -q --no-db --out " + q(with)).status, 0);
  fs::remove(with / "summary.json");
  ::setenv("PATH", root_.c_str(), 1);
  const CliResult w = run_cli_redirected("train --resume " + q(with) + " -q", "/dev/null", (root_ / "stdout").string(),
                                         (root_ / "stderr").string());
  ::setenv("PATH", path.c_str(), 1);
  expect_one_line_error(w, "--no-plots");
}

TEST_F(RealUseTest, AStoreRecordIsFinishedOnlyWithItsSummaryAndAResumeCompletesIt) {
  const fs::path dir = root_ / "run";
  const RunRecord killed = a_run_killed_before_its_record(dir);
  ASSERT_FALSE(killed.name.empty());
  const CliResult again = run("train --resume " + q(dir) + " --db " + db() + " -q --no-plots");
  EXPECT_EQ(again.status, 0) << again.err;
  EXPECT_NE(again.out.find("its record in"), std::string::npos) << again.out;
  Store s(root_ / "s.db");
  EXPECT_EQ(s.find_run(killed.name)->status, "finished");
  EXPECT_EQ(s.episodes(killed.id).size(), 30U);
  // Once complete, --resume says it has finished, and succeeds (the README's `train --resume
  // runs/dyna`, run in order after the run that made runs/dyna): nothing is written.
  const std::string before = read_file(dir / "summary.json");
  const CliResult done = run("train --resume " + q(dir) + " --db " + db() + " -q --no-plots");
  EXPECT_EQ(done.status, 0) << done.err;
  EXPECT_NE(done.out.find("already finished: nothing to resume"), std::string::npos) << done.out;
  EXPECT_EQ(read_file(dir / "summary.json"), before);
}

// A finished folder that lost a final file (or whose summary.json is damaged) was "already
// finished" to --resume while eval sent the user back to --resume: the files are written again
// from the final checkpoint, the same bytes. A temporary file a killed write left is removed.
TEST_F(RealUseTest, AResumeOfAFinishedRunRewritesAFinalFileItLost) {
  const fs::path dir = root_ / "run";
  ASSERT_EQ(run("train --episodes 40 -q --no-plots --no-db --out " + q(dir)).status, 0);
  const std::string qbin = read_file(dir / "q_table.bin");
  const std::string policy = read_file(dir / "policy.csv");
  fs::remove(dir / "q_table.bin");
  write_file_atomic(dir / ".checkpoint.bin.tmp-99999-0badf00d", "left by a kill");
  write_file_atomic(dir / ".notes.tmp-mine", "a user's");  // not the run's: kept
  const CliResult r = run("train --resume " + q(dir) + " -q --no-plots");
  EXPECT_EQ(r.status, 0) << r.err;
  EXPECT_NE(r.err.find("its q_table.bin is missing: its files are written again"), std::string::npos) << r.err;
  EXPECT_EQ(read_file(dir / "q_table.bin"), qbin);
  EXPECT_FALSE(fs::exists(dir / ".checkpoint.bin.tmp-99999-0badf00d"));
  EXPECT_TRUE(fs::exists(dir / ".notes.tmp-mine"));
  write_file_atomic(dir / "summary.json", "not json");
  const CliResult s = run("train --resume " + q(dir) + " -q --no-plots");
  EXPECT_EQ(s.status, 0) << s.err;
  EXPECT_NE(s.err.find("its summary.json is damaged"), std::string::npos) << s.err;
  EXPECT_EQ(run("eval " + q(dir)).status, 0);
  EXPECT_EQ(read_file(dir / "policy.csv"), policy);
  // A lost log is not rebuilt from the checkpoint, and a failed repair keeps summary.json.
  const fs::path logs = root_ / "logs";
  fs::copy(dir, logs);
  fs::remove(logs / "trips.csv");
  expect_one_line_error(run("train --resume " + q(logs) + " -q --no-plots"), "its trips.csv is missing");
  EXPECT_TRUE(fs::exists(logs / "summary.json"));
  EXPECT_TRUE(fs::exists(logs / "metrics.csv"));
  // Without its checkpoint nothing can be rebuilt: one line.
  fs::remove(dir / "q_table.bin");
  fs::remove(dir / "checkpoint.bin");
  expect_one_line_error(run("train --resume " + q(dir) + " -q --no-plots"), "its checkpoint.bin is gone");
  EXPECT_TRUE(fs::exists(dir / "summary.json"));
}

// --resume finds the store and the record the run started with (its folder's .store), from
// another working directory and without the run's --db: it made a new store there, and the run's
// record stayed stale in its own (helper 33).
TEST_F(RealUseTest, AResumeFindsTheStoreAndRecordTheRunStartedWith) {
  const fs::path dir = root_ / "run";
  const RunRecord killed = a_run_killed_before_its_record(dir);
  ASSERT_FALSE(killed.name.empty());
  const fs::path elsewhere = root_ / "elsewhere";
  fs::create_directories(elsewhere);
  const CliResult resumed = run_in(elsewhere, "train --resume ../run -q --no-plots");
  ASSERT_EQ(resumed.status, 0) << resumed.err;
  EXPECT_NE(resumed.out.find("its record in " + (root_ / "s.db").string()), std::string::npos) << resumed.out;
  Store s(root_ / "s.db");
  EXPECT_EQ(s.find_run(killed.name)->status, "finished");
  EXPECT_FALSE(fs::exists(elsewhere / "runs")) << "no new store where it was resumed";
}

// A run trained with --no-db is resumed without a store too (its .store says db=none): its
// --resume made runs/smart-taxi.db where it was run and recorded the run there.
TEST_F(RealUseTest, AResumeOfARunTrainedWithoutAStoreRecordsNothing) {
  const fs::path dir = root_ / "run";
  ASSERT_EQ(run("train --episodes 30 --no-plots -q --no-db --out " + q(dir)).status, 0);
  EXPECT_EQ(read_file(dir / ".store"), "db=none\nplots=no\n");
  fs::remove(dir / "summary.json");  // as if killed before its last file
  const fs::path elsewhere = root_ / "elsewhere";
  fs::create_directories(elsewhere);
  const CliResult resumed = run_in(elsewhere, "train --resume ../run -q --no-plots");
  ASSERT_EQ(resumed.status, 0) << resumed.err;
  EXPECT_TRUE(fs::exists(dir / "summary.json"));
  EXPECT_FALSE(fs::exists(elsewhere / "runs")) << "no store made where it was resumed";
}

// A batch run's episodes are in the store only: `runs export` prints them as CSV, the store's
// columns under metrics.csv's and trips.csv's names. For a train run they equal its folder's
// files column for column (helper 31: batch runs had no reader).
TEST_F(RealUseTest, RunsExportPrintsAStoredRunsEpisodesAndTripsAsItsFolderHasThem) {
  const fs::path dir = root_ / "run";
  ASSERT_EQ(run("train --episodes 300 --seed 4 --no-plots -q --db " + db() + " --out " + q(dir)).status, 0);
  const auto columns = [](const std::string& csv_text, const std::vector<std::string>& names) {
    std::istringstream in(csv_text);
    std::string line;
    std::getline(in, line);
    std::vector<std::string> header;
    {
      std::istringstream h(line);
      std::string cell;
      while (std::getline(h, cell, ',')) header.push_back(cell);
    }
    std::vector<std::size_t> at;
    for (const std::string& n : names) {
      const auto it = std::find(header.begin(), header.end(), n);
      EXPECT_NE(it, header.end()) << n;
      at.push_back(static_cast<std::size_t>(it - header.begin()));
    }
    std::vector<std::vector<std::string>> rows;
    while (std::getline(in, line)) {
      std::vector<std::string> cells;
      std::istringstream l(line);
      std::string cell;
      while (std::getline(l, cell, ',')) cells.push_back(cell);
      if (!line.empty() && line.back() == ',') cells.emplace_back();
      std::vector<std::string> picked;
      for (std::size_t k : at) picked.push_back(k < cells.size() ? cells[k] : std::string("?"));
      rows.push_back(std::move(picked));
    }
    return rows;
  };
  const std::vector<std::string> ep = {"episode", "return", "steps", "penalties", "success", "truncated", "epsilon",
                                       "fare", "income", "weather"};
  const CliResult e = run("runs export " + q(dir) + " --db " + db());  // named by its path: not under ./runs
  ASSERT_EQ(e.status, 0) << e.err;
  EXPECT_EQ(e.out.substr(0, e.out.find('\n')), "episode,return,steps,penalties,success,truncated,epsilon,fare,income,weather");
  const auto exported = columns(e.out, ep);
  EXPECT_EQ(exported.size(), 300U);
  EXPECT_EQ(exported, columns(read_file((dir / "metrics.csv")), ep));
  const std::vector<std::string> tr = {"episode", "pickup_step", "dropoff_step", "origin", "destination",
                                       "original_destination", "cells_driven", "steps_on_board", "dropoff_weather"};
  const CliResult t = run("runs export " + q(dir) + " --trips --db " + db());
  ASSERT_EQ(t.status, 0) << t.err;
  const auto trips = columns(t.out, tr);
  EXPECT_GT(trips.size(), 100U);
  EXPECT_EQ(trips, columns(read_file((dir / "trips.csv")), tr));
  expect_one_line_error(run("runs export nosuch --db " + db()), "no run 'nosuch'");
  // By the folder as the user typed it to train (the store names it by its absolute path): it
  // was "no run 'run'" (helper 47).
  const CliResult rel = run_in(root_, "runs export run/ --db " + db());
  ASSERT_EQ(rel.status, 0) << rel.err;
  EXPECT_EQ(rel.out, e.out);
  // An empty file is not a store, and is left as it was (SQLite would have made it one).
  const fs::path empty = root_ / "empty.db";
  std::ofstream(empty).close();
  expect_one_line_error(run("runs --db " + q(empty)), "is an empty file, not a store");
  expect_one_line_error(run("runs rm x --db " + q(empty)), "is an empty file, not a store");
  EXPECT_EQ(fs::file_size(empty), 0U);
  // rm by the path once the folder is gone (the usual reason to rm), named twice: one run.
  fs::remove_all(dir);
  const CliResult rm = run_in(root_, "runs rm run run/ --db " + db());
  ASSERT_EQ(rm.status, 0) << rm.err;
  EXPECT_EQ(rm.out.substr(0, rm.out.find(" from ")), "removed 1 run");
}

// ---- the store

TEST_F(RealUseTest, RunsFiltersRemovesAndTheStoreIsCheckedAndVacuumed) {
  for (int i = 0; i < 3; ++i) {
    ASSERT_EQ(run(fmt::format("train --episodes 10 --seed {} --no-plots -q --db {} --out {}", i, db(),
                              q(root_ / "runs" / fmt::format("r{}", i))))
                  .status,
              0);
  }
  ASSERT_EQ(run("compare --algos sarsa --seeds 2 --episodes 10 --no-plots -q --name g --db " + db() + " --out " +
                q(root_ / "g"))
                .status,
            0);
  auto lines_of = [](const std::string& csv) { return count_lines(csv) - 1; };  // without the header
  EXPECT_EQ(lines_of(run("runs --csv --db " + db()).out), 5U);
  EXPECT_EQ(lines_of(run("runs --csv --limit 2 --db " + db()).out), 2U);
  EXPECT_EQ(lines_of(run("runs --csv --kind compare --db " + db()).out), 2U);
  EXPECT_EQ(lines_of(run("runs --csv --kind train --limit 1 --db " + db()).out), 1U);
  EXPECT_EQ(lines_of(run("runs --csv --status finished --group g --db " + db()).out), 2U);
  EXPECT_EQ(lines_of(run("runs --csv --status failed --db " + db()).out), 0U);
  const CliResult bad = run("runs --status nonsense --db " + db());
  EXPECT_EQ(bad.status, 1) << bad.err;

  // runs rm: every name checked first; one unknown name removes nothing.
  Store s(root_ / "s.db");
  const std::string r0 = s.list_runs(RunFilter{.group_name = "", .kind = "train", .status = "", .limit = 0}).back().name;
  expect_one_line_error(run("runs rm " + q(r0) + " nosuch --db " + db()), "no run 'nosuch'");
  EXPECT_TRUE(s.find_run(r0).has_value());
  const CliResult rm = run("runs rm " + q(r0) + " g/sarsa-seed0 --db " + db());
  EXPECT_EQ(rm.status, 0) << rm.err;
  EXPECT_EQ(rm.out, fmt::format("removed 2 runs from {}\n", (root_ / "s.db").string()));
  EXPECT_FALSE(s.find_run(r0).has_value());
  EXPECT_EQ(s.list_runs().size(), 3U);

  const CliResult check = run("store check --db " + db());
  EXPECT_EQ(check.status, 0) << check.err;
  EXPECT_NE(check.out.find(": ok (3 runs)"), std::string::npos) << check.out;
  const CliResult vac = run("store vacuum --db " + db());
  EXPECT_EQ(vac.status, 0) << vac.err;
  EXPECT_NE(vac.out.find("MB ->"), std::string::npos) << vac.out;
  // The sizes in bytes too (one decimal of MB read "0.9 MB -> 0.9 MB" for a change of 28 KB).
  const std::string bytes = " -> " + std::to_string(fs::file_size(root_ / "s.db")) + " bytes)";
  EXPECT_NE(vac.out.find(bytes), std::string::npos) << vac.out << " / " << bytes;
}

// store backup: a copy of what is committed, taken while another connection is inside a write
// (a plain cp can copy half of it), written whole or not at all; an existing file is never
// overwritten, and a folder it cannot write leaves nothing behind.
TEST(RealUseStore, ABackupCopiesWhatIsCommittedAndOverwritesNothing) {
  const ScratchDir scratch("smarttaxi-store-backup-test");
  const fs::path path = scratch.path() / "s.db", copy = scratch.path() / "copy.db";
  Store w(path);
  w.add_run(train_record("done"), "finished", 1.5, "{}", StoreRows{});
  Store r(path, Store::Access::read);  // another connection
  w.write_together([&] {
    w.begin_run(train_record("uncommitted"));
    r.backup(copy);  // meanwhile
  });
  ASSERT_TRUE(w.find_run("uncommitted").has_value());
  {
    Store c(copy, Store::Access::read);
    const std::vector<RunRecord> runs = c.list_runs();
    ASSERT_EQ(runs.size(), 1U);
    EXPECT_EQ(runs[0].name, "done");
    EXPECT_EQ(runs[0].status, "finished");
    EXPECT_TRUE(c.check().empty());
  }
  const std::string before = read_file(copy);
  EXPECT_THROW(w.backup(copy), Error);
  EXPECT_EQ(read_file(copy), before) << "an existing file is left as it was";
  // The CLI: one line and status 1 for a target that exists or a folder it cannot write.
  const fs::path out_dir = scratch.path() / "out";
  fs::create_directories(out_dir);
  auto run_cli = [&](const std::string& args) {
    return run_cli_redirected(args, "/dev/null", (out_dir / "stdout").string(), (out_dir / "stderr").string());
  };
  expect_one_line_error(run_cli("store backup --db " + path.string() + " --to " + copy.string()), "already exists");
  expect_one_line_error(run_cli("store backup --db " + path.string() + " --to /nonexistent-smart-taxi/b.db"),
                        "cannot write '/nonexistent-smart-taxi/b.db'");
  const CliResult ok = run_cli("store backup --db " + path.string() + " --to " + (scratch.path() / "b2.db").string());
  EXPECT_EQ(ok.status, 0) << ok.err;
  for (const fs::directory_entry& e : fs::directory_iterator(scratch.path())) {
    EXPECT_EQ(e.path().filename().string().find(".tmp-"), std::string::npos) << e.path();
  }
}

TEST(RealUseStore, TheIntegrityCheckRunsOnOpeningOnlyAfterACrash) {
  const ScratchDir scratch("smarttaxi-store-crash-test");
  const fs::path path = scratch.path() / "s.db";
  {
    Store s(path);
    EXPECT_FALSE(s.checked_on_open()) << "a new store";
    RunRecord r = train_record("a");
    s.begin_run(r);
  }
  {
    Store s(path);
    EXPECT_FALSE(s.checked_on_open()) << "closed cleanly";
    Store second(path);  // a second opener while the first has it open: no check either
    EXPECT_FALSE(second.checked_on_open());
  }
  // A process that dies with the store open leaves its write-ahead log behind.
  const pid_t pid = fork();
  if (pid == 0) {
    try {
      auto* s = new Store(path);  // never closed
      RunRecord r = train_record("b");
      s->begin_run(r);
    } catch (...) {
      _exit(1);
    }
    _exit(0);
  }
  int st = 0;
  waitpid(pid, &st, 0);
  ASSERT_TRUE(WIFEXITED(st) && WEXITSTATUS(st) == 0);
  Store s(path);
  EXPECT_TRUE(s.checked_on_open());
  EXPECT_EQ(s.list_runs().size(), 2U);
  EXPECT_TRUE(s.check().empty());
}

// A store shared read-only (a teacher's results, another user's folder): SQLite needs a WAL
// store's -shm file writable even to read, so `runs`, `store check` and `report --group` opened
// it read-only and failed ("attempt to write a readonly database"). They read it without locks
// now, and say so; a write (`runs rm`) is still one clear error. As root the CLI runs as user
// nobody (root may write anything); otherwise the folder and file are made read-only.
TEST(RealUseStore, AStoreThisUserMayNotWriteIsListedCheckedAndNotChanged) {
  const ScratchDir scratch("smarttaxi-store-readonly-test");
  const fs::path dir = scratch.path() / "shared";
  fs::create_directories(dir);
  const fs::path path = dir / "s.db";
  {
    Store s(path);
    RunRecord r = train_record("lesson-run");
    s.set_status(s.begin_run(r), "finished");
  }
  {
    // Access::read opens only what is there: a missing store is an error, and nothing is made.
    EXPECT_THROW(Store(dir / "missing.db", Store::Access::read), Error);
    EXPECT_FALSE(fs::exists(dir / "missing.db"));
    Store s(path, Store::Access::read);
    EXPECT_EQ(s.list_runs().size(), 1U);
  }
  const bool root = ::geteuid() == 0;
  std::string as_user;
  if (root) {
    as_user = "setpriv --reuid=65534 --regid=65534 --clear-groups ";
    fs::permissions(scratch.path(), fs::perms::owner_all | fs::perms::group_read | fs::perms::group_exec |
                                        fs::perms::others_read | fs::perms::others_exec);
    fs::permissions(dir, fs::perms::owner_all | fs::perms::group_read | fs::perms::group_exec |
                             fs::perms::others_read | fs::perms::others_exec);
    const std::string probe = as_user + "'" + std::string(SMARTTAXI_CLI) + "' --version > /dev/null 2>&1";
    if (std::system(probe.c_str()) != 0) GTEST_SKIP() << "user nobody cannot run " << SMARTTAXI_CLI << " here";
  } else {
    fs::permissions(path, fs::perms::owner_read | fs::perms::group_read | fs::perms::others_read);
    fs::permissions(dir, fs::perms::owner_read | fs::perms::owner_exec | fs::perms::group_read |
                             fs::perms::group_exec | fs::perms::others_read | fs::perms::others_exec);
  }
  const auto listing = [&] {
    std::vector<std::string> names;
    for (const auto& e : fs::directory_iterator(dir)) names.push_back(e.path().filename().string());
    std::sort(names.begin(), names.end());
    return names;
  };
  const std::vector<std::string> before = listing();
  const std::string bytes = read_file_bytes((path).string());
  const auto cli = [&](const std::string& args) {
    const fs::path out = scratch.path() / "out";
    const fs::path err = scratch.path() / "err";
    const std::string cmd =
        as_user + "'" + std::string(SMARTTAXI_CLI) + "' " + args + " > '" + out.string() + "' 2> '" + err.string() + "'";
    const int raw = std::system(cmd.c_str());
    CliResult r;
    r.status = raw != -1 && WIFEXITED(raw) ? WEXITSTATUS(raw) : -1;
    r.out = read_file_bytes(out.string());
    r.err = read_file_bytes(err.string());
    return r;
  };
  const CliResult runs = cli("runs --csv --db '" + path.string() + "'");
  EXPECT_EQ(runs.status, 0) << runs.err;
  EXPECT_NE(runs.out.find("lesson-run"), std::string::npos) << runs.out;
  EXPECT_NE(runs.err.find("read without locks"), std::string::npos) << runs.err;
  EXPECT_EQ(count_lines(runs.err), 1U) << runs.err;
  const CliResult check = cli("store check --db '" + path.string() + "'");
  EXPECT_EQ(check.status, 0) << check.err;
  EXPECT_NE(check.out.find(": ok (1 run)"), std::string::npos) << check.out;
  const CliResult rm = cli("runs rm lesson-run --db '" + path.string() + "'");
  EXPECT_NE(rm.status, 0);
  EXPECT_NE(rm.status, -1);
  EXPECT_NE(rm.err.find("readonly"), std::string::npos) << rm.err;
  // Nothing was written: the same files, the store's bytes unchanged.
  EXPECT_EQ(listing(), before);
  EXPECT_EQ(read_file_bytes(path.string()), bytes);
  fs::permissions(dir, fs::perms::owner_all);
  fs::permissions(path, fs::perms::owner_read | fs::perms::owner_write);
}

// A fresh train took over the store's record of the same name (the run folder's name under
// runs/): a finished one kept its config and the new run was never stored (while "stored as
// run" was printed); a killed one got the new run's rows under the old config; a second project
// sharing the store (--db) lost its run. And trains started in the same second with generated
// names all picked the same folder, so all but one failed (helper 33).
TEST_F(RealUseTest, AFreshTrainNeverTakesOverAnotherRunsRecord) {
  const fs::path projA = root_ / "a";
  const fs::path projB = root_ / "b";
  fs::create_directories(projA);
  fs::create_directories(projB);
  const std::string shared = q(root_ / "shared.db");
  // Two projects, one store: the second's runs/exp is refused before it trains, the first's kept.
  const CliResult a = run_in(projA, "train --algo sarsa --episodes 30 -q --no-plots --out runs/exp --db " + shared);
  ASSERT_EQ(a.status, 0) << a.err;
  const CliResult b = run_in(projB, "train --algo q-learning --episodes 30 -q --no-plots --out runs/exp --db " + shared);
  expect_one_line_error(b, "already has a finished run 'exp'");
  EXPECT_FALSE(fs::exists(projB / "runs" / "exp")) << "refused before its folder was made";
  {
    Store st(root_ / "shared.db");
    const std::optional<RunRecord> r = st.find_run("exp");
    ASSERT_TRUE(r.has_value());
    EXPECT_EQ(r->algo, "sarsa");
    EXPECT_EQ(r->folder, (projA / "runs" / "exp").string());
  }
  // A killed run's record whose folder is gone is replaced whole: config and rows of the new run.
  {
    Store st(projA / "runs" / "smart-taxi.db");
    RunRecord old = train_record("r3", "random", "old");
    old.seed = "3";
    old.folder = (projA / "runs" / "r3").string();
    st.begin_run(old);
  }
  const CliResult r3 = run_in(projA, "train --algo sarsa --episodes 40 --seed 9 -q --no-plots --out runs/r3");
  ASSERT_EQ(r3.status, 0) << r3.err;
  {
    Store st(projA / "runs" / "smart-taxi.db");
    const std::optional<RunRecord> r = st.find_run("r3");
    ASSERT_TRUE(r.has_value());
    EXPECT_EQ(r->status, "finished");
    EXPECT_EQ(r->algo, "sarsa");
    EXPECT_EQ(r->config_toml, read_file_bytes((projA / "runs" / "r3" / "config.toml").string()));
    EXPECT_EQ(st.episodes(r->id).size(), 40U);
  }
  // Three trains with generated names started at once: three runs, three folders, three records.
  const fs::path projC = root_ / "c";
  fs::create_directories(projC);
  std::string cmd = "cd " + q(projC) + " && { ";
  for (int i = 0; i < 3; ++i) {
    cmd += fmt::format("( '{}' train --alpha 0.{} --episodes 2000 -q --no-plots > /dev/null 2> err{}; echo $? > status{} ) & ",
                       SMARTTAXI_CLI, 2 * i + 1, i, i);
  }
  cmd += "wait; }";
  ASSERT_EQ(std::system(cmd.c_str()), 0);
  for (int i = 0; i < 3; ++i) {
    EXPECT_EQ(read_file_bytes((projC / fmt::format("status{}", i)).string()), "0\n")
        << read_file_bytes((projC / fmt::format("err{}", i)).string());
  }
  int folders = 0;
  for (const auto& e : fs::directory_iterator(projC / "runs")) folders += e.is_directory() && fs::exists(e.path() / "summary.json");
  EXPECT_EQ(folders, 3);
  Store st(projC / "runs" / "smart-taxi.db");
  EXPECT_EQ(st.list_runs().size(), 3U);
}

TEST(RealUseStore, EpisodesAndTripsAreKeptCompactAndReadBackAsWritten) {
  const ScratchDir scratch("smarttaxi-store-compact-test");
  const fs::path path = scratch.path() / "s.db";
  std::vector<EpisodeRow> eps;
  std::vector<TripRow> trips;
  for (int i = 0; i < 10000; ++i) {
    EpisodeRow e;
    e.episode = i;
    e.ret = i % 7 == 0 ? -200 : 20 - i % 13;
    e.steps = 13 + i % 200;
    e.penalties = i % 3;
    e.success = i % 7 != 0;
    e.truncated = i % 7 == 0;
    e.epsilon = std::pow(0.999, i);
    e.fare = (i % 900) / 100.0;
    e.income = -e.fare + 0.37;
    e.weather = i % 2 ? "rainy" : "";
    eps.push_back(e);
    TripRow t;
    t.episode = i;
    t.pickup_step = i % 10;
    t.dropoff_step = 20 + i % 10;
    t.origin = "R";
    t.destination = "G";
    t.original_destination = "B";
    t.cells = 7;
    t.steps_on_board = 9;
    t.fare = 7.25;
    t.weather = "sunny";
    trips.push_back(t);
  }
  {
    Store s(path);
    RunRecord r = train_record("big");
    const std::int64_t id = s.begin_run(r);
    s.finish_run(id, "finished", 1.0, "{}", eps, trips);
    s.vacuum();
  }
  // About 20 bytes an episode and a trip: the file is far below one SQLite row each (~90 bytes).
  EXPECT_LT(fs::file_size(path), 20000U * 30U);
  Store s(path);
  const auto id = s.find_run("big")->id;
  const std::vector<EpisodeRow> back = s.episodes(id);
  ASSERT_EQ(back.size(), eps.size());
  for (std::size_t i = 0; i < eps.size(); ++i) {
    ASSERT_EQ(back[i].ret, eps[i].ret) << i;
    ASSERT_EQ(back[i].epsilon, eps[i].epsilon) << i;
    ASSERT_EQ(back[i].fare, eps[i].fare) << i;
    ASSERT_EQ(back[i].income, eps[i].income) << i;
    ASSERT_EQ(back[i].weather, eps[i].weather) << i;
    ASSERT_EQ(back[i].steps, eps[i].steps) << i;
    ASSERT_EQ(back[i].truncated, eps[i].truncated) << i;
  }
  const std::vector<TripRow> tb = s.trips(id);
  ASSERT_EQ(tb.size(), trips.size());
  EXPECT_EQ(tb.back().fare, 7.25);
  EXPECT_EQ(tb.back().episode, 9999);
}

TEST(RealUseStore, AStoreOfTheOlderSchemaIsUpgradedReadAndCompactedByVacuum) {
  const ScratchDir scratch("smarttaxi-store-v1-test");
  const fs::path path = scratch.path() / "old.db";
  {
    sqlite3* db = nullptr;
    ASSERT_EQ(sqlite3_open(path.c_str(), &db), SQLITE_OK);
    const char* v1 = R"sql(
      CREATE TABLE runs (id INTEGER PRIMARY KEY, name TEXT NOT NULL UNIQUE, kind TEXT NOT NULL,
        group_name TEXT NOT NULL DEFAULT '', label TEXT NOT NULL DEFAULT '', algo TEXT NOT NULL, seed TEXT NOT NULL,
        config_toml TEXT NOT NULL, command_line TEXT NOT NULL, tool_version TEXT NOT NULL, status TEXT NOT NULL,
        started_at TEXT NOT NULL, finished_at TEXT NOT NULL DEFAULT '', wall_seconds REAL NOT NULL DEFAULT 0,
        summary_json TEXT NOT NULL DEFAULT '', folder TEXT NOT NULL DEFAULT '');
      CREATE INDEX runs_group ON runs(group_name);
      CREATE TABLE episodes (run_id INTEGER NOT NULL REFERENCES runs(id) ON DELETE CASCADE, episode INTEGER NOT NULL,
        return REAL NOT NULL, steps INTEGER NOT NULL, penalties INTEGER NOT NULL, success INTEGER NOT NULL,
        truncated INTEGER NOT NULL, epsilon REAL NOT NULL, fare REAL NOT NULL, income REAL NOT NULL,
        weather TEXT NOT NULL, PRIMARY KEY (run_id, episode)) WITHOUT ROWID;
      CREATE TABLE trips (run_id INTEGER NOT NULL REFERENCES runs(id) ON DELETE CASCADE, trip INTEGER NOT NULL,
        episode INTEGER NOT NULL, pickup_step INTEGER NOT NULL, dropoff_step INTEGER NOT NULL, origin TEXT NOT NULL,
        destination TEXT NOT NULL, original_destination TEXT NOT NULL, cells INTEGER NOT NULL,
        steps_on_board INTEGER NOT NULL, fare REAL NOT NULL, weather TEXT NOT NULL, PRIMARY KEY (run_id, trip)) WITHOUT ROWID;
      INSERT INTO runs VALUES (1, 'old', 'train', '', '', 'sarsa', '0', 'x', 'c', 'v', 'finished', 't', 't', 1.5, '{}', '');
      INSERT INTO episodes VALUES (1, 0, -200, 200, 3, 0, 1, 0.5, 0, -2, ''), (1, 1, 9, 12, 0, 1, 0, 0.25, 7.5, 7.38, '');
      INSERT INTO trips VALUES (1, 0, 1, 2, 11, 'R', 'G', 'G', 6, 9, 7.5, 'sunny');
      PRAGMA user_version=1;)sql";
    ASSERT_EQ(sqlite3_exec(db, v1, nullptr, nullptr, nullptr), SQLITE_OK) << sqlite3_errmsg(db);
    sqlite3_close(db);
  }
  auto expect_old_rows = [](Store& s) {
    const std::vector<EpisodeRow> e = s.episodes(1);
    ASSERT_EQ(e.size(), 2U);
    EXPECT_EQ(e[0].ret, -200);
    EXPECT_TRUE(e[0].truncated);
    EXPECT_EQ(e[1].income, 7.38);
    const std::vector<TripRow> t = s.trips(1);
    ASSERT_EQ(t.size(), 1U);
    EXPECT_EQ(t[0].destination, "G");
    EXPECT_EQ(t[0].fare, 7.5);
  };
  {
    Store s(path);  // upgraded: the old rows are still read
    expect_old_rows(s);
    s.vacuum();  // moves them into chunks
    expect_old_rows(s);
    EXPECT_EQ(s.find_run("old")->finished_at, "t");
    EXPECT_EQ(s.find_run("old")->status, "finished");
    EXPECT_TRUE(s.check().empty());
  }
  sqlite3* db = nullptr;
  ASSERT_EQ(sqlite3_open(path.c_str(), &db), SQLITE_OK);
  sqlite3_stmt* st = nullptr;
  ASSERT_EQ(sqlite3_prepare_v2(db, "SELECT count(*) FROM sqlite_master WHERE name IN ('episodes', 'trips')", -1, &st, nullptr),
            SQLITE_OK);
  ASSERT_EQ(sqlite3_step(st), SQLITE_ROW);
  EXPECT_EQ(sqlite3_column_int(st, 0), 0) << "the old tables are gone after vacuum";
  sqlite3_finalize(st);
  sqlite3_close(db);
}

// ---- memory bounded by the agent and the world

// Runs the CLI with its address space limited to `kib` KiB (RLIMIT_AS).
int run_limited(const std::vector<std::string>& args, rlim_t kib, const fs::path& log) {
  std::vector<std::string> copy{SMARTTAXI_CLI};
  copy.insert(copy.end(), args.begin(), args.end());
  std::vector<char*> argv;
  for (std::string& a : copy) argv.push_back(a.data());
  argv.push_back(nullptr);
  const pid_t pid = fork();
  if (pid == 0) {
    const int fd = ::open(log.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    dup2(fd, STDOUT_FILENO);
    dup2(fd, STDERR_FILENO);
    const rlimit lim{kib * 1024, kib * 1024};
    setrlimit(RLIMIT_AS, &lim);
    execv(argv[0], argv.data());
    _exit(127);
  }
  int st = 0;
  waitpid(pid, &st, 0);
  return WIFEXITED(st) ? WEXITSTATUS(st) : -1;
}

// The sanitizers' runtimes reserve terabytes of address space (shadow memory): a CLI built with
// them cannot start under an RLIMIT_AS of a few hundred MB, so this test runs in plain builds only.
#if defined(__SANITIZE_ADDRESS__) || defined(__SANITIZE_THREAD__)
#define SMARTTAXI_SANITIZED 1
#elif defined(__has_feature)
#if __has_feature(address_sanitizer) || __has_feature(thread_sanitizer)
#define SMARTTAXI_SANITIZED 1
#endif
#endif

TEST_F(RealUseTest, EvalAndTrainMemoryDoesNotGrowWithTheEpisodes) {
#ifdef SMARTTAXI_SANITIZED
  GTEST_SKIP() << "an address-space limit cannot hold a sanitizer's shadow memory";
#endif
  const fs::path dir = root_ / "run";
  ASSERT_EQ(run("train --episodes 300 --algo q-learning --no-plots -q --no-db --out " + q(dir)).status, 0);
  // 2M sampled episodes kept 171 bytes each before (342 MB); 120 MB of address space is plenty now.
  EXPECT_EQ(run_limited({"eval", dir.string(), "--episodes", "2000000"}, 120 * 1024, root_ / "eval.log"), 0)
      << read_file(root_ / "eval.log");
  // 200k episodes with the store: 165 MB before (a row object per episode for the store).
  EXPECT_EQ(run_limited({"train", "--algo", "q-learning", "--episodes", "200000", "--no-plots", "-q", "--db",
                         (root_ / "s.db").string(), "--out", (root_ / "big").string()},
                        150 * 1024, root_ / "train.log"),
            0)
      << read_file(root_ / "train.log");
}

TEST_F(RealUseTest, AWorldBeyondTheMemoryLimitIsOneLineNotAnInternalError) {
#ifdef SMARTTAXI_SANITIZED
  GTEST_SKIP() << "an address-space limit cannot hold a sanitizer's shadow memory";
#endif
  // 4.1 billion states: their values need 16 GB, under a 1 GB limit.
  const fs::path log = root_ / "solve.log";
  EXPECT_EQ(run_limited({"solve", "--map", "taxi10x10", "--passengers", "4", "--threads", "1", "-q"}, 1024 * 1024, log), 1)
      << read_file(log);
  const std::string err = read_file(log);
  EXPECT_NE(err.find("smart-taxi: error: out of memory"), std::string::npos) << err;
  EXPECT_EQ(err.find("internal error"), std::string::npos) << err;
}

// ---- rollout, driven by a program one action at a time

TEST(RealUseRollout, ARolloutAnswersEachLineBeforeTheNextIsWritten) {
  int to_child[2], from_child[2];
  ASSERT_EQ(pipe(to_child), 0);
  ASSERT_EQ(pipe(from_child), 0);
  const pid_t pid = fork();
  if (pid == 0) {
    dup2(to_child[0], STDIN_FILENO);
    dup2(from_child[1], STDOUT_FILENO);
    close(to_child[1]);
    close(from_child[0]);
    execl(SMARTTAXI_CLI, SMARTTAXI_CLI, "rollout", static_cast<char*>(nullptr));
    _exit(127);
  }
  close(to_child[0]);
  close(from_child[1]);
  std::string pending;
  // One line from the child; "" if none came within a minute (it would hang for ever before).
  auto read_line = [&]() -> std::string {
    const auto deadline = Clock::now() + std::chrono::seconds(60);
    while (pending.find('\n') == std::string::npos && Clock::now() < deadline) {
      pollfd p{from_child[0], POLLIN, 0};
      if (poll(&p, 1, 100) <= 0) continue;
      char buf[256];
      const ssize_t n = ::read(from_child[0], buf, sizeof buf);
      if (n <= 0) break;
      pending.append(buf, static_cast<std::size_t>(n));
    }
    const auto nl = pending.find('\n');
    if (nl == std::string::npos) return {};
    std::string line = pending.substr(0, nl);
    pending.erase(0, nl + 1);
    return line;
  };
  auto send = [&](const std::string& s) { ASSERT_EQ(::write(to_child[1], s.data(), s.size()), static_cast<ssize_t>(s.size())); };
  send("reset 42\n");
  EXPECT_EQ(read_line().rfind("t,action,obs", 0), 0U);
  const std::string reset = read_line();
  EXPECT_EQ(reset.rfind("0,-1,", 0), 0U) << reset;
  send("1\n");
  const std::string step1 = read_line();
  EXPECT_EQ(step1.rfind("1,1,", 0), 0U) << step1;
  send("4\n");
  const std::string step2 = read_line();
  EXPECT_EQ(step2.rfind("2,4,", 0), 0U) << step2;
  close(to_child[1]);
  int st = 0;
  waitpid(pid, &st, 0);
  close(from_child[0]);
  EXPECT_TRUE(WIFEXITED(st) && WEXITSTATUS(st) == 0);
}

// ---- first runs that show what the presets promise, and reports that draw what batches draw

// Lines of a text (without their newlines).
std::vector<std::string> lines_of(const std::string& text) {
  std::vector<std::string> out;
  std::size_t at = 0;
  while (at < text.size()) {
    const std::size_t nl = text.find('\n', at);
    out.push_back(text.substr(at, nl == std::string::npos ? std::string::npos : nl - at));
    at = nl == std::string::npos ? text.size() : nl + 1;
  }
  return out;
}

// `make run`'s main job (scripts/run-main-job.sh: a plain `train`) ends exactly optimal; it
// ended at 296 of 300 starts with Gymnasium's reset for the tuned SARSA's 1000 episodes.
TEST_F(RealUseTest, TheMainJobOfMakeRunEndsExactlyOptimal) {
  const CliResult r = run("train --no-plots -q --no-db --out " + q(root_ / "main"));
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_NE(r.out.find("(300 of 300 starts optimal: exactly optimal)"), std::string::npos) << r.out;
  EXPECT_NE(read_file(root_ / "main" / "config.toml").find("start_order = \"shuffled\""), std::string::npos);
}

// --episodes below a preset's budget is said in one line (compare and sweep); at the budget, nothing.
TEST_F(RealUseTest, AnEpisodesBelowAPresetsBudgetPrintsOneNoteLine) {
  const CliResult c = run("compare --algos q-learning,dyna-q --seeds 1 --episodes 20 --no-db --no-plots -q --out " +
                          q(root_ / "c1"));
  ASSERT_EQ(c.status, 0) << c.err;
  const std::vector<std::string> notes = lines_of(c.err);
  ASSERT_EQ(notes.size(), 1U) << c.err;
  EXPECT_NE(notes[0].find("note: 20 episodes is below the budget of the tuned presets of q-learning (10000), dyna-q (500)"),
            std::string::npos)
      << c.err;
  const CliResult at = run("compare --algos dyna-q --seeds 1 --episodes 500 --no-db --no-plots -q --out " + q(root_ / "c2"));
  ASSERT_EQ(at.status, 0) << at.err;
  EXPECT_EQ(at.err, "");
  const CliResult sw = run("sweep --algo dyna-q --alpha 0.5,1 --seeds 1 --episodes 20 --no-db --no-plots -q --out " +
                           q(root_ / "s1"));
  ASSERT_EQ(sw.status, 0) << sw.err;
  ASSERT_EQ(lines_of(sw.err).size(), 1U) << sw.err;
  EXPECT_NE(sw.err.find("below the budget of the tuned preset of dyna-q (500): its results"), std::string::npos) << sw.err;
  // On a bigger world the tuned budgets grow (world_budget: q-learning 10000 x 15 on taxi10x10),
  // and the note says that budget, not Gymnasium's world's: 20000 episodes were not noted.
  const CliResult big = run("compare --map taxi10x10 --algos q-learning --seeds 1 --episodes 3 --no-db --no-plots -q --out " +
                            q(root_ / "c3"));
  ASSERT_EQ(big.status, 0) << big.err;
  EXPECT_NE(big.err.find("below the budget of the tuned preset of q-learning (150000)"), std::string::npos) << big.err;
}

// solve --config of a run whose algorithm has parameters of its own (factored R-max's known):
// the planner solves the run's env; it refused with "value-iteration has no parameter 'known'".
TEST_F(RealUseTest, SolveTakesTheConfigOfARunWithParametersOfItsOwn) {
  const CliResult t = run("train --algo factored-rmax --episodes 3 --no-db --no-plots -q --out " + q(root_ / "fr"));
  ASSERT_EQ(t.status, 0) << t.err;
  ASSERT_NE(read_file(root_ / "fr" / "config.toml").find("known = "), std::string::npos);
  const CliResult s = run("solve --config " + q(root_ / "fr" / "config.toml"));
  ASSERT_EQ(s.status, 0) << s.err;
  EXPECT_NE(s.out.find("7.9300"), std::string::npos) << s.out;
}

// report --group of a sweep writes what the sweep wrote (results.csv with a column per swept
// parameter, points.csv ranked, heatmap.png) and the best points' learning curves; before, it drew
// nothing above 12 points and its results.csv had the label string only.
TEST_F(RealUseTest, AReportOfASweepGroupDrawsAndWritesWhatTheSweepDid) {
  const fs::path sweep = root_ / "sweep";
  const CliResult s = run("sweep --algo sarsa --alpha 0.25,0.5,0.75,1 --gamma 0.9,0.95,0.99,1 --seeds 2 --episodes 40 "
                          "--jobs 1 -q --name sw --db " + db() + " --out " + q(sweep));
  ASSERT_EQ(s.status, 0) << s.err;
  const fs::path rep = root_ / "report";
  const CliResult r = run("report --group sw --db " + db() + " --out " + q(rep));
  ASSERT_EQ(r.status, 0) << r.err;
  for (const char* f : {"results.csv", "points.csv", "heatmap.png", "learning_curves.png"}) {
    EXPECT_TRUE(fs::exists(rep / f)) << f << "\n" << r.out;
  }
  EXPECT_NE(r.out.find("best 10 of 16 points"), std::string::npos) << r.out;
  // The same rows, the swept values as numbers in their own columns.
  const std::string results = read_file(rep / "results.csv");
  EXPECT_EQ(results, read_file(sweep / "results.csv"));
  EXPECT_EQ(results.rfind("name,label,algo,env,env_seed,agent_seed,alpha,gamma,exact_return", 0), 0U) << results;
  EXPECT_NE(results.find(",alpha=0.75 gamma=0.95,sarsa,taxi-v3,1,1,0.75,0.95,"), std::string::npos) << results;
  EXPECT_EQ(read_file(rep / "points.csv"), read_file(sweep / "points.csv"));
}

// metrics.csv's greedy_exact: the greedy policy's exact mean return after each episode until the
// first optimum (the row of first_optimal_episode holds the optimum), and the last row's value is
// the summary's exact evaluation.
TEST_F(RealUseTest, MetricsHoldTheGreedyPolicysExactReturnAfterEachEpisode) {
  const fs::path dir = root_ / "dyna";
  ASSERT_EQ(run("train --algo dyna-q --planning-steps 20 --episodes 300 --seed 7 --no-plots -q --no-db --out " + q(dir)).status, 0);
  const nlohmann::json sum = nlohmann::json::parse(read_file(dir / "summary.json"));
  const std::int64_t first = sum["first_optimal_episode"].get<std::int64_t>();
  ASSERT_GE(first, 0);
  const std::vector<std::string> rows = lines_of(read_file(dir / "metrics.csv"));
  ASSERT_EQ(rows.size(), 301U);
  EXPECT_EQ(rows[0], "episode,return,steps,penalties,success,truncated,epsilon,alpha,fare,income,weather,start,greedy_exact");
  auto exact_of = [](const std::string& row) { return row.substr(row.rfind(',') + 1); };
  const double optimum = sum["exact_evaluation"]["optimal_mean_return"].get<double>();
  for (std::int64_t e = 0; e <= first; ++e) {
    const std::string v = exact_of(rows[static_cast<std::size_t>(e) + 1]);
    ASSERT_FALSE(v.empty()) << "episode " << e;
    if (e < first) {
      EXPECT_LT(std::stod(v), optimum - 1e-9) << "episode " << e;
    }
  }
  // (the optimum as value iteration's mean; the same sum over the starts, up to its last bits)
  EXPECT_DOUBLE_EQ(std::stod(exact_of(rows[static_cast<std::size_t>(first) + 1])), optimum);
  EXPECT_EQ(std::stod(exact_of(rows.back())), sum["exact_evaluation"]["greedy_mean_return"].get<double>());
}

// ---- the smaller ones

TEST_F(RealUseTest, AnUnknownCommandIsNamedWithTheClosestAndUsageErrorsExitWith1) {
  const CliResult r = run("trian");
  expect_one_line_error(r, "unknown command 'trian': did you mean 'train'?");
  EXPECT_EQ(r.status, 1);
  // The words of a command with commands of its own, and an option before any command, are named
  // too (each was "A subcommand is required").
  expect_one_line_error(run("store bakup"), "'smart-taxi store' has no command 'bakup': did you mean 'backup'?");
  expect_one_line_error(run("bench bogus"), "'smart-taxi bench' has no command 'bogus'");
  expect_one_line_error(run("--bogus"), "unknown option '--bogus'");
  expect_one_line_error(run("store"), "'smart-taxi store' needs a command: check, vacuum, backup");
  EXPECT_EQ(run("store --help").status, 0);
  EXPECT_EQ(run("--version").status, 0);
  EXPECT_EQ(run("train --no-such-flag").status, 1);
  EXPECT_EQ(run("train --episodes 0 --no-db").status, 1);
  // An error in what the flags name (no such run): 1 too, as the README says.
  const CliResult missing = run("eval " + q(root_ / "nosuch"));
  expect_one_line_error(missing, "no run");
  EXPECT_EQ(missing.status, 1);
  const CliResult v = run("--version");
  EXPECT_EQ(v.status, 0);
  EXPECT_EQ(v.out, "smart-taxi 0.1.0\n");
}

TEST_F(RealUseTest, MoneyPerTripIsRoundedToTheCent) {
  // eval's sampled income: net and trips from --json, the table's "per trip" beside them.
  const fs::path dir = root_ / "run";
  ASSERT_EQ(run("train --episodes 2000 --algo q-learning --no-plots -q --no-db --out " + q(dir)).status, 0);
  bool told = false;
  for (int seed = 1; seed < 40 && !told; ++seed) {
    const CliResult j = run(fmt::format("eval {} --episodes 7 --seed {} --json", q(dir), seed));
    ASSERT_EQ(j.status, 0) << j.err;
    const nlohmann::json income = nlohmann::json::parse(j.out).at("income");
    const auto cents = static_cast<long long>(std::llround(income.at("net").get<double>() * 100));
    const long long trips = income.at("trips").get<long long>();
    if (cents <= 0 || trips == 0 || (cents % trips) * 2 < trips) continue;  // rounding and cutting agree here
    told = true;
    const long long rounded = (cents + trips / 2) / trips;
    const CliResult t = run(fmt::format("eval {} --episodes 7 --seed {}", q(dir), seed));
    EXPECT_NE(t.out.find(fmt::format("(${}.{:02d} per trip", rounded / 100, rounded % 100)), std::string::npos)
        << t.out << " net " << cents << " trips " << trips;
  }
  EXPECT_TRUE(told) << "no seed where rounding and cutting differ";
}

TEST_F(RealUseTest, FixedWeatherRunsAreLabelledAsSuch) {
  const CliResult r = run("train --weather-fixed snowy --episodes 5 --no-plots -q --no-db --out " + q(root_ / "w"));
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_NE(r.out.find("on weather-1500-fixed-snowy"), std::string::npos) << r.out;
  const CliResult c = run("train --weather --episodes 5 --no-plots -q --no-db --out " + q(root_ / "c"));
  EXPECT_NE(c.out.find("on weather-1500,"), std::string::npos) << c.out;
}

TEST_F(RealUseTest, ATrailingSlashIsNotPartOfTheStoredName) {
  fs::create_directories(root_ / "runs");
  const CliResult r = run_cli_redirected("train --episodes 5 --no-plots -q --db " + db() + " --out " +
                                             q(root_ / "runs" / "x") + "/",
                                         "/dev/null", (root_ / "stdout").string(), (root_ / "stderr").string());
  ASSERT_EQ(r.status, 0) << r.err;
  Store s(root_ / "s.db");
  const std::vector<RunRecord> all = s.list_runs();
  ASSERT_EQ(all.size(), 1U);
  EXPECT_NE(all[0].name.back(), '/') << all[0].name;
  EXPECT_EQ(fs::path(all[0].name).filename(), "x") << all[0].name;
}

TEST_F(RealUseTest, SolvePrintsMinAndMaxWithTheMeansPrecision) {
  const CliResult r = run("solve");
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_TRUE(std::regex_search(r.out, std::regex(R"(min / max over starts\s+-?\d+\.\d{4} / -?\d+\.\d{4}\n)"))) << r.out;
}

TEST_F(RealUseTest, BenchLearningsAlgosAreTheAlgorithmsOfItsRainyPartToo) {
  const CliResult r = run("bench learning --algos sarsa --seeds 1 --episodes 5 --json");
  ASSERT_EQ(r.status, 0) << r.err;
  std::size_t rows = 0;
  std::size_t pos = 0;
  while (pos < r.out.size()) {
    const std::size_t nl = r.out.find('\n', pos);
    const std::string line = r.out.substr(pos, nl - pos);
    pos = nl == std::string::npos ? r.out.size() : nl + 1;
    if (line.empty() || line[0] != '{') continue;
    const nlohmann::json j = nlohmann::json::parse(line);
    EXPECT_NE(j.dump().find("sarsa"), std::string::npos) << line;
    EXPECT_EQ(j.dump().find("dyna-q"), std::string::npos) << line;
    // --episodes is every table's budget, the rainy ones' too (they kept the preset's 1000 once).
    EXPECT_EQ(j.at("budget_episodes"), 5) << line;
    ++rows;
  }
  EXPECT_EQ(rows, 3U) << "the deterministic table and the two rainy ones: " << r.out;
  EXPECT_EQ(r.err, "") << "no bar under --json";
}

TEST_F(RealUseTest, BenchLearningShowsEachRowsSeedsOnStderr) {
  const CliResult r = run("bench learning --algos sarsa,dyna-q --seeds 2 --episodes 5 --no-rainy");
  ASSERT_EQ(r.status, 0) << r.err;
  // Not a terminal: one final line per row's bar, on stderr only.
  EXPECT_NE(r.err.find("sarsa on v3: 2/2 seeds (100%)"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("dyna-q on v3: 2/2 seeds (100%)"), std::string::npos) << r.err;
  EXPECT_EQ(r.out.find("seeds (100%)"), std::string::npos) << r.out;
}

}  // namespace
}  // namespace smarttaxi::test
