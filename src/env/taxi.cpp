// The Taxi model, following Gymnasium's toy_text/taxi.py (1.2.3 for v3, 1.3+ for v4).
#include "smarttaxi/taxi.hpp"

#include <algorithm>
#include <charconv>
#include <cmath>

#include <fmt/format.h>

#include "smarttaxi/error.hpp"

namespace smarttaxi {

void TaxiConfig::validate() const {
  auto check_prob = [](const char* name, double p) {
    if (!(p >= 0.0 && p <= 1.0)) throw Error(fmt::format("{} must be in [0, 1], got {}", name, p));
  };
  check_prob("rainy_probability", rainy_probability);
  check_prob("fickle_probability", fickle_probability);
  if (max_episode_steps < 0) {
    throw Error(fmt::format("max_episode_steps must be >= 0 (0 = no limit), got {}", max_episode_steps));
  }
  if (version == TaxiVersion::v3 && (rainy_probability != 0.8 || fickle_probability != 0.3)) {
    throw Error("rainy_probability and fickle_probability exist only in Taxi-v4 (use version v4)");
  }
}

TaxiVersion parse_version(std::string_view text) {
  if (text == "v3") return TaxiVersion::v3;
  if (text == "v4") return TaxiVersion::v4;
  throw Error(fmt::format("unknown Taxi version '{}': expected v3 or v4", text));
}

const char* version_name(TaxiVersion v) { return v == TaxiVersion::v3 ? "v3" : "v4"; }

int parse_action(std::string_view text) {
  int a = -1;
  const auto* end = text.data() + text.size();
  auto [ptr, ec] = std::from_chars(text.data(), end, a);
  if (ec != std::errc() || ptr != end || a < 0 || a >= static_cast<int>(kNumActions)) {
    throw Error(fmt::format("invalid action '{}': expected an integer 0..5", text));
  }
  return a;
}

// ---------------------------------------------------------------------------------------------
// Map

TaxiMap::TaxiMap(const std::vector<std::string>& lines) : lines_(lines) {
  if (lines_.size() < 3) throw Error("map needs at least 3 lines (top border, a row, bottom border)");
  const std::size_t width = lines_[0].size();
  if (width < 3 || width % 2 == 0) throw Error("map lines must have an odd width >= 3 (\"+---+\")");
  for (std::size_t i = 0; i < lines_.size(); ++i) {
    if (lines_[i].size() != width) {
      throw Error(fmt::format("map line {} has width {}, expected {}", i + 1, lines_[i].size(), width));
    }
  }
  rows_ = static_cast<int>(lines_.size()) - 2;
  cols_ = static_cast<int>(width - 1) / 2;
  for (int r = 0; r < rows_; ++r) {
    const std::string& ln = lines_[static_cast<std::size_t>(1 + r)];
    if (ln.front() != '|' || ln.back() != '|') {
      throw Error(fmt::format("map line {} must start and end with '|'", r + 2));
    }
    for (int c = 0; c < cols_; ++c) {
      const char ch = ln[static_cast<std::size_t>(2 * c + 1)];
      if (ch >= 'A' && ch <= 'Z') {
        locs_.emplace_back(r, c);
      } else if (ch != ' ') {
        throw Error(fmt::format("map cell ({}, {}) is '{}': expected a space or a letter", r, c, ch));
      }
      if (c + 1 < cols_) {
        const char sep = ln[static_cast<std::size_t>(2 * c + 2)];
        if (sep != ':' && sep != '|') {
          throw Error(fmt::format("map separator east of ({}, {}) is '{}': expected ':' or '|'", r, c, sep));
        }
      }
    }
  }
  if (locs_.size() < 2) throw Error("map needs at least two lettered locations");
  if (rows_ * cols_ * (num_locs() + 1) * num_locs() > 65535 * 4) throw Error("map is too large");
}

const TaxiMap& TaxiMap::gymnasium() {
  static const TaxiMap map(std::vector<std::string>(kGymnasiumMap.begin(), kGymnasiumMap.end()));
  return map;
}

int TaxiMap::loc_at(int r, int c) const {
  for (int i = 0; i < num_locs(); ++i) {
    if (locs_[static_cast<std::size_t>(i)] == std::pair{r, c}) return i;
  }
  return -1;
}

// ---------------------------------------------------------------------------------------------
// Model

TaxiModel::TaxiModel(const TaxiConfig& config, const TaxiMap& map) : config_(config), map_(map) {
  config_.validate();
  build();
}

TaxiModelPtr make_taxi_model(const TaxiConfig& config) { return std::make_shared<const TaxiModel>(config); }

std::uint32_t TaxiModel::encode(const TaxiState& t) const {
  const int L = map_.num_locs();
  return static_cast<std::uint32_t>(((t.row * map_.cols() + t.col) * (L + 1) + t.pass) * L + t.dest);
}

TaxiState TaxiModel::decode(std::uint32_t s) const {
  const auto L = static_cast<std::uint32_t>(map_.num_locs());
  TaxiState t;
  t.dest = static_cast<int>(s % L);
  s /= L;
  t.pass = static_cast<int>(s % (L + 1));
  s /= L + 1;
  t.col = static_cast<int>(s % static_cast<std::uint32_t>(map_.cols()));
  t.row = static_cast<int>(s / static_cast<std::uint32_t>(map_.cols()));
  return t;
}

void TaxiModel::check_state(std::uint64_t s) const {
  if (s >= num_states()) {
    throw Error(fmt::format("state {} is out of range: states are 0..{}", s, num_states() - 1));
  }
}

namespace {

struct Move {
  int dr, dc;
};

}  // namespace

void TaxiModel::build() {
  const int R = map_.rows(), C = map_.cols(), L = map_.num_locs();
  const int max_row = R - 1, max_col = C - 1;
  const auto S = static_cast<std::uint32_t>(R * C * (L + 1) * L);
  const bool v4 = config_.version == TaxiVersion::v4;
  const double p_fwd = v4 ? config_.rainy_probability : 0.8;
  const double p_side = v4 ? (1.0 - config_.rainy_probability) / 2.0 : 0.1;

  MdpBuilder b(S, kNumActions);
  std::vector<double> initial(S, 0.0);
  mask_.assign(S, 0);
  cell_.assign(S, 0);
  on_board_.assign(S, 0);

  auto clamp_r = [&](int r) { return std::clamp(r, 0, max_row); };
  auto clamp_c = [&](int c) { return std::clamp(c, 0, max_col); };

  for (int row = 0; row < R; ++row) {
    for (int col = 0; col < C; ++col) {
      const int here = map_.loc_at(row, col);
      for (int pass = 0; pass <= L; ++pass) {
        for (int dest = 0; dest < L; ++dest) {
          const std::uint32_t s = encode({row, col, pass, dest});
          if (pass < L && pass != dest) initial[s] += 1.0;
          cell_[s] = static_cast<std::uint16_t>(row * C + col);
          on_board_[s] = pass == L;
          auto at = [&](int r, int c, int p = -1) { return encode({r, c, p < 0 ? pass : p, dest}); };

          // action_mask: deterministic geometry only (same in rainy mode).
          std::uint8_t m = 0;
          if (row < max_row) m |= 1U << 0;
          if (row > 0) m |= 1U << 1;
          if (col < max_col && map_.open_east(row, col)) m |= 1U << 2;
          if (col > 0 && map_.open_west(row, col)) m |= 1U << 3;
          if (pass < L && map_.loc(pass) == std::pair{row, col}) m |= 1U << 4;
          if (pass == L && here >= 0) m |= 1U << 5;
          mask_[s] = m;

          for (std::uint32_t a = 0; a < kNumActions; ++a) {
            b.next_pair();
            if (a == kPickup) {
              if (pass < L && map_.loc(pass) == std::pair{row, col}) {
                b.add(1.0, at(row, col, L), -1, false);
              } else {
                b.add(1.0, s, -10, false);
              }
              continue;
            }
            if (a == kDropoff) {
              if (pass == L && here == dest) {
                b.add(1.0, at(row, col, dest), 20, true);
              } else if (pass == L && here >= 0) {
                b.add(1.0, at(row, col, here), -1, false);
              } else {
                b.add(1.0, s, -10, false);
              }
              continue;
            }
            // Moves.
            const bool east_ok = map_.open_east(row, col);
            const bool west_ok = map_.open_west(row, col);
            if (!config_.is_rainy) {
              int nr = row, nc = col;
              if (a == kSouth) nr = std::min(row + 1, max_row);
              if (a == kNorth) nr = std::max(row - 1, 0);
              if (a == kEast && east_ok) nc = std::min(col + 1, max_col);
              if (a == kWest && west_ok) nc = std::max(col - 1, 0);
              b.add(1.0, at(nr, nc), -1, false);
              continue;
            }
            static constexpr Move kForward[4] = {{1, 0}, {-1, 0}, {0, 1}, {0, -1}};
            const Move fwd = kForward[a];
            if (!v4) {
              // Gymnasium 1.2.3 `_build_rainy_transitions`.
              static constexpr Move kLat[4][2] = {{{0, -1}, {0, 1}}, {{0, -1}, {0, 1}}, {{1, 0}, {-1, 0}}, {{1, 0}, {-1, 0}}};
              const bool allowed = a == kSouth || a == kNorth || (a == kEast && east_ok) || (a == kWest && west_ok);
              if (!allowed) {
                b.add(0.8, s, -1, false);
                b.add(0.1, s, -1, false);
                b.add(0.1, s, -1, false);
                continue;
              }
              b.add(p_fwd, at(clamp_r(row + fwd.dr), clamp_c(col + fwd.dc)), -1, false);
              for (int k = 0; k < 2; ++k) {
                const int nr = clamp_r(row + kLat[a][k].dr), nc = clamp_c(col + kLat[a][k].dc);
                // The v3 quirk: lateral 1 checks the target's east separator, lateral 2 its west one.
                const bool ok = k == 0 ? map_.open_east(nr, nc) : map_.open_west(nr, nc);
                b.add(p_side, ok ? at(nr, nc) : s, -1, false);
              }
            } else {
              // Gymnasium 1.3+: correct wall tests, drift left/right of the heading.
              static constexpr Move kLat[4][2] = {{{0, 1}, {0, -1}}, {{0, -1}, {0, 1}}, {{-1, 0}, {1, 0}}, {{1, 0}, {-1, 0}}};
              const bool allowed = (a == kSouth && row < max_row) || (a == kNorth && row > 0) ||
                                   (a == kEast && east_ok) || (a == kWest && west_ok);
              if (!allowed) {
                b.add(p_fwd, s, -1, false);
                b.add(p_side, s, -1, false);
                b.add(p_side, s, -1, false);
                continue;
              }
              b.add(p_fwd, at(clamp_r(row + fwd.dr), clamp_c(col + fwd.dc)), -1, false);
              for (int k = 0; k < 2; ++k) {
                const Move d = kLat[a][k];
                bool ok = true;
                if (d.dc == 1) ok = east_ok;
                if (d.dc == -1) ok = west_ok;
                b.add(p_side, ok ? at(clamp_r(row + d.dr), clamp_c(col + d.dc)) : s, -1, false);
              }
            }
          }
        }
      }
    }
  }
  double total = 0;
  for (double w : initial) total += w;
  for (double& w : initial) w /= total;
  mdp_ = b.finish(std::move(initial));
}

}  // namespace smarttaxi
