/// @file greedy_tracker.hpp
/// Whether a learning agent's greedy policy is exactly optimal from every start of a
/// deterministic table, kept up to date as the agent learns: after each check only the rows the
/// agent touched are looked at again, and only the starts whose greedy path passes a state whose
/// greedy action changed are rolled out again. The answer is always the one of
/// `is_exactly_optimal(mdp, greedy_policy(q, exploit), v_star, starts, max_steps)`.
#pragma once

#include <bit>
#include <cstddef>
#include <cstdint>
#include <vector>

#include "smarttaxi/agents/evaluate.hpp"
#include "smarttaxi/agents/greedy_table.hpp"
#include "smarttaxi/agents/masks.hpp"
#include "smarttaxi/agents/qtable.hpp"
#include "smarttaxi/mdp.hpp"

namespace smarttaxi {

/// Which starts' greedy paths pass each state. A bitmap, states × starts bits, where that is
/// small (Taxi-v3: 20 KB; taxi10x10: 5 MB); else, as it grows with states × starts (8.5 GB on a
/// world of 278,528 states and 245,760 starts), a list per state of (start, the generation of
/// its path), which grows with the paths' total length: a rollout bumps its start's generation
/// (the old path's entries go stale) and appends the new path's, and a state's list drops its
/// stale entries when it is read; all lists are compacted when the stale ones outnumber the rest.
class PathIndex {
 public:
  enum class Layout : std::uint8_t { automatic, bitmap, lists };
  /// Bitmaps above this size are lists (Layout::automatic).
  static constexpr std::size_t kMaxBitmapBytes = std::size_t{16} << 20;

  void init(std::uint32_t states, std::uint32_t starts, Layout layout);
  bool lists() const { return lists_; }
  /// No paths.
  void clear();
  /// Start i's path `path` is no longer its path.
  void remove(std::uint32_t i, const std::vector<std::uint32_t>& path);
  /// Start i's path is `path`.
  void add(std::uint32_t i, const std::vector<std::uint32_t>& path);
  /// Calls f(i) for every start i whose path passes state s (lists: possibly a start whose path
  /// passed s before its generation counter wrapped, 2^32 rollouts of it: never a start missed).
  template <class F>
  void for_each(std::uint32_t s, F&& f);

 private:
  void compact_all();
  bool lists_ = false;
  std::size_t words_ = 0;                // bitmap: 64-bit words per state
  std::vector<std::uint64_t> bits_;      // bitmap: bit i of state s's words: start i's path passes s
  std::vector<std::vector<std::uint64_t>> entries_;  // lists: per state, start | generation << 32
  std::vector<std::uint32_t> generation_;            // lists: per start
  std::size_t total_ = 0;  // lists: entries held
  std::size_t live_ = 0;   // lists: entries of current paths
};

template <class F>
void PathIndex::for_each(std::uint32_t s, F&& f) {
  if (!lists_) {
    const std::uint64_t* w = bits_.data() + static_cast<std::size_t>(s) * words_;
    for (std::size_t k = 0; k < words_; ++k) {
      for (std::uint64_t bits = w[k]; bits != 0; bits &= bits - 1) {
        f(static_cast<std::uint32_t>(k * 64 + static_cast<std::size_t>(std::countr_zero(bits))));
      }
    }
    return;
  }
  // The live entries, the stale ones dropped (f may not change the index).
  std::vector<std::uint64_t>& list = entries_[s];
  std::size_t kept = 0;
  for (const std::uint64_t e : list) {
    const auto i = static_cast<std::uint32_t>(e);
    if (static_cast<std::uint32_t>(e >> 32) != generation_[i]) continue;
    list[kept++] = e;
    f(i);
  }
  total_ -= list.size() - kept;
  list.resize(kept);
}

class GreedyOptimalityTracker {
 public:
  /// `mdp` must outlive the tracker (a deterministic table: each pair's first outcome is the one
  /// followed, as in is_exactly_optimal); `v_star` one value per state, `starts` the start
  /// states, `max_steps` the time limit; `layout` its PathIndex's (automatic: by size).
  GreedyOptimalityTracker(const TabularMdp& mdp, std::vector<double> v_star, std::vector<std::uint32_t> starts,
                          int max_steps, PathIndex::Layout layout = PathIndex::Layout::automatic);

