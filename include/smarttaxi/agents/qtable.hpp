/// @file qtable.hpp
/// A dense, flat action-value table Q[s·A + a] with NumPy's tie rule for argmax (lowest index)
/// and an optional random tie-break.
#pragma once

#include <bit>
#include <cstdint>
#include <vector>

#if defined(__SSE2__)
#include <emmintrin.h>
#endif

#include "smarttaxi/agents/masks.hpp"
#include "smarttaxi/error.hpp"
#include "smarttaxi/rng.hpp"

namespace smarttaxi {

/// A deterministic policy: one action per state.
using Policy = std::vector<std::uint32_t>;

/// One match of a left-biased tournament: the right entry wins only if strictly greater, so
/// ties keep the lower index.
struct ArgmaxEntry {
  double v;
  std::uint32_t i;
};
inline ArgmaxEntry argmax_match(ArgmaxEntry l, ArgmaxEntry r) {
  const bool take = r.v > l.v;
  return {take ? r.v : l.v, take ? r.i : l.i};
}

/// For each mask m and action a: a if a is in m, else the lowest action of m (0 for m = 0).
struct MaskFill {
  std::uint8_t index[256][8] = {};
  constexpr MaskFill() {
    for (unsigned m = 1; m < 256; ++m) {
      const auto low = static_cast<std::uint8_t>(std::countr_zero(m));
      for (unsigned a = 0; a < 8; ++a) index[m][a] = ((m >> a) & 1U) != 0 ? static_cast<std::uint8_t>(a) : low;
    }
  }
};
inline constexpr MaskFill kMaskFill{};

/// Lowest-index argmax (index and value) over the actions in `mask` of a row of exactly 6
/// actions, as a branchless left-biased tournament (depth 3 instead of a chain of 5 comparisons:
/// the argmax is on the critical path of every training step). Its entries are the row's
/// values at kMaskFill's indices, so an action outside the mask enters as a copy of the mask's lowest action (value and index),
/// every entry is an allowed action, and the lowest-position maximum is the lowest-index one,
/// signed zeros included. No entry waits on a branch on a mask bit (those depend on the state and
/// mispredict where states come at random). `mask` must be non-empty (mask 0 gives −∞, as a scan
/// over no action would).
inline ArgmaxEntry argmax_masked6(const double* q, std::uint8_t mask) {
  if (mask == 0) [[unlikely]] return {-__builtin_inf(), 0};
  const std::uint8_t* ix = kMaskFill.index[mask];
  ArgmaxEntry e[6];
  for (std::uint32_t a = 0; a < 6; ++a) e[a] = {q[ix[a]], ix[a]};
  return argmax_match(argmax_match(argmax_match(e[0], e[1]), argmax_match(e[2], e[3])), argmax_match(e[4], e[5]));
}

/// Lowest-index argmax (the index alone) over the actions in `mask` of a row of exactly 6 actions,
/// with no branch at all: the row in three pairs of SSE2 lanes, actions outside the mask set to
/// −∞, the maximum M of the six, and the lowest set bit of the lanes equal to M. It is the index
/// argmax_masked6 gives (the lowest index among the values comparing equal to the maximum, so
/// −0.0 and +0.0 tie as there), for rows whose values compare unpredictably: the rescan of a row
/// whose best fell, where the tournament's comparisons compile to branches that mispredict.
/// `mask` must be non-empty and the row's values not NaN.
inline std::uint32_t argmax_masked6_index(const double* q, std::uint8_t mask) {
#if defined(__SSE2__)
  // kPairKeep[bits of a pair]: both lanes' keep masks (all ones: in the mask).
  alignas(16) static constexpr std::uint64_t kPairKeep[4][2] = {{0, 0}, {~0ULL, 0}, {0, ~0ULL}, {~0ULL, ~0ULL}};
  const __m128d ninf = _mm_set1_pd(-__builtin_inf());
  const auto lanes = [&](unsigned pair) {
    const __m128d keep = _mm_load_pd(reinterpret_cast<const double*>(kPairKeep[(mask >> (2 * pair)) & 3U]));
    const __m128d v = _mm_loadu_pd(q + 2 * pair);
    return _mm_or_pd(_mm_and_pd(keep, v), _mm_andnot_pd(keep, ninf));
  };
  const __m128d v01 = lanes(0);
  const __m128d v23 = lanes(1);
  const __m128d v45 = lanes(2);
  const __m128d m2 = _mm_max_pd(_mm_max_pd(v01, v23), v45);
  const __m128d m = _mm_max_pd(m2, _mm_unpackhi_pd(m2, m2));  // lane 0: the maximum
  const __m128d mm = _mm_unpacklo_pd(m, m);
  const auto eq = static_cast<unsigned>(_mm_movemask_pd(_mm_cmpeq_pd(v01, mm))) |
                  (static_cast<unsigned>(_mm_movemask_pd(_mm_cmpeq_pd(v23, mm))) << 2) |
                  (static_cast<unsigned>(_mm_movemask_pd(_mm_cmpeq_pd(v45, mm))) << 4);
  return static_cast<std::uint32_t>(std::countr_zero(eq | 0x40U));
#else
  return argmax_masked6(q, mask).i;
#endif
}

/// For each mask of six actions, what max_masked6 adds to its lanes [0, 3], [1, 4], [2, 5]:
/// −0.0 to an action in the mask (x + −0.0 is x, signed zeros included), −∞ to one outside.
struct MaskLanes {
  struct alignas(16) Lanes {
    double add[3][2];
  };
  Lanes of[64] = {};
  constexpr MaskLanes() {
    for (unsigned m = 0; m < 64; ++m) {
      for (unsigned a = 0; a < 6; ++a) of[m].add[a % 3][a / 3] = ((m >> a) & 1U) != 0 ? -0.0 : -__builtin_inf();
    }
  }
};
inline constexpr MaskLanes kMaskLanes{};

/// max of q[a] over the actions in `mask` of a row of exactly 6 actions, bit for bit the value
/// at the lowest-index argmax (argmax_masked6's, signed zeros included), with no branch: the
/// left-biased tournament ((0, 1), 2) and ((3, 4), 5) in the two lanes of SSE2 vectors, then
/// lane 0 against lane 1. `_mm_max_pd(r, l)` is `r > l ? r : l` (on equal values, −0.0 and +0.0
/// too, it returns its second operand), so the lower index wins every tie, and every index of
/// lane 0 is below those of lane 1. (GCC compiled the scalar tournament's selects on the mask
/// bits to branches, which mispredict where rows come at random: Dyna-Q's planning on a fresh
/// run.) `mask` must be non-empty (only its six low bits are read); values not NaN.
inline double max_masked6(const double* q, std::uint8_t mask) {
#if defined(__SSE2__)
  const MaskLanes::Lanes& t = kMaskLanes.of[mask & 63U];
  const auto lanes = [&](unsigned a) {  // [q[a], q[a + 3]] with the mask applied
    const __m128d v = _mm_loadh_pd(_mm_load_sd(q + a), q + a + 3);
    return _mm_add_pd(v, _mm_load_pd(t.add[a]));
  };
  const __m128d w = _mm_max_pd(lanes(2), _mm_max_pd(lanes(1), lanes(0)));
  return _mm_cvtsd_f64(_mm_max_sd(_mm_unpackhi_pd(w, w), w));
#else
  return argmax_masked6(q, mask).v;
#endif
}

/// Lowest-index argmax over the actions in `mask` for a row of exactly N actions, unrolled and
/// branchless (the mask bit and the comparison are combined with `&`, every q[a] is loaded).
/// Starting the scan at action 1 is the same as at the lowest mask bit + 1: bits below it are 0.
template <std::uint32_t N>
inline std::uint32_t argmax_masked_n(const double* q, std::uint8_t mask) {
  if constexpr (N == 6) {
    return argmax_masked6(q, mask).i;
  } else {
    std::uint32_t best = static_cast<std::uint32_t>(std::countr_zero(static_cast<unsigned>(mask)));
    double best_v = q[best];
    for (std::uint32_t a = 1; a < N; ++a) {
      const bool take = (((mask >> a) & 1U) != 0) & (q[a] > best_v);  // strict: ties keep the lower index
      best = take ? a : best;
      best_v = take ? q[a] : best_v;
    }
    return best;
  }
}

/// max of q[a] over the actions in `mask` for a row of exactly N actions: the value at
/// `argmax_masked_n` (same comparisons, so the same bits, signed zeros included).
template <std::uint32_t N>
inline double max_masked_n(const double* q, std::uint8_t mask) {
  if constexpr (N == 6) {
    return max_masked6(q, mask);
  } else {
    return q[argmax_masked_n<N>(q, mask)];
  }
}

/// Lowest-index argmax of q[a] over the actions in `mask` (NumPy's `argmax` on the masked row).
/// `mask` must be non-empty. Taxi's six actions take the unrolled path.
inline std::uint32_t argmax_masked(const double* q, std::uint32_t num_actions, std::uint8_t mask) {
  if (num_actions == 6) return argmax_masked6_index(q, mask);
  std::uint32_t best = static_cast<std::uint32_t>(std::countr_zero(static_cast<unsigned>(mask)));
  double best_v = q[best];
  for (std::uint32_t a = best + 1; a < num_actions; ++a) {
    const bool take = ((mask >> a) & 1U) != 0 && q[a] > best_v;  // strict: ties keep the lower index
    best = take ? a : best;
    best_v = take ? q[a] : best_v;
  }
  return best;
}

/// Dense S×A table of doubles, row-major.
class QTable {
 public:
  QTable() = default;
  /// S×A table filled with `initial` (an optimistic value encourages exploration, S&B §2.6).
  QTable(std::uint32_t num_states, std::uint32_t num_actions, double initial = 0.0)
      : S_(num_states), A_(num_actions), q_(static_cast<std::size_t>(num_states) * num_actions, initial) {
    SMARTTAXI_CHECK(num_actions >= 1 && num_actions <= 8);
  }

