/// @file taxi.hpp
/// The constant Taxi model: the map, state encoding, rewards and the transition table of
/// Gymnasium's Taxi (`gymnasium/envs/toy_text/taxi.py`; Taxi-v3 = Gymnasium 1.2.3,
/// Taxi-v4 = Gymnasium 1.3+). The exact rules: docs/TAXI_SEMANTICS.md.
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
  /// The chance an episode's passenger is fickle: v4's fickle_probability, v3's fixed 0.3.
  double fickle_threshold() const { return version == TaxiVersion::v4 ? fickle_probability : 0.3; }
  /// Throws smarttaxi::Error if a value is out of range or not available in the chosen version.
  void validate() const;
};

/// The largest map: rows and columns (docs/worlds.md).
inline constexpr int kMaxMapSide = 64;
/// Stands (lettered cells) a map may have: 2 to 26, one per letter A-Z.
inline constexpr int kMinStands = 2;
inline constexpr int kMaxStands = 26;
/// Passengers a world may have (`passengers = K`).
inline constexpr int kMaxPassengers = 4;

/// A taxi map: a grid with vertical walls and designated letters (in reading order).
class TaxiMap {
 public:
  /// Parses a map in Gymnasium's text form, one string per line. Throws smarttaxi::Error, naming
  /// the line and column, on a malformed map (docs/worlds.md lists the grammar).
  explicit TaxiMap(const std::vector<std::string>& lines);
  /// The same from one text ('\n'-separated lines, a final newline and '\r' before it allowed).
  static TaxiMap parse(std::string_view text);
  static const TaxiMap& gymnasium();
  /// The 10x10 Taxi of Diuk, Cohen and Littman (ICML 2008), 8 stands.
  static const TaxiMap& taxi10x10();
  /// Throws smarttaxi::Error unless every cell can reach every stand (a world where some start or
  /// stand is walled off is impossible).
  void check_connected() const;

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
  /// The map as text, one line per row of text, each ending in '\n'.
  std::string text() const;

 private:
  std::vector<std::string> lines_;
  int rows_ = 0;
  int cols_ = 0;
  std::vector<std::pair<int, int>> locs_;
};

/// A map by name or file: "taxi5x5" (Gymnasium's), "taxi10x10", "city:ROWSxCOLS:STANDS:SEED"
/// (city_map), a map's text itself (a spec with a newline in it: what a run config keeps of a
/// file map), else the path of a text file in Gymnasium's grammar. The map is checked
/// connected. Throws smarttaxi::Error with one clear line.
TaxiMap load_map(std::string_view spec);
/// What a run config keeps of `spec` (RunConfig::map): a name or city spec as given, a file's
/// map as its text (`TaxiMap::text()`, so the config does not depend on the file), checked as
/// `load_map` checks it. Throws smarttaxi::Error with one clear line.
std::string resolve_map_spec(std::string_view spec);
/// The map of `spec` for people: the name or city spec, or "map RxC" for a map given as text.
std::string map_label(std::string_view spec);
/// The map of `spec` in an env id or a folder name: "taxi10x10", "city-32x32-8-1", or for a map
/// given as text "map-RxC-" and the CRC-32 of its text in hex.
std::string map_tag(std::string_view spec);
/// Wall density of the city generator: the share of interior separators that are walls.
inline constexpr double kCityWallDensity = 0.3;
/// A generated connected city of rows x cols with `stands` stands lettered A.. in reading order,
/// deterministic for a seed (rules in docs/worlds.md).
TaxiMap city_map(int rows, int cols, int stands, std::uint64_t seed, double wall_density = kCityWallDensity);

/// A decoded Taxi state.
struct TaxiState {
  int row = 0;
  int col = 0;
  int pass = 0;  ///< 0..L-1 waiting at that letter, L = in the taxi
  int dest = 0;  ///< 0..L-1
  bool operator==(const TaxiState&) const = default;
};

/// A decoded state of a world with K passengers (docs/worlds.md): the taxi's cell and, per
/// passenger i < K, where it is and its destination stand.
struct WorldState {
  int row = 0;
  int col = 0;
  /// 0..N-1 waiting at that stand, N in the taxi, N+1 delivered (only with K >= 2: with one
  /// passenger, Gymnasium's encoding, a delivered passenger waits at its destination).
  std::array<int, kMaxPassengers> loc{};
  std::array<int, kMaxPassengers> dest{};
  bool operator==(const WorldState&) const = default;
};

/// Where a world's table stops paying: above this many states the model has no table (the
/// transitions are computed on the fly, `outcomes`).
inline constexpr std::uint32_t kMaxTableStates = 1U << 20;

/// The constant Taxi model of a world (a map and K passengers): encoding, per-state geometry,
/// the transitions computed from the factored state (`outcomes`) and, where it fits, the
/// transition table built from them. With Gymnasium's map and one passenger it is Gymnasium's
/// Taxi, table and encoding.
class TaxiModel {
 public:
  /// Builds the model for `config` (validated) on `map` (Gymnasium's by default) with
  /// `passengers` (1..kMaxPassengers). `with_table`: build the TabularMdp (throws if the world
  /// has more than kMaxTableStates states); false = transitions on the fly only (`mdp()` empty,
  /// `action_mask`/`cell`/`on_board` unavailable: use `compute_mask` and `decode_world`).
  explicit TaxiModel(const TaxiConfig& config, const TaxiMap& map = TaxiMap::gymnasium(), int passengers = 1,
                     bool with_table = true);

