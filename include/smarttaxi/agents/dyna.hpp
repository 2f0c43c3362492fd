/// @file dyna.hpp
/// Model-based agents that learn a table model from experience and plan on it: Dyna-Q and
/// Dyna-Q+ (S&B §8.2–8.3) and prioritized sweeping (S&B §8.4). The model is flat (no hash maps):
/// pairs are indexed s·A + a and the pairs seen so far are kept in one vector for uniform draws.
#pragma once

#include <cmath>
#include <cstdint>
#include <queue>
#include <utility>
#include <vector>

#include "smarttaxi/agents/tabular.hpp"

namespace smarttaxi {

/// A learnt model of (s, a) → (reward, next, terminated).
/// * deterministic: the last outcome observed (S&B's tabular Dyna-Q model);
/// * counts: every distinct outcome with its count; a backup is the expectation under the
///   empirical distribution (an expected update, S&B §8.5).
class LearnedModel {
 public:
  /// One outcome of a pair and how often it was seen.
  struct Entry {
    std::uint32_t next = 0;
    std::uint32_t count = 0;
    double reward = 0;
    bool terminated = false;
  };

  LearnedModel(std::uint32_t num_states, std::uint32_t num_actions, ModelKind kind)
      : kind_(kind),
        num_actions_(num_actions),
        det_(static_cast<std::size_t>(num_states) * num_actions),
        seen_flag_(static_cast<std::size_t>(num_states) * num_actions, 0) {
    if (kind_ == ModelKind::counts) {
      counts_.resize(det_.size());
      total_.assign(det_.size(), 0);
    }
    seen_.reserve(det_.size());
  }

  /// Records one real transition of pair k = s·A + a. Returns true if (next, reward,
  /// terminated) is new for this pair.
  bool observe(std::uint32_t k, double reward, std::uint32_t next, bool terminated) {
    if (seen_flag_[k] == 0) {
      seen_flag_[k] = 1;
      seen_.push_back(k);
    }
    if (kind_ == ModelKind::deterministic) {
      Entry& e = det_[k];
      const bool fresh = e.count == 0 || e.next != next || e.reward != reward || e.terminated != terminated;
      e = {next, 1, reward, terminated};
      return fresh;
    }
    ++total_[k];
    for (Entry& e : counts_[k]) {
      if (e.next == next && e.reward == reward && e.terminated == terminated) {
        ++e.count;
        return false;
      }
    }
    counts_[k].push_back({next, 1, reward, terminated});  // only on a new outcome
    return true;
  }

  /// The backup target of pair k on `q`: r + γ max_{a' ∈ mask(s')} Q(s', a') (0 after a
  /// terminal outcome), averaged over the empirical distribution for the counts model. The pair
  /// must have been observed.
  double target(std::uint32_t k, const QTable& q, const ActionMasks& exploit, double gamma) const {
    if (kind_ == ModelKind::deterministic) return deterministic_target(k, q, exploit, gamma);
    double sum = 0;
    for (const Entry& e : counts_[k]) {
      const double v = e.terminated ? e.reward : e.reward + gamma * q.max(e.next, exploit[e.next]);
      sum += static_cast<double>(e.count) * v;
    }
    return sum / static_cast<double>(total_[k]);
  }

  /// `target` for the deterministic model (the caller knows the kind).
  double deterministic_target(std::uint32_t k, const QTable& q, const ActionMasks& exploit, double gamma) const {
    const Entry& e = det_[k];
    return e.terminated ? e.reward : e.reward + gamma * q.max(e.next, exploit[e.next]);
  }

  /// The distinct next states recorded for pair k (calls f(next) for each).
  template <class F>
  void for_each_next(std::uint32_t k, F&& f) const {
    if (kind_ == ModelKind::deterministic) {
      f(det_[k].next);
    } else {
      for (const Entry& e : counts_[k]) f(e.next);
    }
  }

