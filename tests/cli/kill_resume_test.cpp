// `smart-taxi train` killed with SIGKILL at random moments (seeded, reproducible) and resumed
// with --resume, possibly killed again, ends with q_table.bin and metrics.csv byte-identical to
// an uninterrupted run, and the store holds the run finished and readable.
// SMARTTAXI_KILL_ROUNDS (default 5; `make test-kill` and CI: 50) is the number of SIGKILLs to
// reach (a run may finish before its kill moment: rounds go on, at most 3x that many, until the
// count is reached); SMARTTAXI_KILL_SECONDS (default 300) bounds the time spent.
#include <fcntl.h>
#include <signal.h>
#include <stdlib.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <random>
#include <string>
#include <thread>
#include <vector>

#include <gtest/gtest.h>

#include "smarttaxi/atomic_file.hpp"
#include "smarttaxi/store.hpp"

namespace smarttaxi {
namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

long env_long(const char* name, long fallback) {
  const char* v = std::getenv(name);
  return v != nullptr && *v != '\0' ? std::strtol(v, nullptr, 10) : fallback;
}

// Starts the CLI with `args`, output to `log`.
pid_t spawn(const std::vector<std::string>& args, const fs::path& log) {
  std::vector<char*> argv;
  std::string exe = SMARTTAXI_CLI;
  argv.push_back(exe.data());
  std::vector<std::string> copy = args;
  for (std::string& a : copy) argv.push_back(a.data());
  argv.push_back(nullptr);
  const pid_t pid = fork();
  if (pid == 0) {
    const int fd = ::open(log.c_str(), O_WRONLY | O_CREAT | O_APPEND, 0644);
    if (fd >= 0) {
      dup2(fd, STDOUT_FILENO);
      dup2(fd, STDERR_FILENO);
    }
    execv(argv[0], argv.data());
    _exit(127);
  }
  return pid;
}

// Waits for `pid`, killing it with SIGKILL after `kill_after` if it is still running.
// Returns true if it was killed, and its exit status in `status`.
bool wait_or_kill(pid_t pid, std::chrono::microseconds kill_after, int& status) {
  const auto deadline = Clock::now() + kill_after;
  while (Clock::now() < deadline) {
    if (waitpid(pid, &status, WNOHANG) == pid) return false;
    std::this_thread::sleep_for(std::chrono::microseconds(500));
  }
  if (waitpid(pid, &status, WNOHANG) == pid) return false;
  kill(pid, SIGKILL);
  waitpid(pid, &status, 0);
  return true;
}

int run_to_end(const std::vector<std::string>& args, const fs::path& log) {
  int status = 0;
  waitpid(spawn(args, log), &status, 0);
  return WIFEXITED(status) ? WEXITSTATUS(status) : 128;
}

std::vector<std::string> train_args(const fs::path& out, const fs::path& db) {
  return {"train",      "--algo",       "q-learning", "--version", "v4",     "--rainy",      "--episodes",
          "5000",       "--seed",       "5",          "--checkpoint-every", "200", "--no-plots", "-q",
          "--out",      out.string(),   "--db",       db.string()};
}

TEST(KillResume, TrainingKilledAtRandomMomentsEndsBitIdentical) {
  const long rounds = env_long("SMARTTAXI_KILL_ROUNDS", 5);
  const long budget_s = env_long("SMARTTAXI_KILL_SECONDS", 300);
  std::string templ = (fs::temp_directory_path() / "smarttaxi-kill-XXXXXX").string();
  ASSERT_NE(mkdtemp(templ.data()), nullptr);
  const fs::path tmp = templ;
  const fs::path log = tmp / "log.txt";

  // The uninterrupted run, and how long it takes (to choose kill moments inside it).
  const auto t0 = Clock::now();
  ASSERT_EQ(run_to_end(train_args(tmp / "ref", tmp / "ref.db"), log), 0) << read_file(log);
  const auto full = std::chrono::duration_cast<std::chrono::microseconds>(Clock::now() - t0);
  const std::string ref_q = read_file(tmp / "ref" / "q_table.bin");
  const std::string ref_metrics = read_file(tmp / "ref" / "metrics.csv");

  std::mt19937_64 rng(20261214);
  std::uniform_int_distribution<long> when(0, full.count() * 11 / 10);
  long kills = 0, resumes = 0, done_rounds = 0;
  const fs::path db = tmp / "killed.db";
  const auto start = Clock::now();
  for (long r = 0; kills < rounds && r < 3 * rounds; ++r) {
    if (Clock::now() - start > std::chrono::seconds(budget_s)) break;
    const fs::path dir = tmp / ("run" + std::to_string(r));
    int status = 0;
    if (wait_or_kill(spawn(train_args(dir, db), log), std::chrono::microseconds(when(rng)), status)) ++kills;
    // Resume (killing the resume too, half the time, at most 3 times) until it finishes.
    for (int attempt = 0; attempt < 20; ++attempt) {
      if (fs::exists(dir / "summary.json")) break;
      // Killed before config.toml was written: nothing was started, so start again.
      const std::vector<std::string> args =
          fs::exists(dir / "config.toml")
              ? std::vector<std::string>{"train", "--resume", dir.string(), "--db", db.string(), "--no-plots", "-q"}
              : train_args(dir, db);
      ++resumes;
      const bool kill_again = attempt < 3 && rng() % 2 == 0;
      const auto delay = kill_again ? std::chrono::microseconds(when(rng)) : std::chrono::hours(1);
      const bool killed = wait_or_kill(spawn(args, log), delay, status);
      kills += killed;
      if (!killed) {
        ASSERT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0) << "round " << r << ": " << read_file(log);
      }
    }
    ASSERT_TRUE(fs::exists(dir / "summary.json")) << "round " << r;
    ASSERT_EQ(read_file(dir / "q_table.bin"), ref_q) << "round " << r;
    ASSERT_EQ(read_file(dir / "metrics.csv"), ref_metrics) << "round " << r;
    // The store has the run, finished, with every episode.
    Store store(db);
    bool found = false;
    for (const RunRecord& rec : store.list_runs()) {
      if (fs::path(rec.folder) != fs::absolute(dir)) continue;
      found = true;
      EXPECT_EQ(rec.status, "finished") << "round " << r;
      EXPECT_EQ(store.episodes(rec.id).size(), 5000U) << "round " << r;
    }
    EXPECT_TRUE(found) << "round " << r << ": the run is not in the store";
    ++done_rounds;
  }
  std::printf("kill-and-resume: %ld rounds, %ld SIGKILLs, %ld resumes (uninterrupted run %.2f s)\n", done_rounds,
              kills, resumes, static_cast<double>(full.count()) / 1e6);
  RecordProperty("kills", static_cast<int>(kills));
  EXPECT_GE(done_rounds, std::min(rounds, 1L));
  EXPECT_GT(kills, 0);
  std::error_code ec;
  fs::remove_all(tmp, ec);
}

}  // namespace
}  // namespace smarttaxi
