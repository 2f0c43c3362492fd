/// @file weather.hpp
/// The weather environment: Taxi with weather ∈ {sunny, rainy, snowy} in the state
/// (state = weather * 500 + taxi state, 1,500 states). Weather follows a Markov chain (per step or
/// per episode), sets the road conditions (Gymnasium v4's corrected rainy model with a per-weather
/// forward probability), the passenger's fickleness, the fare surcharge and a drop-off bonus.
/// The whole thing is one exact TabularMdp, so value iteration, exact evaluation and Dyna-Q work on
/// it; the simulator samples that table with one NumPy-exact `random()` per step, as TaxiEnv.
/// See docs/fares-and-weather.md.
#pragma once

#include <array>
#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "smarttaxi/binfile.hpp"
#include "smarttaxi/env.hpp"
#include "smarttaxi/fare.hpp"
#include "smarttaxi/mdp.hpp"
#include "smarttaxi/rng.hpp"
#include "smarttaxi/table_sim.hpp"
#include "smarttaxi/taxi.hpp"

namespace smarttaxi {

/// When the weather changes.
enum class WeatherChange : std::uint8_t {
  per_step,     ///< after every step, by one step of the chain
  per_episode,  ///< only at reset: each episode's weather is drawn from the initial distribution
};
/// "step" / "episode". Throws smarttaxi::Error otherwise.
WeatherChange parse_weather_change(std::string_view text);
const char* weather_change_name(WeatherChange c);

/// A road segment that a weather closes: the street between cell (row, col) and cell
/// (row, col + 1). Taxi's map only has walls between east–west neighbours, so a closure turns the
/// open separator ':' east of the cell into a wall '|' (moves and slips across it bump, as at any
/// wall). Rows and columns count from 0 at the top left.
struct ClosedSegment {
  int row = 0;
  int col = 0;
  bool operator==(const ClosedSegment&) const = default;
};

/// Segments closed in one weather.
using Closures = std::vector<ClosedSegment>;

/// The default closures: none in sun and rain; snow closes the one crossing of the middle row
/// between columns 1 and 2 (row 2, the only open street there besides the two southern rows), so
/// cross-town trips in snow detour through row 3 (two more moves). See docs/fares-and-weather.md.
PerWeather<Closures> default_closures();

/// `map` with `closed` segments turned into walls. Throws smarttaxi::Error naming the segment if
/// one is outside the grid or not an open separator (an outer edge or an existing wall), and if the
/// closures cut the map into parts (some cell could no longer reach another).
TaxiMap close_segments(const TaxiMap& map, const Closures& closed);

/// "row,col" pairs separated by spaces or semicolons ("2,1 3,3"); empty = none. Throws
/// smarttaxi::Error on malformed text (the range is checked by `close_segments`).
Closures parse_closures(std::string_view text);
/// The inverse of `parse_closures` ("2,1 3,3"; "" for none).
std::string closures_string(const Closures& closed);

/// Options of the weather environment, with documented defaults. Validated by `validate()`.
struct WeatherConfig {
  /// Weather Markov chain, row = current, column = next: P(next | current). Default: weather
  /// persists (sun lasts 50 steps on average, rain and snow 25, i.e. a few episodes); rain is
  /// the usual step between sun and snow. Stationary distribution of the default: exactly 4/7
  /// sunny, 2/7 rainy, 1/7 snowy. Every row must sum to 1 within 1e-12.
  std::array<PerWeather<double>, kNumWeathers> transition = {{
      {0.98, 0.015, 0.005},
      {0.03, 0.96, 0.01},
      {0.02, 0.02, 0.96},
  }};
  /// Per step (default) or per episode.
  WeatherChange change = WeatherChange::per_step;
  /// If set, the weather is always this one (the chain is not used).
  std::optional<Weather> fixed;
  /// Road conditions: probability that a move goes where intended. Below 1, the rest splits
  /// evenly between the two lateral slips of Gymnasium v4's corrected rainy model (walls
  /// respected); exactly 1 gives the deterministic table (one entry per move).
  PerWeather<double> forward = {1.0, 0.8, 0.6};
  /// Road conditions: segments closed in each weather (turned into walls on Gymnasium's map).
  /// Default: snow closes row 2 between columns 1 and 2 (`default_closures()`).
  PerWeather<Closures> closed = default_closures();
  /// Demand: probability, per move that changes the taxi's cell with the passenger aboard, that
  /// the passenger changes destination (uniformly to one of the other letters). Any number of
  /// changes per trip is possible; it is part of the table, so the MDP stays exact.
  PerWeather<double> fickle = {0.0, 0.02, 0.05};
  /// Demand: relative weights of the four letters (R, G, Y, B) as the passenger's start, by
  /// weather; the destination is uniform over the other letters and the taxi cell uniform, as in
  /// Gymnasium. Weights >= 0 with a positive sum, normalised. Default: equal weights in every
  /// weather, which is Gymnasium's start distribution exactly.
  PerWeather<std::array<double, 4>> passenger_start = {{{1, 1, 1, 1}, {1, 1, 1, 1}, {1, 1, 1, 1}}};
  /// Gym reward mode only: bonus added to the +20 of a successful drop-off, by weather.
  PerWeather<double> dropoff_bonus = {0.0, 2.0, 5.0};
  /// Gym rewards (with the bonus) or money (IncomeRewards::income, whose bad-weather premium is
  /// the tariff's weather surcharge).
  RewardMode reward = RewardMode::gym;
  /// The fare model (income rewards and the meter).
  Tariff tariff;
  /// TimeLimit; 0 = no limit.
  int max_episode_steps = 200;

