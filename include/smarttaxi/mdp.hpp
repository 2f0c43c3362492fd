/// @file mdp.hpp
/// A finite MDP as one constant, flat table: every (state, action) pair lists its outcomes
/// (probability, next state, reward, terminated) in a fixed order, with the running sums that
/// Gymnasium's `categorical_sample` compares against. The simulator, the planners (value and
/// policy iteration, exact evaluation) and the model-based agents all read this one table.
#pragma once

#include <atomic>
#include <cstdint>
#include <span>
#include <vector>

#include "smarttaxi/rng.hpp"

namespace smarttaxi {

/// One outcome of taking an action in a state.
struct Outcome {
  double prob = 0;      ///< probability of this entry (entries are not merged)
  double cum = 0;       ///< running sum of `prob` up to and including this entry
  double reward = 0;    ///< reward received
  std::uint32_t next = 0;  ///< next state
  bool terminated = false;  ///< the episode ends on this outcome
};

/// A table's identity for caches built from it (agents/greedy_table.hpp): unique in the process.
/// A copy is another table (it gets a new id, so a cache never mistakes an edited copy for its
/// source); a move keeps the id.
class TableId {
 public:
  TableId() : value_(next()) {}
  TableId(const TableId&) : value_(next()) {}
  TableId(TableId&& o) noexcept : value_(o.value_) { o.value_ = next(); }
  TableId& operator=(const TableId&) {
    value_ = next();
    return *this;
  }
  TableId& operator=(TableId&& o) noexcept {
    value_ = o.value_;
    o.value_ = next();
    return *this;
  }
  std::uint64_t value() const { return value_; }

 private:
  static std::uint64_t next() {
    static std::atomic<std::uint64_t> counter{0};
    return ++counter;
  }
  std::uint64_t value_;
};

/// `sample_cumulative(cum, u)` in O(1): the draws u in [0, 1) fall into 2^bits buckets of equal
/// width, and the bits are chosen so that a bucket holds at most one point where the answer
/// changes (the width is at most the smallest gap between distinct running sums, up to 2^12
/// buckets). A bucket then answers with one comparison, `u < edge ? lo : hi`, a conditional move
/// rather than a search: on Taxi's 300 starts (512 buckets, 8 KB) a reset costs no branch that
/// depends on the draw. A bucket with two or more such points (sums closer than 2^-12) scans
/// forward from its first answer. Bucket edges are exact doubles, so the answer is bit for bit
/// the binary search's for every u.
class CumulativeIndex {
 public:
  CumulativeIndex() = default;
  explicit CumulativeIndex(const std::vector<double>& cum);

  /// `sample_cumulative(cum, u)` for `cum`, the sums the index was made from, and the draw
  /// u = m·2⁻⁵³, m < 2⁵³ (what `Pcg64::random()` returns for `random53()`'s m). In integers:
  /// the bucket is m's top bits and the edge an integer bound (u < edge ⟺ m < ⌈edge·2⁵³⌉, the
  /// scaling by 2⁵³ exact), so a reset's draw goes to its start state with no conversion on
  /// the way.
  std::uint32_t sample53(const std::vector<double>& cum, std::uint64_t m) const {
    const Bucket& b = buckets_[m >> shift_];
    const std::uint32_t lo = b.lo;
    const std::uint32_t hi = b.hi;
    if (hi == kScan) [[unlikely]] return scan(cum, lo, static_cast<double>(m) * 0x1p-53);
    // lo or hi by a mask, not `m < b.edge ? lo : hi`: GCC compiles that to a branch (a
    // conditional load of lo), which a draw in a bucket with a change point mispredicts (about
    // one reset in three on Taxi-v3, cachegrind).
    const std::uint32_t below = 0U - static_cast<std::uint32_t>(m < b.edge);
    return hi ^ ((lo ^ hi) & below);
  }
  /// The buckets are 2^bits().
  int bits() const { return bits_; }
  bool operator==(const CumulativeIndex&) const = default;

 private:
  static constexpr std::uint32_t kScan = 0xFFFFFFFFU;
  /// Answer lo for m < edge, hi from edge on (edge = 2⁶⁴ − 1 where the bucket has no change
  /// point); hi = kScan: several change points, scan cum from index lo.
  struct Bucket {
    std::uint64_t edge = 0;
    std::uint32_t lo = 0;
    std::uint32_t hi = 0;
    bool operator==(const Bucket&) const = default;
  };
  static std::uint32_t scan(const std::vector<double>& cum, std::uint32_t i, double u);

  std::vector<Bucket> buckets_{Bucket{}};
  int shift_ = 53;  ///< 53 − bits
  int bits_ = 0;
};

/// A constant tabular MDP. Outcome lists are stored back to back; `begin` has S*A+1 offsets.
struct TabularMdp {
  std::uint32_t num_states = 0;
  std::uint32_t num_actions = 0;
  std::vector<std::uint32_t> begin;  ///< offsets into `outcomes`, indexed by s*A + a
  std::vector<Outcome> outcomes;
  std::vector<double> initial;      ///< initial-state probabilities
  std::vector<double> initial_cum;  ///< their running sums (sequential double additions)
  CumulativeIndex initial_index;  ///< O(1) sampling of initial_cum
  /// Every pair has exactly one outcome (a deterministic table): outcome k is pair k's, so the
  /// simulator skips the `begin` lookup.
  bool one_outcome_each = false;
  /// This table's identity (for caches keyed on it; a table is constant once built).
  TableId id;

  /// The outcomes of (s, a), in table order.
  std::span<const Outcome> at(std::uint32_t s, std::uint32_t a) const {
    const std::uint32_t k = s * num_actions + a;
    return {outcomes.data() + begin[k], outcomes.data() + begin[k + 1]};
  }
  /// States with a non-zero initial probability, in increasing order.
  std::vector<std::uint32_t> start_states() const;
};

/// Builds a TabularMdp row by row: call `add` for each outcome of (s, a) in order, pairs in
/// increasing s*A + a order, then `finish`.
class MdpBuilder {
 public:
  MdpBuilder(std::uint32_t num_states, std::uint32_t num_actions);
  /// Starts the outcome list of the next (s, a) pair.
  void next_pair();
  void add(double prob, std::uint32_t next, double reward, bool terminated);
  /// Sets the initial distribution (running sums are computed here) and returns the table.
  /// Checks that every pair has at least one outcome and that probabilities are in [0, 1].
  TabularMdp finish(std::vector<double> initial);

 private:
  TabularMdp mdp_;
  double running_ = 0;
};

/// Gymnasium's `categorical_sample` over n outcomes: the first index whose running sum is > u,
/// or 0 if there is none (NumPy's argmax of an all-false array).
inline std::uint32_t sample_outcome(const Outcome* o, std::uint32_t n, double u) {
  for (std::uint32_t i = 0; i < n; ++i) {
    if (o[i].cum > u) return i;
  }
  return 0;
}

/// The outcome a step takes, with Gymnasium's one `random()` per step: drawn among n outcomes,
/// or, when there is a single one, skipped (its value is not needed; `Pcg64::skip` keeps the
/// stream the one of drawing). Every env's step goes through this.
inline const Outcome* step_outcome(const Outcome* o, std::uint32_t n, Pcg64& rng) {
  if (n == 1) {
    rng.skip();
    return o;
  }
  return o + sample_outcome(o, n, rng.random());
}

/// The same rule over a plain array of running sums (the initial distribution).
std::uint32_t sample_cumulative(const std::vector<double>& cum, double u);

}  // namespace smarttaxi
