/// @file run_config.hpp
/// The complete, resolved configuration of one training run, and its TOML form. Writing a run's
/// config and feeding it back with `--config` reproduces the run bit for bit: every value is
/// written (doubles in shortest round-trip form), and reading refuses unknown keys, wrong types
/// and out-of-range values with one line naming the file and the key. Reading is the tool's
/// (smarttaxi/run_config_read.hpp, tomlplusplus); writing is the core's.
#pragma once

#include <cstdint>
#include <string>
#include <string_view>

#include "smarttaxi/agents/config.hpp"
#include "smarttaxi/fare.hpp"
#include "smarttaxi/taxi.hpp"
#include "smarttaxi/weather.hpp"

namespace smarttaxi {

/// Which environment a run trains on.
enum class EnvKind : std::uint8_t {
  taxi,           ///< Gymnasium's Taxi (TaxiEnv)
  weather,        ///< the weather env, weather in the observation (1,500 states)
  weather_blind,  ///< the weather env seen without the weather (500 observations)
};
/// "taxi" / "weather" / "weather-blind". Throws smarttaxi::Error otherwise.
EnvKind parse_env_kind(std::string_view text);
const char* env_kind_name(EnvKind k);

/// Everything that defines a run.
struct RunConfig {
  std::string preset = "tuned";  ///< the preset the values started from ("paper", "tuned", "custom")
  EnvKind env_kind = EnvKind::taxi;
  TaxiConfig taxi;               ///< the Taxi env (env_kind taxi)
  /// The world's map (docs/worlds.md): "taxi5x5" (Gymnasium's), "taxi10x10", a city spec, or a
  /// map's text (what `resolve_map_spec` keeps of a file). The taxi env only.
  std::string map = "taxi5x5";
  /// Passengers K of the world (1..kMaxPassengers); the world must fit a table (kMaxTableStates).
  int passengers = 1;
  RewardMode reward = RewardMode::gym;  ///< taxi env: Gymnasium's rewards or money
  Tariff tariff;                 ///< the fare model (income rewards and the meter)
  WeatherConfig weather;         ///< the weather env (its `tariff` and `reward` follow the two above)
  AgentConfig agent;
  TrainConfig train;
  /// `smart-taxi train` writes a checkpoint every this many episodes (0 = never).
  std::int64_t checkpoint_every = 100;

  /// What a config is for: a run (train, eval, play, compare, sweep: its world must fit a
  /// transition table) or `solve` of a world (computed on the fly, any size).
  enum class Use : std::uint8_t { run, solve_world };
  /// Throws smarttaxi::Error on any bad value (for `use`).
  void validate(Use use = Use::run) const;
  /// What a new run also checks (train, compare, sweep, Python's train; not a run read back):
  /// settings that would be moot, e.g. a step cap at or past the time limit. Throws smarttaxi::Error.
  void check_new_run() const;
  /// An identity of the environment, stored in Q-table and checkpoint files
  /// ("taxi-v3", "taxi-v4-rainy-fickle", "weather-1500", "weather-blind-500", "weather-1500-fixed-snowy",
  /// "+income").
  std::string env_id() const;
  /// True if the env's dynamics are stochastic (rainy, fickle, or weather).
  bool stochastic() const;
  /// Gymnasium's world: the map taxi5x5 with one passenger.
  bool gymnasium_world() const { return map == "taxi5x5" && passengers == 1; }
  /// States of the taxi world (500 for Gymnasium's). Throws smarttaxi::Error for an impossible world.
  std::uint32_t world_states() const;
  /// The world for people: "taxi10x10", "taxi10x10, 2 passengers", "map 7x9" (Gymnasium's: "taxi5x5").
  std::string world_label() const;
  /// The weather env's config: `weather` with the run's `tariff` and `reward` (what every env,
  /// table and session of a weather run is built from).
  WeatherConfig weather_env_config() const;
  /// The episodes of preset `preset_name` for `algo` on this run's env: make_preset's, grown with the
  /// world for the tuned preset off Gymnasium's world (world_budget), as `train --map` has it.
  std::int64_t preset_episodes(const std::string& preset_name, const std::string& algo) const;
};

/// The Taxi model of a run's world (env_kind taxi): `config.taxi` on its map with its passengers,
/// with the table. Throws smarttaxi::Error with one clear line.
TaxiModelPtr make_run_taxi_model(const RunConfig& config);

/// The config as TOML (every key written).
std::string to_toml(const RunConfig& config);
/// to_toml of `config` with its seeds set aside (env and agent seed 0): what the runs of one
/// label of a compare or sweep share, they differ in their seeds only.
std::string toml_without_seeds(RunConfig config);

}  // namespace smarttaxi
