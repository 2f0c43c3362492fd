/// @file tabular.hpp
/// Model-free tabular agents: SARSA, Expected SARSA, Q-learning (one template, the rule is a
/// compile-time parameter), Double Q-learning and a random agent. Each is its update rule; the
/// episode loop is `train` (runner.hpp) and action selection is EpsilonGreedy (explore.hpp).
#pragma once

#include <cstdint>
#include <utility>
#include <vector>

#include "smarttaxi/agents/config.hpp"
#include "smarttaxi/agents/explore.hpp"
#include "smarttaxi/agents/greedy_table.hpp"
#include "smarttaxi/agents/masks.hpp"
#include "smarttaxi/agents/qtable.hpp"
#include "smarttaxi/binfile.hpp"
#include "smarttaxi/rng.hpp"

namespace smarttaxi {

/// What the tabular agents share: the Q table, ε-greedy selection, schedules, γ and the
/// agent's own generator (separate from the env's).
class TabularAgentBase {
 public:
  /// `explore` / `exploit`: one mask per state, or empty for all actions.
  TabularAgentBase(std::uint32_t num_states, std::uint32_t num_actions, const AgentConfig& config,
                   const ActionMasks& explore = {}, const ActionMasks& exploit = {}, std::uint64_t seed = 0)
      : q_(num_states, num_actions, config.initial_q),
        alpha_schedule_(config.alpha),
        epsilon_schedule_(config.epsilon),
        gamma_(config.gamma),
        rng_(seed) {
    config.validate();
    policy_.explore = resolve_masks(explore, num_states, num_actions);
    policy_.exploit = resolve_masks(exploit, num_states, num_actions);
    policy_.random_ties = config.random_ties;
    begin_episode(0);
  }

  /// Reseeds the agent's generator.
  void seed(std::uint64_t s) { rng_.seed_with(s); }
  /// Sets α and ε for episode `episode` from the schedules.
  void begin_episode(std::int64_t episode) {
    alpha_ = alpha_schedule_.at(episode);
    policy_.set_epsilon(epsilon_schedule_.at(episode));
  }
  /// The first action of an episode: ε-greedy in s (the greedy action from the direct path's
  /// table where it is in step: the same action).
  [[gnu::always_inline]] std::uint32_t begin(std::uint32_t s) {
    if (direct_.synced()) {
      if (policy_.explores(rng_)) return uniform_action(policy_.explore[s], rng_);
      return direct_.best(s);
    }
    return policy_.select(q_, s, rng_);
  }
  /// Nothing to do at the end of an episode for these agents.
  void end_episode() {}

  double epsilon() const { return policy_.epsilon(); }
  double alpha() const { return alpha_; }
  double gamma() const { return gamma_; }
  /// The table the agent acts greedily on.
  const QTable& q() const { return q_; }
  /// The table, to change (the direct path's greedy bytes are recomputed before it next runs).
  QTable& q() {
    direct_.invalidate();
    return q_;
  }
  const EpsilonGreedy& policy() const { return policy_; }
  /// The direct path's table where its greedy bytes are in step with Q (its best(s) is then
  /// each row's greedy action), else nullptr.
  const GreedyTable* greedy_bytes() const { return direct_.synced() ? &direct_ : nullptr; }
  /// The greedy policy (lowest-index ties, exploit mask).
  Policy greedy() const { return greedy_policy(q_, policy_.exploit); }
  FastRng& rng() { return rng_; }

  /// Appends the learnt state (Q table, generator) to a checkpoint payload. α and ε are not
  /// stored: they follow from the schedules and the episode index.
  void save_state(ByteWriter& w) const {
    w.put_vector(q_.values());
    for (std::uint64_t x : rng_.get_state()) w.put(x);
  }
  /// Reads what save_state wrote. Throws smarttaxi::Error on a damaged payload.
  void load_state(ByteReader& r) {
    direct_.invalidate();
    q_.values() = r.get_finite_doubles(q_.values().size());
    FastRng::State st;
    for (auto& x : st) x = r.get<std::uint64_t>();
    rng_.set_state(st);
  }

 protected:
  /// The greedy action in s2 after learning, then ε-greedy on it.
  std::uint32_t next_action(std::uint32_t s2) {
    if (policy_.explores(rng_)) return uniform_action(policy_.explore[s2], rng_);
    return policy_.greedy(q_, s2, rng_);
  }