  /// Throws smarttaxi::Error on a row not summing to 1 within 1e-12, a probability outside [0, 1],
  /// a negative bonus, a bad closure (see `close_segments`), a bad tariff or a negative time limit.
  void validate() const;
  /// Weather distribution at reset: the chain's stationary distribution, or the fixed weather.
  PerWeather<double> initial_distribution() const;
};

/// The stationary distribution of a 3x3 chain: the mean of the rows of P^(2^60) (repeated
/// squaring), normalised. For an irreducible aperiodic chain this is the unique stationary
/// distribution to rounding; for other chains it is the long-run distribution from a uniform start.
PerWeather<double> stationary_distribution(const std::array<PerWeather<double>, kNumWeathers>& p);

/// The constant weather model: one base TaxiModel per weather (its road conditions), the
/// combined 1,500-state table and the weather geometry.
class WeatherModel {
 public:
  /// Builds the model for `config` (validated).
  explicit WeatherModel(const WeatherConfig& config);

  const WeatherConfig& config() const { return config_; }
  /// The combined table: per (s, a), the taxi outcomes of the current weather's road table in
  /// order, each split by a destination change (keep first, then the other letters in increasing
  /// order) and then by the next weather (in index order); zero-probability entries are omitted.
  /// Reward: the outcome's gym reward plus the drop-off bonus, or the income reward.
  const TabularMdp& mdp() const { return mdp_; }
  /// The same table with the meter's rewards (IncomeRewards::metered), for exact income evaluation.
  const TabularMdp& metered_mdp() const { return metered_; }
  /// The base model of a weather (its map, geometry and road table).
  const TaxiModel& taxi(Weather w) const { return *taxi_[static_cast<std::size_t>(weather_index(w))]; }
  /// The base model of sunny weather (for geometry: cells, masks, decoding).
  const TaxiModel& geometry() const { return *taxi_[0]; }
  /// Taxi states per weather (500).
  std::uint32_t taxi_states() const { return taxi_states_; }
  std::uint32_t num_states() const { return mdp_.num_states; }
  /// Weather of a combined state.
  Weather weather(std::uint32_t s) const { return weather_from_index(static_cast<int>(s / taxi_states_)); }
  /// Taxi part of a combined state.
  std::uint32_t taxi_state(std::uint32_t s) const { return s % taxi_states_; }
  /// Combined state of (weather, taxi state).
  std::uint32_t encode(Weather w, std::uint32_t taxi) const {
    return static_cast<std::uint32_t>(weather_index(w)) * taxi_states_ + taxi;
  }
  /// Running sums of the initial weather distribution.
  const PerWeather<double>& weather_cum() const { return weather_cum_; }
  /// Running sums of the taxi start distribution (500 states) in weather w: Gymnasium's own
  /// unless `passenger_start` of w is uneven.
  const std::vector<double>& start_cum(Weather w) const { return start_cum_[static_cast<std::size_t>(weather_index(w))]; }
  /// The O(1) sampling index of `start_cum(w)`.
  const CumulativeIndex& start_index(Weather w) const {
    return start_index_[static_cast<std::size_t>(weather_index(w))];
  }
  /// Gymnasium's action mask of combined state s on its weather's road map (a closed segment
  /// masks the move across it).
  std::uint8_t action_mask(std::uint32_t s) const { return mask_[s]; }
  /// Throws smarttaxi::Error if s is not a state id.
  void check_state(std::uint64_t s) const;

