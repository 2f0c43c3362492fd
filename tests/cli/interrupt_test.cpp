// `smart-taxi train` stopped with SIGINT (Ctrl-C) or SIGTERM stops at an episode boundary,
// checkpoints, marks the run interrupted in the store, says so in one line with the command that
// continues it, and exits 130; --resume then ends with the bytes of an uninterrupted run.
#include <signal.h>
#include <sys/wait.h>

#include <chrono>
#include <filesystem>
#include <string>
#include <thread>
#include <vector>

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

std::vector<std::string> train_args(const fs::path& out, const fs::path& db) {
  return {"train", "--algo", "dyna-q", "--planning-steps", "20", "--episodes", "3000", "--seed", "11",
          "--checkpoint-every", "10", "--no-plots", "-q", "--out", out.string(), "--db", db.string()};
}

/// Waits until `pred` holds (polling every millisecond) or `pid` exits; true if `pred` held
/// while the process was still running.
template <class Pred>
bool wait_while_running(pid_t pid, Pred pred) {
  const auto deadline = Clock::now() + std::chrono::seconds(120);
  while (Clock::now() < deadline) {
    if (pred()) return true;
    int status = 0;
    if (waitpid(pid, &status, WNOHANG) == pid) return false;
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
  }
  return false;
}

/// Sends `sig` to `pid` and returns its exit status (-1 if it did not exit normally).
int signal_and_wait(pid_t pid, int sig) {
  kill(pid, sig);
  int status = 0;
  waitpid(pid, &status, 0);
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

std::string status_in_store(const fs::path& db, const fs::path& dir) {
  Store store(db);
  for (const RunRecord& r : store.list_runs()) {
    if (fs::path(r.folder) == fs::absolute(dir)) return r.status;
  }
  return "(not in the store)";
}

TEST(Interrupt, SigintAndSigtermCheckpointMarkTheRunInterruptedAndResumeBitIdentical) {
  const test::ScratchDir scratch("smarttaxi-interrupt");
  const fs::path& tmp = scratch.path();
  const fs::path log = tmp / "log.txt";
  const fs::path err = tmp / "err.txt";
  const fs::path db = tmp / "store.db";

  ASSERT_EQ(test::run_cli_to_end(train_args(tmp / "ref", tmp / "ref.db"), log), 0) << read_file(log);
  const std::string ref_q = read_file(tmp / "ref" / "q_table.bin");
  const std::string ref_metrics = read_file(tmp / "ref" / "metrics.csv");

  // SIGINT once the first checkpoint is there (episode 10 of 3000).
  const fs::path dir = tmp / "run";
  const pid_t first = test::spawn_cli(train_args(dir, db), log, err);
  ASSERT_TRUE(wait_while_running(first, [&] { return fs::exists(dir / "checkpoint.bin"); }))
      << "the run ended before its first checkpoint: " << read_file(log);
  ASSERT_EQ(signal_and_wait(first, SIGINT), 130) << read_file(err);
  const std::string line = read_file(err);
  EXPECT_EQ(test::count_lines(line), 1U) << line;
  EXPECT_EQ(line.rfind("smart-taxi: interrupted after episode ", 0), 0U) << line;
  EXPECT_NE(line.find("; continue with: smart-taxi train --resume " + dir.string() + " --db " + db.string() + "\n"),
            std::string::npos)
      << line;
  EXPECT_EQ(status_in_store(db, dir), "interrupted");
  EXPECT_FALSE(fs::exists(dir / "summary.json"));
  EXPECT_FALSE(fs::exists(dir / "q_table.bin"));

  // The resume, stopped with SIGTERM once it has written a checkpoint of its own.
  const std::vector<std::string> resume = {"train", "--resume", dir.string(), "--db", db.string(), "--no-plots", "-q"};
  const std::string before = read_file(dir / "checkpoint.bin");
  const pid_t second = test::spawn_cli(resume, log, err);
  ASSERT_TRUE(wait_while_running(second, [&] {
    try {
      return read_file(dir / "checkpoint.bin") != before;
    } catch (const Error&) {
      return false;
    }
  })) << "the resume ended before its first checkpoint: "
      << read_file(log);
  ASSERT_EQ(signal_and_wait(second, SIGTERM), 130) << read_file(err);
  EXPECT_EQ(test::count_lines(read_file(err)), 1U) << read_file(err);
  EXPECT_EQ(status_in_store(db, dir), "interrupted");

  // The last resume finishes, bit-identical to the uninterrupted run.
  ASSERT_EQ(test::run_cli_to_end(resume, log), 0) << read_file(log);
  EXPECT_EQ(read_file(dir / "q_table.bin"), ref_q);
  EXPECT_EQ(read_file(dir / "metrics.csv"), ref_metrics);
  EXPECT_EQ(status_in_store(db, dir), "finished");
  {
    Store store(db);
    const auto rec = store.find_run(dir.string());
    ASSERT_TRUE(rec.has_value());
    EXPECT_EQ(store.episodes(rec->id).size(), 3000U);
  }
}

TEST(Interrupt, ASecondSignalAtOnceIsTheFirstsEcho) {
  // GNU timeout and a terminal's Ctrl-C signal the process and its process group: the same
  // signal twice at once. The run still stops cleanly (130, one line, interrupted); it was killed
  // by the second (143, 'stale') in 3 of 14 tries while the handler reset itself.
  const test::ScratchDir scratch("smarttaxi-interrupt-echo");
  const fs::path& tmp = scratch.path();
  const fs::path log = tmp / "log.txt";
  const fs::path err = tmp / "err.txt";
  const fs::path db = tmp / "store.db";
  const fs::path dir = tmp / "run";
  const pid_t pid = test::spawn_cli(train_args(dir, db), log, err);
  ASSERT_TRUE(wait_while_running(pid, [&] { return fs::exists(dir / "checkpoint.bin"); })) << read_file(log);
  kill(pid, SIGTERM);
  ASSERT_EQ(signal_and_wait(pid, SIGTERM), 130) << read_file(err);
  EXPECT_EQ(test::count_lines(read_file(err)), 1U) << read_file(err);
  EXPECT_EQ(status_in_store(db, dir), "interrupted");
}

}  // namespace
}  // namespace smarttaxi
