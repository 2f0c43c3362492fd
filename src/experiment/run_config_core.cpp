#include "smarttaxi/run_config.hpp"

#include <fmt/format.h>

#include "smarttaxi/agents/registry.hpp"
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

void RunConfig::validate() const {
  if (preset != "paper" && preset != "tuned" && preset != "custom") {
    throw Error(fmt::format("unknown preset '{}': expected paper, tuned or custom", preset));
  }
  taxi.validate();
  tariff.validate();
  weather.validate();
  agent.validate();
  train.validate();
  if (checkpoint_every < 0) throw Error(fmt::format("checkpoint_every must be >= 0, got {}", checkpoint_every));
  if (env_kind != EnvKind::taxi && train.start_order == StartOrder::shuffled) {
    throw Error("start order 'shuffled' works only on the taxi env (the weather env's start draws the weather too)");
  }
  if (env_kind != EnvKind::taxi && find_algorithm(agent.algo).taxi_only) {
    throw Error(fmt::format("{} works only on the taxi env", agent.algo));
  }
}

std::string RunConfig::env_id() const {
  std::string id;
  if (env_kind == EnvKind::taxi) {
    id = fmt::format("taxi-{}", version_name(taxi.version));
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

namespace {

std::string num(double x) { return python_float_repr(x); }
std::string b(bool v) { return v ? "true" : "false"; }

std::string schedule_toml(const Schedule& s) {
  return fmt::format("{{ kind = \"{}\", start = {}, floor = {}, decay = {}, episodes = {} }}", schedule_kind_name(s.kind),
                     num(s.start), num(s.floor), num(s.decay), s.episodes);
}

}  // namespace

std::string to_toml(const RunConfig& c) {
  const AgentConfig& a = c.agent;
  const TrainConfig& t = c.train;
  std::string out = "# smart-taxi run config: feed it back with --config to reproduce the run bit for bit.\n";
  out += fmt::format("preset = \"{}\"\n\n", c.preset);
  out += "[env]\n";
  out += fmt::format("kind = \"{}\"            # taxi, weather or weather-blind\n", env_kind_name(c.env_kind));
  out += fmt::format("version = \"{}\"\n", version_name(c.taxi.version));
  out += fmt::format("rainy = {}\n", b(c.taxi.is_rainy));
  out += fmt::format("fickle = {}\n", b(c.taxi.fickle_passenger));
  out += fmt::format("rainy_probability = {}\n", num(c.taxi.rainy_probability));
  out += fmt::format("fickle_probability = {}\n", num(c.taxi.fickle_probability));
  out += fmt::format("max_episode_steps = {}\n", c.taxi.max_episode_steps);
  out += fmt::format("reward = \"{}\"            # gym or income\n\n", reward_mode_name(c.reward));
  out += "[agent]\n";
  out += fmt::format("algo = \"{}\"\n", a.algo);
  out += fmt::format("alpha = {}\n", schedule_toml(a.alpha));
  out += fmt::format("epsilon = {}\n", schedule_toml(a.epsilon));
  out += fmt::format("gamma = {}\n", num(a.gamma));
  out += fmt::format("initial_q = {}\n", num(a.initial_q));
  out += fmt::format("explore = \"{}\"          # all, gym or study\n", mask_kind_name(a.explore));
  out += fmt::format("exploit = \"{}\"\n", mask_kind_name(a.exploit));
  out += fmt::format("random_ties = {}\n", b(a.random_ties));
  out += fmt::format("planning_steps = {}\n", a.planning_steps);
  out += fmt::format("model = \"{}\"     # deterministic or counts\n", model_kind_name(a.model));
  out += fmt::format("kappa = {}\n", num(a.kappa));
  out += fmt::format("priority_threshold = {}\n", num(a.priority_threshold));
  out += fmt::format("tolerance = {}\n", num(a.tolerance));
  for (const auto& [name, value] : a.params) out += fmt::format("{} = {}\n", name, num(value));  // the algorithm's own
  out += fmt::format("lambda = {}            # SARSA(lambda) trace decay; 0 = one-step SARSA\n\n", num(a.lambda));
  out += "[train]\n";
  out += fmt::format("episodes = {}\n", t.episodes);
  out += fmt::format("max_steps = {}            # per episode, on top of the env's time limit; 0 = none\n", t.max_steps);
  out += fmt::format("env_seed = {}\n", t.env_seed);
  out += fmt::format("agent_seed = {}\n", t.agent_seed);
  out += fmt::format("start_order = \"{}\"   # env (Gymnasium's reset) or shuffled (each start once per cycle)\n",
                     start_order_name(t.start_order));
  out += fmt::format("checkpoint_every = {}   # episodes; 0 = no checkpoints\n\n", c.checkpoint_every);
  out += fare_weather_toml(c.tariff, c.weather);
  return out;
}

}  // namespace smarttaxi