 private:
  WeatherConfig config_;
  std::vector<std::uint8_t> mask_;
  std::array<TaxiModelPtr, kNumWeathers> taxi_;
  std::uint32_t taxi_states_ = 0;
  PerWeather<double> weather_cum_{};
  PerWeather<std::vector<double>> start_cum_;
  PerWeather<CumulativeIndex> start_index_;
  TabularMdp mdp_;
  TabularMdp metered_;
};

/// Shared immutable weather model.
using WeatherModelPtr = std::shared_ptr<const WeatherModel>;
WeatherModelPtr make_weather_model(const WeatherConfig& config);

/// The weather environment with its time limit. Same interface as TaxiEnv (the agents' env
/// concept): `reset(seed)`, `reset()`, `step`, `step_unchecked`, `num_states()` (1,500),
/// `num_actions()`, `mdp()`.
///
/// Randomness (Pcg64, as TaxiEnv): reset draws the weather with one `random()` unless it is fixed,
/// then the taxi state with one `random()` from the base initial distribution; a step draws exactly
/// one `random()` and samples the combined table. So with the weather fixed, the same seed gives
/// the same draws as TaxiEnv, and fixed sunny without bonus and fickleness is TaxiEnv step for step.
class WeatherEnv {
 public:
  explicit WeatherEnv(const WeatherConfig& config = {});
  explicit WeatherEnv(WeatherModelPtr model);

  /// `reset(seed=seed)`: a new generator from the seed, then one episode start.
  ResetResult reset(const Seed& seed);
  /// `reset()`: the generator continues (seeded from OS entropy if never seeded).
  ResetResult reset();
  /// Checked step. Throws smarttaxi::Error for an action outside 0..5 or a step before reset.
  StepResult step(int action) {
    if (static_cast<unsigned>(action) >= kNumActions) [[unlikely]] throw_bad_action(action);
    if (!has_reset_) [[unlikely]] throw_reset_needed();
    return step_unchecked(static_cast<std::uint32_t>(action));
  }
  /// Step without the checks (0 <= a < 6 and a prior reset guaranteed by the caller).
  StepResult step_unchecked(std::uint32_t a) {
    const Outcome& o = sim_.advance(a, rng_);
    last_action_ = static_cast<int>(a);
    return {sim_.state, o.reward, o.terminated, sim_.truncated(), o.prob, model_->action_mask(sim_.state)};
  }

  /// Current combined state.
  std::uint32_t state() const { return sim_.state; }
  /// Current weather.
  Weather weather() const { return model_->weather(sim_.state); }
  /// Taxi part of the current state (0..499).
  std::uint32_t taxi_state() const { return sim_.state % taxi_states_; }
  int last_action() const { return last_action_; }
  int elapsed_steps() const { return sim_.elapsed; }
  bool has_reset() const { return has_reset_; }

