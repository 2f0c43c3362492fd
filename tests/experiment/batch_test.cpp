#include "smarttaxi/batch.hpp"

#include <gtest/gtest.h>

#include <cmath>

#include <unistd.h>

#include <filesystem>
#include <functional>

#include <fmt/format.h>

#include "smarttaxi/agents/presets.hpp"
#include "smarttaxi/error.hpp"
#include "smarttaxi/run_folder.hpp"
#include "smarttaxi/session.hpp"
#include "smarttaxi/store.hpp"

namespace smarttaxi {
namespace {

std::vector<BatchRun> small_batch() {
  std::vector<BatchRun> runs;
  for (const std::string a : {"sarsa", "dyna-q", "q-learning"}) {
    for (std::uint64_t seed = 0; seed < 3; ++seed) {
      BatchRun r;
      const Preset p = tuned_preset(a);
      r.config.agent = p.agent;
      r.config.train = p.train;
      r.config.agent.planning_steps = 5;
      r.config.train.episodes = 40;
      r.config.train.env_seed = seed;
      r.config.train.agent_seed = seed;
      r.name = fmt::format("t/{}-{}", a, seed);
      r.label = a;
      runs.push_back(r);
    }
  }
  return runs;
}

TEST(Batch, ResultsDoNotDependOnTheNumberOfWorkers) {
  const auto runs = small_batch();
  BatchOptions one;
  one.jobs = 1;
  one.keep_returns = true;
  BatchOptions three = one;
  three.jobs = 3;
  const auto a = run_batch(runs, one, nullptr);
  const auto b = run_batch(runs, three, nullptr);
  ASSERT_EQ(a.size(), runs.size());
  for (std::size_t i = 0; i < runs.size(); ++i) {
    EXPECT_TRUE(a[i].done && b[i].done);
    EXPECT_EQ(a[i].curve.means, b[i].curve.means) << runs[i].name;
    EXPECT_EQ(a[i].exact_return, b[i].exact_return) << runs[i].name;
    EXPECT_EQ(a[i].first_optimal_episode, b[i].first_optimal_episode) << runs[i].name;
  }
  // Different seeds give different runs (the test would pass trivially otherwise).
  EXPECT_NE(a[0].curve.means, a[1].curve.means);
}

// An empty temporary folder for a store, unique to this process.
std::filesystem::path fresh_dir(const char* tag) {
  const auto dir = std::filesystem::temp_directory_path() / fmt::format("{}-{}", tag, ::getpid());
  std::filesystem::remove_all(dir);
  return dir;
}

// Options of a batch written to a store, in group "t".
BatchOptions store_options(int jobs) {
  BatchOptions o;
  o.jobs = jobs;
  o.group = "t";
  return o;
}

TEST(Batch, AStoredRunOfTheSameNameButAnotherConfigIsRefusedNotReused) {
  const auto dir = fresh_dir("st-batch-cfg");
  {
    Store store(dir / "s.db");
    auto runs = small_batch();
    runs.resize(2);
    const BatchOptions o = store_options(1);
    const auto first = run_batch(runs, o, &store);
    auto changed = runs;
    changed[1].config.train.start_order =
        runs[1].config.train.start_order == StartOrder::shuffled ? StartOrder::env : StartOrder::shuffled;
    try {
      (void)run_batch(changed, o, &store);
      ADD_FAILURE() << "a run of another config was taken from the store";
    } catch (const Error& e) {
      const std::string msg = e.what();
      EXPECT_NE(msg.find(runs[1].name), std::string::npos) << msg;
      EXPECT_NE(msg.find("another config"), std::string::npos) << msg;
    }
    EXPECT_EQ(store.list_runs("t").size(), runs.size());  // nothing added or lost
    const auto again = run_batch(runs, o, &store);  // the same config is still taken
    EXPECT_TRUE(again[0].skipped && again[1].skipped);
    EXPECT_EQ(again[1].exact_return, first[1].exact_return);
  }
  std::filesystem::remove_all(dir);
}

// The store's rows of a batch (written by the batch's own writer thread while the workers go
// on training) are, field by field, the records of the same run trained alone.
TEST(Batch, TheStoreHoldsTheRowsOfEachRunTrainedAlone) {
  const auto dir = fresh_dir("st-batch-rows");
  {
    std::filesystem::create_directories(dir);
    Store store(dir / "s.db");
    const auto runs = small_batch();
    (void)run_batch(runs, store_options(2), &store);
    std::size_t trips = 0;
    for (const BatchRun& run : runs) {
      std::vector<EpisodeRow> want_e;
      std::vector<TripRow> want_t;
      TrainingSession s(run.config);
      s.run(run.config.train.episodes, [&](const EpisodeMetrics& m) {
        want_e.push_back(episode_row(m));
        for (const TripRecord& t : s.meter().episode_trips()) want_t.push_back(trip_row(t));
      });
      const auto rec = store.find_run(run.name);
      ASSERT_TRUE(rec.has_value()) << run.name;
      EXPECT_EQ(rec->status, "finished");
      const std::vector<EpisodeRow> got_e = store.episodes(rec->id);
      const std::vector<TripRow> got_t = store.trips(rec->id);
      ASSERT_EQ(got_e.size(), want_e.size()) << run.name;
      for (std::size_t k = 0; k < got_e.size(); ++k) {
        const EpisodeRow &g = got_e[k], &w = want_e[k];
        EXPECT_TRUE(g.episode == w.episode && g.ret == w.ret && g.steps == w.steps && g.penalties == w.penalties &&
                    g.success == w.success && g.truncated == w.truncated && g.epsilon == w.epsilon &&
                    g.fare == w.fare && g.income == w.income && g.weather == w.weather)
            << run.name << " episode " << k;
      }
      ASSERT_EQ(got_t.size(), want_t.size()) << run.name;
      for (std::size_t k = 0; k < got_t.size(); ++k) {
        const TripRow &g = got_t[k], &w = want_t[k];
        EXPECT_TRUE(g.episode == w.episode && g.pickup_step == w.pickup_step && g.dropoff_step == w.dropoff_step &&
                    g.origin == w.origin && g.destination == w.destination &&
                    g.original_destination == w.original_destination && g.cells == w.cells &&
                    g.steps_on_board == w.steps_on_board && g.fare == w.fare && g.weather == w.weather)
            << run.name << " trip " << k;
      }
      trips += got_t.size();
    }
    EXPECT_GT(trips, 100U);  // the trips were compared, not only empty lists
  }
  std::filesystem::remove_all(dir);
}

// The batch's writer gathers a few milliseconds of writes into one commit, not the whole batch:
// another connection sees a run as running while it trains, and a finished run while the batch
// goes on. (The worker waits for it between episodes, at most 10 s in all; a writer that held
// its writes until the end fails the test.)
TEST(Batch, AnotherConnectionSeesARunWhileItTrainsAndOnceItFinished) {
  const auto dir = fresh_dir("st-batch-visible");
  {
    std::filesystem::create_directories(dir);
    Store store(dir / "s.db");
    Store other(dir / "s.db");
    auto runs = small_batch();
    runs.resize(2);
    runs[0].config.train.episodes = 200;
    BatchOptions o = store_options(1);
    auto seen = [&](const std::string& name, const char* status) {
      const auto r = other.find_run(name);
      return r.has_value() && r->status == status;
    };
    auto wait_for = [&](const std::function<bool()>& done, int ms) {
      for (int k = 0; k < ms && !done(); ++k) ::usleep(1000);
      return done();
    };
    int calls = 0;
    bool running_seen = false, finished_seen = false;
    o.stop_requested = [&] {
      // Called before each run and after each episode (one job: run 0, then run 1).
      if (++calls >= 2 && !running_seen && calls < 2 + 200) {
        running_seen = wait_for([&] { return seen(runs[0].name, "running"); }, 50);
      }
      return false;
    };
    const auto results = run_batch(runs, o, &store, [&](std::size_t i) {
      if (i == 0) finished_seen = wait_for([&] { return seen(runs[0].name, "finished"); }, 10000);
    });
    EXPECT_TRUE(results[0].done && results[1].done);
    EXPECT_TRUE(running_seen) << "run 0 was never seen running while it trained";
    EXPECT_TRUE(finished_seen) << "run 0 was not seen finished while run 1 trained";
    EXPECT_EQ(other.find_run(runs[1].name)->status, "finished");
  }
  std::filesystem::remove_all(dir);
}

TEST(Batch, FinishedRunsInTheStoreAreSkipped) {
  const auto dir = fresh_dir("st-batch");
  {
    Store store(dir / "s.db");
    auto runs = small_batch();
    runs.resize(4);
    const BatchOptions o = store_options(2);
    const auto first = run_batch(runs, o, &store);
    const auto again = run_batch(runs, o, &store);
    for (std::size_t i = 0; i < runs.size(); ++i) {
      EXPECT_FALSE(first[i].skipped);
      EXPECT_TRUE(again[i].skipped);
      EXPECT_EQ(again[i].exact_return, first[i].exact_return);
      EXPECT_EQ(again[i].first_optimal_episode, first[i].first_optimal_episode);
    }
    EXPECT_EQ(store.list_runs("t").size(), runs.size());
    // Shards: each runs its part; together they cover the batch.
    auto more = small_batch();
    for (auto& r : more) r.name = "u/" + r.name;
    BatchOptions s0 = o, s1 = o;
    s0.group = s1.group = "u";
    s0.shard_count = s1.shard_count = 2;
    s1.shard_index = 1;
    const auto part0 = run_batch(more, s0, &store);
    std::size_t done0 = 0;
    for (const auto& r : part0) done0 += r.done ? 1 : 0;
    EXPECT_EQ(done0, (more.size() + 1) / 2);
    const auto part1 = run_batch(more, s1, &store);
    for (const auto& r : part1) EXPECT_TRUE(r.done);
    BatchOptions bad = o;
    bad.shard_index = 2;
    bad.shard_count = 2;
    EXPECT_THROW(run_batch(more, bad, &store), Error);
  }
  std::filesystem::remove_all(dir);
}

TEST(Batch, MedianIntervalUsesOrderStatistics) {
  std::vector<double> v;
  for (int i = 1; i <= 30; ++i) v.push_back(i);
  const MedianCi m = median_ci(v);
  EXPECT_DOUBLE_EQ(m.median, 15.5);
  // n = 30: P(Binomial(30, 1/2) <= 9) = 0.0214 <= 2.5% < P(<= 10): the interval is [x(10), x(21)].
  EXPECT_DOUBLE_EQ(m.lo, 10);
  EXPECT_DOUBLE_EQ(m.hi, 21);
  const MedianCi small = median_ci({3, 1, 2});
  EXPECT_DOUBLE_EQ(small.median, 2);
  EXPECT_DOUBLE_EQ(small.lo, 1);
  EXPECT_DOUBLE_EQ(small.hi, 3);
  EXPECT_DOUBLE_EQ(quantile({0, 10}, 0.25), 2.5);
  // Many seeds: 0.5^n underflowed from n = 1075 on and the interval came out as [max, min]. The
  // order statistics k of scipy.stats.binom (the largest k with cdf(k - 1) <= 2.5%):
  for (const auto& [n, k] : {std::pair<int, int>{1074, 505}, {1075, 505}, {2000, 956}, {10000, 4902}}) {
    std::vector<double> w;
    for (int i = 1; i <= n; ++i) w.push_back(i);
    const MedianCi big = median_ci(w);
    EXPECT_DOUBLE_EQ(big.lo, k) << n;
    EXPECT_DOUBLE_EQ(big.hi, n - k + 1) << n;
  }
}

TEST(Batch, MedianCountsRunsBeyondTheBudget) {
  // Runs that never reached the optimum enter as +inf: the median is over every seed.
  const double inf = HUGE_VAL;
  EXPECT_DOUBLE_EQ(median_ci({900, 950, 1000, inf, inf}).median, 1000);
  EXPECT_TRUE(std::isinf(median_ci({900, 950, inf, inf, inf}).median));
  EXPECT_TRUE(std::isinf(median_ci({900, 950, inf, inf}).median));  // between 950 and inf: beyond
  EXPECT_DOUBLE_EQ(quantile({5, inf}, 0.0), 5);                      // not inf * 0 = NaN
  EXPECT_DOUBLE_EQ(quantile({5, 5, inf}, 0.5), 5);
}

// A stored summary (the store's summary_json) read back: the fields it names, no income per trip
// without trips, and a whole number written as a float refused in one line (1e300 would overflow
// the integer: undefined behaviour before).
TEST(BatchResultFromSummary, ReadsTheFieldsAndRefusesAFloatWhereAWholeNumberIs) {
  const std::string summary = R"({"exact_evaluation": {"greedy_mean_return": 7.5, "optimal_mean_return": 8.25, "optimal": false},
    "first_optimal_episode": -1, "steps_to_optimal": -1, "mean_return": -120.5, "last100_mean_return": -99.0,
    "total_steps": 4321, "income": {"net": 12.5, "trips": 3, "net_per_trip": 4.25}, "train_seconds": 0.5})";
  const BatchResult r = batch_result_from_summary(summary);
  EXPECT_TRUE(r.done && r.skipped);
  EXPECT_EQ(r.exact_return, 7.5);
  EXPECT_EQ(r.optimum, 8.25);
  EXPECT_FALSE(r.optimal);
  EXPECT_EQ(r.total_steps, 4321);
  EXPECT_EQ(r.mean_return, -120.5);
  EXPECT_EQ(r.last100_mean_return, -99.0);
  EXPECT_EQ(r.net_income, 12.5);
  EXPECT_EQ(r.net_per_trip, 4.25);
  std::string no_trips = summary;
  no_trips.replace(no_trips.find("\"trips\": 3"), 10, "\"trips\": 0");
  EXPECT_TRUE(std::isnan(batch_result_from_summary(no_trips).net_per_trip));
  for (const char* bad : {"1e300", "4321.5"}) {
    std::string s = summary;
    s.replace(s.find("4321"), 4, bad);
    try {
      (void)batch_result_from_summary(s);
      ADD_FAILURE() << bad << " accepted";
    } catch (const Error& e) {
      EXPECT_STREQ(e.what(), "a run summary's field 'total_steps' is not a whole number");
    }
  }
}


