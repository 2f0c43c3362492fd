#include "smarttaxi/run_config.hpp"

#include <bit>
#include <cstdint>
#include <mutex>
#include <vector>

#include <fmt/format.h>

#include "smarttaxi/agents/presets.hpp"
#include "smarttaxi/agents/registry.hpp"
#include "smarttaxi/config_fields.hpp"
#include "smarttaxi/error.hpp"
#include "smarttaxi/fare_weather_toml.hpp"
#include "smarttaxi/format.hpp"

namespace smarttaxi {

EnvKind parse_env_kind(std::string_view text) {
  if (text == "taxi") return EnvKind::taxi;
  if (text == "weather") return EnvKind::weather;
  if (text == "weather-blind") return EnvKind::weather_blind;
  throw Error(fmt::format("unknown env '{}': expected taxi, weather or weather-blind", text));
}

const char* env_kind_name(EnvKind k) {
  switch (k) {
    case EnvKind::taxi: return "taxi";
    case EnvKind::weather: return "weather";
    case EnvKind::weather_blind: return "weather-blind";
  }
  return "?";
}

void RunConfig::validate(Use use) const {
  check_fields(*this);  // the bounds and names of config_fields.hpp, one line naming the key
  if (env_kind != EnvKind::taxi) {
    // The weather env builds its own roads (Taxi-v4's corrected slips, forward per weather) and
    // passengers: a Taxi option was kept in the config and changed nothing.
    const TaxiConfig plain;
    if (taxi.version != plain.version || taxi.is_rainy || taxi.fickle_passenger ||
        taxi.rainy_probability != plain.rainy_probability || taxi.fickle_probability != plain.fickle_probability) {
      throw Error("--version, --rainy, --fickle and their probabilities are Taxi options: the weather env has its own "
                  "road and demand model (set [weather] forward and fickle in --config)");
    }
  }
  taxi.validate();
  tariff.validate();
  weather.validate();
  agent.validate();
  train.validate();
  if (env_kind != EnvKind::taxi && train.start_order == StartOrder::shuffled) {
    throw Error("start order 'shuffled' works only on the taxi env (the weather env's start draws the weather too)");
  }
  if (env_kind != EnvKind::taxi && find_algorithm(agent.algo).taxi_only) {
    throw Error(fmt::format("{} works only on the taxi env", agent.algo));
  }
  if (!gymnasium_world()) {
    if (env_kind != EnvKind::taxi) {
      throw Error(fmt::format("the weather env is built on taxi5x5 with one passenger (its closures and passenger starts "
                              "are that map's), not on {}: drop --map/--passengers or the weather",
                              world_label()));
    }
    if (passengers != 1 && use == Use::run) {
      throw Error(fmt::format("passengers = {}: runs (train, eval, play, compare, sweep) take worlds with one passenger "
                              "for now (the fare meter, the trip log and the pictures count one); 'smart-taxi solve "
                              "--passengers {}' solves the world",
                              passengers, passengers));
    }
    // The world must exist (the map checked as load_map checks it) and fit a table.
    const std::uint32_t states = world_states();
    if (use == Use::run && states > kMaxTableStates) {
      throw Error(fmt::format("{} has {} states: training and evaluation need its transition table, which holds at most "
                              "{} ('smart-taxi solve' computes such a world's optimum on the fly)",
                              world_label(), states, kMaxTableStates));
    }
  }
}

void RunConfig::check_new_run() const {
  // Said, not ignored: the cap is the training's cut below the env's own. A preset's own cap
  // (the paper preset's 30) under a shorter time limit is allowed: the user did not give it.
  // Not part of validate: a run trained before this check keeps being read.
  if (train.step_cap > 0 && taxi.max_episode_steps > 0 && train.step_cap >= taxi.max_episode_steps &&
      !(preset != "custom" && train.step_cap == make_preset(preset, agent.algo, stochastic()).train.step_cap)) {
    throw Error(fmt::format("the step cap {} (--step-cap, step_cap) is not below the time limit of {} steps "
                            "(--max-steps, max_episode_steps): it would cut no episode; give a smaller cap, or none",
                            train.step_cap, taxi.max_episode_steps));
  }
}

std::int64_t RunConfig::preset_episodes(const std::string& preset_name, const std::string& algo) const {
  const std::int64_t episodes = make_preset(preset_name, algo, stochastic()).train.episodes;
  return preset_name == "tuned" && !gymnasium_world() ? world_budget(episodes, world_states()) : episodes;
}

std::uint32_t RunConfig::world_states() const {
  if (gymnasium_world()) return kTunedWorldStates;
  return TaxiModel(taxi, load_map(map), passengers, /*with_table=*/false).num_states();
}

std::string RunConfig::world_label() const {
  return passengers == 1 ? map_label(map) : fmt::format("{}, {} passengers", map_label(map), passengers);
}

TaxiModelPtr make_run_taxi_model(const RunConfig& c) {
  if (!c.gymnasium_world()) return make_taxi_model(c.taxi, c.map, c.passengers);
  // Gymnasium's world: the few models a batch's runs share are built once per process (a
  // model is immutable; building its table took about as long as 300 episodes of training).
  static std::mutex mu;
  static std::vector<TaxiModelPtr> cache;  // newest last, at most kKeep
  constexpr std::size_t kKeep = 8;
  const TaxiConfig& t = c.taxi;
  static_assert(sizeof(TaxiConfig) == 32, "a field added to TaxiConfig must be compared here");
  auto same = [&t](const TaxiConfig& o) {
    return o.version == t.version && o.is_rainy == t.is_rainy && o.fickle_passenger == t.fickle_passenger &&
           std::bit_cast<std::uint64_t>(o.rainy_probability) == std::bit_cast<std::uint64_t>(t.rainy_probability) &&
           std::bit_cast<std::uint64_t>(o.fickle_probability) == std::bit_cast<std::uint64_t>(t.fickle_probability) &&
           o.max_episode_steps == t.max_episode_steps;
  };
  {
    std::lock_guard lock(mu);
    for (const TaxiModelPtr& m : cache) {
      if (same(m->config())) return m;
    }
  }
  TaxiModelPtr m = make_taxi_model(c.taxi, c.map, c.passengers);
  std::lock_guard lock(mu);
  if (cache.size() == kKeep) cache.erase(cache.begin());
  cache.push_back(m);
  return m;
}

std::string RunConfig::env_id() const {
  std::string id;
  if (env_kind == EnvKind::taxi) {
    // Gymnasium's world keeps its old id; another world names its map (and passengers).
    const std::string world =
        gymnasium_world() ? "taxi" : map_tag(map) + (passengers == 1 ? "" : fmt::format("-{}p", passengers));
    id = fmt::format("{}-{}", world, version_name(taxi.version));
    if (taxi.is_rainy) id += "-rainy";
    if (taxi.fickle_passenger) id += "-fickle";
  } else {
    id = env_kind == EnvKind::weather ? "weather-1500" : "weather-blind-500";
    // A fixed weather is another env (another table) than the changing one: its own id.
    if (weather.fixed) id += fmt::format("-fixed-{}", weather_name(*weather.fixed));
  }
  if (reward == RewardMode::income) id += "+income";
  return id;
}

bool RunConfig::stochastic() const {
  return env_kind != EnvKind::taxi || taxi.is_rainy || taxi.fickle_passenger;
}

WeatherConfig RunConfig::weather_env_config() const {
  WeatherConfig w = weather;
  w.tariff = tariff;
  w.reward = reward;
  return w;
}

namespace {

// The registry's help line of an algorithm's own parameter `name` (ParamInfo::own), with its range.
std::string own_param_help(std::string_view name) {
  for (const AlgorithmInfo* info : algorithms()) {
    if (const ParamInfo* p = info->find_own(name)) {
      return fmt::format("{}: {}, in {} (default {})", info->name, p->help, p->range, p->default_text);
    }
  }
  return "the algorithm's own parameter";
}

}  // namespace

std::string toml_without_seeds(RunConfig config) {
  config.train.env_seed = 0;
  config.train.agent_seed = 0;
  return to_toml(config);
}

std::string to_toml(const RunConfig& c) {
  // Every field of the table (config_fields.hpp), each with its help line as a comment; the
  // algorithm's own parameters (the registry's) after the [agent] fields.
  std::string out = "# smart-taxi run config: feed it back with --config to reproduce the run bit for bit.\n";
  std::string_view table = "";
  for (const ConfigField& f : config_fields()) {
    if (!f.get) continue;
    if (f.table != table) {
      if (table == "agent") {
        for (const auto& [name, value] : c.agent.params) {
          out += fmt::format("{} = {}  # {}\n", name, python_float_repr(value), own_param_help(name));
        }
      }
      table = f.table;
      out += fmt::format("\n[{}]\n", table);
    }
    out += fmt::format("{} = {}  # {}\n", f.key, field_toml(f.get(c)), f.help);
  }
  out += "\n";
  out += fare_weather_toml(c.tariff, c.weather);
  return out;
}

}  // namespace smarttaxi
