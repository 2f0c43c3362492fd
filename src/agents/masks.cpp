// Per-state action masks: all actions, Gymnasium's action_mask, the study's allowed set.
#include "smarttaxi/agents/masks.hpp"

#include <fmt/format.h>

#include "smarttaxi/error.hpp"
#include "smarttaxi/taxi.hpp"

namespace smarttaxi {

ActionMasks resolve_masks(const ActionMasks& masks, std::uint32_t num_states, std::uint32_t num_actions) {
  SMARTTAXI_CHECK(num_actions >= 1 && num_actions <= 8);
  const std::uint8_t full = full_mask(num_actions);
  if (masks.empty()) return ActionMasks(num_states, full);
  if (masks.size() != num_states) {
    throw Error(fmt::format("action masks have {} entries, the env has {} states", masks.size(), num_states));
  }
  for (std::uint32_t s = 0; s < num_states; ++s) {
    if ((masks[s] & full) == 0 || (masks[s] & ~full) != 0) {
      throw Error(fmt::format("action mask of state {} is {:#x}: it must allow at least one of the {} actions "
                              "and no others",
                              s, masks[s], num_actions));
    }
  }
  return masks;
}

ActionMasks gym_masks(const TaxiModel& model) {
  ActionMasks m(model.num_states());
  for (std::uint32_t s = 0; s < model.num_states(); ++s) m[s] = model.action_mask(s);
  return m;
}

ActionMasks study_allowed_masks(const TaxiModel& model) {
  const TaxiMap& map = model.map();
  const int L = map.num_locs();
  ActionMasks m(model.num_states());
  for (std::uint32_t s = 0; s < model.num_states(); ++s) {
    const TaxiState t = model.decode(s);
    const int here = map.loc_at(t.row, t.col);
    if (t.pass == L && here == t.dest) {
      m[s] = 1U << kDropoff;
    } else if (t.pass < L && here == t.pass) {
      m[s] = 1U << kPickup;
    } else {
      m[s] = 0x0F;  // the four moves
    }
  }
  return m;
}

}  // namespace smarttaxi
