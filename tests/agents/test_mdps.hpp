// Small hand-made MDPs shared by the agent and planning tests.
#pragma once

#include <vector>

#include "smarttaxi/mdp.hpp"

namespace smarttaxi::testing {

/// A chain s0 → s1 → ... → s(n-1) with one action; the last step terminates with reward 1,
/// the others give 0. Starts in s0.
inline TabularMdp chain_mdp(std::uint32_t n) {
  MdpBuilder b(n + 1, 1);
  for (std::uint32_t s = 0; s <= n; ++s) {
    b.next_pair();
    if (s + 1 < n) b.add(1.0, s + 1, 0.0, false);
    else b.add(1.0, s == n ? n : n, s + 1 == n ? 1.0 : 0.0, true);
  }
  std::vector<double> init(n + 1, 0.0);
  init[0] = 1.0;
  return b.finish(init);
}

/// Two states, two actions. From s0: action 0 → terminal reward 1 (prob 1); action 1 → with
/// prob 0.5 terminal reward 4, with prob 0.5 back to s0 reward -1. s1 is absorbing (reward 0,
/// terminated) and is never a start.
inline TabularMdp gamble_mdp() {
  MdpBuilder b(2, 2);
  b.next_pair();
  b.add(1.0, 1, 1.0, true);
  b.next_pair();
  b.add(0.5, 1, 4.0, true);
  b.add(0.5, 0, -1.0, false);
  b.next_pair();
  b.add(1.0, 1, 0.0, true);
  b.next_pair();
  b.add(1.0, 1, 0.0, true);
  return b.finish({1.0, 0.0});
}

}  // namespace smarttaxi::testing
