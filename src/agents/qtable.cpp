#include "smarttaxi/agents/qtable.hpp"

#include <cstring>
#include <limits>

#include "smarttaxi/error.hpp"

namespace smarttaxi {

Policy greedy_policy(const QTable& q, const ActionMasks& exploit) {
  const ActionMasks m = resolve_masks(exploit, q.num_states(), q.num_actions());
  Policy pi(q.num_states());
  for (std::uint32_t s = 0; s < q.num_states(); ++s) pi[s] = q.argmax(s, m[s]);
  return pi;
}

QTable exploit_view(const QTable& q, const ActionMasks& exploit) {
  QTable view = q;
  if (exploit.empty()) return view;
  const ActionMasks m = resolve_masks(exploit, q.num_states(), q.num_actions());
  constexpr double kOut = -std::numeric_limits<double>::infinity();
  for (std::uint32_t s = 0; s < q.num_states(); ++s) {
    double* row = view.row(s);
    for (std::uint32_t a = 0; a < q.num_actions(); ++a) {
      if (((m[s] >> a) & 1U) == 0) row[a] = kOut;
    }
  }
  return view;
}

QTable planner_view(const QTable& q, const std::vector<std::uint8_t>& ties) {
  if (ties.empty()) throw Error("planner_view needs the planner's optimal actions (one mask per state)");
  const ActionMasks m = resolve_masks(ties, q.num_states(), q.num_actions());
  QTable view = q;
  for (std::uint32_t s = 0; s < q.num_states(); ++s) {
    double* row = view.row(s);
    const double best = q.max(s);
    for (std::uint32_t a = 0; a < q.num_actions(); ++a) {
      if (((m[s] >> a) & 1U) != 0) row[a] = best;
    }
  }
  return view;
}

std::uint64_t fnv1a_hash(const QTable& q) {
  std::uint64_t h = 0xcbf29ce484222325ULL;
  const auto* p = reinterpret_cast<const unsigned char*>(q.values().data());
  const std::size_t n = q.values().size() * sizeof(double);
  for (std::size_t i = 0; i < n; ++i) {
    h ^= p[i];
    h *= 0x100000001b3ULL;
  }
  return h;
}

}  // namespace smarttaxi
