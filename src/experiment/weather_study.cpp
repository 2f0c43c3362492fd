// What the weather observation is worth (see weather_study.hpp and docs/fares-and-weather.md).
#include "smarttaxi/weather_study.hpp"

#include <algorithm>
#include <array>
#include <atomic>
#include <chrono>
#include <cmath>
#include <exception>
#include <numeric>
#include <string>
#include <thread>

#include <fmt/format.h>

#include "smarttaxi/agents/evaluate.hpp"
#include "smarttaxi/agents/planning.hpp"
#include "smarttaxi/error.hpp"
#include "smarttaxi/ledger.hpp"
#include "smarttaxi/session.hpp"

namespace smarttaxi {

namespace {

template <class Count>
TabularMdp counting_table(const TabularMdp& m, Count&& count) {
  TabularMdp t = m;
  for (Outcome& o : t.outcomes) o.reward = count(o) ? 1.0 : 0.0;
  return t;
}

}  // namespace

TabularMdp trips_table(const TabularMdp& m) {
  return counting_table(m, [](const Outcome& o) { return o.terminated; });
}

TabularMdp steps_table(const TabularMdp& m) {
  return counting_table(m, [](const Outcome&) { return true; });
}

// ---------------------------------------------------------------------------------------------
// Exact evaluation

WeatherEvaluator::WeatherEvaluator(const WeatherModel& model, int horizon)
    : model_(model), horizon_(horizon), trips_(trips_table(model.mdp())), steps_(steps_table(model.mdp())) {
  if (horizon < 1) throw Error(fmt::format("the evaluation horizon must be >= 1, got {}", horizon));
}

PolicyFigures WeatherEvaluator::evaluate(const Policy& policy) const {
  const TabularMdp& m = model_.mdp();
  if (policy.size() != m.num_states) {
    throw Error(fmt::format("a policy of {} actions for the {}-state weather table", policy.size(), m.num_states));
  }
  PolicyEvalOptions o;
  o.horizon = horizon_;
  const std::vector<double> v = policy_values(m, policy, o);
  const std::vector<double> money = policy_values(model_.metered_mdp(), policy, o);
  const std::vector<double> trips = policy_values(trips_, policy, o);
  const std::vector<double> steps = policy_values(steps_, policy, o);
  PolicyFigures e;
  e.ret = initial_mean(m, v);
  e.income = initial_mean(m, money);
  e.trips = initial_mean(m, trips);
  e.steps = initial_mean(m, steps);
  const std::uint32_t T = model_.taxi_states();
  const std::vector<double>& base = model_.geometry().mdp().initial;
  for (int w = 0; w < kNumWeathers; ++w) {
    const std::uint32_t off = static_cast<std::uint32_t>(w) * T;
    double mass = 0;
    for (std::uint32_t s = 0; s < T; ++s) mass += m.initial[off + s];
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

// ---------------------------------------------------------------------------------------------
// Sampled through the meter

SampledIncome sample_income(const WeatherModelPtr& model, const Policy& policy, std::int64_t episodes, std::uint64_t seed) {
  SMARTTAXI_CHECK(model != nullptr);
  if (policy.size() != model->num_states()) {
    throw Error(fmt::format("a policy of {} actions for the {}-state weather table", policy.size(), model->num_states()));
  }
  for (const std::uint32_t a : policy) {
    if (a >= kNumActions) throw Error(fmt::format("invalid action {} in the policy", a));
  }
  WeatherEnv env(model);
  FareMeter meter(model->geometry(), model->config().tariff);
  const std::uint32_t T = model->taxi_states();
  double sum = 0, sum_sq = 0;
  for (std::int64_t i = 0; i < episodes; ++i) {
    std::uint32_t obs = i == 0 ? env.reset(Seed(seed)).obs : env.reset().obs;
    meter.begin_episode();
    for (;;) {
      const std::uint32_t s = env.state();
      const Weather w = env.weather();
      const std::uint32_t a = policy[obs];
      const StepResult x = env.step_unchecked(a);
      meter.observe(s % T, a, env.state() % T, x.terminated, w, env.elapsed_steps());
      obs = x.obs;
      if (x.terminated || x.truncated) break;
    }
    meter.end_episode();
    const double net = static_cast<double>(meter.episode().net()) / 100.0;
    sum += net;
    sum_sq += net * net;
  }
  SMARTTAXI_CHECK(meter.ledger_fare_total() == meter.cumulative().fare);
  SampledIncome r;
  r.episodes = episodes;
  const IncomeTotals& c = meter.cumulative();
  r.income_per_trip = c.trips ? static_cast<double>(c.net()) / 100.0 / static_cast<double>(c.trips) : 0.0;
  r.net_per_100_steps = c.net_per_100_steps() / 100.0;
  if (episodes > 0) {
    const auto n = static_cast<double>(episodes);
    r.income_per_episode = sum / n;
    r.trips_per_episode = static_cast<double>(c.trips) / n;
    r.steps_per_episode = static_cast<double>(c.steps) / n;
    if (episodes > 1) {
      const double var = std::max(0.0, (sum_sq - sum * sum / n) / (n - 1.0));
      r.income_per_episode_se = std::sqrt(var / n);
    }
  }
  for (std::size_t w = 0; w < r.trips.size(); ++w) {
    const IncomeTotals t = meter.by_weather()[w];
    r.trips[w] = t.trips;
    r.fare_per_trip[w] = t.trips ? static_cast<double>(t.fare) / 100.0 / static_cast<double>(t.trips) : 0.0;
  }
  return r;
}

// ---------------------------------------------------------------------------------------------
// Blind policy search

BlindSearch search_blind_policy(const WeatherModel& model, Policy start, int horizon, int max_rounds) {
  const TabularMdp& m = model.mdp();
  const std::uint32_t T = model.taxi_states();
  if (start.size() != T) throw Error(fmt::format("a blind policy has {} actions, got {}", T, start.size()));
  if (horizon < 1) throw Error(fmt::format("the evaluation horizon must be >= 1, got {}", horizon));
  PolicyEvalOptions o;
  o.horizon = horizon;
  BlindSearch best{start, expected_return(m, lift_blind_policy(start, model), o), 0};
  Policy pi = std::move(start);
  for (int round = 1; round <= max_rounds; ++round) {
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

// ---------------------------------------------------------------------------------------------
// Small statistics

double median(std::vector<double> v) {
  SMARTTAXI_CHECK(!v.empty());
  std::sort(v.begin(), v.end());
  const std::size_t n = v.size();
  return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

std::size_t median_index(const std::vector<double>& v) {
  SMARTTAXI_CHECK(!v.empty());
  std::vector<std::size_t> idx(v.size());
  std::iota(idx.begin(), idx.end(), std::size_t{0});
  std::stable_sort(idx.begin(), idx.end(), [&](std::size_t x, std::size_t y) { return v[x] < v[y]; });
  return idx[(idx.size() - 1) / 2];
}

// ---------------------------------------------------------------------------------------------
// The study

void WeatherStudyConfig::validate() const {
  if (seeds < 1) throw Error(fmt::format("the weather study needs seeds >= 1, got {}", seeds));
  if (weather.max_episode_steps < 1) {
    throw Error(fmt::format("the weather study needs a time limit >= 1 (its evaluation horizon), got {}",
                            weather.max_episode_steps));
  }
  if (threads < 0) throw Error(fmt::format("the weather study needs threads >= 0 (0 = one per core), got {}", threads));
  if (sample_episodes < 0) throw Error(fmt::format("the weather study needs sample episodes >= 0, got {}", sample_episodes));
  weather.validate();
  agent.validate();
  train.validate();
}

RunConfig study_run_config(const WeatherStudyConfig& config, EnvKind view, int seed) {
  SMARTTAXI_CHECK(view == EnvKind::weather || view == EnvKind::weather_blind);
  RunConfig c;
  c.preset = "custom";
  c.env_kind = view;
  c.weather = config.weather;
  c.tariff = config.weather.tariff;
  c.reward = config.weather.reward;
  c.agent = config.agent;
  c.train = config.train;
  c.train.env_seed = static_cast<std::uint64_t>(seed);
  c.train.agent_seed = 1000 + static_cast<std::uint64_t>(seed);
  c.checkpoint_every = 0;
  return c;
}

std::vector<double> WeatherStudy::returns(EnvKind view) const {
  const std::vector<StudyRun>& runs = view == EnvKind::weather_blind ? blind : aware;
  std::vector<double> out;
  for (const StudyRun& r : runs) out.push_back(r.exact.ret);
  return out;
}

std::vector<double> WeatherStudy::incomes(EnvKind view) const {
  const std::vector<StudyRun>& runs = view == EnvKind::weather_blind ? blind : aware;
  std::vector<double> out;
  for (const StudyRun& r : runs) out.push_back(r.exact.income);
  return out;
}

int WeatherStudy::aware_at(double fraction) const {
  return static_cast<int>(std::count_if(aware.begin(), aware.end(), [&](const StudyRun& r) {
    return fraction_of_optimum(r.exact.ret, optimum.ret) >= fraction;
  }));
}

namespace {

// Trains one (seed, view) run through the training session.
StudyRun train_run(const WeatherStudyConfig& config, EnvKind view, int seed) {
  TrainingSession session(study_run_config(config, view, seed));
  StudyRun r;
  session.run(config.train.episodes, [&](const EpisodeMetrics& m) { r.steps += m.rec.steps; });
  r.train_seconds = session.train_seconds();
  r.policy = session.greedy();
  return r;
}

}  // namespace

WeatherStudy run_weather_study(const WeatherStudyConfig& config) {
  config.validate();
  const auto clock0 = std::chrono::steady_clock::now();
  WeatherStudy st;
  st.model = make_weather_model(config.weather);
  const WeatherModel& model = *st.model;
  const int horizon = config.weather.max_episode_steps;
  const WeatherEvaluator eval(model, horizon);

  // The optimum.
  const PlanningResult vi = value_iteration(model.mdp());
  if (!vi.converged) throw Error("value iteration did not converge on the weather table");
  st.v_star = initial_mean(model.mdp(), vi.v);
  st.optimal_policy = vi.policy;
  st.optimum = eval.evaluate(vi.policy);

  // The learners: the same agent, budget and seeds; one sees the weather, one does not. The
  // (seed, view) runs are independent and deterministic, so they run on worker threads.
  const auto n = static_cast<std::size_t>(config.seeds);
  st.aware.resize(n);
  st.blind.resize(n);
  std::vector<std::string> failures(2 * n);
  {
    std::atomic<std::size_t> next_job{0};
    auto worker = [&] {
      for (std::size_t job = next_job++; job < 2 * n; job = next_job++) {
        const std::size_t i = job / 2;
        const bool aware = job % 2 == 0;
        try {
          (aware ? st.aware : st.blind)[i] =
              train_run(config, aware ? EnvKind::weather : EnvKind::weather_blind, static_cast<int>(i));
        } catch (const std::exception& e) {
          failures[job] = e.what();
        }
      }
    };
    const unsigned hw = std::max(1U, std::thread::hardware_concurrency());
    const std::size_t threads =
        std::min<std::size_t>(2 * n, config.threads > 0 ? static_cast<std::size_t>(config.threads) : hw);
    std::vector<std::thread> pool;
    for (std::size_t t = 1; t < threads; ++t) pool.emplace_back(worker);
    worker();
    for (std::thread& t : pool) t.join();
  }
  for (const std::string& e : failures) {
    if (!e.empty()) throw Error(e);
  }
  for (std::size_t i = 0; i < n; ++i) {
    st.aware[i].exact = eval.evaluate(st.aware[i].policy);
    st.blind[i].exact = eval.evaluate(lift_blind_policy(st.blind[i].policy, model));
  }
  const std::vector<double> blind_ret = st.returns(EnvKind::weather_blind);
  st.aware_median = median_index(st.returns(EnvKind::weather));
  st.blind_median = median_index(blind_ret);

  // The best blind policy we can plan, from the best learnt blind policy and from the optimal
  // policy of each weather (read as a blind policy).
  st.best_blind.ret = -1e300;
  {
    std::vector<Policy> starts;
    starts.push_back(st.blind[static_cast<std::size_t>(std::max_element(blind_ret.begin(), blind_ret.end()) -
                                                       blind_ret.begin())]
                         .policy);
    const std::uint32_t T = model.taxi_states();
    for (int w = 0; w < kNumWeathers; ++w) {
      starts.emplace_back(vi.policy.begin() + static_cast<std::ptrdiff_t>(w) * T,
                          vi.policy.begin() + static_cast<std::ptrdiff_t>(w + 1) * T);
    }
    for (Policy& s : starts) {
      BlindSearch r = search_blind_policy(model, std::move(s), horizon);
      if (r.ret > st.best_blind.ret) st.best_blind = std::move(r);
    }
  }
  st.best_blind_exact = eval.evaluate(lift_blind_policy(st.best_blind.policy, model));

  // Sampled check through the fare meter and the trip ledger (median seeds).
  if (config.sample_episodes > 0) {
    st.sampled = true;
    st.sampled_aware = sample_income(st.model, st.aware[st.aware_median].policy, config.sample_episodes, config.sample_seed);
    st.sampled_blind = sample_income(st.model, lift_blind_policy(st.blind[st.blind_median].policy, model),
                                     config.sample_episodes, config.sample_seed);
    st.sampled_optimal = sample_income(st.model, vi.policy, config.sample_episodes, config.sample_seed);
  }
  st.wall_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - clock0).count();
  return st;
}

}  // namespace smarttaxi