  std::uint32_t num_states() const { return S_; }
  std::uint32_t num_actions() const { return A_; }
  /// Row of state s (A values).
  double* row(std::uint32_t s) { return q_.data() + static_cast<std::size_t>(s) * A_; }
  const double* row(std::uint32_t s) const { return q_.data() + static_cast<std::size_t>(s) * A_; }
  double& operator()(std::uint32_t s, std::uint32_t a) { return q_[static_cast<std::size_t>(s) * A_ + a]; }
  double operator()(std::uint32_t s, std::uint32_t a) const { return q_[static_cast<std::size_t>(s) * A_ + a]; }
  /// All values, index s·A + a.
  const std::vector<double>& values() const { return q_; }
  std::vector<double>& values() { return q_; }
  void fill(double v) { q_.assign(q_.size(), v); }

  /// Lowest-index argmax over the actions in `mask` (default: all).
  std::uint32_t argmax(std::uint32_t s, std::uint8_t mask = 0xFF) const {
    return argmax_masked(row(s), A_, mask);
  }
  /// Argmax over `mask` with ties broken uniformly at random (one `rng.below` draw, only when
  /// there is a tie).
  std::uint32_t argmax_random(std::uint32_t s, std::uint8_t mask, FastRng& rng) const {
    const double* q = row(s);
    const std::uint32_t a0 = argmax_masked(q, A_, mask);
    std::uint8_t ties = 0;
    for (std::uint32_t a = a0; a < A_; ++a) {
      if (((mask >> a) & 1U) != 0 && q[a] == q[a0]) ties = static_cast<std::uint8_t>(ties | (1U << a));
    }
    if ((ties & (ties - 1U)) == 0) return a0;  // a single best action
    return uniform_action(ties, rng);
  }
  /// max over the actions in `mask`.
  double max(std::uint32_t s, std::uint8_t mask = 0xFF) const {
    if (A_ == 6) return max_masked_n<6>(row(s), mask);
    return row(s)[argmax(s, mask)];
  }