  const WeatherModel& model() const { return *model_; }
  const WeatherModelPtr& model_ptr() const { return model_; }
  const TabularMdp& mdp() const { return *sim_.mdp; }
  std::uint32_t num_states() const { return sim_.mdp->num_states; }
  std::uint32_t num_actions() const { return kNumActions; }
  Pcg64& rng() { return rng_; }
  const Pcg64& rng() const { return rng_; }
  /// As TaxiEnv's: seeds the generator from OS entropy if it has none yet (np_random before any
  /// reset), and marks one set from outside as the env's.
  void ensure_generator() {
    if (!has_rng_) seed_from_entropy();
  }
  void adopt_generator() { has_rng_ = true; }

  /// Appends the episode state and generator to a checkpoint payload.
  void save_state(ByteWriter& w) const;
  /// Reads what save_state wrote. Throws smarttaxi::Error on a damaged payload.
  void load_state(ByteReader& r);

 private:
  ResetResult start_episode();
  [[noreturn]] static void throw_bad_action(int action);
  [[noreturn]] static void throw_reset_needed();

  WeatherModelPtr model_;
  TableSim sim_;
  const TaxiModel* geometry_ = nullptr;
  std::uint32_t taxi_states_ = 500;
  Pcg64 rng_;
  int last_action_ = -1;
  bool has_reset_ = false;
  bool has_rng_ = false;
  void seed_from_entropy();
};

/// The weather-blind view of a WeatherEnv: the same dynamics, seeds and draws, but observations
/// are the taxi part only (0..499). `mdp()` is the underlying 1,500-state table (the agent cannot
/// see which of its rows applies): use it for exact evaluation through `lift_blind_policy`, not for
/// planning over observations.
class WeatherBlindEnv {
 public:
  explicit WeatherBlindEnv(const WeatherConfig& config = {}) : env_(config) {}
  explicit WeatherBlindEnv(WeatherModelPtr model) : env_(std::move(model)) {}
  /// Seeded reset; observation = taxi part.
  ResetResult reset(const Seed& seed) { return blind(env_.reset(seed)); }
  /// Unseeded reset.
  ResetResult reset() { return blind(env_.reset()); }
  /// Checked step; observation = taxi part.
  StepResult step(int action) {
    StepResult r = env_.step(action);
    r.obs %= taxi_states();
    return r;
  }
  /// Unchecked step; observation = taxi part.
  StepResult step_unchecked(std::uint32_t a) {
    StepResult r = env_.step_unchecked(a);
    r.obs %= taxi_states();
    return r;
  }
  /// Observations: 500.
  std::uint32_t num_states() const { return taxi_states(); }
  std::uint32_t num_actions() const { return kNumActions; }
  /// The underlying 1,500-state table (see the class comment).
  const TabularMdp& mdp() const { return env_.mdp(); }
  /// Checkpoint of the env underneath.
  void save_state(ByteWriter& w) const { env_.save_state(w); }
  /// Reads what save_state wrote.
  void load_state(ByteReader& r) { env_.load_state(r); }
  /// The full env underneath (weather, state, model).
  const WeatherEnv& inner() const { return env_; }
  WeatherEnv& inner() { return env_; }

 private:
  std::uint32_t taxi_states() const { return env_.model().taxi_states(); }
  ResetResult blind(ResetResult r) const {
    r.obs %= taxi_states();
    return r;
  }
  WeatherEnv env_;
};

/// A weather-blind policy (one action per taxi state) as a policy over the 1,500 weather states:
/// state s gets `blind[s % taxi_states]`.
std::vector<std::uint32_t> lift_blind_policy(const std::vector<std::uint32_t>& blind, const WeatherModel& model);

}  // namespace smarttaxi