  const TaxiConfig& config() const { return config_; }
  const TaxiMap& map() const { return map_; }
  const TabularMdp& mdp() const { return mdp_; }
  bool has_table() const { return !mdp_.begin.empty(); }
  std::uint32_t num_states() const { return num_states_; }
  /// Passengers K.
  int passengers() const { return passengers_; }
  /// Values of one passenger's location: N+1 with one passenger, N+2 with several.
  int loc_values() const { return loc_values_; }
  /// States per taxi cell, (loc_values * N)^K: state = cell * block + passengers' part.
  std::uint32_t block() const { return block_; }
  /// Start states: cells * (N (N-1))^K.
  std::uint64_t num_start_states() const;

  /// One-passenger encoding (Gymnasium's): only with K = 1.
  std::uint32_t encode(const TaxiState& t) const;
  TaxiState decode(std::uint32_t s) const;
  /// Any K.
  std::uint32_t encode_world(const WorldState& w) const;
  WorldState decode_world(std::uint32_t s) const;
  /// Throws smarttaxi::Error if s is not a state id.
  void check_state(std::uint64_t s) const;

  /// The outcomes of (s, a) computed from the factored state, in table order, written to out[0..n)
  /// (n <= kMaxOutcomes, returned) with Gymnasium's running sums. Equal to `mdp().at(s, a)`.
  std::uint32_t outcomes(std::uint32_t s, std::uint32_t a, Outcome* out) const;
  static constexpr std::uint32_t kMaxOutcomes = 3;
  /// Gymnasium's action mask generalised (docs/worlds.md), from the factored state.
  std::uint8_t compute_mask(std::uint32_t s) const;
  /// A start state (every passenger waiting at its origin, not its destination).
  bool is_start(std::uint32_t s) const;
  /// Every passenger delivered (K >= 2 only; no such state with one passenger).
  bool all_delivered(std::uint32_t s) const;

  /// Where move action a (0..3) takes the taxi from `cell`: up to 3 (probability, cell) entries in
  /// Gymnasium's order. The passengers' part of the state is unchanged by moves.
  struct CellMoves {
    std::uint32_t n = 0;
    std::array<double, kMaxOutcomes> prob{};
    std::array<std::uint16_t, kMaxOutcomes> cell{};
  };
  const CellMoves& moves(int cell, std::uint32_t a) const { return moves_[static_cast<std::size_t>(cell) * 4 + a]; }
  /// Stand index at a cell, or -1.
  int stand_at(int cell) const { return stand_at_[static_cast<std::size_t>(cell)]; }

  /// Gymnasium's `action_mask(state)` as a 6-bit set (bit a = action a changes the state). Table only.
  std::uint8_t action_mask(std::uint32_t s) const { return mask_[s]; }
  /// Taxi cell (row*cols + col) of state s.
  std::uint16_t cell(std::uint32_t s) const { return cell_[s]; }
  /// True if a passenger is in the taxi in state s. Table only.
  bool on_board(std::uint32_t s) const { return on_board_[s] != 0; }
  /// Destination index of state s (one passenger).
  int dest(std::uint32_t s) const { return static_cast<int>(s % static_cast<std::uint32_t>(map_.num_locs())); }
  /// State s with its destination replaced by d (one passenger).
  std::uint32_t with_dest(std::uint32_t s, int d) const {
    const auto L = static_cast<std::uint32_t>(map_.num_locs());
    return s - s % L + static_cast<std::uint32_t>(d);
  }
  /// The passenger in the taxi (0..K-1), or -1.
  int carried(std::uint32_t s) const;
  /// Passenger i's destination in s, and s with it replaced by d (the fickle passenger).
  int dest_of(std::uint32_t s, int i) const;
  std::uint32_t with_dest_of(std::uint32_t s, int i, int d) const;

 private:
  void build_moves();
  void build_table();
  std::uint32_t dest_weight(int i) const { return dest_weight_[static_cast<std::size_t>(i)]; }
  TaxiConfig config_;
  TaxiMap map_;
  int passengers_ = 1;
  int loc_values_ = 0;
  std::uint32_t block_ = 0;
  std::uint32_t num_states_ = 0;
  std::array<std::uint32_t, kMaxPassengers> dest_weight_{};  ///< weight of passenger i's dest digit
  std::vector<CellMoves> moves_;
  std::vector<int> stand_at_;
  TabularMdp mdp_;
  std::vector<std::uint8_t> mask_;
  std::vector<std::uint16_t> cell_;
  std::vector<std::uint8_t> on_board_;
};

/// Shared immutable model, for envs and agents that keep it alive.
using TaxiModelPtr = std::shared_ptr<const TaxiModel>;
TaxiModelPtr make_taxi_model(const TaxiConfig& config);
/// The model of a world with its table: `config` on the map of `map_spec` (load_map) with
/// `passengers`. Throws smarttaxi::Error with one clear line.
TaxiModelPtr make_taxi_model(const TaxiConfig& config, std::string_view map_spec, int passengers);

/// "v3" / "v4". Throws smarttaxi::Error on anything else.
TaxiVersion parse_version(std::string_view text);
const char* version_name(TaxiVersion v);
/// Parses an action id "0".."5". Throws smarttaxi::Error otherwise.
int parse_action(std::string_view text);

}  // namespace smarttaxi
