#include "smarttaxi/run_folder.hpp"

#include <nlohmann/json.hpp>

#include <fmt/format.h>

#include "smarttaxi/atomic_file.hpp"
#include "smarttaxi/binfile.hpp"
#include "smarttaxi/format.hpp"
#include "smarttaxi/plot.hpp"

namespace smarttaxi {

std::string tool_version() { return "smart-taxi 0.1.0"; }

namespace {

double dollars(Cents c) { return static_cast<double>(c) / 100.0; }

nlohmann::json totals_json(const IncomeTotals& t) {
  return {{"steps", t.steps},
          {"trips", t.trips},
          {"unpaid_trips", t.unpaid_trips},
          {"fare", dollars(t.fare)},
          {"cost", dollars(t.cost)},
          {"net", dollars(t.net())},
          // null without trips: there is no net income per trip to speak of (0 would read as break-even)
          {"net_per_trip", t.trips > 0 ? nlohmann::json(dollars(t.net()) / static_cast<double>(t.trips)) : nlohmann::json()},
          {"net_per_100_steps", t.net_per_100_steps() / 100.0}};
}

nlohmann::json exact_object(const Assessment& a) {
  nlohmann::json ex;
  ex["deterministic_env"] = a.deterministic;
  ex["optimal_mean_return"] = a.optimum;
  ex["greedy_mean_return"] = a.exact_return;
  ex["gap"] = a.gap;
  ex["starts"] = a.num_starts;
  if (a.deterministic) ex["optimal_starts"] = a.num_optimal;
  ex["optimal"] = a.optimal();
  return ex;
}

nlohmann::json income_object(const RunConfig& c, const RunSummary& s) {
  nlohmann::json inc = totals_json(s.income);
  if (c.env_kind != EnvKind::taxi) {
    for (int w = 0; w < kNumWeathers; ++w) {
      inc["by_weather"][weather_name(weather_from_index(w))] = totals_json(s.income_by_weather[static_cast<std::size_t>(w)]);
    }
  }
  return inc;
}

}  // namespace

std::string exact_evaluation_json(const Assessment& a) { return exact_object(a).dump(); }

std::string income_json(const RunConfig& config, const RunSummary& s) { return income_object(config, s).dump(); }

RunSummary summarize(const TrainingSession& session) {
  RunSummary s;
  const auto& eps = session.episodes();
  s.episodes = static_cast<std::int64_t>(eps.size());
  double sum = 0, last = 0, steps = 0, succ = 0;
  const std::size_t tail = std::min<std::size_t>(100, eps.size());
  for (std::size_t i = 0; i < eps.size(); ++i) {
    const EpisodeRecord& r = eps[i].rec;
    sum += r.ret;
    steps += r.steps;
    succ += r.success ? 1 : 0;
    s.penalties += r.penalties;
    if (i + tail >= eps.size()) last += r.ret;
  }
  s.total_steps = static_cast<std::int64_t>(steps);
  if (!eps.empty()) {
    const auto n = static_cast<double>(eps.size());
    s.mean_return = sum / n;
    s.mean_steps = steps / n;
    s.success_rate = succ / n;
    s.last100_mean_return = last / static_cast<double>(tail);
  }
  s.exact = assess_policy(session.config(), session.mdp(), session.greedy());
  s.income = session.meter().cumulative();
  s.income_by_weather = session.meter().by_weather();
  s.train_seconds = session.train_seconds();
  s.first_optimal_episode = session.first_optimal_episode();
  s.steps_to_optimal = session.steps_to_optimal();
  return s;
}

std::string summary_json(const RunConfig& c, const RunMeta& meta, const RunSummary& s) {
  nlohmann::json j;
  j["name"] = meta.name;
  j["tool_version"] = tool_version();
  j["command_line"] = meta.command_line;
  j["started_at"] = meta.started_at;
  j["finished_at"] = meta.finished_at;
  j["algo"] = algo_name(c.agent.algo);
  j["preset"] = c.preset;
  j["env"] = c.env_id();
  j["env_seed"] = c.train.env_seed;
  j["start_order"] = start_order_name(c.train.start_order);
  j["agent_seed"] = c.train.agent_seed;
  j["episodes"] = s.episodes;
  j["total_steps"] = s.total_steps;
  j["mean_return"] = s.mean_return;
  j["last100_mean_return"] = s.last100_mean_return;
  j["mean_steps"] = s.mean_steps;
  j["penalties"] = s.penalties;
  j["success_rate"] = s.success_rate;
  j["train_seconds"] = s.train_seconds;
  j["steps_per_second"] = s.train_seconds > 0 ? static_cast<double>(s.total_steps) / s.train_seconds : 0.0;
  j["first_optimal_episode"] = s.first_optimal_episode;
  j["episodes_to_optimal"] = s.first_optimal_episode < 0 ? -1 : s.first_optimal_episode + 1;
  j["steps_to_optimal"] = s.steps_to_optimal;
  nlohmann::json ex = exact_object(s.exact);
  if (s.exact.sampled.episodes > 0) {
    ex["sampled_mean_return"] = s.exact.sampled.mean;
    ex["sampled_ci95_half_width"] = s.exact.sampled.half_width;
    ex["sampled_episodes"] = s.exact.sampled.episodes;
  }
  j["exact_evaluation"] = ex;
  j["income"] = income_object(c, s);
  return j.dump(2) + "\n";
}

std::string metrics_csv(const std::vector<EpisodeMetrics>& episodes) {
  fmt::memory_buffer out;
  fmt::format_to(std::back_inserter(out), "episode,return,steps,penalties,success,truncated,epsilon,alpha,fare,income,weather,start\n");
  for (const EpisodeMetrics& m : episodes) {
    const EpisodeRecord& r = m.rec;
    fmt::format_to(std::back_inserter(out), "{},{},{},{},{:d},{:d},{},{},{},{},{},{}\n", r.episode, number_repr(r.ret), r.steps,
                   r.penalties, r.success, r.truncated, python_float_repr(r.epsilon), python_float_repr(r.alpha),
                   format_dollars(m.fare), format_dollars(m.fare - m.cost),
                   m.weather < 0 ? "" : weather_name(weather_from_index(m.weather)), r.start);
  }
  return fmt::to_string(out);
}

std::string trips_csv(const FareMeter& meter) { return ledger_csv(meter.ledger()); }

std::string q_table_csv(const TrainingSession& session) {
  const QTable view = exploit_view(session.q(), session.exploit_masks());
  return encode_qtable_csv(view.num_states(), view.num_actions(), view.values());
}

std::string policy_csv(const Policy& policy) {
  fmt::memory_buffer out;
  fmt::format_to(std::back_inserter(out), "s,action\n");
  for (std::size_t s = 0; s < policy.size(); ++s) fmt::format_to(std::back_inserter(out), "{},{}\n", s, policy[s]);
  return fmt::to_string(out);
}

void write_run_plots(const std::filesystem::path& dir, const std::string& title, const std::vector<EpisodeMetrics>& eps) {
  if (eps.empty()) return;
  std::vector<double> x, ret, steps, income, cumulative;
  double cum = 0;
  for (const EpisodeMetrics& m : eps) {
    x.push_back(static_cast<double>(m.rec.episode + 1));
    ret.push_back(m.rec.ret);
    steps.push_back(m.rec.steps);
    income.push_back(dollars(m.fare - m.cost));
    cum += dollars(m.fare - m.cost);
    cumulative.push_back(cum);
  }
  const std::size_t window = std::max<std::size_t>(10, eps.size() / 50);
  {
    LinePlot p;
    p.title = title + ": return per episode (the study's Figure 3)";
    p.xlabel = "episode";
    p.ylabel = "return (sum of rewards)";
    p.series.push_back({"return of each episode", x, ret, {}, {}, true});
    p.series.push_back({fmt::format("moving average ({} episodes)", window), x, moving_average(ret, window), {}, {}, false});
    draw_line_plot(p, dir / "learning_curve.png");
  }
  {
    LinePlot p;
    p.title = title + ": steps per episode";
    p.xlabel = "episode";
    p.ylabel = "steps (env steps in the episode)";
    p.y_from_zero = true;
    p.series.push_back({"steps of each episode", x, steps, {}, {}, true});
    p.series.push_back({fmt::format("moving average ({} episodes)", window), x, moving_average(steps, window), {}, {}, false});
    draw_line_plot(p, dir / "steps.png");
  }
  {
    LinePlot p;
    p.title = title + ": income over training";
    p.xlabel = "episode";
    p.ylabel = "cumulative net income (US dollars)";
    p.y2label = "net income per episode (US dollars)";
    p.series.push_back({"cumulative net income (left axis)", x, cumulative, {}, {}, false});
    p.series.push_back({fmt::format("net income per episode, moving average of {} (right axis)", window), x,
                        moving_average(income, window), {}, {}, false, true});
    draw_line_plot(p, dir / "income.png");
  }
}

std::vector<EpisodeRow> episode_rows(const TrainingSession& session) {
  std::vector<EpisodeRow> rows;
  rows.reserve(session.episodes().size());
  for (const EpisodeMetrics& m : session.episodes()) {
    EpisodeRow e;
    e.episode = m.rec.episode;
    e.ret = m.rec.ret;
    e.steps = m.rec.steps;
    e.penalties = m.rec.penalties;
    e.success = m.rec.success;
    e.truncated = m.rec.truncated;
    e.epsilon = m.rec.epsilon;
    e.fare = dollars(m.fare);
    e.income = dollars(m.fare - m.cost);
    e.weather = m.weather < 0 ? "" : weather_name(weather_from_index(m.weather));
    rows.push_back(std::move(e));
  }
  return rows;
}

std::vector<TripRow> trip_rows(const TrainingSession& session) {
  std::vector<TripRow> rows;
  for (const TripRecord& t : session.meter().ledger()) {
    TripRow r;
    r.episode = t.episode;
    r.pickup_step = t.pickup_step;
    r.dropoff_step = t.dropoff_step;
    r.origin = std::string(1, t.origin);
    r.destination = std::string(1, t.destination);
    r.original_destination = std::string(1, t.original_destination);
    r.cells = t.cells_driven;
    r.steps_on_board = t.steps_on_board;
    r.fare = dollars(t.fare.total());
    r.weather = weather_name(t.dropoff_weather);
    rows.push_back(std::move(r));
  }
  return rows;
}

void write_run_outputs(const std::filesystem::path& dir, const TrainingSession& session, const RunMeta& meta,
                       const RunSummary& summary, bool plots) {
  const RunConfig& c = session.config();
  const QTable& q = session.q();
  write_file_atomic(dir / "config.toml", to_toml(c));
  write_file_atomic(dir / "metrics.csv", metrics_csv(session.episodes()));
  // q_table.csv is the argmax-safe view (what users read with np.argmax); q_table.bin keeps the
  // real values (eval and play read it, with the run's exploit mask).
  write_file_atomic(dir / "q_table.csv", q_table_csv(session));
  write_file_atomic(dir / "q_table.bin", encode_qtable_binary(c.env_id(), q.num_states(), q.num_actions(), q.values()));
  write_file_atomic(dir / "policy.csv", policy_csv(session.greedy()));
  write_file_atomic(dir / "trips.csv", trips_csv(session.meter()));
  if (plots) write_run_plots(dir, fmt::format("{} on {}", algo_name(c.agent.algo), c.env_id()), session.episodes());
  // Last: its presence marks a complete run folder.
  write_file_atomic(dir / "summary.json", summary_json(c, meta, summary));
}

}  // namespace smarttaxi