  /// The runner's direct path (greedy_table.hpp): `table` if it applies to m (no random
  /// ties), in step with q_, else nullptr.
  GreedyTable* direct_table(const TabularMdp& m) {
    if (policy_.random_ties) return nullptr;
    return direct_.ready(m, policy_.exploit, q_);
  }
  /// The ε-greedy next action in s2 of the direct path after the update of Q(s, ·): the
  /// entry's greedy action, or the row's new one where s2 = s.
  std::uint32_t next_action_direct(std::uint32_t s, std::uint32_t s2, std::uint32_t greedy) {
    if (policy_.explores(rng_)) return uniform_action(policy_.explore[s2], rng_);
    return s2 == s ? direct_.best(s) : greedy;
  }

  QTable q_;
  GreedyTable direct_;  ///< the direct path's table (agents with step_direct keep it in step)
  EpsilonGreedy policy_;
  Schedule alpha_schedule_;
  Schedule epsilon_schedule_;
  double alpha_ = 0.1;
  double gamma_ = 0.99;
  FastRng rng_;
};

/// A direct stepper (runner.hpp's DirectAgent) that calls the agent's own `step_direct`.
template <class Agent>
class CallingStepper {
 public:
  CallingStepper(Agent& ag, GreedyTable::View t) : ag_(ag), t_(t) {}
  const GreedyEntry* entries() const { return t_.entries; }
  double reward(const GreedyEntry& e) const { return t_.reward(e); }
  template <std::uint32_t A = 0>
  std::uint32_t step(std::uint32_t s, std::uint32_t a, const GreedyEntry& e, bool truncated) {
    return ag_.step_direct(s, a, e, truncated);
  }
  void finish() {}

 private:
  Agent& ag_;
  GreedyTable::View t_;
};

/// Which one-step TD target a TdAgent uses.
enum class TdRule : std::uint8_t { sarsa, expected_sarsa, q_learning };

/// One-step TD control. Update Q(s,a) += α (target − Q(s,a)) with target
/// r + γ·X(s') (X = 0 if s' is terminal), where X is
/// * SARSA (S&B §6.4): Q(s', a') for the next action a' chosen ε-greedily *before* the update
///   (and returned, so the agent then takes it);
/// * Expected SARSA (S&B §6.6): E_π Q(s', ·) under the ε-greedy policy;
/// * Q-learning (S&B §6.5): max over the exploit mask of Q(s', ·).
/// For Expected SARSA and Q-learning the next action is chosen after the update.
/// On truncation the target still bootstraps; the returned action is then unused.
/// SARSA with λ > 0 is SARSA(λ) with replacing traces (S&B §12.7): the TD error
/// δ = target − Q(s,a) updates every traced pair by α δ e, the pair (s,a) gets e = 1, traces
/// decay by γλ per step, are dropped below 1e-6 and cleared at the end of each episode.
template <TdRule Rule>
class TdAgent : public TabularAgentBase {
 public:
  TdAgent(std::uint32_t num_states, std::uint32_t num_actions, const AgentConfig& config,
          const ActionMasks& explore = {}, const ActionMasks& exploit = {}, std::uint64_t seed = 0)
      : TabularAgentBase(num_states, num_actions, config, explore, exploit, seed) {
    if constexpr (Rule == TdRule::sarsa) {
      lambda_ = config.lambda;
      plain_ = !(lambda_ > 0) && !config.random_ties;
      if (lambda_ > 0) {
        trace_.assign(q_.values().size(), 0.0);
        active_.reserve(q_.values().size());
      }
    }
  }

