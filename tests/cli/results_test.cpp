// What the commands write, checked against an independent source: the store's rows against the
// run's own files read back (metrics.csv, trips.csv, summary.json), the compare and sweep tables
// recomputed from the stored summaries, what sweep --top, --random and --heatmap choose, the
// plots of train, report, sweep and play read back, and report on a damaged summary.json.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <set>
#include <sstream>
#include <string>
#include <vector>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "smarttaxi/store.hpp"
#include "support/cli.hpp"
#include "support/csv.hpp"
#include "support/image.hpp"
#include "support/scratch.hpp"

namespace smarttaxi::test {
namespace {

namespace fs = std::filesystem;
using Row = std::map<std::string, std::string>;

std::vector<std::string> lines_of(const std::string& text) {
  std::vector<std::string> out;
  std::istringstream in(text);
  for (std::string l; std::getline(in, l);) out.push_back(l);
  return out;
}

// A CSV file (no commas inside fields; quotes around a field dropped) as rows by header name.
std::vector<Row> read_csv(const fs::path& path) {
  const std::vector<std::string> ls = lines_of(read_file_bytes(path.string()));
  std::vector<Row> rows;
  if (ls.empty()) return rows;
  std::vector<std::string> head;
  for (std::string_view h : split_csv_line(ls[0])) head.emplace_back(h);
  for (std::size_t i = 1; i < ls.size(); ++i) {
    const auto f = split_csv_line(ls[i]);
    EXPECT_EQ(f.size(), head.size()) << path << " line " << i + 1;
    Row r;
    for (std::size_t k = 0; k < head.size() && k < f.size(); ++k) {
      std::string v(f[k]);
      if (v.size() >= 2 && v.front() == '"' && v.back() == '"') v = v.substr(1, v.size() - 2);
      r[head[k]] = v;
    }
    rows.push_back(std::move(r));
  }
  return rows;
}

double num(const Row& r, const std::string& k) { return parse_double(r.at(k)); }
long long integer(const Row& r, const std::string& k) { return parse_int(r.at(k)); }

nlohmann::json read_json(const fs::path& p) { return nlohmann::json::parse(read_file_bytes(p.string())); }

// The median as the batch tables define it (linear between the two middle values).
double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  const std::size_t n = v.size();
  return n % 2 ? v[n / 2] : (v[n / 2 - 1] + v[n / 2]) / 2;
}

class ResultsCliTest : public ::testing::Test {
 protected:
  CliResult run(const std::string& args) const {
    return run_cli_redirected(args, "/dev/null", (dir_ / "stdout").string(), (dir_ / "stderr").string());
  }
  fs::path db() const { return dir_ / "store.db"; }
  std::string in_dir(const std::string& name) const { return "'" + (dir_ / name).string() + "'"; }
  ScratchDir scratch_{"smarttaxi-results"};
  const fs::path& dir_ = scratch_.path();
};

TEST_F(ResultsCliTest, StoredRowsEqualTheRunFilesTheyComeFrom) {
  // The weather env with every action allowed: trips, penalties and weathers all occur.
  const CliResult r = run("train --algo q-learning --weather --explore all --exploit all --episodes 120 --seed 3 --out " +
                          in_dir("run") + " --db " + in_dir("store.db") + " -q --no-plots");
  ASSERT_EQ(r.status, 0) << r.err;
  const fs::path run_dir = dir_ / "run";
  const std::vector<Row> metrics = read_csv(run_dir / "metrics.csv");
  const std::vector<Row> trips = read_csv(run_dir / "trips.csv");
  const nlohmann::json summary = read_json(run_dir / "summary.json");
  ASSERT_EQ(metrics.size(), 120U);
  ASSERT_GT(trips.size(), 3U) << "the test needs trips";

  Store store(db());
  const std::vector<RunRecord> runs = store.list_runs();
  ASSERT_EQ(runs.size(), 1U);
  const RunRecord& rec = runs[0];
  EXPECT_EQ(rec.status, "finished");
  EXPECT_EQ(rec.kind, "train");
  EXPECT_EQ(rec.algo, summary.at("algo").get<std::string>());
  EXPECT_EQ(rec.seed, std::to_string(summary.at("env_seed").get<long long>()));
  EXPECT_EQ(nlohmann::json::parse(rec.summary_json), summary);
  EXPECT_DOUBLE_EQ(rec.wall_seconds, summary.at("train_seconds").get<double>());

  const std::vector<EpisodeRow> eps = store.episodes(rec.id);
  ASSERT_EQ(eps.size(), metrics.size());
  std::set<std::string> weathers;
  long long penalties = 0;
  double ret_sum = 0;
  for (std::size_t i = 0; i < eps.size(); ++i) {
    const Row& m = metrics[i];
    const EpisodeRow& e = eps[i];
    EXPECT_EQ(e.episode, integer(m, "episode")) << i;
    EXPECT_EQ(e.ret, num(m, "return")) << i;
    EXPECT_EQ(e.steps, integer(m, "steps")) << i;
    EXPECT_EQ(e.penalties, integer(m, "penalties")) << i;
    EXPECT_EQ(e.success, integer(m, "success") == 1) << i;
    EXPECT_EQ(e.truncated, integer(m, "truncated") == 1) << i;
    EXPECT_EQ(e.epsilon, num(m, "epsilon")) << i;
    EXPECT_NEAR(e.fare, num(m, "fare"), 1e-9) << i;
    EXPECT_NEAR(e.income, num(m, "income"), 1e-9) << i;
    EXPECT_EQ(e.weather, m.at("weather")) << i;
    weathers.insert(e.weather);
    penalties += e.penalties;
    ret_sum += e.ret;
  }
  EXPECT_GT(penalties, 0);
  EXPECT_GT(weathers.size(), 1U);
  // summary.json's totals are those of metrics.csv and trips.csv.
  EXPECT_EQ(summary.at("penalties").get<long long>(), penalties);
  EXPECT_EQ(summary.at("episodes").get<long long>(), 120);
  EXPECT_NEAR(summary.at("mean_return").get<double>(), ret_sum / 120.0, 1e-9);
  EXPECT_EQ(summary.at("income").at("trips").get<long long>(), static_cast<long long>(trips.size()));

  const std::vector<TripRow> st = store.trips(rec.id);
  ASSERT_EQ(st.size(), trips.size());
  double fares = 0;
  for (std::size_t i = 0; i < st.size(); ++i) {
    const Row& t = trips[i];
    const TripRow& s = st[i];
    EXPECT_EQ(s.episode, integer(t, "episode")) << i;
    EXPECT_EQ(s.pickup_step, integer(t, "pickup_step")) << i;
    EXPECT_EQ(s.dropoff_step, integer(t, "dropoff_step")) << i;
    EXPECT_EQ(s.origin, t.at("origin")) << i;
    EXPECT_EQ(s.destination, t.at("destination")) << i;
    EXPECT_EQ(s.original_destination, t.at("original_destination")) << i;
    EXPECT_EQ(s.cells, integer(t, "cells_driven")) << i;
    EXPECT_EQ(s.steps_on_board, integer(t, "steps_on_board")) << i;
    EXPECT_NEAR(s.fare, num(t, "fare"), 1e-9) << i;
    EXPECT_EQ(s.weather, t.at("dropoff_weather")) << i;
    // The tariff's own rule (0.70 a cell driven, 0.70 a minute aboard without moving): the
    // counts are in their columns (the store's rows are read from this file, so cannot tell).
    EXPECT_NEAR(num(t, "distance"), 0.70 * static_cast<double>(integer(t, "cells_driven")), 1e-9) << i;
    EXPECT_NEAR(num(t, "time"), 0.70 * static_cast<double>(integer(t, "idle_steps")), 1e-9) << i;
    fares += num(t, "fare");
  }
  EXPECT_NEAR(summary.at("income").at("fare").get<double>(), fares, 1e-6);
}

TEST_F(ResultsCliTest, ReportOnASummaryLackingAKeyIsOneLineNamingFileAndKey) {
  // 150 episodes: the mean and the last-100 mean differ, so report.csv cannot swap them unseen.
  const CliResult t = run("train --algo sarsa --episodes 150 --out " + in_dir("run") + " --no-db -q --no-plots");
  ASSERT_EQ(t.status, 0) << t.err;
  const fs::path file = dir_ / "run" / "summary.json";
  const nlohmann::json whole = read_json(file);
  ASSERT_NE(whole.at("mean_return").get<double>(), whole.at("last100_mean_return").get<double>());
  const std::string report = "report " + in_dir("run") + " --no-plots --out " + in_dir("rep");

  // Intact: report.csv's numbers are summary.json's.
  const CliResult ok = run(report);
  ASSERT_EQ(ok.status, 0) << ok.err;
  const std::vector<Row> rep = read_csv(dir_ / "rep" / "report.csv");
  ASSERT_EQ(rep.size(), 1U);
  EXPECT_EQ(num(rep[0], "mean_return"), whole.at("mean_return").get<double>());
  EXPECT_EQ(num(rep[0], "last100_mean_return"), whole.at("last100_mean_return").get<double>());
  EXPECT_EQ(num(rep[0], "exact_return"), whole.at("exact_evaluation").at("greedy_mean_return").get<double>());
  EXPECT_EQ(num(rep[0], "gap"), whole.at("exact_evaluation").at("gap").get<double>());
  EXPECT_EQ(num(rep[0], "net_income"), whole.at("income").at("net").get<double>());
  EXPECT_EQ(integer(rep[0], "episodes"), whole.at("episodes").get<long long>());

  const std::vector<std::vector<std::string>> keys = {
      {"exact_evaluation", "gap"}, {"episodes"}, {"income", "net"}, {"algo"}, {"exact_evaluation", "optimal"}};
  for (const auto& k : keys) {
    nlohmann::json s = whole;
    std::string name = k[0];
    if (k.size() == 1) {
      s.erase(k[0]);
    } else {
      s[k[0]].erase(k[1]);
      name += "." + k[1];
    }
    {
      std::ofstream out(file, std::ios::binary | std::ios::trunc);
      out << s.dump(2);
    }
    const CliResult r = run(report);
    expect_one_line_error(r, file.string() + " lacks the key '" + name + "'");
    EXPECT_TRUE(r.out.empty()) << "nothing printed before the error: " << r.out;
  }
  {  // A value of the wrong type.
    nlohmann::json s = whole;
    s["episodes"] = "many";
    std::ofstream(file, std::ios::binary | std::ios::trunc) << s.dump(2);
    const CliResult r = run(report);
    expect_one_line_error(r, "'episodes' has a value of the wrong type");
    EXPECT_TRUE(r.out.empty()) << r.out;
  }
  for (const char* episodes : {"1e300", "5.5"}) {  // a whole number written as a float (1e300 overflows a long)
    nlohmann::json s = whole;
    s["episodes"] = std::stod(episodes);
    std::ofstream(file, std::ios::binary | std::ios::trunc) << s.dump(2);
    const CliResult r = run(report);
    expect_one_line_error(r, "'episodes' has a value of the wrong type");
    EXPECT_TRUE(r.out.empty()) << r.out;
  }
}

TEST_F(ResultsCliTest, ReportOnACutOrGarbledMetricsFileIsOneLine) {
  // A metrics.csv cut short (a copy that stopped) or with bytes overwritten is an error, not a
  // learning curve that ends early beside a table that counts every episode.
  const CliResult t = run("train --algo sarsa --episodes 150 --out " + in_dir("run") + " --no-db -q --no-plots");
  ASSERT_EQ(t.status, 0) << t.err;
  const fs::path metrics = dir_ / "run" / "metrics.csv";
  const std::string whole = test::read_file_bytes(metrics.string());
  const std::string report = "report " + in_dir("run") + " --no-plots --out " + in_dir("rep");
  const std::size_t cut = whole.find('\n', whole.size() / 2) + 1;  // whole rows: 75-odd episodes left
  std::ofstream(metrics, std::ios::binary | std::ios::trunc) << whole.substr(0, cut);
  CliResult r = run(report);
  expect_one_line_error(r, "episodes, its summary.json 150: the file is cut short");
  EXPECT_TRUE(r.out.empty()) << r.out;
  std::string garbled = whole;
  garbled.replace(whole.size() / 2, 2, "x,");
  std::ofstream(metrics, std::ios::binary | std::ios::trunc) << garbled;
  r = run(report);
  expect_one_line_error(r, "not a");
  EXPECT_TRUE(r.out.empty()) << r.out;
  std::ofstream(metrics, std::ios::binary | std::ios::trunc) << whole;
  EXPECT_EQ(run(report).status, 0);
  // An --out that cannot be a folder is refused before the table is printed.
  r = run("report " + in_dir("run") + " --no-plots --out " + in_dir("run") + "/config.toml");
  expect_one_line_error(r, "config.toml");
  EXPECT_TRUE(r.out.empty()) << r.out;
}

constexpr std::uint32_t kWhite = 0xffffff;
constexpr std::uint32_t kBlue = 0x1f77b4;  // first series (src/io/plot.cpp)
constexpr std::uint32_t kRed = 0xd62728;   // second series

void expect_plot(const fs::path& png, int w, int h, int series) {
  SCOPED_TRACE(png.string());
  ASSERT_TRUE(fs::exists(png));
  const Rgb img = read_png(png.string());
  EXPECT_EQ(img.width, w);
  EXPECT_EQ(img.height, h);
  EXPECT_EQ(img.at(0, 0), kWhite);
  EXPECT_GT(img.count_not(kWhite), static_cast<std::size_t>(w) * static_cast<std::size_t>(h) / 100U) << "blank";
  EXPECT_GT(img.count(kBlue, 8), 100U) << "first series";
  if (series >= 2) {
    EXPECT_GT(img.count(kRed, 8), 100U) << "second series";
  }
  // The command that made it, in grey type in the top 16 pixels (the picture 16 px taller for it).
  std::size_t grey = 0;
  for (int y = 0; y < 16; ++y) {
    for (int x = 0; x < w; ++x) {
      const std::uint32_t c = img.at(x, y);
      grey += c != kWhite && ((c >> 16) & 0xff) == ((c >> 8) & 0xff) && ((c >> 8) & 0xff) == (c & 0xff) ? 1 : 0;
    }
  }
  EXPECT_GT(grey, 100U) << "the command at the top";
}

TEST_F(ResultsCliTest, TrainReportAndPlayDrawTheirPictures) {
  const CliResult t = run("train --algo q-learning --episodes 3000 --seed 1 --out " + in_dir("run") + " --no-db -q");
  ASSERT_EQ(t.status, 0) << t.err;
  // 600 px, and 16 more for the command at the top.
  for (const char* f : {"steps.png", "income.png"}) expect_plot(dir_ / "run" / f, 1000, 616, 2);
  // The learning curve's key has four entries (returns, their moving average, the exact curve, the
  // optimum) in two rows: the picture is one row (18 px) taller.
  expect_plot(dir_ / "run" / "learning_curve.png", 1000, 634, 2);
  const CliResult rep = run("report " + in_dir("run") + " --out " + in_dir("rep"));
  ASSERT_EQ(rep.status, 0) << rep.err;
  expect_plot(dir_ / "rep" / "learning_curves.png", 1000, 616, 1);

  // A --gif or --png where nothing can be made (/proc, even for root) is refused before playing:
  // the episodes were shown, then the write failed.
  for (const char* bad : {" --gif /proc/smart-taxi.gif", " --png /proc/smart-taxi-frames"}) {
    const CliResult b = run("play " + in_dir("run") + " --episodes 1 --quiet" + bad);
    expect_one_line_error(b, "cannot write in /proc");
    EXPECT_TRUE(b.out.empty()) << b.out;
  }
  // play --gif: one frame per state shown, the reset included (steps + 1 per episode).
  const CliResult p = run("play " + in_dir("run") + " --episodes 2 --quiet --gif " + in_dir("e.gif"));
  ASSERT_EQ(p.status, 0) << p.err;
  int frames = 0;
  for (const std::string& l : lines_of(p.out)) {
    const auto at = l.find(" steps");
    const auto in = l.rfind(" in ", at);
    if (l.rfind("episode ", 0) == 0 && at != std::string::npos && in != std::string::npos) {
      frames += std::stoi(l.substr(in + 4, at - in - 4)) + 1;
    }
  }
  ASSERT_GT(frames, 2) << p.out;
  EXPECT_NE(p.out.find(fmt::format("({} frames)", frames)), std::string::npos) << p.out;
  EXPECT_EQ(gif_frame_count((dir_ / "e.gif").string()), frames);
  // The first frame is a reset: an empty (yellow) taxi and a waiting (blue) passenger; the
  // trained policy delivers, so some frame shows the taxi green with the passenger aboard.
  ASSERT_LE(frames, 64) << "a trained policy delivers in a few steps";
  const std::vector<Rgb> shown = read_gif_frames((dir_ / "e.gif").string(), 64);
  ASSERT_EQ(shown.size(), static_cast<std::size_t>(frames));
  EXPECT_EQ(shown[0].width, 560);
  EXPECT_EQ(shown[0].height, 520);
  EXPECT_GT(shown[0].count(0xffcc00, 6), 300U);
  EXPECT_EQ(shown[0].count(0x2ca02c, 6), 0U);
  EXPECT_GT(shown[0].count(0x1f4fd6, 6), 50U);
  EXPECT_TRUE(std::any_of(shown.begin(), shown.end(), [](const Rgb& f) { return f.count(0x2ca02c, 6) > 300; }));
}

// The stored summaries of a group's finished runs, by label.
std::map<std::string, std::vector<nlohmann::json>> summaries_by_label(const fs::path& db, const std::string& group) {
  Store store(db);
  std::map<std::string, std::vector<nlohmann::json>> out;
  for (const RunRecord& r : store.list_runs(group)) {
    EXPECT_EQ(r.status, "finished") << r.name;
    out[r.label].push_back(nlohmann::json::parse(r.summary_json));
  }
  return out;
}

std::vector<double> field(const std::vector<nlohmann::json>& v, const char* a, const char* b = nullptr) {
  std::vector<double> out;
  for (const auto& j : v) out.push_back(b ? j.at(a).at(b).get<double>() : j.at(a).get<double>());
  return out;
}

// A group's table rows (summary.csv, points.csv) against the stored summaries of its runs.
void expect_group_rows_match_store(const std::vector<Row>& rows, const std::map<std::string, std::vector<nlohmann::json>>& by,
                                   std::size_t seeds) {
  ASSERT_EQ(rows.size(), by.size());
  for (const Row& row : rows) {
    SCOPED_TRACE(row.at("label"));
    const auto& runs = by.at(row.at("label"));
    ASSERT_EQ(runs.size(), seeds);
    EXPECT_EQ(integer(row, "seeds"), static_cast<long long>(seeds));
    const std::vector<double> ex = field(runs, "exact_evaluation", "greedy_mean_return");
    EXPECT_NEAR(num(row, "exact_return_median"), median(ex), 1e-9);
    // Fewer than 6 seeds: the interval is the range.
    EXPECT_NEAR(num(row, "exact_return_lo"), *std::min_element(ex.begin(), ex.end()), 1e-9);
    EXPECT_NEAR(num(row, "exact_return_hi"), *std::max_element(ex.begin(), ex.end()), 1e-9);
    EXPECT_NEAR(num(row, "last100_median"), median(field(runs, "last100_mean_return")), 1e-9);
    long long optimal = 0;
    for (const auto& j : runs) optimal += j.at("exact_evaluation").at("optimal").get<bool>() ? 1 : 0;
    EXPECT_EQ(integer(row, "optimal"), optimal);
  }
}

TEST_F(ResultsCliTest, CompareTableNumbersAreTheMediansOfTheStoredRuns) {
  const CliResult r = run("compare --algos sarsa,q-learning,expected-sarsa --seeds 3 --episodes 150 -j 2 --name cmp --out " +
                          in_dir("cmp") + " --db " + in_dir("store.db") + " -q --no-plots");
  ASSERT_EQ(r.status, 0) << r.err;
  const auto by = summaries_by_label(db(), "cmp");
  expect_group_rows_match_store(read_csv(dir_ / "cmp" / "summary.csv"), by, 3);
  // results.csv: one row per run, its exact return that of the run's stored summary.
  Store store(db());
  const std::vector<Row> res = read_csv(dir_ / "cmp" / "results.csv");
  ASSERT_EQ(res.size(), 9U);
  for (const Row& row : res) {
    const auto rec = store.find_run(row.at("name"));
    ASSERT_TRUE(rec.has_value()) << row.at("name");
    const nlohmann::json s = nlohmann::json::parse(rec->summary_json);
    EXPECT_EQ(num(row, "exact_return"), s.at("exact_evaluation").at("greedy_mean_return").get<double>());
    EXPECT_EQ(num(row, "mean_return"), s.at("mean_return").get<double>());
    EXPECT_EQ(row.at("algo"), s.at("algo").get<std::string>());
  }
  // The printed table: each label's line carries its median and range to 4 decimals.
  for (const auto& [label, runs] : by) {
    const std::vector<double> ex = field(runs, "exact_evaluation", "greedy_mean_return");
    const std::string want = fmt::format("{:.4f} [{:.4f}, {:.4f}]", median(ex), *std::min_element(ex.begin(), ex.end()),
                                         *std::max_element(ex.begin(), ex.end()));
    bool found = false;
    for (const std::string& l : lines_of(r.out)) {
      if (l.rfind(label + " ", 0) == 0) found = l.find(want) != std::string::npos;
    }
    EXPECT_TRUE(found) << label << " " << want << "\n" << r.out;
  }
}

// The labels of the table printed after "best N of M points".
std::vector<std::string> table_labels(const std::string& out) {
  std::vector<std::string> labels;
  bool in = false;
  for (const std::string& l : lines_of(out)) {
    if (l.rfind("best ", 0) == 0) {
      in = true;
      continue;
    }
    if (!in) continue;
    if (l.empty()) break;
    if (l.rfind("alpha=", 0) == 0) labels.push_back(l.substr(0, l.find("  ")));
  }
  return labels;
}

TEST_F(ResultsCliTest, SweepRanksTopAndHeatmapAxesFromTheStoredRuns) {
  const std::string grid = " --algo q-learning --alpha 0.1,0.5,0.9 --gamma 0.9,0.99 --seeds 2 --episodes 150 -j 2 -q --db " +
                           in_dir("store.db");
  const CliResult r = run("sweep" + grid + " --name sw --out " + in_dir("sw") + " --top 2 --heatmap alpha,gamma");
  ASSERT_EQ(r.status, 0) << r.err;
  const auto by = summaries_by_label(db(), "sw");
  ASSERT_EQ(by.size(), 6U);
  const std::vector<Row> points = read_csv(dir_ / "sw" / "points.csv");
  expect_group_rows_match_store(points, by, 2);
  // points.csv is the ranking: medians not increasing.
  for (std::size_t i = 1; i < points.size(); ++i) {
    EXPECT_GE(num(points[i - 1], "exact_return_median"), num(points[i], "exact_return_median")) << i;
  }
  // --top 2: the table shows the two best points by the recomputed median, best first.
  std::vector<std::pair<double, std::string>> ranked;
  for (const auto& [label, runs] : by) ranked.emplace_back(median(field(runs, "exact_evaluation", "greedy_mean_return")), label);
  std::sort(ranked.begin(), ranked.end(), [](const auto& a, const auto& b) { return a.first > b.first; });
  ASSERT_GT(ranked[1].first, ranked[2].first) << "the test needs a strict second best";
  EXPECT_EQ(table_labels(r.out), (std::vector<std::string>{ranked[0].second, ranked[1].second})) << r.out;
  EXPECT_NE(r.out.find("best 2 of 6 points"), std::string::npos) << r.out;

  // --heatmap A,B puts A on the x axis: 3 alphas make 3 columns of cells, 2 gammas make 2.
  const Rgb ag = read_png((dir_ / "sw" / "heatmap.png").string());
  EXPECT_EQ(columns_of_cells(ag, 80), 3);
  const CliResult r2 = run("sweep" + grid + " --name sw2 --out " + in_dir("sw2") + " --heatmap gamma,alpha");
  ASSERT_EQ(r2.status, 0) << r2.err;
  EXPECT_EQ(table_labels(r2.out).size(), 6U) << "the default --top 10 shows every point";
  const Rgb ga = read_png((dir_ / "sw2" / "heatmap.png").string());
  EXPECT_EQ(columns_of_cells(ga, 80), 2);
}

TEST_F(ResultsCliTest, SweepRandomDrawsItsPointsInsideTheRanges) {
  auto points_of = [&](const std::string& name, int seed) {
    const CliResult r = run(fmt::format("sweep --algo q-learning --alpha 0.2,0.8 --gamma 0.9,0.99 --random 5 --sweep-seed {} "
                                        "--seeds 1 --episodes 20 -j 2 -q --db {} --name {} --out {}",
                                        seed, in_dir("store.db"), name, in_dir(name)));
    EXPECT_EQ(r.status, 0) << r.err;
    EXPECT_FALSE(fs::exists(dir_ / name / "heatmap.png")) << "no heatmap for a random search";
    std::vector<std::pair<double, double>> pts;
    for (const Row& row : read_csv(dir_ / name / "results.csv")) pts.emplace_back(num(row, "alpha"), num(row, "gamma"));
    return pts;
  };
  const auto a = points_of("ra", 5);
  ASSERT_EQ(a.size(), 5U);
  std::set<std::pair<double, double>> distinct(a.begin(), a.end());
  EXPECT_EQ(distinct.size(), 5U);
  int off_grid = 0;
  for (const auto& [alpha, gamma] : a) {
    EXPECT_GE(alpha, 0.2);
    EXPECT_LE(alpha, 0.8);
    EXPECT_GE(gamma, 0.9);
    EXPECT_LE(gamma, 0.99);
    off_grid += (alpha != 0.2 && alpha != 0.8) ? 1 : 0;
  }
  EXPECT_GT(off_grid, 0) << "uniform in [min, max], not the listed values";
  EXPECT_EQ(points_of("rb", 5), a) << "the same --sweep-seed draws the same points";
  EXPECT_NE(points_of("rc", 6), a) << "another seed, other points";
}

}  // namespace
}  // namespace smarttaxi::test
