// bench weather: what the weather observation is worth. The exact optimum of the weather MDP
// (value iteration), a weather-aware and a weather-blind agent trained the same way, each with its
// exact expected return and income per trip by weather, plus a sampled check through the meter.
#include <algorithm>
#include <array>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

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
  std::int64_t episodes = 20000;
  double alpha = 0;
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

// Exact figures of one policy on the weather MDP (horizon = the TimeLimit).
struct Exact {
  double ret = 0;                  // expected return (the table's reward)
  double income = 0;               // expected metered net income per episode
  double trips = 0;                // expected completed trips per episode
  double steps = 0;                // expected steps per episode
  PerWeather<double> income_per_trip{};  // by starting weather
  PerWeather<double> ret_by_weather{};
  // Net per 100 steps (the "hourly" rate): expected income / expected steps.
  double net_per_100_steps() const { return steps > 0 ? 100.0 * income / steps : 0.0; }
};

// The table with reward 1 on the outcomes `count` selects (trips: terminations; steps: all).
template <class Count>
TabularMdp counting_table(const TabularMdp& m, Count&& count) {
  TabularMdp t = m;
  for (Outcome& o : t.outcomes) o.reward = count(o) ? 1.0 : 0.0;
  return t;
}

struct CountTables {
  TabularMdp trips, steps;
  explicit CountTables(const TabularMdp& m)
      : trips(counting_table(m, [](const Outcome& o) { return o.terminated; })),
        steps(counting_table(m, [](const Outcome&) { return true; })) {}
};

