// `smart-taxi sweep` killed with SIGKILL at random moments (seeded, reproducible), then the same
// command run again (possibly killed again) until it finishes. After every kill the store opens,
// every run it calls finished is complete and equal to the uninterrupted sweep's, and the others
// are not marked finished; every re-run keeps the runs finished before it (same row, not run
// again) and says how many it took from the store; the final results.csv, points.csv and the
// store's episodes and trips equal those of an uninterrupted sweep (wall times aside).
// SMARTTAXI_SWEEP_KILL_ROUNDS (default: SMARTTAXI_KILL_ROUNDS, else 3; `make test-kill`: 20) is
// the number of SIGKILLs to reach (rounds go on, at most 3x that many + 3, until it is reached);
// SMARTTAXI_KILL_SECONDS (default 300) bounds the time spent. Kill moments: see KillMoments in
// tests/support/process.hpp.
#include <gtest/gtest.h>

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <map>
#include <set>
#include <string>
#include <vector>

#include <fmt/format.h>

#include "smarttaxi/atomic_file.hpp"
#include "smarttaxi/batch.hpp"
#include "smarttaxi/store.hpp"
#include "support/csv.hpp"
#include "support/process.hpp"

namespace smarttaxi::test {
namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

constexpr const char* kGroup = "kill-sweep";
constexpr std::size_t kRuns = 8;  // 2 alphas x 2 gammas x 2 seeds

std::vector<std::string> sweep_args(const fs::path& out, const fs::path& db) {
  return {"sweep",    "--algo",     "q-learning", "--alpha", "0.5,0.9", "--gamma", "0.95,0.99", "--seeds",
          "2",        "--episodes", "3000",       "--jobs",  "2",       "--name",  kGroup,      "--out",
          out.string(), "--db",     db.string(),  "--no-plots", "-q"};
}

// Everything the store keeps of a finished run except its wall times: the figures of its
// summary, every episode and every trip, as text.
std::string run_fingerprint(Store& store, const RunRecord& r) {
  const BatchResult b = batch_result_from_summary(r.summary_json);
  std::string s = fmt::format("{} {} {} {} {} {} {} {} {} {} {}\n", r.name, r.label, r.config_toml, b.exact_return,
                              b.optimum, b.optimal, b.first_optimal_episode, b.steps_to_optimal, b.mean_return,
                              b.last100_mean_return, b.total_steps);
  for (const EpisodeRow& e : store.episodes(r.id)) {
    s += fmt::format("e {} {} {} {} {} {} {} {} {} {}\n", e.episode, e.ret, e.steps, e.penalties, e.success,
                     e.truncated, e.epsilon, e.fare, e.income, e.weather);
  }
  for (const TripRow& t : store.trips(r.id)) {
    s += fmt::format("t {} {} {} {} {} {} {} {} {} {}\n", t.episode, t.pickup_step, t.dropoff_step, t.origin,
                     t.destination, t.original_destination, t.cells, t.steps_on_board, t.fare, t.weather);
  }
  return s;
}

struct Finished {
  std::int64_t id = 0;
  std::string finished_at;
};

// Checks the store after a kill (or a finished run) against the reference; returns the runs it
// has finished. Fails the test if a finished run is incomplete or differs.
std::map<std::string, Finished> check_store(const fs::path& db, const std::map<std::string, std::string>& ref,
                                            const std::string& where) {
  std::map<std::string, Finished> done;
  if (!fs::exists(db)) return done;  // killed before the store was created
  Store store(db);                    // throws (fails the test) if the store is corrupt
  for (const RunRecord& r : store.list_runs(kGroup)) {
    if (r.status == "finished") {
      EXPECT_EQ(run_fingerprint(store, r), ref.at(r.name)) << where << ": finished run " << r.name << " differs";
      done[r.name] = {r.id, r.finished_at};
    } else {
      // Unfinished: marked as such, with nothing of it taken for a result.
      EXPECT_EQ(r.status, "running") << where << ": " << r.name;
      EXPECT_TRUE(store.episodes(r.id).empty()) << where << ": unfinished run " << r.name << " has episodes";
      EXPECT_TRUE(r.summary_json.empty()) << where << ": unfinished run " << r.name << " has a summary";
    }
  }
  return done;
}

TEST(KillResume, SweepKilledAtRandomMomentsSkipsFinishedRunsAndEndsIdentical) {
  const long rounds = env_long("SMARTTAXI_SWEEP_KILL_ROUNDS", env_long("SMARTTAXI_KILL_ROUNDS", 3));
  const long budget_s = env_long("SMARTTAXI_KILL_SECONDS", 300);
  std::string templ = (fs::temp_directory_path() / "smarttaxi-sweepkill-XXXXXX").string();
  ASSERT_NE(mkdtemp(templ.data()), nullptr);
  const fs::path tmp = templ;
  const fs::path log = tmp / "log.txt";

  // The uninterrupted sweep, and how long it takes (to choose kill moments inside it).
  const auto t0 = Clock::now();
  ASSERT_EQ(run_cli_to_end(sweep_args(tmp / "ref", tmp / "ref.db"), log), 0) << read_file(log);
  const auto full = std::chrono::duration_cast<std::chrono::microseconds>(Clock::now() - t0);
  const std::string ref_results = without_last_column(read_file(tmp / "ref" / "results.csv"));
  const std::string ref_points = without_last_column(read_file(tmp / "ref" / "points.csv"));
  std::map<std::string, std::string> ref;
  {
    Store store(tmp / "ref.db");
    for (const RunRecord& r : store.list_runs(kGroup)) {
      ASSERT_EQ(r.status, "finished");
      ref[r.name] = run_fingerprint(store, r);
    }
  }
  ASSERT_EQ(ref.size(), kRuns);

  KillMoments moments(20261215, full);
  long kills = 0, reruns = 0, done_rounds = 0, partial_kills = 0;
  const auto start = Clock::now();
  for (long r = 0; kills < rounds && r < 3 * rounds + 3; ++r) {
    if (Clock::now() - start > std::chrono::seconds(budget_s)) break;
    const fs::path out = tmp / fmt::format("out{}", r);
    const fs::path db = tmp / fmt::format("sweep{}.db", r);
    int status = 0;
    std::map<std::string, Finished> before;
    bool killed = run_cli_maybe_killed(sweep_args(out, db), log, moments, true, true, status);
    bool finished = !killed;
    if (!killed) {
      ASSERT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0) << "round " << r << ": " << read_file(log);
    }
    for (int attempt = 0; !finished && attempt < 20; ++attempt) {
      ++kills;
      const auto now = check_store(db, ref, fmt::format("round {} after kill {}", r, attempt));
      partial_kills += !now.empty() && now.size() < kRuns;
      // Nothing finished is lost, and nothing finished is run again.
      for (const auto& [name, f] : before) {
        ASSERT_TRUE(now.count(name)) << "round " << r << ": finished run " << name << " lost";
        EXPECT_EQ(now.at(name).id, f.id) << "round " << r << ": finished run " << name << " was run again";
        EXPECT_EQ(now.at(name).finished_at, f.finished_at) << "round " << r << ": " << name;
      }
      before = now;
      // The same command again, killed again half the time (at most 3 times).
      ++reruns;
      const fs::path run_log = tmp / fmt::format("rerun{}-{}.txt", r, attempt);
      const bool kill_again = attempt < 3 && moments.coin();
      killed = run_cli_maybe_killed(sweep_args(out, db), run_log, moments, kill_again, false, status);
      if (!killed) {
        ASSERT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0) << "round " << r << ": " << read_file(run_log);
        // It took every run finished before it from the store.
        const std::string text = read_file(run_log);
        EXPECT_NE(text.find(fmt::format("({} done in all, {} taken from the store)", kRuns, before.size())),
                  std::string::npos)
            << "round " << r << ": expected " << before.size() << " runs taken from the store: " << text;
        finished = true;
      }
    }
    ASSERT_TRUE(finished) << "round " << r;
    const auto final_runs = check_store(db, ref, fmt::format("round {} at the end", r));
    ASSERT_EQ(final_runs.size(), kRuns) << "round " << r;
    for (const auto& [name, f] : before) {
      EXPECT_EQ(final_runs.at(name).id, f.id) << "round " << r << ": finished run " << name << " was run again";
    }
    EXPECT_EQ(without_last_column(read_file(out / "results.csv")), ref_results) << "round " << r;
    EXPECT_EQ(without_last_column(read_file(out / "points.csv")), ref_points) << "round " << r;
    if (::testing::Test::HasFailure()) break;
    ++done_rounds;
  }
  std::printf("sweep kill-and-resume: %ld rounds, %ld SIGKILLs (%ld with some runs finished and some not), %ld "
              "re-runs (uninterrupted sweep of %zu runs %.2f s, kill window at the end %.2f s)\n",
              done_rounds, kills, partial_kills, reruns, kRuns, static_cast<double>(full.count()) / 1e6,
              moments.window_seconds());
  RecordProperty("kills", static_cast<int>(kills));
  EXPECT_GE(done_rounds, std::min(rounds, 1L));
  EXPECT_GT(kills, 0);
  std::error_code ec;
  if (!::testing::Test::HasFailure()) fs::remove_all(tmp, ec);
}

}  // namespace
}  // namespace smarttaxi::test
