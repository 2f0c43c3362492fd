#include "smarttaxi/mdp.hpp"

#include <algorithm>
#include <cmath>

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

CumulativeIndex::CumulativeIndex(const std::vector<double>& cum) {
  const auto n = static_cast<std::uint32_t>(cum.size());
  // The first answer above u (n where none: the caller's fallback 0 is applied below).
  const auto first_above = [&](double u) {
    return static_cast<std::uint32_t>(std::upper_bound(cum.begin(), cum.end(), u) - cum.begin());
  };
  // Buckets no wider than the smallest gap between the change points (the distinct sums in
  // (0, 1), and 0 itself): then each holds at most one.
  double gap = 1;
  double prev = 0;
  for (double c : cum) {
    if (c > prev && c < 1) {
      gap = std::min(gap, c - prev);
      prev = c;
    }
  }
  bits_ = 0;
  while (bits_ < 12 && std::ldexp(1.0, -bits_) > gap) ++bits_;
  const std::uint32_t count = 1U << bits_;
  shift_ = 53 - bits_;
  buckets_.assign(count, Bucket{});
  const auto answer = [n](std::uint32_t i) { return i == n ? 0U : i; };
  for (std::uint32_t k = 0; k < count; ++k) {
    const double low = std::ldexp(static_cast<double>(k), -bits_);  // exact
    const double high = std::ldexp(static_cast<double>(k + 1), -bits_);
    Bucket& b = buckets_[k];
    const std::uint32_t lo = first_above(low);
    b.edge = ~std::uint64_t{0};
    b.lo = answer(lo);
    b.hi = b.lo;
    if (lo == n || !(cum[lo] < high)) continue;  // no change point in [low, high)
    const std::uint32_t hi = first_above(cum[lo]);
    if (hi < n && cum[hi] < high) {
      b.lo = lo;  // a second change point: scan
      b.hi = kScan;
      continue;
    }
    // ⌈cum[lo]·2⁵³⌉: cum[lo] < high <= 1, and the scaling is exact.
    b.edge = static_cast<std::uint64_t>(std::ceil(std::ldexp(cum[lo], 53)));
    b.hi = answer(hi);
  }
}

std::uint32_t CumulativeIndex::scan(const std::vector<double>& cum, std::uint32_t i, double u) {
  const std::size_t n = cum.size();
  while (i < n && cum[i] <= u) ++i;
  return i == n ? 0U : i;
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
  mdp_.initial_index = CumulativeIndex(mdp_.initial_cum);
  mdp_.one_outcome_each = mdp_.outcomes.size() == pairs;
  return std::move(mdp_);
}

}  // namespace smarttaxi