Exact evaluate(const WeatherModel& model, const CountTables& tables, const Policy& policy, int horizon) {
  PolicyEvalOptions o;
  o.horizon = horizon;
  const TabularMdp& m = model.mdp();
  const std::vector<double> v = policy_values(m, policy, o);
  const std::vector<double> money = policy_values(model.metered_mdp(), policy, o);
  const std::vector<double> trips = policy_values(tables.trips, policy, o);
  const std::vector<double> steps = policy_values(tables.steps, policy, o);
  Exact e;
  e.ret = initial_mean(m, v);
  e.income = initial_mean(m, money);
  e.trips = initial_mean(m, trips);
  e.steps = initial_mean(m, steps);
  // By starting weather: the start distribution of that weather (the base one for a weather the
  // episode never starts in, e.g. with a fixed weather).
  const std::uint32_t T = model.taxi_states();
  for (int w = 0; w < kNumWeathers; ++w) {
    const std::uint32_t off = static_cast<std::uint32_t>(w) * T;
    double mass = 0;
    for (std::uint32_t s = 0; s < T; ++s) mass += m.initial[off + s];
    const std::vector<double>& base = model.geometry().mdp().initial;
    double r = 0, mo = 0, t = 0;
    for (std::uint32_t s = 0; s < T; ++s) {
      const double p = mass > 0 ? m.initial[off + s] / mass : base[s];
      r += p * v[off + s];
      mo += p * money[off + s];
      t += p * trips[off + s];
    }
    e.ret_by_weather[static_cast<std::size_t>(w)] = r;
    e.income_per_trip[static_cast<std::size_t>(w)] = t > 0 ? mo / t : 0.0;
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

// Masks of kind `k` for the 1,500 weather states: each weather's own road map (a closed segment
// masks the move across it).
ActionMasks aware_masks(const WeatherModel& model, MaskKind k) {
  if (k == MaskKind::all) return {};
  ActionMasks out;
  for (int w = 0; w < kNumWeathers; ++w) {
    const ActionMasks m = taxi_masks(model.taxi(weather_from_index(w)), k);
    out.insert(out.end(), m.begin(), m.end());
  }
  return out;
}

// Masks for the 500 blind observations: an action is allowed if some weather allows it (the
// agent cannot tell which map applies).
ActionMasks blind_masks(const WeatherModel& model, MaskKind k) {
  if (k == MaskKind::all) return {};
  ActionMasks out(model.taxi_states(), 0);
  for (int w = 0; w < kNumWeathers; ++w) {
    const ActionMasks m = taxi_masks(model.taxi(weather_from_index(w)), k);
    for (std::size_t s = 0; s < out.size(); ++s) out[s] = static_cast<std::uint8_t>(out[s] | m[s]);
  }
  return out;
}

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  const std::size_t n = v.size();
  return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

// The best weather-blind policy we can find by planning (a reference, not a learner): policy
// iteration restricted to blind policies. Each round evaluates the lifted policy exactly
// (horizon steps), weights Q^π of the three weather copies of a taxi state by how often π visits
// them, and takes the best action per taxi state. Aliasing makes this a local search (a round can
// make things worse), so it stops when a round does not improve and keeps the best policy seen.
// A lower bound on the best blind policy, not a proof of optimality (finding that is NP-hard).
struct BlindSearch {
  Policy policy;  // 500 actions
  double ret = 0;
  int rounds = 0;
};

BlindSearch search_blind_policy(const WeatherModel& model, Policy start, int horizon) {
  const TabularMdp& m = model.mdp();
  const std::uint32_t T = model.taxi_states();
  PolicyEvalOptions o;
  o.horizon = horizon;
  BlindSearch best{start, expected_return(m, lift_blind_policy(start, model), o), 0};
  Policy pi = std::move(start);
  for (int round = 1; round <= 100; ++round) {
    const Policy lifted = lift_blind_policy(pi, model);
    const std::vector<double> v = policy_values(m, lifted, o);
    const QTable q = q_from_v(m, v, 1.0);
    // Expected visits of each state under π in the first `horizon` steps.
    std::vector<double> d = m.initial, visits(m.num_states, 0.0), nd(m.num_states);
    for (int t = 0; t < horizon; ++t) {
      std::fill(nd.begin(), nd.end(), 0.0);
      for (std::uint32_t s = 0; s < m.num_states; ++s) {
        if (d[s] == 0.0) continue;
        visits[s] += d[s];
        for (const Outcome& out : m.at(s, lifted[s])) {
          if (!out.terminated) nd[out.next] += d[s] * out.prob;
        }
      }
      d.swap(nd);
    }
    Policy next = pi;
    for (std::uint32_t x = 0; x < T; ++x) {
      std::array<double, kNumActions> score{};
      double weight = 0;
      for (std::uint32_t w = 0; w < static_cast<std::uint32_t>(kNumWeathers); ++w) {
        const std::uint32_t s = w * T + x;
        weight += visits[s];
        for (std::uint32_t a = 0; a < kNumActions; ++a) score[a] += visits[s] * q(s, a);
      }
      if (weight <= 0.0) continue;
      std::uint32_t arg = pi[x];
      for (std::uint32_t a = 0; a < kNumActions; ++a) {
        if (score[a] > score[arg] + 1e-9 * weight) arg = a;
      }
      next[x] = arg;
    }
    if (next == pi) break;
    pi = std::move(next);
    const double r = expected_return(m, lift_blind_policy(pi, model), o);
    if (!(r > best.ret)) break;
    best = {pi, r, round};
  }
  return best;
}

// The agent settings of the bench: the algorithm's tuned stochastic preset, then the bench's
// budget and exploration (see the help text and docs/fares-and-weather.md).
Preset bench_preset(const WeatherBenchFlags& f) {
  Preset p = tuned_preset(parse_algo(f.algo), /*stochastic=*/true);
  if (!is_learning_algo(p.agent.algo)) throw Error(fmt::format("--algo must be a learning algorithm, got {}", f.algo));
  if (f.episodes < 1) throw Error(fmt::format("--episodes must be >= 1, got {}", f.episodes));
  p.train.episodes = f.episodes;
  p.agent.epsilon = Schedule::linear(f.epsilon_start, f.epsilon_end, f.episodes);
  if (p.agent.algo == Algo::dyna_q || p.agent.algo == Algo::prioritized_sweeping) {
    p.agent.planning_steps = f.planning_steps;
  } else if (f.planning_steps_set) {
    throw Error(fmt::format("--planning-steps applies to dyna-q and prioritized-sweeping, not {}", f.algo));
  }
  if (f.alpha > 0) p.agent.alpha = Schedule::constant(f.alpha);
  p.agent.validate();
  return p;
}

// A return as a fraction of the optimum: 1 − (optimum − r) / |optimum|, which is r / optimum for a
// positive optimum and still reads "1 = optimal, lower = worse" when the optimum is negative (e.g.
// with the weather fixed to snow).
double fraction_of(double r, double opt) {
  if (opt == 0.0) return r == 0.0 ? 1.0 : 1.0 + r;
  return 1.0 - (opt - r) / std::fabs(opt);
}

nlohmann::json by_weather(const PerWeather<double>& v) {
  nlohmann::json j;
  for (int w = 0; w < kNumWeathers; ++w) j[weather_name(weather_from_index(w))] = v[static_cast<std::size_t>(w)];
  return j;
}

nlohmann::json exact_json(const std::string& name, const Exact& e, double opt) {
  nlohmann::json j;
  j["row"] = "policy";
  j["policy"] = name;
  j["return"] = e.ret;
  j["fraction_of_optimum"] = fraction_of(e.ret, opt);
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
  if (f.horizon < 1) throw Error(fmt::format("--horizon must be >= 1, got {}", f.horizon));
  if (f.threads < 0) throw Error(fmt::format("--threads must be >= 0 (0 = all cores), got {}", f.threads));
  const WeatherConfig wc = f.biz.weather_config(f.horizon);
  const auto model = make_weather_model(wc);
  const CountTables tables(model->mdp());
  const Preset p = bench_preset(f);
  const auto clock0 = std::chrono::steady_clock::now();

  // The optimum.
  const PlanningResult vi = value_iteration(model->mdp());
  if (!vi.converged) throw Error("value iteration did not converge on the weather table");
  const double v_star = initial_mean(model->mdp(), vi.v);
  const Exact opt = evaluate(*model, tables, vi.policy, f.horizon);

  // The learners: the same preset, budget and seeds; one sees the weather, one does not. The
  // (seed, view) runs are independent and deterministic, so they run on worker threads.
  const ActionMasks explore_a = aware_masks(*model, p.agent.explore), exploit_a = aware_masks(*model, p.agent.exploit);
  const ActionMasks explore_b = blind_masks(*model, p.agent.explore), exploit_b = blind_masks(*model, p.agent.exploit);
  const auto n = static_cast<std::size_t>(f.seeds);
  std::vector<TrainResult> aware(n), blind(n);
  std::vector<std::string> failures(2 * n);
  {
    std::atomic<std::size_t> next_job{0};
    auto worker = [&] {
      for (std::size_t job = next_job++; job < 2 * n; job = next_job++) {
        const std::size_t i = job / 2;
        TrainConfig tc = p.train;
        tc.env_seed = static_cast<std::uint64_t>(i);
        tc.agent_seed = 1000 + static_cast<std::uint64_t>(i);
        try {
          if (job % 2 == 0) {
            WeatherEnv env(model);
            aware[i] = train_agent(env, p.agent, tc, explore_a, exploit_a);
          } else {
            WeatherBlindEnv env(model);
            blind[i] = train_agent(env, p.agent, tc, explore_b, exploit_b);
          }
        } catch (const std::exception& e) {
          failures[job] = e.what();
        }
      }
    };
    const unsigned hw = std::max(1U, std::thread::hardware_concurrency());
    const std::size_t threads = std::min<std::size_t>(2 * n, f.threads > 0 ? static_cast<std::size_t>(f.threads) : hw);
    std::vector<std::thread> pool;
    for (std::size_t t = 1; t < threads; ++t) pool.emplace_back(worker);
    worker();
    for (std::thread& t : pool) t.join();
  }
  for (const std::string& e : failures) {
    if (!e.empty()) throw Error(e);
  }

  std::vector<double> aware_ret, blind_ret, aware_inc, blind_inc;
  std::vector<Exact> aware_ex, blind_ex;
  std::vector<Policy> blind_lifted;
  double aware_secs = 0, blind_secs = 0;
  std::int64_t aware_steps = 0, blind_steps = 0;
  for (std::size_t i = 0; i < n; ++i) {
    aware_secs += aware[i].train_seconds;
    blind_secs += blind[i].train_seconds;
    aware_steps += aware[i].summary.steps;
    blind_steps += blind[i].summary.steps;
    blind_lifted.push_back(lift_blind_policy(blind[i].policy, *model));
    aware_ex.push_back(evaluate(*model, tables, aware[i].policy, f.horizon));
    blind_ex.push_back(evaluate(*model, tables, blind_lifted.back(), f.horizon));
    aware_ret.push_back(aware_ex.back().ret);
    blind_ret.push_back(blind_ex.back().ret);
    aware_inc.push_back(aware_ex.back().income);
    blind_inc.push_back(blind_ex.back().income);
  }

  // The best blind policy we can plan, from the best learnt blind policy and from the optimal
  // policy of each fixed weather (read as a blind policy).
  BlindSearch best_blind;
  best_blind.ret = -1e300;
  {
    std::vector<Policy> starts;
    starts.push_back(blind[static_cast<std::size_t>(std::max_element(blind_ret.begin(), blind_ret.end()) - blind_ret.begin())].policy);
    for (int w = 0; w < kNumWeathers; ++w) {
      Policy s(vi.policy.begin() + static_cast<std::ptrdiff_t>(w) * model->taxi_states(),
               vi.policy.begin() + static_cast<std::ptrdiff_t>(w + 1) * model->taxi_states());
      starts.push_back(std::move(s));
    }
    for (Policy& s : starts) {
      BlindSearch r = search_blind_policy(*model, std::move(s), f.horizon);
      if (r.ret > best_blind.ret) best_blind = std::move(r);
    }
  }
  const Exact best_blind_ex = evaluate(*model, tables, lift_blind_policy(best_blind.policy, *model), f.horizon);

  // The median seed of each view, for the by-weather columns.
  auto median_index = [](const std::vector<double>& v) {
    std::vector<std::size_t> idx(v.size());
    for (std::size_t i = 0; i < v.size(); ++i) idx[i] = i;
    std::sort(idx.begin(), idx.end(), [&](std::size_t x, std::size_t y) { return v[x] < v[y]; });
    return idx[(idx.size() - 1) / 2];
  };
  const std::size_t am = median_index(aware_ret), bm = median_index(blind_ret);
  const auto at99 = std::count_if(aware_ret.begin(), aware_ret.end(), [&](double r) { return fraction_of(r, opt.ret) >= 0.99; });

  // Sampled check through the fare meter and the trip ledger (median seeds).
  Sampled sa, sb, so;
  if (f.sample_episodes > 0) {
    WeatherEnv e1(model), e2(model);
    sa = sample(e1, e1, aware[am].policy, *model, f.sample_episodes, 7);
    WeatherBlindEnv bl(model);
    sb = sample(bl, bl.inner(), blind[bm].policy, *model, f.sample_episodes, 7);
    so = sample(e2, e2, vi.policy, *model, f.sample_episodes, 7);
  }
  const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - clock0).count();
  const std::string algo = algo_name(p.agent.algo);

  if (f.json) {
    nlohmann::json env;
    env["row"] = "env";
    env["states"] = model->num_states();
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
        nlohmann::json j = exact_json(is_aware ? "weather-aware" : "weather-blind", is_aware ? aware_ex[i] : blind_ex[i], opt.ret);
        j["row"] = "seed";
        j["seed"] = i;
        j["algo"] = algo;
        j["train_seconds"] = is_aware ? aware[i].train_seconds : blind[i].train_seconds;
        fmt::print("{}\n", j.dump());
      }
    }
    for (const bool is_aware : {true, false}) {
      const std::vector<double>& r = is_aware ? aware_ret : blind_ret;
      nlohmann::json j = exact_json(is_aware ? "weather-aware" : "weather-blind", is_aware ? aware_ex[am] : blind_ex[bm], opt.ret);
      j["row"] = "median";
      j["algo"] = algo;
      j["median_seed"] = is_aware ? am : bm;
      j["return_median"] = median(r);
      j["return_min"] = *std::min_element(r.begin(), r.end());
      j["return_max"] = *std::max_element(r.begin(), r.end());
      j["fraction_of_optimum_median"] = fraction_of(median(r), opt.ret);
      j["per_seed_return"] = r;
      if (is_aware) j["seeds_at_99_percent"] = at99;
      fmt::print("{}\n", j.dump());
    }
    nlohmann::json bb = exact_json("best-blind-search", best_blind_ex, opt.ret);
    bb["rounds"] = best_blind.rounds;
    fmt::print("{}\n", bb.dump());
    nlohmann::json value;
    value["row"] = "value_of_weather";
    value["learnt_return"] = median(aware_ret) - median(blind_ret);
    value["learnt_income_per_episode"] = median(aware_inc) - median(blind_inc);
    value["planned_return"] = opt.ret - best_blind_ex.ret;
    value["planned_income_per_episode"] = opt.income - best_blind_ex.income;
    value["learnt_net_per_100_steps"] = aware_ex[am].net_per_100_steps() - blind_ex[bm].net_per_100_steps();
    value["planned_net_per_100_steps"] = opt.net_per_100_steps() - best_blind_ex.net_per_100_steps();
    value["train_seconds_aware"] = aware_secs;
    value["train_seconds_blind"] = blind_secs;
    value["wall_seconds"] = wall;
    fmt::print("{}\n", value.dump());
    if (f.sample_episodes > 0) {
      for (const auto& [name, s] : {std::pair<const char*, const Sampled&>{"optimal", so}, {"weather-aware", sa}, {"weather-blind", sb}}) {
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
             model->num_states(), weather_change_name(wc.change), wc.initial_distribution()[0],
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
               100.0 * fraction_of(aware_ret[i], opt.ret), blind_ret[i], 100.0 * fraction_of(blind_ret[i], opt.ret));
  }

  fmt::print("\n{:<34} {:>8} {:>8} {:>8} {:>6} {:>6} {:>7} | {:>21} | {:>21}\n", "policy", "return", "% opt", "income",
             "trips", "steps", "net", "return by weather", "income/trip by weather");
  fmt::print("{:<34} {:>8} {:>8} {:>8} {:>6} {:>6} {:>7} | {:>6} {:>6} {:>7} | {:>6} {:>6} {:>7}\n", "", "(exact)", "",
             "$/ep", "/ep", "/ep", "$/100st", "sunny", "rainy", "snowy", "sunny", "rainy", "snowy");
  auto row = [&](const std::string& name, const Exact& e) {
    fmt::print("{:<34} {:>8.4f} {:>7.2f}% {:>8.4f} {:>6.4f} {:>6.2f} {:>7.3f} | {:>6.3f} {:>6.3f} {:>7.3f} | {:>6.3f} {:>6.3f} "
               "{:>7.3f}\n",
               name, e.ret, 100.0 * fraction_of(e.ret, opt.ret), e.income, e.trips, e.steps, e.net_per_100_steps(),
               e.ret_by_weather[0], e.ret_by_weather[1], e.ret_by_weather[2], e.income_per_trip[0],
               e.income_per_trip[1], e.income_per_trip[2]);
  };
  row("optimal (value iteration)", opt);
  row(fmt::format("weather-aware {} (median seed)", algo), aware_ex[am]);
  row(fmt::format("weather-blind {} (median seed)", algo), blind_ex[bm]);
  row("blind policy search (bound)", best_blind_ex);
  const auto [amin, amax] = std::minmax_element(aware_ret.begin(), aware_ret.end());
  const auto [bmin, bmax] = std::minmax_element(blind_ret.begin(), blind_ret.end());
  fmt::print("\nweather-aware: median {:.4f} = {:.2f}% of the optimum (range {:.4f}..{:.4f}); seeds >= 99%: {}/{}\n",
             median(aware_ret), 100.0 * fraction_of(median(aware_ret), opt.ret), *amin, *amax, at99, f.seeds);
  fmt::print("weather-blind: median {:.4f} = {:.2f}% of the optimum (range {:.4f}..{:.4f})\n", median(blind_ret),
             100.0 * fraction_of(median(blind_ret), opt.ret), *bmin, *bmax);
  fmt::print("value of the weather observation:\n"
             "  learnt  (median aware - median blind):       return {:+.4f}, income {:+.4f} $/episode, {:+.3f} $/100 steps\n"
             "  planned (optimum - best blind policy found): return {:+.4f}, income {:+.4f} $/episode, {:+.3f} $/100 steps\n"
             "  (blind policy search: {} improving rounds; a lower bound on the best blind policy, not its optimum)\n",
             median(aware_ret) - median(blind_ret), median(aware_inc) - median(blind_inc),
             aware_ex[am].net_per_100_steps() - blind_ex[bm].net_per_100_steps(), opt.ret - best_blind_ex.ret,
             opt.income - best_blind_ex.income, opt.net_per_100_steps() - best_blind_ex.net_per_100_steps(),
             best_blind.rounds);
  fmt::print("training: aware {:.2f} s ({} steps), blind {:.2f} s ({} steps) over {} seeds; wall {:.2f} s\n", aware_secs,
             aware_steps, blind_secs, blind_steps, f.seeds, wall);

  if (f.sample_episodes > 0) {
    fmt::print("\nsampled through the meter ({} episodes, seed 7; median seeds): net income per trip, fare per trip by\n"
               "drop-off weather, net per 100 steps\n", f.sample_episodes);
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
      "optimum, expected income (the meter's net) per episode and per trip by weather; the best blind policy a\n"
      "local policy search finds; then a sampled check through the fare meter and trip ledger.\n\n"
      "Agents: the algorithm's tuned stochastic preset (dyna-q: counts model with expected updates, alpha 1,\n"
      "gamma 1, Q0 0) with the bench's budget and exploration: --episodes, epsilon linear from --epsilon-start\n"
      "to --epsilon-end over the budget, --planning-steps for the model-based agents.\n\n"
      "Example:\n  smart-taxi bench weather --seeds 5 --algo dyna-q --json");
  cmd->add_option("--seeds", f->seeds, "Seeds (env seed i, agent seed 1000+i)")->capture_default_str();
  cmd->add_option("--algo", f->algo, "Learning algorithm (its tuned stochastic preset)")->capture_default_str();
  cmd->add_option("--episodes", f->episodes, "Training episodes per agent")->capture_default_str();
  cmd->add_option("--epsilon-start", f->epsilon_start, "Exploration rate in the first episode")->capture_default_str();
  cmd->add_option("--epsilon-end", f->epsilon_end, "Exploration rate in the last episode (linear in between)")
      ->capture_default_str();
  cmd->add_option("--alpha", f->alpha, "Constant step size instead of the preset's (0 = preset's)");
  cmd->add_option("--planning-steps", f->planning_steps, "Planning updates per real step (dyna-q, prioritized-sweeping)")
      ->capture_default_str()
      ->each([f](const std::string&) { f->planning_steps_set = true; });
  cmd->add_option("--horizon", f->horizon, "TimeLimit of the env and of exact evaluation")->capture_default_str();
  cmd->add_option("--sample-episodes", f->sample_episodes, "Episodes of the sampled meter check (0 = skip)")
      ->capture_default_str();
  cmd->add_option("--threads", f->threads, "Worker threads for the training runs (0 = one per core; results do not depend on it)")
      ->capture_default_str();
  cmd->add_flag("--json", f->json, "One JSON object per line (env, optimum, each seed, medians, best blind, value, sampled)");
  f->biz.add_env_options(*cmd);
  f->biz.add_tariff_options(*cmd);
  cmd->callback([f] { run_weather_bench(*f); });
}

}  // namespace smarttaxi::cli