  /// Appends the model to a checkpoint payload.
  void save_state(ByteWriter& w) const {
    w.put_vector(seen_);
    for (std::uint32_t k : seen_) {
      if (kind_ == ModelKind::deterministic) {
        put_entry(w, det_[k]);
      } else {
        w.put(static_cast<std::uint64_t>(counts_[k].size()));
        for (const Entry& e : counts_[k]) put_entry(w, e);
      }
    }
  }
  /// Reads what save_state wrote (into a fresh model of the same size and kind).
  void load_state(ByteReader& r) {
    const std::size_t pairs = det_.size();
    seen_ = r.get_vector<std::uint32_t>(pairs, /*exact=*/false);
    seen_flag_.assign(pairs, 0);
    for (std::uint32_t k : seen_) {
      if (k >= pairs || seen_flag_[k] != 0) throw Error("checkpoint holds a damaged model (pair index)");
      seen_flag_[k] = 1;
      if (kind_ == ModelKind::deterministic) {
        det_[k] = get_entry(r, pairs);
      } else {
        const auto n = r.get<std::uint64_t>();
        if (n == 0 || n > 64) throw Error("checkpoint holds a damaged model (outcome count)");
        counts_[k].clear();
        total_[k] = 0;
        for (std::uint64_t i = 0; i < n; ++i) {
          counts_[k].push_back(get_entry(r, pairs));
          total_[k] += counts_[k].back().count;
        }
      }
    }
  }

  /// Pairs observed so far, in order of first observation.
  const std::vector<std::uint32_t>& seen_pairs() const { return seen_; }
  bool seen(std::uint32_t k) const { return seen_flag_[k] != 0; }
  ModelKind kind() const { return kind_; }
  std::uint32_t num_actions() const { return num_actions_; }

 private:
  static void put_entry(ByteWriter& w, const Entry& e) {
    w.put(e.next);
    w.put(e.count);
    w.put(e.reward);
    w.put(static_cast<std::uint8_t>(e.terminated));
  }
  Entry get_entry(ByteReader& r, std::size_t pairs) const {
    Entry e;
    e.next = r.get<std::uint32_t>();
    e.count = r.get<std::uint32_t>();
    e.reward = r.get<double>();
    e.terminated = r.get<std::uint8_t>() != 0;
    if (e.next >= pairs / num_actions_ || e.count == 0 || !std::isfinite(e.reward)) {
      throw Error("checkpoint holds a damaged model (outcome)");
    }
    return e;
  }

  ModelKind kind_;
  std::uint32_t num_actions_;
  std::vector<Entry> det_;
  std::vector<std::vector<Entry>> counts_;
  std::vector<std::uint32_t> total_;
  std::vector<std::uint8_t> seen_flag_;
  std::vector<std::uint32_t> seen_;
};

/// Dyna-Q (S&B §8.2, tabular Dyna-Q box): after each real step, (e) the model update,
/// (d) a Q-learning update (with the counts model: the expected update over the model), (f) `planning_steps` updates of pairs drawn uniformly from those seen,
/// Q(k) += α (model target(k) − Q(k)). With κ > 0 it is Dyna-Q+ (S&B §8.3): planning rewards get
/// the bonus κ·sqrt(τ), τ = real steps since the pair was last tried. The next action is chosen
/// after planning.
class DynaQAgent : public TabularAgentBase {
 public:
  DynaQAgent(std::uint32_t num_states, std::uint32_t num_actions, const AgentConfig& config,
             const ActionMasks& explore = {}, const ActionMasks& exploit = {}, std::uint64_t seed = 0)
      : TabularAgentBase(num_states, num_actions, config, explore, exploit, seed),
        model_(num_states, num_actions, config.model),
        n_(config.planning_steps),
        kappa_(config.kappa) {
    if (kappa_ > 0) last_tried_.assign(static_cast<std::size_t>(num_states) * num_actions, 0);
  }

  /// Learns from the real step, plans, and returns the next action.
  std::uint32_t step(std::uint32_t s, std::uint32_t a, double r, std::uint32_t s2, bool terminated,
                     bool truncated) {
    const std::uint32_t A = q_.num_actions();
    const std::uint32_t k = s * A + a;
    double& qsa = q_(s, a);
    model_.observe(k, r, s2, terminated);
    // (d) direct RL: the sample target; with the counts model the expected target over it.
    const double target = model_.kind() == ModelKind::counts
                              ? model_.target(k, q_, policy_.exploit, gamma_)
                              : (terminated ? r : r + gamma_ * q_.max(s2, policy_.exploit[s2]));
    qsa += alpha_ * (target - qsa);
    ++time_;
    if (kappa_ > 0) last_tried_[k] = time_;
    plan();
    if (terminated || truncated) return 0;
    return next_action(s2);
  }

  const LearnedModel& model() const { return model_; }
  /// Real steps so far.
  std::uint64_t time() const { return time_; }

  /// Checkpoint: the base state, the model, the step counter and Dyna-Q+'s last-tried times.
  void save_state(ByteWriter& w) const {
    TabularAgentBase::save_state(w);
    model_.save_state(w);
    w.put(time_);
    w.put_vector(last_tried_);
  }
  /// Reads what save_state wrote.
  void load_state(ByteReader& r) {
    TabularAgentBase::load_state(r);
    model_.load_state(r);
    time_ = r.get<std::uint64_t>();
    last_tried_ = r.get_vector<std::uint64_t>(last_tried_.size());
  }

