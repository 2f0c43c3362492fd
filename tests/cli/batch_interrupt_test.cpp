// `smart-taxi sweep` and `compare` stopped with SIGINT (Ctrl-C) or SIGTERM stop their runs at an
// episode boundary, start no further run, mark the unfinished runs "interrupted" in the store (none
// stays "running"), leave no output folder (it was made at the start, and stays empty), say so in
// one line and exit 130; the same command run again takes the finished runs from the store, runs
// the others and ends with exit 0 and every run finished.
#include <signal.h>
#include <sys/wait.h>

#include <chrono>
#include <filesystem>
#include <map>
#include <string>
#include <thread>
#include <vector>

#include <fmt/format.h>
#include <gtest/gtest.h>

#include "smarttaxi/atomic_file.hpp"
#include "smarttaxi/error.hpp"
#include "smarttaxi/store.hpp"
#include "support/cli.hpp"
#include "support/process.hpp"
#include "support/scratch.hpp"

namespace smarttaxi {
namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

// Dyna-Q with many planning steps over many episodes: each run takes a noticeable time (about
// half a second here: `train --algo dyna-q --planning-steps 100 --episodes 80000` took 0.58 s,
// 2026-12-24), so the batch is still running when the signal comes. (At 20,000
// episodes a run took 0.1 s, which left the signal a window of about 0.2 s: a faster machine or
// the next speed-up would have let the batch finish first.)
constexpr std::size_t kRuns = 6;

std::vector<std::string> sweep_args(const fs::path& out, const fs::path& db) {
  return {"sweep",   "--algo",  "dyna-q",     "--planning-steps", "100",      "--episodes", "80000",
          "--alpha", "0.5,0.9", "--seeds",    "3",                "--jobs",   "2",          "--name",
          "int-sweep", "--out", out.string(), "--db",             db.string(), "--no-plots", "-q"};
}

std::vector<std::string> compare_args(const fs::path& out, const fs::path& db) {
  return {"compare", "--algos", "dyna-q,sarsa", "--planning-steps", "100",      "--episodes", "80000",
          "--seeds", "3",       "--jobs",       "2",                "--name",   "int-compare", "--out",
          out.string(), "--db", db.string(),    "--no-plots",       "-q"};
}

// The status of each run of `group` in the store, by name (empty if the store cannot be read now).
std::map<std::string, std::string> statuses(const fs::path& db, const std::string& group) {
  std::map<std::string, std::string> m;
  if (!fs::exists(db)) return m;
  try {
    Store store(db);
    for (const RunRecord& r : store.list_runs(group)) m[r.name] = r.status;
  } catch (const Error&) {
    m.clear();
  }
  return m;
}

std::size_t count_status(const std::map<std::string, std::string>& m, const std::string& status) {
  std::size_t n = 0;
  for (const auto& [name, s] : m) n += s == status ? 1 : 0;
  return n;
}

// Starts the batch, waits until the store has a run finished while the process still runs, sends
// `sig`, and checks what the interrupted batch left. Then runs the same command to its end.
void interrupt_and_continue(const std::vector<std::string>& args, const std::string& group, const fs::path& out,
                            const fs::path& db, const fs::path& tmp, int sig, const std::string& taken) {
  // The store made first: the test reads it while the batch runs (two processes creating a store
  // at once is not what this test is about).
  { Store made(db); }
  const pid_t pid = test::spawn_cli(args, tmp / (group + "-log1.txt"), tmp / (group + "-err1.txt"));
  bool ended = false;
  const auto deadline = Clock::now() + std::chrono::seconds(120);
  while (Clock::now() < deadline) {
    if (count_status(statuses(db, group), "finished") >= 1) break;
    int st = 0;
    if (waitpid(pid, &st, WNOHANG) == pid) {
      ended = true;
      break;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(20));  // each look opens the store
  }
  ASSERT_FALSE(ended) << "the batch ended before the signal: " << read_file(tmp / (group + "-log1.txt"))
                       << read_file(tmp / (group + "-err1.txt"));
  kill(pid, sig);
  int status = 0;
  waitpid(pid, &status, 0);
  const std::string err = read_file(tmp / (group + "-err1.txt"));
  ASSERT_TRUE(WIFEXITED(status)) << "killed by the signal: " << err;
  ASSERT_EQ(WEXITSTATUS(status), 130) << err;
  EXPECT_EQ(test::count_lines(err), 1U) << err;

  const auto after = statuses(db, group);
  const std::size_t finished = count_status(after, "finished");
  EXPECT_EQ(err, fmt::format("smart-taxi: interrupted: {} of {} runs finished; run the same command again to continue\n",
                             finished, kRuns));
  EXPECT_GE(finished, 1U);
  EXPECT_LT(finished, kRuns) << "every run finished before the signal";
  EXPECT_EQ(count_status(after, "running"), 0U);
  EXPECT_EQ(count_status(after, "finished") + count_status(after, "interrupted"), after.size());
  EXPECT_FALSE(fs::exists(out)) << "the output folder was made for the batch and nothing was written to it";
  // Where the signal lands is not up to the test, and two outcomes are right, each checked for
  // itself: (a) a run was under way: it is stopped and marked interrupted; (b) the signal came
  // between two runs (a worker had finished one and not begun the next): no run is interrupted,
  // and no run was begun after the signal, so the store holds exactly the finished runs.
  const std::size_t interrupted = count_status(after, "interrupted");
  const test::CliResult runs = test::run_cli_redirected("runs --db '" + db.string() + "' --csv", "/dev/null",
                                                        (tmp / "runs-out.txt").string(), (tmp / "runs-err.txt").string());
  ASSERT_EQ(runs.status, 0) << runs.err;
  EXPECT_EQ(runs.out.find(",running"), std::string::npos) << runs.out;
  if (interrupted > 0) {  // (a): at most one run per job was under way
    EXPECT_LE(interrupted, 2U);
    EXPECT_NE(runs.out.find("interrupted"), std::string::npos) << runs.out;
  } else {  // (b)
    EXPECT_EQ(after.size(), finished);
    EXPECT_EQ(runs.out.find("interrupted"), std::string::npos) << runs.out;
  }

  // The same command again finishes, taking the finished runs from the store.
  ASSERT_EQ(test::run_cli_to_end(args, tmp / (group + "-log2.txt"), tmp / (group + "-err2.txt")), 0)
      << read_file(tmp / (group + "-err2.txt"));
  const auto end = statuses(db, group);
  EXPECT_EQ(end.size(), kRuns);
  EXPECT_EQ(count_status(end, "finished"), kRuns);
  EXPECT_TRUE(fs::exists(out / "results.csv"));
  const std::string log2 = read_file(tmp / (group + "-log2.txt"));
  EXPECT_NE(log2.find(fmt::format(fmt::runtime(taken), finished)), std::string::npos) << log2;
}

TEST(BatchInterrupt, SweepStoppedWithSigintMarksUnfinishedRunsInterruptedAndContinues) {
  const test::ScratchDir scratch("smarttaxi-batch-interrupt");
  const fs::path& tmp = scratch.path();
  interrupt_and_continue(sweep_args(tmp / "out", tmp / "store.db"), "int-sweep", tmp / "out", tmp / "store.db", tmp,
                         SIGINT, ", {} taken from the store");
}

TEST(BatchInterrupt, CompareStoppedWithSigtermMarksUnfinishedRunsInterruptedAndContinues) {
  const test::ScratchDir scratch("smarttaxi-batch-interrupt");
  const fs::path& tmp = scratch.path();
  interrupt_and_continue(compare_args(tmp / "out", tmp / "store.db"), "int-compare", tmp / "out", tmp / "store.db",
                         tmp, SIGTERM, "({} run");
}

}  // namespace
}  // namespace smarttaxi
