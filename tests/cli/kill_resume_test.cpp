// `smart-taxi train` killed with SIGKILL at random moments (seeded, reproducible) and resumed
// with --resume, possibly killed again, ends with q_table.bin, metrics.csv and trips.csv
// byte-identical to an uninterrupted run, and the store holds the run finished and readable.
// SMARTTAXI_KILL_ROUNDS (default 5; `make test-kill` and CI: 50) is the number of SIGKILLs to
// reach (a run may finish before its kill moment: rounds go on, at most 3x that many + 3, until
// the count is reached); SMARTTAXI_KILL_SECONDS (default 300) bounds the time spent. Kill moments:
// see KillMoments in tests/support/process.hpp.
#include <sys/wait.h>

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "smarttaxi/atomic_file.hpp"
#include "smarttaxi/store.hpp"
#include "support/process.hpp"

namespace smarttaxi {
namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;
using test::env_long;
using test::KillMoments;
using test::run_cli_maybe_killed;

int run_to_end(const std::vector<std::string>& args, const fs::path& log) { return test::run_cli_to_end(args, log); }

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
  const std::string ref_trips = read_file(tmp / "ref" / "trips.csv");

  KillMoments moments(20261214, full);
  long kills = 0, resumes = 0, done_rounds = 0;
  const fs::path db = tmp / "killed.db";
  const auto start = Clock::now();
  for (long r = 0; kills < rounds && r < 3 * rounds + 3; ++r) {
    if (Clock::now() - start > std::chrono::seconds(budget_s)) break;
    const fs::path dir = tmp / ("run" + std::to_string(r));
    int status = 0;
    if (run_cli_maybe_killed(train_args(dir, db), log, moments, true, true, status)) {
      ++kills;
    } else {
      ASSERT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0) << "round " << r << ": " << read_file(log);
    }
    // Resume (killing the resume too, half the time, at most 3 times) until it finishes.
    // A kill after the folder's last file and before the store had it finished leaves the store's
    // run "running" (stale): --resume brings the store up to date then.
    auto stored_finished = [&] {
      if (!fs::exists(db)) return false;
      Store store(db);
      for (const RunRecord& rec : store.list_runs()) {
        if (fs::path(rec.folder) == fs::absolute(dir)) return rec.status == "finished";
      }
      return false;
    };
    for (int attempt = 0; attempt < 20; ++attempt) {
      if (fs::exists(dir / "summary.json") && stored_finished()) break;
      // Killed before config.toml was written: nothing was started, so start again.
      const bool started = fs::exists(dir / "config.toml");
      const std::vector<std::string> args =
          started ? std::vector<std::string>{"train", "--resume", dir.string(), "--db", db.string(), "--no-plots", "-q"}
                  : train_args(dir, db);
      ++resumes;
      const bool kill_again = attempt < 3 && moments.coin();
      const bool killed = run_cli_maybe_killed(args, log, moments, kill_again, !started, status);
      kills += killed;
      if (!killed) {
        ASSERT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0) << "round " << r << ": " << read_file(log);
      }
    }
    ASSERT_TRUE(fs::exists(dir / "summary.json")) << "round " << r;
    ASSERT_EQ(read_file(dir / "q_table.bin"), ref_q) << "round " << r;
    ASSERT_EQ(read_file(dir / "metrics.csv"), ref_metrics) << "round " << r;
    ASSERT_EQ(read_file(dir / "trips.csv"), ref_trips) << "round " << r;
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
  std::printf("kill-and-resume: %ld rounds, %ld SIGKILLs, %ld resumes (uninterrupted run %.2f s, kill window at "
              "the end %.2f s)\n",
              done_rounds, kills, resumes, static_cast<double>(full.count()) / 1e6, moments.window_seconds());
  RecordProperty("kills", static_cast<int>(kills));
  EXPECT_GE(done_rounds, std::min(rounds, 1L));
  EXPECT_GT(kills, 0);
  std::error_code ec;
  fs::remove_all(tmp, ec);
}

}  // namespace
}  // namespace smarttaxi