 private:
  // The planning loop, specialised on the model kind and on the Dyna-Q+ bonus so neither is
  // tested per update.
  void plan() {
    const bool det = model_.kind() == ModelKind::deterministic;
    if (kappa_ > 0) {
      det ? plan_loop<true, true>() : plan_loop<false, true>();
    } else {
      det ? plan_loop<true, false>() : plan_loop<false, false>();
    }
  }
  template <bool Det, bool Bonus>
  void plan_loop() {
    const std::vector<std::uint32_t>& seen = model_.seen_pairs();
    const auto m = static_cast<std::uint32_t>(seen.size());
    const std::uint32_t* pairs = seen.data();
    double* q = q_.values().data();
    const double alpha = alpha_;
    // The draws of FastRng::below(m), 64 at a time (FastRng::fill).
    constexpr int kChunk = 64;
    std::uint64_t draws[kChunk];
    for (int done = 0; done < n_; done += kChunk) {
      const int c = n_ - done < kChunk ? n_ - done : kChunk;
      rng_.fill(draws, static_cast<std::size_t>(c));
      for (int i = 0; i < c; ++i) {
        const std::uint32_t k = pairs[FastRng::below_of(draws[i], m)];
        double target = Det ? model_.deterministic_target(k, q_, policy_.exploit, gamma_)
                            : model_.target(k, q_, policy_.exploit, gamma_);
        if constexpr (Bonus) target += kappa_ * std::sqrt(static_cast<double>(time_ - last_tried_[k]));
        q[k] += alpha * (target - q[k]);
      }
    }
  }

  LearnedModel model_;
  int n_;
  double kappa_;
  std::uint64_t time_ = 0;
  std::vector<std::uint64_t> last_tried_;
};

/// Prioritized sweeping for a deterministic or counts model (S&B §8.4 box): after each real
/// step the model is updated and the pair enters the queue with priority |target − Q| if that
/// exceeds θ; then up to `planning_steps` times the highest-priority pair k is popped,
/// Q(k) += α (target(k) − Q(k)), and every known predecessor pair of k's state is queued by its
/// own priority. A pair is in the queue at most once (a higher priority replaces the old one).
/// Ties in priority pop the lower pair index first. The real step itself makes no direct Q update.
class PrioritizedSweepingAgent : public TabularAgentBase {
 public:
  PrioritizedSweepingAgent(std::uint32_t num_states, std::uint32_t num_actions, const AgentConfig& config,
                           const ActionMasks& explore = {}, const ActionMasks& exploit = {}, std::uint64_t seed = 0)
      : TabularAgentBase(num_states, num_actions, config, explore, exploit, seed),
        model_(num_states, num_actions, config.model),
        predecessors_(num_states),
        priority_(static_cast<std::size_t>(num_states) * num_actions, 0.0),
        n_(config.planning_steps),
        theta_(config.priority_threshold) {
    std::vector<Item> storage;
    storage.reserve(static_cast<std::size_t>(num_states) * num_actions * 2);
    queue_ = Queue(Less{}, std::move(storage));
    last_updates_.reserve(static_cast<std::size_t>(n_ > 0 ? n_ : 0));
  }

  /// Learns from the real step, sweeps, and returns the next action.
  std::uint32_t step(std::uint32_t s, std::uint32_t a, double r, std::uint32_t s2, bool terminated,
                     bool truncated) {
    const std::uint32_t k = s * q_.num_actions() + a;
    if (model_.observe(k, r, s2, terminated)) add_predecessor(s2, k);
    push(k);
    sweep();
    if (terminated || truncated) return 0;
    return next_action(s2);
  }

  const LearnedModel& model() const { return model_; }
  /// Pairs currently queued.
  std::size_t queue_size() const { return queue_.size(); }