  /// Row `s` of the table may have changed since the last check. No allocation.
  void touch(std::uint32_t s) {
    if (touched_mark_[s] == 0) {
      touched_mark_[s] = 1;
      touched_.push_back(s);
    }
  }
  /// Any row may have changed (agents that plan update rows they do not visit).
  void touch_all() { all_touched_ = true; }
  /// Forgets what it knows: the next check starts from scratch.
  void reset();

  /// True iff the greedy policy of `q` (lowest-index argmax within `exploit`, one mask per
  /// state, or empty: every action) is exactly optimal from every start. Every row that changed since the previous
  /// check must have been touched.
  /// `table`, if given: the agent's own GreedyTable, kept over the same `exploit` masks and in
  /// step with its Q (`q`); where it is in step for this tracker's table
  /// (GreedyTable::in_step_for) it supplies each row's argmax (the same action) instead of a
  /// search of the row, else it is not read.
  bool check(const QTable& q, const ActionMasks& exploit, const GreedyTable* table = nullptr) {
    return check_impl(q, exploit, false, table);
  }
  /// As check, but rolls out every start whose path changed (no early answer), so that
  /// mean_return() is then the greedy policy's exact mean return.
  bool check_all(const QTable& q, const ActionMasks& exploit, const GreedyTable* table = nullptr) {
    return check_impl(q, exploit, true, table);
  }
  /// The exact mean return over the starts (weighted by the table's start distribution, as
  /// evaluate_deterministic computes it) of the greedy policy as of the last check_all.
  double mean_return() const;

  /// Starts rolled out again by the checks so far (for tests and benchmarks).
  std::int64_t rollouts() const { return rollouts_; }

 private:
  enum Status : std::uint8_t { kDirty, kOptimal, kShort };
  bool check_impl(const QTable& q, const ActionMasks& exploit, bool all, const GreedyTable* table);
  void update_row(const QTable& q, const ActionMasks& exploit, const GreedyTable* table, std::uint32_t s);
  void mark_dirty(std::uint32_t i);
  void roll_out(std::uint32_t i);
  // Makes witness_ a start that is short (short_ > 0); returns false.
  bool keep_witness();

  const TabularMdp* mdp_;
  std::vector<double> v_star_;
  std::vector<std::uint32_t> starts_;
  bool equal_starts_ = false;  ///< equal_start_probabilities: mean_return is the plain mean
  int max_steps_;
  bool built_ = false;
  std::vector<std::uint32_t> pi_;        // greedy action of every state, as of the last check
  PathIndex passes_;                     // the starts whose path passes each state
  std::vector<Status> status_;           // per start
  std::vector<double> ret_;              // per start: the return of its last rollout
  LoopAwareRollout rollout_;             // its scratch
  std::vector<std::vector<std::uint32_t>> paths_;  // per start: the states its path consults
  std::vector<std::uint32_t> dirty_;     // the starts whose status is kDirty
  std::size_t short_ = 0;                // starts known not to be optimal
  std::uint32_t witness_ = 0;            // a start known to be short (valid while short_ > 0)
  ActionMasks all_actions_;              // every action of every state, for empty masks
  std::vector<std::uint32_t> on_path_;   // per state: == path_stamp_ if on the witness's path
  std::uint32_t path_stamp_ = 0;
  std::vector<std::uint8_t> touched_mark_;
  std::vector<std::uint32_t> touched_;
  std::size_t off_path_ = 0;  // touched_[0, off_path_): not on the witness's path, left for later
  bool all_touched_ = false;
  std::int64_t rollouts_ = 0;
};

}  // namespace smarttaxi
