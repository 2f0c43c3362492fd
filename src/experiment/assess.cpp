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

// The fickle env (Gymnasium 1.2+'s fickle_passenger) as a table. Gymnasium's P has no fickle
// outcomes (its step redraws the destination after the table's draw), and its 500 observations
// do not say whether the change of mind is still to come; so this table has two states for each,
// s (settled) and s + S (pending). From a pending state an outcome that moves the taxi with the
// passenger aboard (judged on s, as TaxiEnv::apply_fickle judges it) splits into one outcome per
// other destination, each with 1/(L−1) of its probability, to the settled state; every other
// outcome stays pending. An episode starts pending with the env's threshold (TaxiEnv::reset).
TabularMdp fickle_table(const TaxiModel& model, const TabularMdp& base, double threshold) {
  const std::uint32_t S = base.num_states;
  const std::uint32_t A = base.num_actions;
  const int L = model.map().num_locs();
  MdpBuilder b(2 * S, A);
  for (std::uint32_t pending = 0; pending < 2; ++pending) {
    for (std::uint32_t s = 0; s < S; ++s) {
      for (std::uint32_t a = 0; a < A; ++a) {
        b.next_pair();
        for (const Outcome& o : base.at(s, a)) {
          if (pending == 0) {
            b.add(o.prob, o.next, o.reward, o.terminated);
          } else if (!model.on_board(s) || model.cell(s) == model.cell(o.next)) {
            b.add(o.prob, o.next + S, o.reward, o.terminated);
          } else {
            const int who = model.carried(s);
            const int old = model.dest_of(s, who);
            for (int d = 0; d < L; ++d) {
              if (d != old) b.add(o.prob / (L - 1), model.with_dest_of(o.next, who, d), o.reward, o.terminated);
            }
          }
        }
      }
    }
  }
  std::vector<double> initial(2 * S, 0.0);
  for (std::uint32_t s = 0; s < S; ++s) {
    initial[s] = base.initial[s] * (1.0 - threshold);
    initial[s + S] = base.initial[s] * threshold;
  }
  return b.finish(std::move(initial));
}

// The key of everything that shapes an env's table: the env part of the config file.
std::string env_key(const RunConfig& config, const TabularMdp& mdp) {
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
  return key;
}

bool fickle(const RunConfig& config) { return config.env_kind == EnvKind::taxi && config.taxi.fickle_passenger; }

}  // namespace

const TabularMdp& assessed_table(const RunConfig& config, const TabularMdp& mdp) {
  if (!fickle(config)) return mdp;
  static std::mutex mu;
  static std::map<std::string, TabularMdp> cache;
  const std::string key = env_key(config, mdp) + "|" + std::to_string(config.taxi.fickle_probability);
  std::lock_guard lock(mu);
  auto it = cache.find(key);
  if (it != cache.end()) return it->second;
  const TaxiModelPtr model = make_run_taxi_model(config);
  return cache.emplace(key, fickle_table(*model, mdp, config.taxi.fickle_threshold())).first->second;
}

const Optimum& optimum_for(const RunConfig& config, const TabularMdp& env_table) {
  static std::mutex mu;
  static std::map<std::string, Optimum> cache;
  const TabularMdp& mdp = assessed_table(config, env_table);
  const std::string key =
      env_key(config, env_table) + (fickle(config) ? "|fickle|" + std::to_string(config.taxi.fickle_probability) : "");
  {
    std::lock_guard lock(mu);
    auto it = cache.find(key);
    if (it != cache.end()) return it->second;
  }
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
  std::lock_guard lock(mu);
  return cache.emplace(key, std::move(o)).first->second;  // (a racing thread's equal one kept)
}

Assessment assess_policy(const RunConfig& config, const TabularMdp& env_table, const Policy& policy,
                         std::int64_t sample_episodes, std::uint64_t sample_seed) {
  const Optimum& opt = optimum_for(config, env_table);
  const TabularMdp& mdp = assessed_table(config, env_table);
  Assessment a;
  a.deterministic = opt.deterministic;
  a.optimum = opt.mean;
  // A weather-blind policy acts on the taxi part of the state (one action per taxi state: a third
  // of the weather table's states); any other size is a mistake (an empty one divided by zero).
  // A fickle env's table has a settled and a pending state per observation (fickle_table).
  const bool lifted = (config.env_kind == EnvKind::weather_blind || fickle(config)) && policy.size() > 0 &&
                      policy.size() * (fickle(config) ? 2 : 3) == mdp.num_states;
  if (policy.size() != mdp.num_states && !lifted) {
    throw Error(fmt::format("a policy of {} states for an env of {}", policy.size(), env_table.num_states));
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
    a.num_starts = static_cast<std::uint32_t>(env_table.start_states().size());
    if (sample_episodes > 0) {
      if (config.env_kind == EnvKind::taxi) {
        TaxiEnv env(make_run_taxi_model(config));
        a.sampled = sample_return(env, policy, sample_episodes, Seed(sample_seed));  // (the env's observations)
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