  /// Checkpoint: the base state, the model, predecessors, priorities and the queue's live
  /// entries (live_entries: at most one per pair).
  void save_state(ByteWriter& w) const {
    TabularAgentBase::save_state(w);
    model_.save_state(w);
    for (const auto& p : predecessors_) w.put_vector(p);
    w.put_vector(priority_);
    const std::vector<Item> live = live_entries(std::vector<Item>(queue_contents(queue_)));
    w.put(static_cast<std::uint64_t>(live.size()));
    for (const Item& it : live) {
      w.put(it.priority);
      w.put(it.k);
    }
  }
  /// Reads what save_state wrote (and a checkpoint of before 2026-12-25, which kept the stale
  /// entries too: they are dropped). The queue pops the same pairs in the same order afterwards:
  /// its order is a strict total order on (priority, pair), and `sweep` skips a stale entry.
  void load_state(ByteReader& r) {
    TabularAgentBase::load_state(r);
    model_.load_state(r);
    for (auto& p : predecessors_) p = r.get_vector<std::uint32_t>(priority_.size(), /*exact=*/false);
    priority_ = r.get_vector<double>(priority_.size());
    const auto n = r.get<std::uint64_t>();
    r.need_items(n, sizeof(double) + sizeof(std::uint32_t));
    std::vector<Item> items;
    items.reserve(static_cast<std::size_t>(std::min<std::uint64_t>(n, priority_.size())));
    for (std::uint64_t i = 0; i < n; ++i) {
      const auto p = r.get<double>();
      const auto k = r.get<std::uint32_t>();
      if (k >= priority_.size()) throw Error("checkpoint holds a damaged queue");
      if (p == priority_[k]) items.push_back({p, k});
    }
    queue_ = Queue(Less{}, live_entries(std::move(items)));
  }
  /// The pairs the last `step` updated, in order (for tests; cleared at each step).
  const std::vector<std::uint32_t>& last_updates() const { return last_updates_; }

 private:
  struct Item {
    double priority;
    std::uint32_t k;
  };
  struct Less {
    bool operator()(const Item& x, const Item& y) const {
      return x.priority < y.priority || (x.priority == y.priority && x.k > y.k);
    }
  };
  using Queue = std::priority_queue<Item, std::vector<Item>, Less>;

  void add_predecessor(std::uint32_t s2, std::uint32_t k) {
    std::vector<std::uint32_t>& p = predecessors_[s2];
    for (std::uint32_t x : p) {
      if (x == k) return;
    }
    p.push_back(k);  // only when the model learns a new outcome
  }
  void push(std::uint32_t k) {
    const double p = std::fabs(model_.target(k, q_, policy_.exploit, gamma_) - q_.values()[k]);
    if (p > theta_ && p > priority_[k]) {
      priority_[k] = p;
      queue_.push({p, k});
      // A raised priority leaves its old entry behind (skipped when popped): on a noisy table
      // they outgrew every bound (a checkpoint of 600 KB its reader refused). Dropped when the
      // queue holds twice the pairs; the pops are the same.
      if (queue_.size() > 2 * priority_.size() + 16) [[unlikely]] {
        queue_ = Queue(Less{}, live_entries(std::vector<Item>(queue_contents(queue_))));
      }
    }
  }
  /// The underlying container of a priority_queue (its protected member `c`).
  static const std::vector<Item>& queue_contents(const Queue& q) {
    struct Access : Queue {
      static const std::vector<Item>& of(const Queue& x) { return x.*(&Access::c); }
    };
    return Access::of(q);
  }
  /// The entries whose priority is their pair's (the others are stale), one per pair: two
  /// equal entries pop one after the other, and the second is then stale.
  std::vector<Item> live_entries(std::vector<Item> items) const {
    std::vector<Item> out;
    out.reserve(items.size());
    std::vector<bool> seen(priority_.size(), false);
    for (const Item& it : items) {
      if (it.priority != priority_[it.k] || seen[it.k]) continue;
      seen[it.k] = true;
      out.push_back(it);
    }
    return out;
  }
  void sweep() {
    last_updates_.clear();
    const std::uint32_t A = q_.num_actions();
    double* q = q_.values().data();
    for (int i = 0; i < n_ && !queue_.empty();) {
      const Item top = queue_.top();
      queue_.pop();
      if (top.priority != priority_[top.k]) continue;  // stale: replaced by a higher priority
      priority_[top.k] = 0;
      q[top.k] += alpha_ * (model_.target(top.k, q_, policy_.exploit, gamma_) - q[top.k]);
      last_updates_.push_back(top.k);
      ++i;
      const std::uint32_t st = top.k / A;
      for (std::uint32_t pk : predecessors_[st]) push(pk);
    }
  }

  LearnedModel model_;
  std::vector<std::vector<std::uint32_t>> predecessors_;
  std::vector<double> priority_;  ///< priority of the queued entry of each pair (0 = not queued)
  Queue queue_;
  int n_;
  double theta_;
  std::vector<std::uint32_t> last_updates_;
};

}  // namespace smarttaxi