  bool operator==(const QTable&) const = default;

 private:
  std::uint32_t S_ = 0;
  std::uint32_t A_ = 0;
  std::vector<double> q_;
};

/// The greedy policy of `q` with lowest-index ties, restricted to `exploit` (empty = all).
Policy greedy_policy(const QTable& q, const ActionMasks& exploit = {});

/// The argmax-safe view of `q` under the exploit masks a user reads (q_table.csv, the Python
/// package): `q` with every action outside its row's exploit mask set to −∞. The plain
/// lowest-index argmax over all actions of each row (NumPy's `np.argmax(q[s])`) is then exactly
/// `greedy_policy(q, exploit)`: agents never update masked actions, so their values (Q0) would
/// otherwise win the argmax. `exploit` empty means all actions (the view is `q` itself); every
/// row's mask is non-empty (resolve_masks refuses an empty one), so every row keeps at least one
/// finite value. Throws smarttaxi::Error on masks of the wrong size or an empty mask.
QTable exploit_view(const QTable& q, const ActionMasks& exploit = {});

/// The argmax-safe view of a planner's Q* (solve --q-out): `q` with every action of `ties[s]`
/// (PlanningResult::optimal_actions: the actions within the planner's tie tolerance of the row's
/// best) written as the row's best value. The plain lowest-index argmax of each row is then the
/// planner's policy (the lowest-index optimal action), not whichever of two equally good actions
/// came out a rounding error ahead (the weather env has such rows). Values move by at most the
/// tie tolerance, and only within ties; rows with exact ties are unchanged. Throws
/// smarttaxi::Error if `ties` has not one non-empty mask per state.
QTable planner_view(const QTable& q, const std::vector<std::uint8_t>& ties);

/// FNV-1a (64-bit) of the table's bytes: a fingerprint for determinism checks.
std::uint64_t fnv1a_hash(const QTable& q);

}  // namespace smarttaxi
