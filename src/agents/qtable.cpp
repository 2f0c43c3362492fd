#include "smarttaxi/agents/qtable.hpp"

#include <cstring>

namespace smarttaxi {

Policy greedy_policy(const QTable& q, const ActionMasks& exploit) {
  const ActionMasks m = resolve_masks(exploit, q.num_states(), q.num_actions());
  Policy pi(q.num_states());
  for (std::uint32_t s = 0; s < q.num_states(); ++s) pi[s] = q.argmax(s, m[s]);
  return pi;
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
