/// @file greedy_table.hpp
/// A learner's own compact copy of a deterministic table (TabularMdp::one_outcome_each), with
/// the current greedy action of each entry's next state stored in the entry. The runner's direct
/// path (runner.hpp) steps on it: the critical path of a training step is then one load of
/// entry s·A + a and a conditional move (explore or take the stored greedy action), instead of a
/// load followed by an argmax over the next state's row. An update that changes a row's argmax
/// rewrites that byte in the row's predecessor entries (a few, rare after the first episodes).
#pragma once

#include <cstdint>
#include <vector>

#include "smarttaxi/agents/masks.hpp"
#include "smarttaxi/agents/qtable.hpp"
#include "smarttaxi/mdp.hpp"

namespace smarttaxi {

/// An action id in one byte that is not a character type: a store through it aliases nothing but
/// other ActionBytes, so a training loop that writes greedy bytes keeps its other values (the
/// table's pointers, its counters) in registers across the store.
enum class ActionByte : std::uint8_t {};
inline ActionByte action_byte(std::uint32_t a) { return static_cast<ActionByte>(a); }
inline std::uint32_t action_of(ActionByte b) { return static_cast<std::uint32_t>(b); }

/// One compact entry of pair k = s·A + a: 4 bytes.
struct GreedyEntry {
  std::uint16_t next;        ///< next state
  ActionByte greedy_action;  ///< lowest-index argmax of Q(next, ·) over next's exploit mask
  std::uint8_t info;  ///< bit 7: terminated; bit 6: reward −10 (a penalty); bits 0..5: reward index
  std::uint32_t greedy() const { return action_of(greedy_action); }
  bool terminated() const { return (info & 0x80U) != 0; }
  /// 1 if the reward is −10 (the runner's penalty count), else 0.
  int penalty() const { return (info >> 6) & 1; }
};

/// What the greedy bytes' upkeep keeps of a state, in one 16-byte record (one load base for the
/// loop instead of four arrays).
struct GreedyStateInfo {
  double second;            ///< the runner-up's value (−∞ if none)
  ActionByte best;          ///< the row's lowest-index argmax over the exploit mask
  ActionByte second_index;  ///< the runner-up
  std::uint8_t exploit;     ///< the exploit mask
};

/// The compact table and its greedy bytes, kept in step with one Q table by its owner (the
/// agent calls `update_pair` after every change of Q(s, a) and `invalidate` after any other).
class GreedyTable {
 public:
  /// True if `m` can be held: one outcome per pair, at most 65536 states, at most 8 actions,
  /// at most 64 distinct rewards.
  static bool fits(const TabularMdp& m);

  /// The table for `m`, built if it is not (or was built for another table), with its greedy
  /// bytes computed from `q` if they are not in step. `exploit` holds one resolved mask per state.
  /// Returns nullptr if `m` does not fit or its size is not q's.
  GreedyTable* ready(const TabularMdp& m, const ActionMasks& exploit, const QTable& q) {
    if (table_id_ == m.id.value() && synced_) [[likely]] return this;
    return make_ready(m, exploit, q);
  }
  /// The greedy bytes no longer match Q (it changed outside `update_pair`).
  void invalidate() { synced_ = false; }
  /// The greedy bytes match Q.
  bool synced() const { return synced_; }
  /// Built for `m` and in step with Q: best(s) is then the lowest-index argmax of row s over the
  /// exploit mask, what QTable::argmax would compute.
  bool in_step_for(const TabularMdp& m) const { return synced_ && table_id_ == m.id.value(); }

  /// Entry k = s·A + a.
  const GreedyEntry* entries() const { return entries_.data(); }
  /// The reward of an entry.
  double reward(const GreedyEntry& e) const { return rewards_[e.info & 0x3FU]; }
  /// The greedy action of state s (what every predecessor entry of s holds).
  std::uint32_t best(std::uint32_t s) const { return action_of(states_[s].best); }

  /// The table as plain pointers: what a training loop copies into values once per episode, so
  /// that its stores into Q and into the greedy bytes do not make it reload them.
  struct View {
    GreedyEntry* entries;
    const double* rewards;
    GreedyStateInfo* states;
    const std::uint32_t* pred_begin;
    const std::uint32_t* preds;
    std::uint32_t num_actions;

