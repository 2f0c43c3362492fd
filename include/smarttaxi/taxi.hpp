/// @file taxi.hpp
/// The constant Taxi model: the map, state encoding, rewards and the transition table of
/// Gymnasium's Taxi (`gymnasium/envs/toy_text/taxi.py`; Taxi-v3 = Gymnasium 1.2.3,
/// Taxi-v4 = Gymnasium 1.3+). See docs and ../shared/TAXI_SEMANTICS.md for the exact rules.
#pragma once

#include <array>
#include <cstdint>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include "smarttaxi/mdp.hpp"

namespace smarttaxi {

/// Action ids, as Gymnasium numbers them.
enum Action : std::uint8_t { kSouth = 0, kNorth = 1, kEast = 2, kWest = 3, kPickup = 4, kDropoff = 5 };
inline constexpr std::uint32_t kNumActions = 6;
/// Action names as Gymnasium's render prints them.
inline constexpr std::array<const char*, 6> kActionNames = {"South", "North", "East", "West", "Pickup", "Dropoff"};

/// Which Gymnasium Taxi: v3 (Gymnasium 1.2.3, with its rainy quirks) or v4 (1.3+).
enum class TaxiVersion { v3, v4 };

/// Gymnasium's map, 7 lines of 11 characters.
inline constexpr std::array<std::string_view, 7> kGymnasiumMap = {
    "+---------+", "|R: | : :G|", "| : | : : |", "| : : : : |", "| | : | : |", "|Y| : |B: |", "+---------+"};

/// Options of the Taxi environment, with Gymnasium's defaults. Validated by `validate()`.
struct TaxiConfig {
  TaxiVersion version = TaxiVersion::v3;
  bool is_rainy = false;
  bool fickle_passenger = false;
  double rainy_probability = 0.8;   ///< v4 only: probability the move goes forward
  double fickle_probability = 0.3;  ///< v4 only (v3 uses 0.3): chance a passenger is fickle
  int max_episode_steps = 200;      ///< TimeLimit; 0 = no limit
  /// Throws smarttaxi::Error if a value is out of range or not available in the chosen version.
  void validate() const;
};

/// A taxi map: a grid with vertical walls and designated letters (in reading order).
class TaxiMap {
 public:
  /// Parses a map in Gymnasium's text form. Throws smarttaxi::Error on a malformed map.
  explicit TaxiMap(const std::vector<std::string>& lines);
  static const TaxiMap& gymnasium();

  int rows() const { return rows_; }
  int cols() const { return cols_; }
  int num_locs() const { return static_cast<int>(locs_.size()); }
  const std::vector<std::string>& lines() const { return lines_; }
  /// (row, col) of designated location i.
  std::pair<int, int> loc(int i) const { return locs_[static_cast<std::size_t>(i)]; }
  char loc_letter(int i) const { return lines_[1 + loc(i).first][2 * loc(i).second + 1]; }
  /// Index of the location at (r, c), or -1.
  int loc_at(int r, int c) const;
  /// The separator east of cell (r, c) is open (':'); false at the outer edge.
  bool open_east(int r, int c) const { return lines_[1 + r][2 * c + 2] == ':'; }
  /// The separator west of cell (r, c) is open.
  bool open_west(int r, int c) const { return lines_[1 + r][2 * c] == ':'; }
  /// Raw map character (used by the v3 rainy quirk, which reads separators of clamped cells).
  char at(int line, int col) const { return lines_[line][col]; }

 private:
  std::vector<std::string> lines_;
  int rows_ = 0;
  int cols_ = 0;
  std::vector<std::pair<int, int>> locs_;
};

/// A decoded Taxi state.
struct TaxiState {
  int row = 0;
  int col = 0;
  int pass = 0;  ///< 0..L-1 waiting at that letter, L = in the taxi
  int dest = 0;  ///< 0..L-1
  bool operator==(const TaxiState&) const = default;
};

/// The constant Taxi model: map, encoding, per-state geometry and the transition table.
class TaxiModel {
 public:
  /// Builds the model for `config` (validated) on `map` (Gymnasium's by default).
  explicit TaxiModel(const TaxiConfig& config, const TaxiMap& map = TaxiMap::gymnasium());

  const TaxiConfig& config() const { return config_; }
  const TaxiMap& map() const { return map_; }
  const TabularMdp& mdp() const { return mdp_; }
  std::uint32_t num_states() const { return mdp_.num_states; }

  std::uint32_t encode(const TaxiState& t) const;
  TaxiState decode(std::uint32_t s) const;
  /// Throws smarttaxi::Error if s is not a state id.
  void check_state(std::uint64_t s) const;

  /// Gymnasium's `action_mask(state)` as a 6-bit set (bit a = action a changes the state).
  std::uint8_t action_mask(std::uint32_t s) const { return mask_[s]; }
  /// Taxi cell (row*cols + col) of state s.
  std::uint16_t cell(std::uint32_t s) const { return cell_[s]; }
  /// True if the passenger is in the taxi in state s.
  bool on_board(std::uint32_t s) const { return on_board_[s] != 0; }
  /// Destination index of state s.
  int dest(std::uint32_t s) const { return static_cast<int>(s % static_cast<std::uint32_t>(map_.num_locs())); }
  /// State s with its destination replaced by d.
  std::uint32_t with_dest(std::uint32_t s, int d) const {
    const auto L = static_cast<std::uint32_t>(map_.num_locs());
    return s - s % L + static_cast<std::uint32_t>(d);
  }

 private:
  void build();
  TaxiConfig config_;
  TaxiMap map_;
  TabularMdp mdp_;
  std::vector<std::uint8_t> mask_;
  std::vector<std::uint16_t> cell_;
  std::vector<std::uint8_t> on_board_;
};

/// Shared immutable model, for envs and agents that keep it alive.
using TaxiModelPtr = std::shared_ptr<const TaxiModel>;
TaxiModelPtr make_taxi_model(const TaxiConfig& config);

/// "v3" / "v4". Throws smarttaxi::Error on anything else.
TaxiVersion parse_version(std::string_view text);
const char* version_name(TaxiVersion v);
/// Parses an action id "0".."5". Throws smarttaxi::Error otherwise.
int parse_action(std::string_view text);

}  // namespace smarttaxi
