#include "smarttaxi/mdp.hpp"

#include <algorithm>

#include <fmt/format.h>

#include "smarttaxi/error.hpp"

namespace smarttaxi {

std::vector<std::uint32_t> TabularMdp::start_states() const {
  std::vector<std::uint32_t> out;
  for (std::uint32_t s = 0; s < initial.size(); ++s) {
    if (initial[s] > 0) out.push_back(s);
  }
  return out;
}

std::uint32_t sample_cumulative(const std::vector<double>& cum, double u) {
  // Running sums never decrease, so the first one > u is found by binary search.
  const auto it = std::upper_bound(cum.begin(), cum.end(), u);
  return it == cum.end() ? 0U : static_cast<std::uint32_t>(it - cum.begin());
}

std::vector<std::uint32_t> cumulative_index(const std::vector<double>& cum) {
  constexpr std::uint32_t kBuckets = 1U << kCumulativeIndexBits;
  std::vector<std::uint32_t> index(kBuckets + 1);
  for (std::uint32_t b = 0; b <= kBuckets; ++b) {
    const double edge = static_cast<double>(b) / static_cast<double>(kBuckets);  // exact
    index[b] = static_cast<std::uint32_t>(std::upper_bound(cum.begin(), cum.end(), edge) - cum.begin());
  }
  return index;
}

MdpBuilder::MdpBuilder(std::uint32_t num_states, std::uint32_t num_actions) {
  mdp_.num_states = num_states;
  mdp_.num_actions = num_actions;
  mdp_.begin.reserve(static_cast<std::size_t>(num_states) * num_actions + 1);
}

void MdpBuilder::next_pair() {
  mdp_.begin.push_back(static_cast<std::uint32_t>(mdp_.outcomes.size()));
  running_ = 0;
}

void MdpBuilder::add(double prob, std::uint32_t next, double reward, bool terminated) {
  SMARTTAXI_CHECK(!mdp_.begin.empty());
  SMARTTAXI_CHECK(next < mdp_.num_states);
  if (!(prob >= 0.0 && prob <= 1.0)) {
    throw Error(fmt::format("transition probability {} is outside [0, 1]", prob));
  }
  running_ += prob;
  mdp_.outcomes.push_back(Outcome{prob, running_, reward, next, terminated});
}

TabularMdp MdpBuilder::finish(std::vector<double> initial) {
  const std::size_t pairs = static_cast<std::size_t>(mdp_.num_states) * mdp_.num_actions;
  SMARTTAXI_CHECK(mdp_.begin.size() == pairs);
  mdp_.begin.push_back(static_cast<std::uint32_t>(mdp_.outcomes.size()));
  for (std::size_t k = 0; k < pairs; ++k) SMARTTAXI_CHECK(mdp_.begin[k + 1] > mdp_.begin[k]);
  SMARTTAXI_CHECK(initial.size() == mdp_.num_states);
  mdp_.initial = std::move(initial);
  mdp_.initial_cum.resize(mdp_.initial.size());
  double run = 0;
  for (std::size_t s = 0; s < mdp_.initial.size(); ++s) {
    run += mdp_.initial[s];  // NumPy cumsum: plain sequential additions
    mdp_.initial_cum[s] = run;
  }
  mdp_.initial_index = cumulative_index(mdp_.initial_cum);
  mdp_.one_outcome_each = mdp_.outcomes.size() == pairs;
  return std::move(mdp_);
}

}  // namespace smarttaxi
