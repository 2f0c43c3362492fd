// bench weather: what the weather observation is worth. Flags and output only: the study (the
// exact optimum, the two views trained through TrainingSession, exact and sampled income, the
// blind policy search) is run_weather_study (weather_study.hpp).
#include <algorithm>
#include <cstdio>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "cli.hpp"
#include "run_common.hpp"
#include "run_flags.hpp"
#include "smarttaxi/agents.hpp"
#include "smarttaxi/agents/registry.hpp"
#include "smarttaxi/error.hpp"
#include "smarttaxi/fare_config.hpp"
#include "smarttaxi/weather.hpp"
#include "smarttaxi/weather_study.hpp"

namespace smarttaxi::cli {

namespace {

struct WeatherBenchFlags {
  int seeds = 5;
  std::string algo = "dyna-q";
  std::int64_t episodes = 20000;
  std::optional<double> alpha;
  int planning_steps = 2;
  bool planning_steps_set = false;
  double epsilon_start = 1.0;
  double epsilon_end = 0.1;
  int horizon = 200;
  std::int64_t sample_episodes = 20000;
  int threads = 0;
  bool json = false;
  BusinessFlags biz;
};

// The agent settings of the bench: the algorithm's tuned stochastic preset, then the bench's
// budget and exploration (see the help text and docs/fares-and-weather.md).
Preset bench_preset(const WeatherBenchFlags& f) {
  const AlgorithmInfo& info = find_algorithm(f.algo);
  Preset p = tuned_preset(info.name, /*stochastic=*/true);
  if (!is_learning_algo(p.agent.algo)) throw Error(fmt::format("--algo must be a learning algorithm, got {}", f.algo));
  if (f.episodes < 1) throw Error(fmt::format("--episodes must be >= 1, got {}", f.episodes));
  p.train.episodes = f.episodes;
  p.agent.epsilon = Schedule::linear(f.epsilon_start, f.epsilon_end, f.episodes);
  const bool plans = std::any_of(info.params.begin(), info.params.end(),
                                 [](const ParamInfo& q) { return q.name == "planning_steps"; });
  if (plans) {
    p.agent.planning_steps = f.planning_steps;
  } else if (f.planning_steps_set) {
    throw Error(fmt::format("--planning-steps applies to dyna-q and prioritized-sweeping, not {}", f.algo));
  }
  if (f.alpha) p.agent.alpha = Schedule::constant(*f.alpha);
  p.agent.validate();
  return p;
}

nlohmann::json by_weather(const PerWeather<double>& v) {
  nlohmann::json j;
  for (int w = 0; w < kNumWeathers; ++w) j[weather_name(weather_from_index(w))] = v[static_cast<std::size_t>(w)];
  return j;
}

nlohmann::json exact_json(const std::string& name, const PolicyFigures& e, double opt) {
  nlohmann::json j;
  j["row"] = "policy";
  j["policy"] = name;
  j["return"] = e.ret;
  j["fraction_of_optimum"] = fraction_of_optimum(e.ret, opt);
  j["income_per_episode"] = e.income;
  j["trips_per_episode"] = e.trips;
  j["steps_per_episode"] = e.steps;
  j["net_per_100_steps"] = e.net_per_100_steps();
  j["return_by_weather"] = by_weather(e.ret_by_weather);
  j["income_per_trip_by_weather"] = by_weather(e.income_per_trip);
  return j;
}

void run_weather_bench(const WeatherBenchFlags& f) {
  if (f.seeds < 1) throw Error(fmt::format("--seeds must be >= 1, got {}", f.seeds));
  if (f.threads < 0) throw Error(fmt::format("--threads must be >= 0 (0 = all cores), got {}", f.threads));
  if (f.sample_episodes < 0) throw Error(fmt::format("--sample-episodes must be >= 0, got {}", f.sample_episodes));
  WeatherStudyConfig sc;
  sc.weather = f.biz.weather_config(f.horizon);
  const Preset p = bench_preset(f);
  sc.agent = p.agent;
  sc.train = p.train;
  sc.seeds = f.seeds;
  sc.sample_episodes = f.sample_episodes;
  sc.threads = f.threads;
  const WeatherStudy st = run_weather_study(sc);

  const WeatherConfig& wc = sc.weather;
  const WeatherModel& model = *st.model;
  const PolicyFigures& opt = st.optimum;
  const double v_star = st.v_star;
  const auto n = static_cast<std::size_t>(f.seeds);
  const std::vector<double> aware_ret = st.returns(EnvKind::weather), blind_ret = st.returns(EnvKind::weather_blind);
  const std::vector<double> aware_inc = st.incomes(EnvKind::weather), blind_inc = st.incomes(EnvKind::weather_blind);
  double aware_secs = 0, blind_secs = 0;
  std::int64_t aware_steps = 0, blind_steps = 0;
  for (std::size_t i = 0; i < n; ++i) {
    aware_secs += st.aware[i].train_seconds;
    blind_secs += st.blind[i].train_seconds;
    aware_steps += st.aware[i].steps;
    blind_steps += st.blind[i].steps;
  }
  const std::size_t am = st.aware_median, bm = st.blind_median;
  const PolicyFigures& aware_am = st.aware[am].exact;
  const PolicyFigures& blind_bm = st.blind[bm].exact;
  const PolicyFigures& best_blind_ex = st.best_blind_exact;
  const int at99 = st.aware_at(0.99);
  const SampledIncome &sa = st.sampled_aware, &sb = st.sampled_blind, &so = st.sampled_optimal;
  const double wall = st.wall_seconds;
  const std::string& algo = p.agent.algo;

  if (f.json) {
    nlohmann::json env;
    env["row"] = "env";
    env["states"] = model.num_states();
    env["weather_change"] = weather_change_name(wc.change);
    env["initial_weather"] = by_weather(wc.initial_distribution());
    env["forward"] = by_weather(wc.forward);
    env["fickle"] = by_weather(wc.fickle);
    env["dropoff_bonus"] = by_weather(wc.dropoff_bonus);
    nlohmann::json closed;
    for (int w = 0; w < kNumWeathers; ++w) {
      closed[weather_name(weather_from_index(w))] = closures_string(wc.closed[static_cast<std::size_t>(w)]);
    }
    env["closed"] = closed;
    env["reward"] = reward_mode_name(wc.reward);
    env["horizon"] = f.horizon;
    env["v_star_infinite_horizon"] = v_star;
    env["algo"] = algo;
    env["episodes"] = p.train.episodes;
    env["alpha"] = p.agent.alpha.at(0);
    env["epsilon_start"] = f.epsilon_start;
    env["epsilon_end"] = f.epsilon_end;
    env["gamma"] = p.agent.gamma;
    env["planning_steps"] = p.agent.planning_steps;
    env["model"] = model_kind_name(p.agent.model);
    env["seeds"] = f.seeds;
    fmt::print("{}\n", env.dump());
    fmt::print("{}\n", exact_json("optimal", opt, opt.ret).dump());
    for (std::size_t i = 0; i < n; ++i) {
      for (const bool is_aware : {true, false}) {
        nlohmann::json j = exact_json(is_aware ? "weather-aware" : "weather-blind", (is_aware ? st.aware[i] : st.blind[i]).exact, opt.ret);
        j["row"] = "seed";
        j["seed"] = i;
        j["algo"] = algo;
        j["train_seconds"] = (is_aware ? st.aware[i] : st.blind[i]).train_seconds;
        fmt::print("{}\n", j.dump());
      }
    }
    for (const bool is_aware : {true, false}) {
      const std::vector<double>& r = is_aware ? aware_ret : blind_ret;
      nlohmann::json j = exact_json(is_aware ? "weather-aware" : "weather-blind", is_aware ? aware_am : blind_bm, opt.ret);
      j["row"] = "median";
      j["algo"] = algo;
      j["median_seed"] = is_aware ? am : bm;
      j["return_median"] = median(r);
      j["return_min"] = *std::min_element(r.begin(), r.end());
      j["return_max"] = *std::max_element(r.begin(), r.end());
      j["fraction_of_optimum_median"] = fraction_of_optimum(median(r), opt.ret);
      j["per_seed_return"] = r;
      if (is_aware) j["seeds_at_99_percent"] = at99;
      fmt::print("{}\n", j.dump());
    }
    nlohmann::json bb = exact_json("best-blind-search", best_blind_ex, opt.ret);
    bb["rounds"] = st.best_blind.rounds;
    fmt::print("{}\n", bb.dump());
    nlohmann::json value;
    value["row"] = "value_of_weather";
    value["learnt_return"] = median(aware_ret) - median(blind_ret);
    value["learnt_income_per_episode"] = median(aware_inc) - median(blind_inc);
    value["planned_return"] = opt.ret - best_blind_ex.ret;
    value["planned_income_per_episode"] = opt.income - best_blind_ex.income;
    value["learnt_net_per_100_steps"] = aware_am.net_per_100_steps() - blind_bm.net_per_100_steps();
    value["planned_net_per_100_steps"] = opt.net_per_100_steps() - best_blind_ex.net_per_100_steps();
    value["train_seconds_aware"] = aware_secs;
    value["train_seconds_blind"] = blind_secs;
    value["wall_seconds"] = wall;
    fmt::print("{}\n", value.dump());
    if (f.sample_episodes > 0) {
      for (const auto& [name, s] : {std::pair<const char*, const SampledIncome&>{"optimal", so}, {"weather-aware", sa}, {"weather-blind", sb}}) {
        nlohmann::json j;
        j["row"] = "sampled";
        j["policy"] = name;
        j["episodes"] = f.sample_episodes;
        j["income_per_trip"] = s.income_per_trip;
        j["fare_per_trip_by_weather"] = by_weather(s.fare_per_trip);
        j["net_per_100_steps"] = s.net_per_100_steps;
        fmt::print("{}\n", j.dump());
      }
    }
    return;
  }

  fmt::print("bench weather: {} states, weather changes per {} (initial sunny {:.4f} rainy {:.4f} snowy {:.4f}{}),\n",
             model.num_states(), weather_change_name(wc.change), wc.initial_distribution()[0],
             wc.initial_distribution()[1], wc.initial_distribution()[2], wc.fixed ? ", fixed" : "");
  fmt::print("road forward sunny {} rainy {} snowy {}; closed segments (row,col east) sunny [{}] rainy [{}] snowy [{}];\n",
             wc.forward[0], wc.forward[1], wc.forward[2], closures_string(wc.closed[0]), closures_string(wc.closed[1]),
             closures_string(wc.closed[2]));
  fmt::print("fickle per move {} {} {}; drop-off bonus {} {} {}; reward {}.\n", wc.fickle[0], wc.fickle[1], wc.fickle[2],
             wc.dropoff_bonus[0], wc.dropoff_bonus[1], wc.dropoff_bonus[2], reward_mode_name(wc.reward));
  fmt::print("Agents: {} ({} model, alpha {}, gamma {}, Q0 {}, {} planning steps, epsilon linear {} -> {} over the budget),\n"
             "{} episodes, seeds 0..{} (env seed i, agent seed 1000+i), the same for both views.\n",
             algo, model_kind_name(p.agent.model), p.agent.alpha.at(0), p.agent.gamma, p.agent.initial_q,
             p.agent.planning_steps, f.epsilon_start, f.epsilon_end, p.train.episodes, f.seeds - 1);
  fmt::print("Exact: policy evaluation on the 1,500-state table over {} steps (TimeLimit); a blind policy maps each\n"
             "weather state to the action of its taxi state. Income = the meter's expected net (fare - operating\n"
             "cost); by weather = episodes starting in that weather. % opt = 1 - (optimum - return) / |optimum|.\n"
             "V* (value iteration, infinite horizon) = {:.6f}.\n\n",
             f.horizon, v_star);
  for (std::size_t i = 0; i < n; ++i) {
    fmt::print("  seed {}: aware {:.4f} ({:.2f}% of opt)   blind {:.4f} ({:.2f}%)\n", i, aware_ret[i],
               100.0 * fraction_of_optimum(aware_ret[i], opt.ret), blind_ret[i], 100.0 * fraction_of_optimum(blind_ret[i], opt.ret));
  }

  fmt::print("\n{:<34} {:>8} {:>8} {:>8} {:>6} {:>6} {:>7} | {:>21} | {:>21}\n", "policy", "return", "% opt", "income",
             "trips", "steps", "net", "return by weather", "income/trip by weather");
  fmt::print("{:<34} {:>8} {:>8} {:>8} {:>6} {:>6} {:>7} | {:>6} {:>6} {:>7} | {:>6} {:>6} {:>7}\n", "", "(exact)", "",
             "$/ep", "/ep", "/ep", "$/100st", "sunny", "rainy", "snowy", "sunny", "rainy", "snowy");
  auto row = [&](const std::string& name, const PolicyFigures& e) {
    fmt::print("{:<34} {:>8.4f} {:>7.2f}% {:>8.4f} {:>6.4f} {:>6.2f} {:>7.3f} | {:>6.3f} {:>6.3f} {:>7.3f} | {:>6.3f} {:>6.3f} "
               "{:>7.3f}\n",
               name, e.ret, 100.0 * fraction_of_optimum(e.ret, opt.ret), e.income, e.trips, e.steps, e.net_per_100_steps(),
               e.ret_by_weather[0], e.ret_by_weather[1], e.ret_by_weather[2], e.income_per_trip[0],
               e.income_per_trip[1], e.income_per_trip[2]);
  };
  row("optimal (value iteration)", opt);
  row(fmt::format("weather-aware {} (median seed)", algo), aware_am);
  row(fmt::format("weather-blind {} (median seed)", algo), blind_bm);
  row("blind policy search (bound)", best_blind_ex);
  const auto [amin, amax] = std::minmax_element(aware_ret.begin(), aware_ret.end());
  const auto [bmin, bmax] = std::minmax_element(blind_ret.begin(), blind_ret.end());
  fmt::print("\nweather-aware: median {:.4f} = {:.2f}% of the optimum (range {:.4f}..{:.4f}); seeds >= 99%: {}/{}\n",
             median(aware_ret), 100.0 * fraction_of_optimum(median(aware_ret), opt.ret), *amin, *amax, at99, f.seeds);
  fmt::print("weather-blind: median {:.4f} = {:.2f}% of the optimum (range {:.4f}..{:.4f})\n", median(blind_ret),
             100.0 * fraction_of_optimum(median(blind_ret), opt.ret), *bmin, *bmax);
  fmt::print("value of the weather observation:\n"
             "  learnt  (median aware - median blind):       return {:+.4f}, income {:+.4f} $/episode, {:+.3f} $/100 steps\n"
             "  planned (optimum - best blind policy found): return {:+.4f}, income {:+.4f} $/episode, {:+.3f} $/100 steps\n"
             "  (blind policy search: {} improving rounds; a lower bound on the best blind policy, not its optimum)\n",
             median(aware_ret) - median(blind_ret), median(aware_inc) - median(blind_inc),
             aware_am.net_per_100_steps() - blind_bm.net_per_100_steps(), opt.ret - best_blind_ex.ret,
             opt.income - best_blind_ex.income, opt.net_per_100_steps() - best_blind_ex.net_per_100_steps(),
             st.best_blind.rounds);
  fmt::print("training: aware {:.2f} s ({} steps), blind {:.2f} s ({} steps) over {} seeds; wall {:.2f} s\n", aware_secs,
             aware_steps, blind_secs, blind_steps, f.seeds, wall);

  if (f.sample_episodes > 0) {
    fmt::print("\nsampled through the meter ({} episodes, seed 7; median seeds): net income per trip, fare per trip by\n"
               "drop-off weather, net per 100 steps\n", f.sample_episodes);
    auto srow = [](const char* name, const SampledIncome& s) {
      fmt::print("  {:<14} {:>7.3f} $/trip | fare {:>6.3f} {:>6.3f} {:>6.3f} (trips {} {} {}) | {:>7.3f} $/100 steps\n", name,
                 s.income_per_trip, s.fare_per_trip[0], s.fare_per_trip[1], s.fare_per_trip[2], s.trips[0], s.trips[1],
                 s.trips[2], s.net_per_100_steps);
    };
    srow("optimal", so);
    srow("weather-aware", sa);
    srow("weather-blind", sb);
  }
}

}  // namespace

void add_bench_weather(CLI::App& bench) {
  auto f = std::make_shared<WeatherBenchFlags>();
  CLI::App* cmd = bench.add_subcommand(
      "weather",
      "What the weather observation is worth: the exact optimum of the weather MDP (value iteration), then a\n"
      "weather-aware agent (1,500 observations) and a weather-blind one (500, the taxi part only) trained the same\n"
      "way over the same seeds, each evaluated exactly on the 1,500-state table: expected return, % of the\n"
      "optimum, expected income (the meter's net) per episode and per trip by weather; the best blind policy a\n"
      "local policy search finds; then a sampled check through the fare meter and trip ledger.\n\n"
      "Agents: the algorithm's tuned stochastic preset (dyna-q: counts model with expected updates, alpha 1,\n"
      "gamma 1, Q0 0) with the bench's budget and exploration: --episodes, epsilon linear from --epsilon-start\n"
      "to --epsilon-end over the budget, --planning-steps for the model-based agents.\n\n"
      "Example:\n  smart-taxi bench weather --seeds 5 --algo dyna-q --json");
  cmd->add_option("--seeds", f->seeds, "Seeds (env seed i, agent seed 1000+i), in [1, 10^4]")
      ->capture_default_str()
      ->check(count_check(1, kMaxSeeds, "[1, 10^4]"));
  cmd->add_option("--algo", f->algo, "Learning algorithm (its tuned stochastic preset)")->capture_default_str();
  cmd->add_option("--episodes", f->episodes, "Training episodes per agent, in [1, 10^9]")
      ->capture_default_str()
      ->check(count_check(1, kMaxEpisodes, "[1, 10^9]"));
  cmd->add_option("--epsilon-start", f->epsilon_start, "Exploration rate in the first episode")->capture_default_str();
  cmd->add_option("--epsilon-end", f->epsilon_end, "Exploration rate in the last episode (linear in between)")
      ->capture_default_str();
  cmd->add_option("--alpha", f->alpha, "Constant step size in (0, 1] instead of the preset's")->check(step_size_check());
  cmd->add_option("--planning-steps", f->planning_steps, "Planning updates per real step (dyna-q, prioritized-sweeping), in [0, 10^5]")
      ->capture_default_str()
      ->check(count_check(0, kMaxPlanningSteps, "[0, 10^5]"))
      ->each([f](const std::string&) { f->planning_steps_set = true; });
  // The time limit is --max-steps in every command (the field table's flag; here it must be >= 1).
  add_field_option(*cmd, "--max-steps", f->horizon)->capture_default_str();
  cmd->add_option("--sample-episodes", f->sample_episodes, "Episodes of the sampled meter check, in [0, 10^9] (0 = skip)")
      ->capture_default_str()
      ->check(count_check(0, kMaxEvalEpisodes, "[0, 10^9]"));
  cmd->add_option("--threads", f->threads,
                  "Worker threads for the training runs, in [0, 1024] (0 = one per core; results do not depend on it)")
      ->capture_default_str()
      ->check(count_check(0, kMaxJobs, "[0, 1024]"));
  cmd->add_flag("--json", f->json, "One JSON object per line (env, optimum, each seed, medians, best blind, value, sampled)");
  f->biz.add_env_options(*cmd);
  f->biz.add_tariff_options(*cmd);
  cmd->callback([f] { run_weather_bench(*f); });
}

}  // namespace smarttaxi::cli
