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
  ActionMasks m(model.num_states());
  for (std::uint32_t s = 0; s < model.num_states(); ++s) m[s] = world_mask(model, MaskKind::study, s);
  return m;
}

std::uint8_t world_mask(const TaxiModel& model, MaskKind k, std::uint32_t s) {
  switch (k) {
    case MaskKind::all: return full_mask(kNumActions);
    case MaskKind::gym: return model.compute_mask(s);
    case MaskKind::study: {
      if (model.passengers() != 1) throw Error("the study's masks are defined for one passenger");
      const TaxiMap& map = model.map();
      const int L = map.num_locs();
      const TaxiState t = model.decode(s);
      const int here = map.loc_at(t.row, t.col);
      if (t.pass == L && here == t.dest) return 1U << kDropoff;  // only Dropoff
      if (t.pass < L && here == t.pass) return 1U << kPickup;   // only Pickup
      return 0x0F;                                              // the four moves
    }
  }
  return full_mask(kNumActions);
}

}  // namespace smarttaxi