    double reward(const GreedyEntry& e) const { return rewards[e.info & 0x3FU]; }
    std::uint32_t best(std::uint32_t s) const { return action_of(states[s].best); }
    /// After row[a] of state s changed from `old` (and nothing else): the new argmax of the row,
    /// written to the predecessor entries of s if it moved. Each state keeps its runner-up (the
    /// lowest-index argmax over the mask without the best), so that a change of the best's
    /// value needs a scan of the row (one argmax, for the new runner-up) only when it falls
    /// below the runner-up: the test rarely changes its outcome near convergence (whether the
    /// best's value fell alone is a coin flip), and early in training, where every step's best
    /// falls below the untried actions, the runner-up takes over without a search. A change of
    /// another action's value needs one only where that action was the runner-up and fell.
    /// Ties go to the lower index, as in argmax_masked.
    void update_pair(std::uint32_t s, std::uint32_t a, double old, const double* row) const {
      GreedyStateInfo& st = states[s];
      const std::uint32_t b = action_of(st.best);
      const double x = row[a];
      const double v2 = st.second;
      const std::uint32_t i2 = action_of(st.second_index);
      if (a == b) {
        // One branch: bitwise, not short-circuit.
        if ((x >= old) | (x > v2) | ((x == v2) & (b < i2))) [[likely]] return;
        // The best fell below the runner-up (or to it, at a higher index): the runner-up, the
        // lowest-index argmax of the rest, is the row's argmax now, and the runner-up is found
        // afresh among the others, b included. (A mask of one action never comes here: its
        // runner-up is −∞.)
        const auto rest = static_cast<std::uint8_t>(st.exploit & ~(1U << i2));
        const std::uint32_t j = argmax_masked(row, num_actions, rest);
        st.second_index = action_byte(j);
        st.second = row[j];
        set_best(s, i2);
        return;
      }
      if (((st.exploit >> a) & 1U) == 0) return;  // never the best nor the runner-up
      const double vb = row[b];
      if ((x > vb) | ((x == vb) & (a < b))) [[unlikely]] {
        // a overtakes the best, which becomes the runner-up.
        st.second = vb;
        st.second_index = action_byte(b);
        set_best(s, a);
        return;
      }
      // The best stays. The runner-up is a where a now beats it, and stays where a does not,
      // picked by conditional moves (these outcomes depend on the explored action's value, and
      // as branches they mispredicted: this path is mostly the step after an exploration); only
      // where a was the runner-up and fell is it found afresh, among the others.
      const bool above = (x > v2) | ((x == v2) & (a < i2));
      if ((a == i2) & !above) {
        const auto rest = static_cast<std::uint8_t>(st.exploit & ~(1U << b));
        const std::uint32_t j = argmax_masked(row, num_actions, rest);
        st.second_index = action_byte(j);
        st.second = row[j];
        return;
      }
      st.second = above ? x : v2;
      st.second_index = action_byte(above ? a : i2);
    }
    void set_best(std::uint32_t s, std::uint32_t g) const {
      states[s].best = action_byte(g);
      for (std::uint32_t i = pred_begin[s]; i < pred_begin[s + 1]; ++i) entries[preds[i]].greedy_action = action_byte(g);
    }
    /// Best and runner-up of row s afresh (after any change of the row); the best's predecessor
    /// entries if it moved.
    void rescan(std::uint32_t s, const double* row) const {
      GreedyStateInfo& st = states[s];
      const std::uint8_t m = st.exploit;
      const std::uint32_t g = argmax_masked(row, num_actions, m);
      const auto rest = static_cast<std::uint8_t>(m & ~(1U << g));
      if (rest != 0) {
        const std::uint32_t j = argmax_masked(row, num_actions, rest);
        st.second_index = action_byte(j);
        st.second = row[j];
      } else {
        st.second_index = action_byte(0);
        st.second = -__builtin_inf();
      }
      if (g != action_of(st.best)) set_best(s, g);
    }
  };
  View view() { return {entries_.data(), rewards_.data(), states_.data(), pred_begin_.data(), preds_.data(), num_actions_}; }

  /// `View::update_pair` on row s of q.
  void update_pair(std::uint32_t s, std::uint32_t a, double old, const QTable& q) {
    view().update_pair(s, a, old, q.row(s));
  }

 private:
  GreedyTable* make_ready(const TabularMdp& m, const ActionMasks& exploit, const QTable& q);
  void build(const TabularMdp& m, const ActionMasks& exploit);
  void resync(const QTable& q);

  std::uint64_t table_id_ = 0;  ///< TableId of the table built for (0 = none)
  bool synced_ = false;
  std::uint32_t num_states_ = 0;
  std::uint32_t num_actions_ = 0;
  std::vector<GreedyEntry> entries_;
  std::vector<double> rewards_;
  std::vector<GreedyStateInfo> states_;
  std::vector<std::uint32_t> pred_begin_;  ///< S+1 offsets into preds_
  std::vector<std::uint32_t> preds_;       ///< entries k whose next state is s, by s
};

}  // namespace smarttaxi