  /// Learns from (s, a, r, s2) and returns the next action.
  std::uint32_t step(std::uint32_t s, std::uint32_t a, double r, std::uint32_t s2, bool terminated,
                     bool truncated) {
    direct_.invalidate();
    double& qsa = q_(s, a);
    if constexpr (Rule == TdRule::sarsa) {
      if (!plain_) [[unlikely]] return sarsa_general(qsa, s, a, r, s2, terminated);
      if (terminated) {
        qsa += alpha_ * (r - qsa);
        return 0;
      }
      // The greedy entry first (off the coin's branch), then the coin: the same draws and
      // the same action as select().
      const ArgmaxEntry g = argmax_of(s2);
      std::uint32_t a2 = g.i;
      double q2 = g.v;
      if (policy_.explores(rng_)) {
        a2 = uniform_action(policy_.explore[s2], rng_);
        q2 = q_(s2, a2);
      }
      qsa += alpha_ * (r + gamma_ * q2 - qsa);
      return a2;
    } else if constexpr (Rule == TdRule::expected_sarsa) {
      const double target = terminated ? r : r + gamma_ * policy_.expected_value(q_, s2);
      qsa += alpha_ * (target - qsa);
      if (terminated || truncated) return 0;
      return next_action(s2);
    } else {
      if (terminated) {
        qsa += alpha_ * (r - qsa);
        return 0;
      }
      std::uint32_t g = q_.argmax(s2, policy_.exploit[s2]);
      qsa += alpha_ * (r + gamma_ * q_(s2, g) - qsa);
      if (truncated) return 0;
      if (policy_.explores(rng_)) return uniform_action(policy_.explore[s2], rng_);
      if (policy_.random_ties) return q_.argmax_random(s2, policy_.exploit[s2], rng_);
      if (s2 == s) g = q_.argmax(s2, policy_.exploit[s2]);  // the update may have changed the row
      return g;
    }
  }

  /// The direct path's table for m (runner.hpp's DirectAgent), nullptr for SARSA(λ) or random ties.
  GreedyTable* greedy_table(const TabularMdp& m) {
    if constexpr (Rule == TdRule::sarsa) {
      if (!plain_) return nullptr;
    }
    return direct_table(m);
  }

  /// The direct path's step (runner.hpp's DirectAgent): `step(s, a, reward(e), e.next,
  /// e.terminated(), truncated)` with the greedy action of e.next read from e, the same update,
  /// draws and action. The agent's hot state (α, γ, the coin's threshold, the generator, the
  /// table's pointers) is copied into values, so the loop keeps them in registers; made per
  /// episode once `greedy_table` returned the table, `finish` hands the generator back.
  class DirectStepper {
   public:
    explicit DirectStepper(TdAgent& ag)
        : ag_(ag),
          t_(ag.direct_.view()),
          q_(ag.q_.values().data()),
          explore_(ag.policy_.explore.data()),
          alpha_(ag.alpha_),
          gamma_(ag.gamma_),
          threshold_(ag.policy_.threshold()),
          rng_(ag.rng_),
          num_actions_(ag.q_.num_actions()) {}
    const GreedyEntry* entries() const { return t_.entries; }
    double reward(const GreedyEntry& e) const { return t_.reward(e); }
    /// SARSA's step does not branch on `truncated` (runner.hpp's kStepperReadsTruncation).
    static constexpr bool kReadsTruncation = Rule != TdRule::sarsa;
    /// A: the number of actions as a constant (0: the agent's).
    template <std::uint32_t A = 0>
    std::uint32_t step(std::uint32_t s, std::uint32_t a, const GreedyEntry& e, bool truncated) {
      const std::uint32_t na = A != 0 ? A : num_actions_;
      const double r = t_.reward(e);
      const std::uint32_t s2 = e.next;
      double* row = q_ + static_cast<std::size_t>(s) * na;
      const double old = row[a];
      if (e.terminated()) {
        row[a] = old + alpha_ * (r - old);
        t_.update_pair(s, a, old, row);
        return 0;
      }
      const double* row2 = q_ + static_cast<std::size_t>(s2) * na;
      if constexpr (Rule == TdRule::sarsa) {
        std::uint32_t a2 = e.greedy();
        if (EpsilonGreedy::coin(threshold_, rng_)) a2 = uniform_action(explore_[s2], rng_);
        row[a] = old + alpha_ * (r + gamma_ * row2[a2] - old);
        t_.update_pair(s, a, old, row);
        return a2;
      } else if constexpr (Rule == TdRule::expected_sarsa) {
        const double x = ag_.policy_.expected_value(ag_.q_, s2, e.greedy());
        row[a] = old + alpha_ * (r + gamma_ * x - old);
        t_.update_pair(s, a, old, row);
        if (truncated) return 0;
        if (EpsilonGreedy::coin(threshold_, rng_)) return uniform_action(explore_[s2], rng_);
        return s2 == s ? t_.best(s) : e.greedy();  // the update may have moved the row's argmax
      } else {
        // The next action before the update (the update draws nothing, so the draws are the
        // same), so that the step to the next entry does not wait behind the update's stores;
        // only where s2 = s can the update move the greedy action, and then it is read after.
        const std::uint32_t g = e.greedy();
        std::uint32_t a2 = g;
        bool explored = false;
        if (!truncated) [[likely]] {
          explored = EpsilonGreedy::coin(threshold_, rng_);
          if (explored) a2 = uniform_action(explore_[s2], rng_);
        }
        row[a] = old + alpha_ * (r + gamma_ * row2[g] - old);
        t_.update_pair(s, a, old, row);
        if (truncated) return 0;
        if (s2 == s && !explored) [[unlikely]] return t_.best(s);
        return a2;
      }
    }
    void finish() { ag_.rng_.set_state(rng_.get_state()); }