// A learning curve keeps at most kMaxPoints points whatever the episodes: up to that many each
// point is one episode's return; beyond, the mean of `bin` consecutive ones (the last bin shorter).
TEST(Batch, TheLearningCurveIsBoundedAndItsPointsAreTheMeansOfTheirEpisodes) {
  ReturnCurve small(2000);
  for (int e = 0; e < 2000; ++e) small.add(static_cast<double>(e % 7));
  small.finish();
  ASSERT_EQ(small.bin, 1);
  ASSERT_EQ(small.means.size(), 2000U);
  EXPECT_EQ(small.means[9], 2.0);

  const std::int64_t n = 1'000'001;  // bin ceil(n / 2000) = 501; 1997 points, the last of 5 episodes
  ReturnCurve big(n);
  for (std::int64_t e = 0; e < n; ++e) big.add(static_cast<double>(e));
  big.finish();
  EXPECT_EQ(big.bin, 501);
  ASSERT_EQ(big.means.size(), 1997U);
  EXPECT_LE(static_cast<std::int64_t>(big.means.size()), ReturnCurve::kMaxPoints);
  EXPECT_DOUBLE_EQ(big.means[0], 250.0);                        // mean of 0..500
  EXPECT_DOUBLE_EQ(big.means[1], 501.0 + 250.0);                // mean of 501..1001
  EXPECT_DOUBLE_EQ(big.means.back(), (999'996.0 + 1'000'000.0) / 2);  // 999996..1000000
}

}  // namespace
}  // namespace smarttaxi
