// The paper and tuned presets, and the Taxi entry point that trains any algorithm by name.
#include "smarttaxi/agents/presets.hpp"

#include <fmt/format.h>

#include "smarttaxi/agents/shortest_path.hpp"

namespace smarttaxi {

Preset paper_preset(Algo algo) {
  Preset p;
  p.name = "paper";
  p.description = "the study's setup: eps 0.1 x0.99/episode over the allowed set, argmax over all, "
                  "alpha 0.1, gamma 0.95, 1000 episodes of <= 30 steps";
  AgentConfig& a = p.agent;
  a.algo = algo;
  a.alpha = Schedule::constant(0.1);
  a.epsilon = Schedule::exponential(0.1, 0.99, 0.0);
  a.gamma = 0.95;
  a.initial_q = 0.0;
  a.explore = MaskKind::study;
  a.exploit = MaskKind::all;
  a.planning_steps = 50;
  p.train.episodes = 1000;
  p.train.max_steps = 30;
  return p;
}

Preset tuned_preset(Algo algo, bool stochastic) {
  Preset p;
  p.name = "tuned";
  AgentConfig& a = p.agent;
  a.algo = algo;
  // Shared by all tuned presets: ε-greedy over Gymnasium's action mask (exploration and
  // exploitation), lowest-index ties, the env's own TimeLimit (200).
  a.explore = MaskKind::gym;
  a.exploit = MaskKind::gym;
  a.gamma = 0.99;
  a.alpha = Schedule::constant(0.1);
  a.epsilon = Schedule::constant(0.1);
  p.train.max_steps = 0;
  switch (algo) {
    case Algo::sarsa:
      // Greedy SARSA with optimistic initial values (S&B §2.6): Q0 = 20 is above every return,
      // so untried actions are tried systematically; α = 1 suits the deterministic table.
      // Stochastic envs: α 0.1, ε 0.1 decayed to a 0.001 floor, Q0 = 0.
      a.alpha = Schedule::constant(stochastic ? 0.1 : 1.0);
      a.epsilon = stochastic ? Schedule::exponential(0.1, 0.999, 0.001) : Schedule::constant(0.0);
      a.initial_q = stochastic ? 0.0 : 20.0;
      a.gamma = 1.0;
      p.train.episodes = stochastic ? 20000 : 1000;
      break;
    case Algo::expected_sarsa:
      a.alpha = Schedule::constant(stochastic ? 0.1 : 1.0);
      a.epsilon = Schedule::constant(0.1);
      a.initial_q = stochastic ? 0.0 : 20.0;
      p.train.episodes = stochastic ? 20000 : 4000;
      break;
    case Algo::q_learning:
      // The reference settings: α 0.1, γ 0.99, ε 0.1 (constant), Q0 = 0.
      p.train.episodes = stochastic ? 20000 : 10000;
      break;
    case Algo::double_q:
      // Deterministic table: α 0.7, ε 0.7 (constant), Q0 = 20, γ 0.99. The double estimator
      // Q_other(s', argmax Q_own(s')) stays below max Q(s') until both tables agree on every action
      // of s', and each real step updates only one of them: with ε 0.1 the non-greedy actions are
      // tried too rarely for that, and an optimal action left underestimated is never chosen
      // greedily (the former α 0.5, ε 0.1, Q0 0 ended at a median 7.8967, 1/30 seeds optimal).
      // Off-policy, so heavy exploration costs nothing in the greedy policy (docs/agents.md).
      a.alpha = Schedule::constant(stochastic ? 0.1 : 0.7);
      if (!stochastic) {
        a.epsilon = Schedule::constant(0.7);
        a.initial_q = 20.0;
      }
      p.train.episodes = stochastic ? 20000 : 10000;
      break;
    case Algo::dyna_q:
      // Optimistic Q0 = 20 plus 50 planning updates per step spread the optimism through the
      // model; α = 1 on the deterministic table; counts model with expected updates when noisy.
      // Noisy tables: Q0 = 0 (optimism left on rarely tried pairs misleads the greedy policy) and
      // ε 0.5 for 5000 episodes: the greedy policy is the optimum of the *empirical* model, so its
      // loss comes from pairs with few samples; ε 0.1 left ~2.5% of the optimum on the table, ε 0.5
      // samples the pairs off the greedy path often enough for >= 99% (docs/agents.md).
      a.alpha = Schedule::constant(1.0);
      a.initial_q = stochastic ? 0.0 : 20.0;
      a.planning_steps = 50;
      a.model = stochastic ? ModelKind::counts : ModelKind::deterministic;
      if (stochastic) a.epsilon = Schedule::constant(0.5);
      p.train.episodes = stochastic ? 5000 : 500;
      break;
    case Algo::prioritized_sweeping:
      a.alpha = Schedule::constant(1.0);
      a.initial_q = stochastic ? 0.0 : 20.0;
      a.planning_steps = 50;
      a.model = stochastic ? ModelKind::counts : ModelKind::deterministic;
      p.train.episodes = stochastic ? 2000 : 500;
      break;
    case Algo::random:
      a.gamma = 0.99;
      a.explore = MaskKind::all;
      a.exploit = MaskKind::all;
      p.train.episodes = 1000;
      break;
    case Algo::shortest_path:
    case Algo::value_iteration:
    case Algo::policy_iteration:
      a.gamma = 1.0;
      a.explore = MaskKind::all;
      a.exploit = MaskKind::all;
      p.train.episodes = 1;
      break;
  }
  // The optimum that counts is undiscounted: on noisy tables a discounted agent prefers a
  // different (worse undiscounted) policy, so stochastic presets learn with γ = 1.
  if (stochastic) a.gamma = 1.0;
  p.description = fmt::format("tuned {}{}", algo_name(algo), stochastic ? " (stochastic env)" : "");
  return p;
}

Preset make_preset(std::string_view name, Algo algo, bool stochastic) {
  if (name == "paper") return paper_preset(algo);
  if (name == "tuned") return tuned_preset(algo, stochastic);
  throw Error(fmt::format("unknown preset '{}': expected paper or tuned", name));
}

ActionMasks taxi_masks(const TaxiModel& model, MaskKind k) {
  switch (k) {
    case MaskKind::all: return {};
    case MaskKind::gym: return gym_masks(model);
    case MaskKind::study: return study_allowed_masks(model);
  }
  return {};
}

TrainResult train_taxi(TaxiEnv& env, const AgentConfig& cfg, const TrainConfig& tc, const ProgressFn& progress) {
  if (cfg.algo == Algo::shortest_path) {
    cfg.validate();
    TrainResult r;
    r.algo = cfg.algo;
    r.policy = shortest_path_policy(env.model());
    return r;
  }
  return train_agent(env, cfg, tc, taxi_masks(env.model(), cfg.explore), taxi_masks(env.model(), cfg.exploit),
                     progress);
}

}  // namespace smarttaxi