   private:
    TdAgent& ag_;
    GreedyTable::View t_;
    double* q_;
    const std::uint8_t* explore_;
    double alpha_;
    double gamma_;
    std::uint64_t threshold_;
    FastRngAhead rng_;  ///< the agent's generator, each draw computed one ahead
    std::uint32_t num_actions_;
  };
  DirectStepper direct_stepper() { return DirectStepper(*this); }

  /// SARSA with random ties or eligibility traces; `step` inlines the plain case, which gives
  /// the same result as this with lowest-index ties and no traces.
  std::uint32_t sarsa_general(double& qsa, std::uint32_t s, std::uint32_t a, double r, std::uint32_t s2,
                              bool terminated) {
    std::uint32_t a2 = 0;
    double q2 = 0;
    if (!terminated) {
      a2 = policy_.select(q_, s2, rng_);
      q2 = q_(s2, a2);
    }
    const double target = terminated ? r : r + gamma_ * q2;
    if (lambda_ > 0) {
      trace_update(s * q_.num_actions() + a, target - qsa);
    } else {
      qsa += alpha_ * (target - qsa);
    }
    return a2;
  }

  /// Clears the eligibility traces (SARSA(λ)).
  void end_episode() {
    for (std::uint32_t k : active_) trace_[k] = 0;
    active_.clear();
  }

 private:
  void trace_update(std::uint32_t k, double delta) {
    if (trace_[k] == 0) active_.push_back(k);
    trace_[k] = 1.0;  // replacing trace
    double* q = q_.values().data();
    const double ad = alpha_ * delta;
    const double decay = gamma_ * lambda_;
    for (std::size_t i = 0; i < active_.size();) {
      const std::uint32_t j = active_[i];
      q[j] += ad * trace_[j];
      trace_[j] *= decay;
      if (trace_[j] < 1e-6) {
        trace_[j] = 0;
        active_[i] = active_.back();
        active_.pop_back();
      } else {
        ++i;
      }
    }
  }

  /// Lowest-index argmax of Q(s2, ·) over the exploit mask, with its value.
  ArgmaxEntry argmax_of(std::uint32_t s2) const {
    const double* row = q_.row(s2);
    const std::uint8_t m = policy_.exploit[s2];
    if (q_.num_actions() == 6) return argmax_masked6(row, m);
    const std::uint32_t i = argmax_masked(row, q_.num_actions(), m);
    return {row[i], i};
  }

  double lambda_ = 0;
  bool plain_ = true;  ///< no random ties, no traces: the inlined path of `step`
  std::vector<double> trace_;
  std::vector<std::uint32_t> active_;
};

/// SARSA (S&B §6.4).
using SarsaAgent = TdAgent<TdRule::sarsa>;
/// Expected SARSA (S&B §6.6).
using ExpectedSarsaAgent = TdAgent<TdRule::expected_sarsa>;
/// Q-learning (S&B §6.5).
using QLearningAgent = TdAgent<TdRule::q_learning>;

/// Double Q-learning (S&B §6.7): two tables; a fair coin (the top bit of one generator draw,
/// taken first in each step) picks the one updated: with heads Q1(s,a) += α (r + γ Q2(s',
/// argmax_a Q1(s', a)) − Q1(s,a)), with tails the same with 1 and 2 swapped. Acts ε-greedily
/// on Q1 + Q2, which `q()` holds (kept up to date entry by entry).
class DoubleQAgent : public TabularAgentBase {
 public:
  DoubleQAgent(std::uint32_t num_states, std::uint32_t num_actions, const AgentConfig& config,
               const ActionMasks& explore = {}, const ActionMasks& exploit = {}, std::uint64_t seed = 0)
      : TabularAgentBase(num_states, num_actions, config, explore, exploit, seed),
        q1_(num_states, num_actions, config.initial_q),
        q2_(num_states, num_actions, config.initial_q) {
    q_.fill(2.0 * config.initial_q);
  }

