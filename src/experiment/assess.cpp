#include "smarttaxi/assess.hpp"

#include <algorithm>
#include <limits>
#include <map>
#include <mutex>

#include <fmt/format.h>

#include "smarttaxi/agents/evaluate.hpp"
#include "smarttaxi/error.hpp"
#include "smarttaxi/agents/planning.hpp"
#include "smarttaxi/env.hpp"
#include "smarttaxi/weather.hpp"

namespace smarttaxi {

bool Assessment::optimal() const {
  if (deterministic) return num_optimal == num_starts && num_starts > 0;
  return gap <= 1e-9;
}

namespace {

// True if V* is also the optimum within `horizon` steps from every start of a deterministic
// table: the optimal policy's path from each start ends within the limit with V*, and no path
// cut at the limit can return more (every non-terminal reward r <= r_max, horizon·r_max <= V*).
bool optimum_within(const TabularMdp& mdp, const std::vector<double>& v, const Policy& policy, int horizon) {
  double r_max = -std::numeric_limits<double>::infinity();
  for (const Outcome& out : mdp.outcomes) {
    if (!out.terminated) r_max = std::max(r_max, out.reward);
  }
  LoopAwareRollout rollout;
  for (std::uint32_t s : mdp.start_states()) {
    const PolicyRollout r = rollout.run(mdp, policy, s, horizon, [](std::uint32_t) {});
    if (!r.terminated || r.ret != v[s]) return false;
    if (r_max > -std::numeric_limits<double>::infinity() && static_cast<double>(horizon) * r_max > v[s]) return false;
  }
  return true;
}

}  // namespace

const Optimum& optimum_for(const RunConfig& config, const TabularMdp& mdp) {
  static std::mutex mu;
  static std::map<std::string, Optimum> cache;
  // The key is everything that shapes the table: the env part of the config file.
  std::string key = config.env_id() + "|" + std::to_string(config.taxi.rainy_probability) + "|" +
                    std::to_string(mdp.num_states) + "|" + std::to_string(mdp.outcomes.size()) + "|" +
                    std::to_string(config.taxi.max_episode_steps) + "|" + std::to_string(config.weather.max_episode_steps);
  if (config.env_kind != EnvKind::taxi || config.reward != RewardMode::gym) {
    RunConfig env_only;
    env_only.env_kind = config.env_kind;
    env_only.taxi = config.taxi;
    env_only.reward = config.reward;
    env_only.tariff = config.tariff;
    env_only.weather = config.weather;
    key += "|" + to_toml(env_only);
  }
  std::lock_guard lock(mu);
  auto it = cache.find(key);
  if (it != cache.end()) return it->second;
  Optimum o;
  ValueIterationOptions vo;
  vo.gamma = 1.0;
  vo.tolerance = 0.0;  // exact fixed point
  vo.max_iterations = 100000;
  PlanningResult p = value_iteration(mdp, vo);
  if (!p.converged) {
    vo.tolerance = 1e-12;
    p = value_iteration(mdp, vo);
  }
  // Stochastic envs: the optimum under the time limit (exactly `horizon` backups), the same
  // horizon the policies are evaluated with (an improper policy has no infinite-horizon value).
  // Deterministic ones too where the limit binds: some start's optimal tour is longer than it
  // (a big map; --max-steps below a tour), where V* is out of reach within the limit and no
  // policy would ever count as optimal from that start.
  const int horizon = config.env_kind == EnvKind::taxi ? config.taxi.max_episode_steps : config.weather.max_episode_steps;
  const bool deterministic = is_deterministic(mdp);
  if (horizon > 0 && (!deterministic || !optimum_within(mdp, p.v, p.policy, horizon))) {
    ValueIterationOptions fo;
    fo.gamma = 1.0;
    fo.horizon = horizon;
    PlanningResult f = value_iteration(mdp, fo);
    p.v = std::move(f.v);
    o.within_limit = deterministic;
  }
  o.v = std::move(p.v);
  o.policy = std::move(p.policy);
  o.mean = initial_mean(mdp, o.v);
  o.deterministic = deterministic;
  return cache.emplace(key, std::move(o)).first->second;
}

Assessment assess_policy(const RunConfig& config, const TabularMdp& mdp, const Policy& policy,
                         std::int64_t sample_episodes, std::uint64_t sample_seed) {
  const Optimum& opt = optimum_for(config, mdp);
  Assessment a;
  a.deterministic = opt.deterministic;
  a.optimum = opt.mean;
  // A weather-blind policy acts on the taxi part of the state (one action per taxi state: a third
  // of the weather table's states); any other size is a mistake (an empty one divided by zero).
  const bool blind = config.env_kind == EnvKind::weather_blind && policy.size() > 0 &&
                     policy.size() * 3 == mdp.num_states;
  if (policy.size() != mdp.num_states && !blind) {
    throw Error(fmt::format("a policy of {} states for an env of {}", policy.size(), mdp.num_states));
  }
  Policy full = policy;
  if (policy.size() != mdp.num_states) {
    full.resize(mdp.num_states);
    for (std::uint32_t s = 0; s < mdp.num_states; ++s) full[s] = policy[s % policy.size()];
  }
  const int horizon = config.env_kind == EnvKind::taxi ? config.taxi.max_episode_steps : config.weather.max_episode_steps;
  // A run's time limit is at least 1 (config_fields.cpp): the evaluation's horizon and what
  // ends a sampled episode of a policy that loops.
  SMARTTAXI_CHECK(horizon > 0);
  if (opt.within_limit) a.within_limit = horizon;
  if (opt.deterministic) {
    const GreedyEvaluation g = evaluate_deterministic(mdp, full, opt.v, horizon);
    a.exact_return = g.mean_return;
    a.num_starts = g.num_starts;
    a.num_optimal = g.num_optimal;
  } else {
    PolicyEvalOptions po;
    po.gamma = 1.0;
    po.tolerance = 1e-12;
    po.max_sweeps = 200000;
    po.horizon = horizon;  // the TimeLimit: exact expected return of an episode as the env runs it
    a.exact_return = expected_return(mdp, full, po);
    a.num_starts = static_cast<std::uint32_t>(mdp.start_states().size());
    if (sample_episodes > 0) {
      if (config.env_kind == EnvKind::taxi) {
        TaxiEnv env(make_run_taxi_model(config));
        a.sampled = sample_return(env, full, sample_episodes, Seed(sample_seed));
      } else {
        WeatherEnv env(config.weather_env_config());
        a.sampled = sample_return(env, full, sample_episodes, Seed(sample_seed));
      }
    }
  }
  a.gap = a.optimum - a.exact_return;
  return a;
}

}  // namespace smarttaxi
