// Breadth-first search on the Taxi map: the baseline the study's related work compares with.
#include "smarttaxi/agents/shortest_path.hpp"

#include <deque>
#include <vector>

namespace smarttaxi {

namespace {

// The cell reached by move a from (r, c) under the deterministic geometry, or -1 if blocked.
int move_target(const TaxiMap& m, int r, int c, int a) {
  switch (a) {
    case kSouth: return r + 1 < m.rows() ? (r + 1) * m.cols() + c : -1;
    case kNorth: return r > 0 ? (r - 1) * m.cols() + c : -1;
    case kEast: return c + 1 < m.cols() && m.open_east(r, c) ? r * m.cols() + c + 1 : -1;
    case kWest: return c > 0 && m.open_west(r, c) ? r * m.cols() + c - 1 : -1;
    default: return -1;
  }
}

// BFS distances from every cell to `target` (moves are symmetric, so search from the target).
std::vector<int> distances_to(const TaxiMap& m, int target) {
  std::vector<int> d(static_cast<std::size_t>(m.rows() * m.cols()), -1);
  std::deque<int> q{target};
  d[static_cast<std::size_t>(target)] = 0;
  while (!q.empty()) {
    const int x = q.front();
    q.pop_front();
    for (int a = 0; a < 4; ++a) {
      const int y = move_target(m, x / m.cols(), x % m.cols(), a);
      if (y >= 0 && d[static_cast<std::size_t>(y)] < 0) {
        d[static_cast<std::size_t>(y)] = d[static_cast<std::size_t>(x)] + 1;
        q.push_back(y);
      }
    }
  }
  return d;
}

}  // namespace

Policy shortest_path_policy(const TaxiModel& model) {
  const TaxiMap& m = model.map();
  const int L = m.num_locs();
  std::vector<std::vector<int>> dist(static_cast<std::size_t>(L));
  for (int i = 0; i < L; ++i) dist[static_cast<std::size_t>(i)] = distances_to(m, m.loc(i).first * m.cols() + m.loc(i).second);
  Policy pi(model.num_states(), kSouth);
  for (std::uint32_t s = 0; s < model.num_states(); ++s) {
    const TaxiState t = model.decode(s);
    const bool aboard = t.pass == L;
    const int goal = aboard ? t.dest : t.pass;
    const auto [gr, gc] = m.loc(goal);
    if (t.row == gr && t.col == gc) {
      pi[s] = aboard ? kDropoff : kPickup;
      continue;
    }
    const std::vector<int>& d = dist[static_cast<std::size_t>(goal)];
    const int here = d[static_cast<std::size_t>(t.row * m.cols() + t.col)];
    for (int a = 0; a < 4; ++a) {
      const int y = move_target(m, t.row, t.col, a);
      if (y >= 0 && d[static_cast<std::size_t>(y)] == here - 1) {
        pi[s] = static_cast<std::uint32_t>(a);
        break;
      }
    }
  }
  return pi;
}

}  // namespace smarttaxi
