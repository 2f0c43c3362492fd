/// @file masks.hpp
/// Action restrictions as data: one bitmask per state (bit a = action a may be chosen). An agent
/// explores uniformly over its explore mask and takes the argmax over its exploit mask. An empty
/// `ActionMasks` means "all actions" and is expanded by `resolve_masks`.
#pragma once

#include <bit>
#include <cstdint>
#include <vector>

#include "smarttaxi/agents/config.hpp"
#include "smarttaxi/rng.hpp"

namespace smarttaxi {

class TaxiModel;

/// One action bitmask per state (at most 8 actions).
using ActionMasks = std::vector<std::uint8_t>;

/// The mask with all `num_actions` bits set.
inline std::uint8_t full_mask(std::uint32_t num_actions) {
  return static_cast<std::uint8_t>((1U << num_actions) - 1U);
}

/// `masks` checked for size S and non-empty, in-range masks; empty input becomes all actions.
/// Throws smarttaxi::Error on a wrong size or an empty mask for some state.
ActionMasks resolve_masks(const ActionMasks& masks, std::uint32_t num_states, std::uint32_t num_actions);

/// Gymnasium's `info["action_mask"]` for every state (an action is allowed if it changes the
/// state under the deterministic geometry; see TAXI_SEMANTICS.md).
ActionMasks gym_masks(const TaxiModel& model);

/// The study's allowed set: only Dropoff when the passenger is aboard and the taxi is on its
/// destination; only Pickup when the taxi is on the waiting passenger's cell; otherwise the four
/// moves.
ActionMasks study_allowed_masks(const TaxiModel& model);

/// The mask of kind `k` of state s of any world, computed from the state (no table: for worlds
/// too large for one): all = every action, gym = `TaxiModel::compute_mask`, study = the rule of
/// `study_allowed_masks` (one passenger only: throws smarttaxi::Error otherwise). Equals the
/// tables' masks where a world has them.
std::uint8_t world_mask(const TaxiModel& model, MaskKind k, std::uint32_t s);

/// Per-mask tables for the 256 masks: the number of set bits and the index of the i-th set
/// bit. Lookups, because a portable x86-64 build has no popcnt instruction (std::popcount
/// becomes a library call there).
struct MaskTables {
  std::uint8_t count[256] = {};
  std::uint8_t nth[256][8] = {};
  constexpr MaskTables() {
    for (unsigned m = 0; m < 256; ++m) {
      unsigned c = 0;
      for (unsigned a = 0; a < 8; ++a) {
        if (((m >> a) & 1U) != 0) nth[m][c++] = static_cast<std::uint8_t>(a);
      }
      count[m] = static_cast<std::uint8_t>(c);
    }
  }
};
inline constexpr MaskTables kMaskTables{};

/// The number of actions in `mask`.
inline std::uint32_t mask_count(std::uint8_t mask) { return kMaskTables.count[mask]; }

/// The index of the i-th set bit of `mask` (0-based, lowest first); i < popcount(mask).
inline std::uint32_t nth_set_bit(std::uint8_t mask, std::uint32_t i) { return kMaskTables.nth[mask][i & 7U]; }

/// A uniformly random action among the bits of `mask` (one draw of `rng.below`).
template <class Rng = FastRng>
inline std::uint32_t uniform_action(std::uint8_t mask, Rng& rng) {
  return nth_set_bit(mask, rng.below(mask_count(mask)));
}

}  // namespace smarttaxi
