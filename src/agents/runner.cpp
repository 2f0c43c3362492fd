// The shuffled start order of `train` (runner.hpp).
#include "smarttaxi/agents/runner.hpp"

#include <utility>

namespace smarttaxi {

std::uint32_t shuffled_start(const std::vector<std::uint32_t>& starts, std::uint64_t seed, std::int64_t episode,
                             std::vector<std::uint32_t>& cycle, std::int64_t& cached_cycle) {
  SMARTTAXI_CHECK(!starts.empty() && episode >= 0);
  const auto n = static_cast<std::int64_t>(starts.size());
  const std::int64_t c = episode / n;
  if (c != cached_cycle || cycle.size() != starts.size()) {
    std::uint64_t mix = seed ^ (0x9E3779B97F4A7C15ULL * (static_cast<std::uint64_t>(c) + 1));
    FastRng rng(splitmix64(mix));
    cycle = starts;
    for (std::size_t i = cycle.size(); i > 1; --i) std::swap(cycle[i - 1], cycle[rng.below(static_cast<std::uint32_t>(i))]);
    cached_cycle = c;
  }
  return cycle[static_cast<std::size_t>(episode % n)];
}

}  // namespace smarttaxi
