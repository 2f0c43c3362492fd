// bench weather: what the weather observation is worth. The exact optimum of the weather MDP
// (value iteration), a weather-aware and a weather-blind agent trained the same way, each with its
// exact expected return and income per trip by weather, plus a sampled check through the meter.
#include <algorithm>
#include <cstdio>
#include <memory>
#include <string>
#include <vector>

#include <fmt/format.h>

#include "cli.hpp"
#include "smarttaxi/agents.hpp"
#include "smarttaxi/error.hpp"
#include "smarttaxi/fare_config.hpp"
#include "smarttaxi/ledger.hpp"
#include "smarttaxi/weather.hpp"

namespace smarttaxi::cli {

namespace {

struct WeatherBenchFlags {
  int seeds = 5;
  std::string algo = "dyna-q";
  std::int64_t episodes = 0;
  double alpha = 0;
  int planning_steps = -1;
  int horizon = 200;
  std::int64_t sample_episodes = 20000;
  BusinessFlags biz;
};

// Exact figures of one policy on the weather MDP (horizon = the TimeLimit).
struct Exact {
  double ret = 0;                  // expected return (the table's reward)
  double income = 0;               // expected metered net income per episode
  double trips = 0;                // expected completed trips per episode
  PerWeather<double> income_per_trip{};  // by starting weather
  PerWeather<double> ret_by_weather{};
};

TabularMdp trip_table(const TabularMdp& m) {
  TabularMdp t = m;
  for (Outcome& o : t.outcomes) o.reward = o.terminated ? 1.0 : 0.0;
  return t;
}

Exact evaluate(const WeatherModel& model, const TabularMdp& trips_mdp, const Policy& policy, int horizon) {
  PolicyEvalOptions o;
  o.horizon = horizon;
  const std::vector<double> v = policy_values(model.mdp(), policy, o);
  const std::vector<double> money = policy_values(model.metered_mdp(), policy, o);
  const std::vector<double> trips = policy_values(trips_mdp, policy, o);
  Exact e;
  e.ret = initial_mean(model.mdp(), v);
  e.income = initial_mean(model.mdp(), money);
  e.trips = initial_mean(model.mdp(), trips);
  const std::uint32_t T = model.taxi_states();
  const std::vector<double>& init = model.geometry().mdp().initial;
  for (int w = 0; w < kNumWeathers; ++w) {
    double r = 0, m = 0, t = 0;
    for (std::uint32_t s = 0; s < T; ++s) {
      const std::uint32_t ws = static_cast<std::uint32_t>(w) * T + s;
      r += init[s] * v[ws];
      m += init[s] * money[ws];
      t += init[s] * trips[ws];
    }
    e.ret_by_weather[static_cast<std::size_t>(w)] = r;
    e.income_per_trip[static_cast<std::size_t>(w)] = t > 0 ? m / t : 0.0;
  }
  return e;
}

// Sampled: run the policy through the meter; per-trip fare by drop-off weather from the ledger.
struct Sampled {
  double income_per_trip = 0;
  PerWeather<double> fare_per_trip{};
  PerWeather<long long> trips{};
  double net_per_100_steps = 0;
};

template <class Env>
Sampled sample(Env& env, const WeatherEnv& inner, const Policy& policy, const WeatherModel& model, std::int64_t episodes,
               std::uint64_t seed) {
  FareMeter meter(model.geometry(), model.config().tariff);
  const std::uint32_t T = model.taxi_states();
  for (std::int64_t i = 0; i < episodes; ++i) {
    std::uint32_t obs = i == 0 ? env.reset(Seed(seed)).obs : env.reset().obs;
    meter.begin_episode();
    for (;;) {
      const std::uint32_t s = inner.state();
      const Weather w = inner.weather();
      const std::uint32_t a = policy[obs];
      const StepResult x = env.step_unchecked(a);
      meter.observe(s % T, a, inner.state() % T, x.terminated, w, inner.elapsed_steps());
      obs = x.obs;
      if (x.terminated || x.truncated) break;
    }
    meter.end_episode();
  }
  SMARTTAXI_CHECK(meter.ledger_fare_total() == meter.cumulative().fare);
  Sampled r;
  const IncomeTotals& c = meter.cumulative();
  r.income_per_trip = c.trips ? static_cast<double>(c.net()) / 100.0 / static_cast<double>(c.trips) : 0.0;
  r.net_per_100_steps = c.net_per_100_steps() / 100.0;
  for (std::size_t w = 0; w < 3; ++w) {
    const IncomeTotals& t = meter.by_weather()[w];
    r.trips[w] = t.trips;
    r.fare_per_trip[w] = t.trips ? static_cast<double>(t.fare) / 100.0 / static_cast<double>(t.trips) : 0.0;
  }
  return r;
}

ActionMasks replicate(const ActionMasks& m, std::uint32_t copies) {
  if (m.empty()) return m;
  ActionMasks out;
  out.reserve(m.size() * copies);
  for (std::uint32_t c = 0; c < copies; ++c) out.insert(out.end(), m.begin(), m.end());
  return out;
}

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  const std::size_t n = v.size();
  return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

void run_weather_bench(const WeatherBenchFlags& f) {
  if (f.seeds < 1) throw Error(fmt::format("--seeds must be >= 1, got {}", f.seeds));
  if (f.horizon < 1) throw Error(fmt::format("--horizon must be >= 1, got {}", f.horizon));
  const WeatherConfig wc = f.biz.weather_config(f.horizon);
  const auto model = make_weather_model(wc);
  const TabularMdp trips_mdp = trip_table(model->mdp());

  // The optimum.
  const PlanningResult vi = value_iteration(model->mdp());
  if (!vi.converged) throw Error("value iteration did not converge on the weather table");
  const double v_star = initial_mean(model->mdp(), vi.v);
  const Exact opt = evaluate(*model, trips_mdp, vi.policy, f.horizon);

  // The learners: the same preset, budget and seeds; one sees the weather, one does not.
  Preset p = tuned_preset(parse_algo(f.algo), /*stochastic=*/true);
  if (!is_learning_algo(p.agent.algo)) throw Error(fmt::format("--algo must be a learning algorithm, got {}", f.algo));
  if (f.episodes > 0) p.train.episodes = f.episodes;
  if (f.alpha > 0) p.agent.alpha = Schedule::constant(f.alpha);
  if (f.planning_steps >= 0) p.agent.planning_steps = f.planning_steps;
  const ActionMasks explore500 = taxi_masks(model->geometry(), p.agent.explore);
  const ActionMasks exploit500 = taxi_masks(model->geometry(), p.agent.exploit);
  const ActionMasks explore1500 = replicate(explore500, kNumWeathers);
  const ActionMasks exploit1500 = replicate(exploit500, kNumWeathers);

  fmt::print("bench weather: {} states, weather changes per {} (chain stationary sunny {:.4f} rainy {:.4f} snowy {:.4f}{}),\n",
             model->num_states(), weather_change_name(wc.change), wc.initial_distribution()[0],
             wc.initial_distribution()[1], wc.initial_distribution()[2], wc.fixed ? ", fixed" : "");
  fmt::print("road forward sunny {} rainy {} snowy {}; fickle per move {} {} {}; drop-off bonus {} {} {}; reward {}.\n",
             wc.forward[0], wc.forward[1], wc.forward[2], wc.fickle[0], wc.fickle[1], wc.fickle[2], wc.dropoff_bonus[0],
             wc.dropoff_bonus[1], wc.dropoff_bonus[2], reward_mode_name(wc.reward));
  fmt::print("Agents: {} ({}, alpha {}, {} planning steps), {} episodes, seeds 0..{} (env seed i, agent seed 1000+i), same for both views.\n",
             algo_name(p.agent.algo), p.description, p.agent.alpha.at(0), p.agent.planning_steps, p.train.episodes, f.seeds - 1);
  fmt::print("Exact: policy evaluation on the 1,500-state table over {} steps (TimeLimit); the blind policy maps\n"
             "each weather state to the action of its taxi state. Income = meter's expected net (fare - operating\n"
             "cost) per trip, by the weather at the start of the episode. V* (value iteration, infinite horizon) = {:.6f}.\n\n",
             f.horizon, v_star);

  std::vector<double> aware_ret, blind_ret, aware_inc, blind_inc;
  std::vector<Exact> aware_ex, blind_ex;
  std::vector<Policy> aware_pol, blind_pol;
  double aware_secs = 0, blind_secs = 0;
  for (int i = 0; i < f.seeds; ++i) {
    TrainConfig tc = p.train;
    tc.env_seed = static_cast<std::uint64_t>(i);
    tc.agent_seed = 1000 + static_cast<std::uint64_t>(i);
    WeatherEnv aware_env(model);
    const TrainResult a = train_agent(aware_env, p.agent, tc, explore1500, exploit1500);
    WeatherBlindEnv blind_env(model);
    const TrainResult b = train_agent(blind_env, p.agent, tc, explore500, exploit500);
    aware_secs += a.train_seconds;
    blind_secs += b.train_seconds;
    const Policy lifted = lift_blind_policy(b.policy, *model);
    aware_ex.push_back(evaluate(*model, trips_mdp, a.policy, f.horizon));
    blind_ex.push_back(evaluate(*model, trips_mdp, lifted, f.horizon));
    aware_ret.push_back(aware_ex.back().ret);
    blind_ret.push_back(blind_ex.back().ret);
    aware_inc.push_back(aware_ex.back().income);
    blind_inc.push_back(blind_ex.back().income);
    aware_pol.push_back(a.policy);
    blind_pol.push_back(b.policy);
    fmt::print("  seed {}: aware {:.4f} ({:.2f}% of opt)   blind {:.4f} ({:.2f}%)\n", i, aware_ret.back(),
               100.0 * aware_ret.back() / opt.ret, blind_ret.back(), 100.0 * blind_ret.back() / opt.ret);
    std::fflush(stdout);
  }

  // The median seed of each view, for the by-weather columns.
  auto median_index = [](const std::vector<double>& v) {
    std::vector<std::size_t> idx(v.size());
    for (std::size_t i = 0; i < v.size(); ++i) idx[i] = i;
    std::sort(idx.begin(), idx.end(), [&](std::size_t x, std::size_t y) { return v[x] < v[y]; });
    return idx[(idx.size() - 1) / 2];
  };
  const std::size_t am = median_index(aware_ret), bm = median_index(blind_ret);

  fmt::print("\n{:<28} {:>9} {:>8} {:>9} | {:>21} | {:>21}\n", "policy", "return", "% opt", "income", "return by weather",
             "income/trip by weather");
  fmt::print("{:<28} {:>9} {:>8} {:>9} | {:>6} {:>6} {:>7} | {:>6} {:>6} {:>7}\n", "", "(exact)", "", "$/episode", "sunny",
             "rainy", "snowy", "sunny", "rainy", "snowy");
  auto row = [&](const std::string& name, const Exact& e) {
    fmt::print("{:<28} {:>9.4f} {:>7.2f}% {:>9.4f} | {:>6.3f} {:>6.3f} {:>7.3f} | {:>6.3f} {:>6.3f} {:>7.3f}\n", name, e.ret,
               100.0 * e.ret / opt.ret, e.income, e.ret_by_weather[0], e.ret_by_weather[1], e.ret_by_weather[2],
               e.income_per_trip[0], e.income_per_trip[1], e.income_per_trip[2]);
  };
  row("optimal (value iteration)", opt);
  row(fmt::format("weather-aware {} (median)", f.algo), aware_ex[am]);
  row(fmt::format("weather-blind {} (median)", f.algo), blind_ex[bm]);
  const auto [amin, amax] = std::minmax_element(aware_ret.begin(), aware_ret.end());
  const auto [bmin, bmax] = std::minmax_element(blind_ret.begin(), blind_ret.end());
  fmt::print("\nweather-aware: median {:.4f} = {:.2f}% of the optimum (range {:.4f}..{:.4f}); seeds >= 99%: {}/{}\n",
             median(aware_ret), 100.0 * median(aware_ret) / opt.ret, *amin, *amax,
             std::count_if(aware_ret.begin(), aware_ret.end(), [&](double r) { return r >= 0.99 * opt.ret; }), f.seeds);
  fmt::print("weather-blind: median {:.4f} = {:.2f}% of the optimum (range {:.4f}..{:.4f})\n", median(blind_ret),
             100.0 * median(blind_ret) / opt.ret, *bmin, *bmax);
  fmt::print("value of the weather observation (median aware - median blind): return {:+.4f}, income {:+.4f} $/episode\n",
             median(aware_ret) - median(blind_ret), median(aware_inc) - median(blind_inc));
  fmt::print("training time: aware {:.2f} s, blind {:.2f} s ({} seeds)\n", aware_secs, blind_secs, f.seeds);

  // Sampled check through the fare meter and the trip ledger (median seeds).
  if (f.sample_episodes > 0) {
    WeatherEnv e1(model), e2(model);
    const Sampled sa = sample(e1, e1, aware_pol[am], *model, f.sample_episodes, 7);
    WeatherBlindEnv blind(model);
    const Sampled sb = sample(blind, blind.inner(), blind_pol[bm], *model, f.sample_episodes, 7);
    const Sampled so = sample(e2, e2, vi.policy, *model, f.sample_episodes, 7);
    fmt::print("\nsampled through the meter ({} episodes, seed 7): net income per trip, fare per trip by drop-off weather,"
               " net per 100 steps\n", f.sample_episodes);
    auto srow = [](const char* name, const Sampled& s) {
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
      "optimum, expected income (the meter's net) per trip by weather; then a sampled check through the fare\n"
      "meter and trip ledger.\n\n"
      "Example:\n  smart-taxi bench weather --seeds 5 --algo dyna-q");
  cmd->add_option("--seeds", f->seeds, "Seeds (env seed i, agent seed 1000+i)")->capture_default_str();
  cmd->add_option("--algo", f->algo, "Learning algorithm (its tuned stochastic preset)")->capture_default_str();
  cmd->add_option("--episodes", f->episodes, "Override the preset's episode budget (0 = preset's)");
  cmd->add_option("--alpha", f->alpha, "Override the preset's step size with a constant (0 = preset's)");
  cmd->add_option("--planning-steps", f->planning_steps, "Override the preset's planning steps (-1 = preset's)");
  cmd->add_option("--horizon", f->horizon, "TimeLimit of the env and of exact evaluation")->capture_default_str();
  cmd->add_option("--sample-episodes", f->sample_episodes, "Episodes of the sampled meter check (0 = skip)")
      ->capture_default_str();
  f->biz.add_env_options(*cmd);
  f->biz.add_tariff_options(*cmd);
  cmd->callback([f] { run_weather_bench(*f); });
}

}  // namespace smarttaxi::cli
