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

/// One compact entry of pair k = s·A + a: 4 bytes.
struct GreedyEntry {
  std::uint16_t next;   ///< next state
  std::uint8_t greedy;  ///< lowest-index argmax of Q(next, ·) over next's exploit mask
  std::uint8_t info;    ///< bit 7: terminated; bits 0..6: index into GreedyTable::reward
  bool terminated() const { return (info & 0x80U) != 0; }
};

/// The compact table and its greedy bytes, kept in step with one Q table by its owner (the
/// agent calls `update_pair` after every change of Q(s, a) and `invalidate` after any other).
class GreedyTable {
 public:
  /// True if `m` can be held: one outcome per pair, at most 65536 states, at most 8 actions,
  /// at most 128 distinct rewards.
  static bool fits(const TabularMdp& m);

  /// The table for `m`, built if it is not (or was built for another table), with its greedy
  /// bytes computed from `q` if they are not in step. `exploit` holds one resolved mask per state.
  /// Returns nullptr if `m` does not fit or its size is not q's.
  GreedyTable* ready(const TabularMdp& m, const ActionMasks& exploit, const QTable& q);
  /// The greedy bytes no longer match Q (it changed outside `update_pair`).
  void invalidate() { synced_ = false; }
  /// The greedy bytes match Q.
  bool synced() const { return synced_; }

  /// Entry k = s·A + a.
  const GreedyEntry* entries() const { return entries_.data(); }
  /// The reward of an entry.
  double reward(const GreedyEntry& e) const { return rewards_[e.info & 0x7FU]; }
  /// The greedy action of state s (what every predecessor entry of s holds).
  std::uint32_t best(std::uint32_t s) const { return best_[s]; }

  /// The table as plain pointers: what a training loop copies into values once per episode, so
  /// that its stores into Q and into the greedy bytes do not make it reload them.
  struct View {
    GreedyEntry* entries;
    const double* rewards;
    std::uint8_t* best;
    const std::uint8_t* exploit;
    const std::uint32_t* pred_begin;
    const std::uint32_t* preds;
    std::uint32_t num_actions;

    double reward(const GreedyEntry& e) const { return rewards[e.info & 0x7FU]; }
    /// After row[a] of state s changed from `old` (and nothing else): the new argmax of the row,
    /// from the old one and the changed value (a full argmax only when the argmax's own value
    /// fell), written to the predecessor entries of s if it moved.
    void update_pair(std::uint32_t s, std::uint32_t a, double old, const double* row) const {
      const std::uint32_t b = best[s];
      std::uint32_t g = b;
      if (a == b) {
        // Risen or equal: still above the actions before it and at least those after it.
        if (row[a] >= old) [[likely]] return;
        g = num_actions == 6 ? argmax_masked6(row, exploit[s]).i : argmax_masked(row, num_actions, exploit[s]);
      } else if (((exploit[s] >> a) & 1U) != 0 && (row[a] > row[b] || (row[a] == row[b] && a < b))) {
        // Only row[a] moved: every other action is below row[b] (before b) or at most row[b].
        g = a;
      }
      if (g != b) [[unlikely]] {
        best[s] = static_cast<std::uint8_t>(g);
        for (std::uint32_t i = pred_begin[s]; i < pred_begin[s + 1]; ++i) entries[preds[i]].greedy = static_cast<std::uint8_t>(g);
      }
    }
  };
  View view() {
    return {entries_.data(), rewards_.data(), best_.data(), exploit_.data(), pred_begin_.data(), preds_.data(), num_actions_};
  }

  /// `View::update_pair` on row s of q.
  void update_pair(std::uint32_t s, std::uint32_t a, double old, const QTable& q) { view().update_pair(s, a, old, q.row(s)); }

 private:
  void build(const TabularMdp& m, const ActionMasks& exploit);
  void resync(const QTable& q);

  std::uint64_t table_id_ = 0;  ///< TableId of the table built for (0 = none)
  bool synced_ = false;
  std::uint32_t num_states_ = 0;
  std::uint32_t num_actions_ = 0;
  std::vector<GreedyEntry> entries_;
  std::vector<double> rewards_;
  std::vector<std::uint8_t> best_;
  std::vector<std::uint8_t> exploit_;
  std::vector<std::uint32_t> pred_begin_;  ///< S+1 offsets into preds_
  std::vector<std::uint32_t> preds_;       ///< entries k whose next state is s, by s
};

}  // namespace smarttaxi