  /// Learns from (s, a, r, s2) and returns the next action (ε-greedy on Q1 + Q2).
  std::uint32_t step(std::uint32_t s, std::uint32_t a, double r, std::uint32_t s2, bool terminated,
                     bool truncated) {
    direct_.invalidate();
    update(s, a, r, s2, terminated);
    if (terminated || truncated) return 0;
    return next_action(s2);
  }
  /// The direct path's table for m (runner.hpp's DirectAgent; it holds the greedy actions of
  /// Q1 + Q2), nullptr with random ties.
  GreedyTable* greedy_table(const TabularMdp& m) { return direct_table(m); }
  /// The direct path's step (through `step_direct`).
  CallingStepper<DoubleQAgent> direct_stepper() { return {*this, direct_.view()}; }
  /// `step` on the direct path.
  std::uint32_t step_direct(std::uint32_t s, std::uint32_t a, const GreedyEntry& e, bool truncated) {
    const double old = q_(s, a);
    update(s, a, direct_.reward(e), e.next, e.terminated());
    direct_.update_pair(s, a, old, q_);
    if (e.terminated() || truncated) return 0;
    return next_action_direct(s, e.next, e.greedy());
  }
  /// Replaces both tables (for tests and checkpoints); Q1 + Q2 is recomputed.
  void set_tables(const QTable& q1, const QTable& q2) {
    SMARTTAXI_CHECK(q1.values().size() == q_.values().size() && q2.values().size() == q_.values().size());
    direct_.invalidate();
    q1_ = q1;
    q2_ = q2;
    for (std::size_t i = 0; i < q_.values().size(); ++i) q_.values()[i] = q1_.values()[i] + q2_.values()[i];
  }
  /// Checkpoint: the base state plus both tables.
  void save_state(ByteWriter& w) const {
    TabularAgentBase::save_state(w);
    w.put_vector(q1_.values());
    w.put_vector(q2_.values());
  }
  /// Reads what save_state wrote.
  void load_state(ByteReader& r) {
    TabularAgentBase::load_state(r);
    q1_.values() = r.get_finite_doubles(q1_.values().size());
    q2_.values() = r.get_finite_doubles(q2_.values().size());
  }
  /// The first table (updated on heads).
  const QTable& q1() const { return q1_; }
  /// The second table (updated on tails).
  const QTable& q2() const { return q2_; }

 private:
  /// The coin, then the update of the table it picks and of Q1 + Q2 at (s, a).
  void update(std::uint32_t s, std::uint32_t a, double r, std::uint32_t s2, bool terminated) {
    const bool heads = (rng_.next_u64() >> 63) != 0;
    QTable& upd = heads ? q1_ : q2_;
    const QTable& other = heads ? q2_ : q1_;
    double target = r;
    if (!terminated) target += gamma_ * other(s2, upd.argmax(s2, policy_.exploit[s2]));
    double& x = upd(s, a);
    x += alpha_ * (target - x);
    q_(s, a) = q1_(s, a) + q2_(s, a);
  }

  QTable q1_;
  QTable q2_;
};

/// Uniformly random actions over the explore mask; learns nothing (its Q stays at initial_q).
class RandomAgent : public TabularAgentBase {
 public:
  using TabularAgentBase::TabularAgentBase;
  /// A uniform action in s.
  std::uint32_t begin(std::uint32_t s) { return uniform_action(policy_.explore[s], rng_); }
  /// A uniform action in s2.
  std::uint32_t step(std::uint32_t, std::uint32_t, double, std::uint32_t s2, bool, bool) {
    return uniform_action(policy_.explore[s2], rng_);
  }
};

}  // namespace smarttaxi
