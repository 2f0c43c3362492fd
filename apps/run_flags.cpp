#include "run_flags.hpp"

#include <exception>
#include <string>

#include <toml++/toml.h>

#include <fmt/format.h>

#include "run_common.hpp"
#include "smarttaxi/agents/presets.hpp"
#include "smarttaxi/agents/registry.hpp"
#include "smarttaxi/atomic_file.hpp"
#include "smarttaxi/error.hpp"
#include "smarttaxi/toml_text.hpp"

namespace smarttaxi::cli {

std::string g_command_line;

std::string command_line_string(int argc, char** argv) {
  std::string s;
  for (int i = 0; i < argc; ++i) {
    if (i) s += ' ';
    const std::string a = argv[i];
    const bool plain = a.find_first_of(" \t\"'$\\") == std::string::npos && !a.empty();
    s += plain ? a : "'" + a + "'";
  }
  return s;
}

void RunFlags::add_to(CLI::App& cmd, bool with_algo, bool with_hyper) {
  if (with_algo) {
    cmd.add_option("--algo", algo,
                   "Algorithm (default sarsa; the planners and shortest-path are in 'smart-taxi solve'):\n" +
                       algorithm_help(AlgoKind::learning));
  }
  cmd.add_option("--preset", preset,
                 "Starting values: tuned (per algorithm, reaches the optimum; default) or paper (the study's "
                 "setup: SARSA, eps 0.1 x0.99/episode, alpha 0.1, gamma 0.95, 1000 episodes of <= 30 steps)")
      ->check(CLI::IsMember({"tuned", "paper"}));
  cmd.add_option("--episodes", episodes, "Training episodes (>= 1)")->check(positive_count());
  cmd.add_option("--max-steps", max_steps, "Cap on steps per episode on top of the time limit (0 = none; the study: 30)")
      ->check(non_negative_count());
  cmd.add_option("--time-limit", time_limit, "The env's TimeLimit in steps (Gymnasium: 200; 0 = none)")
      ->check(non_negative_count());
  if (with_hyper) {
    cmd.add_option("--alpha", alpha, "Step size alpha in (0, 1] (constant)");
    cmd.add_option("--gamma", gamma, "Discount gamma in [0, 1]");
    cmd.add_option("--epsilon", epsilon, "Exploration rate epsilon in [0, 1] at episode 0");
    cmd.add_option("--epsilon-decay", epsilon_decay, "Multiply epsilon by this after each episode, in (0, 1]");
    cmd.add_option("--initial-q", initial_q, "Initial value of every Q entry (optimistic if high)");
    cmd.add_option("--planning-steps", planning_steps, "Dyna-Q / prioritized sweeping: model updates per real step");
  }
  cmd.add_option("--epsilon-min", epsilon_min, "Floor of the decayed epsilon, in [0, 1]");
  cmd.add_option("--explore", explore, "Actions tried when exploring: all, gym (Gymnasium's action_mask) or study")
      ->check(CLI::IsMember({"all", "gym", "study"}));
  cmd.add_option("--exploit", exploit, "Actions the greedy choice ranges over: all, gym or study")
      ->check(CLI::IsMember({"all", "gym", "study"}));
  cmd.add_option("--start-order", start_order, kStartOrderHelp)->check(start_order_check());
  cmd.add_option("--seed", seed, "Seed of the env's first reset and of the agent's generator (default 0)")
      ->check(seed_check());
  cmd.add_option("--version", version, "Taxi version: v3 (Gymnasium 1.2.3) or v4 (Gymnasium 1.3+)")
      ->check(CLI::IsMember({"v3", "v4"}));
  cmd.add_flag("--rainy", rainy, "Slippery roads (is_rainy=True)");
  cmd.add_flag("--fickle", fickle, "Fickle passenger (fickle_passenger=True)");
  cmd.add_option("--rainy-probability", rainy_probability, "v4 only: probability a move goes forward when rainy");
  cmd.add_option("--fickle-probability", fickle_probability, "v4 only: probability a passenger is fickle");
  cmd.add_flag("--weather", weather, "The weather env (1,500 states: weather x taxi state)");
  cmd.add_flag("--weather-blind", weather_blind, "The weather env seen without the weather (500 observations)");
  cmd.add_option("--weather-fixed", weather_fixed, "Weather env with the weather fixed: sunny, rainy or snowy")
      ->check(CLI::IsMember({"sunny", "rainy", "snowy"}));
  cmd.add_option("--reward", reward, "Reward: gym (Gymnasium's) or income (money, weather env)")
      ->check(CLI::IsMember({"gym", "income"}));
  cmd.add_option("--checkpoint-every", checkpoint_every, "Write a checkpoint every N episodes (0 = never; default 100)");
  cmd.add_option("--param", params,
                 "NAME=VALUE: a parameter of the algorithm's own, one its registry entry declares (repeatable; "
                 "written to [agent] in config.toml)")
      ->take_all();
  cmd.add_option("--config", config_file,
                 "A run config (TOML: [env], [agent], [train], [fare], [weather]); a run folder's config.toml "
                 "reproduces that run bit for bit. Flags override it.");
}

bool RunFlags::any_given() const {
  return algo || preset || episodes || max_steps || time_limit || alpha || gamma || epsilon || epsilon_decay ||
         epsilon_min || initial_q || planning_steps || seed || explore || exploit || start_order || version || rainy || fickle ||
         rainy_probability || fickle_probability || weather || weather_blind || weather_fixed || reward ||
         checkpoint_every || !config_file.empty() || !params.empty();
}

namespace {

void apply_env_flags(const RunFlags& f, RunConfig& c) {
  if (f.weather && f.weather_blind) throw Error("--weather and --weather-blind exclude each other");
  if (f.weather || f.weather_fixed) c.env_kind = EnvKind::weather;
  if (f.weather_blind) c.env_kind = EnvKind::weather_blind;
  if (f.weather_fixed) c.weather.fixed = parse_weather(*f.weather_fixed);
  if (f.version) c.taxi.version = parse_version(*f.version);
  if (f.rainy) c.taxi.is_rainy = true;
  if (f.fickle) c.taxi.fickle_passenger = true;
  if ((f.rainy_probability || f.fickle_probability) && c.taxi.version != TaxiVersion::v4) {
    throw Error("--rainy-probability and --fickle-probability exist only in Taxi-v4 (add --version v4)");
  }
  if (f.rainy_probability) c.taxi.rainy_probability = *f.rainy_probability;
  if (f.fickle_probability) c.taxi.fickle_probability = *f.fickle_probability;
  if (f.time_limit) {
    c.taxi.max_episode_steps = *f.time_limit;
    c.weather.max_episode_steps = *f.time_limit;
  }
  if (f.reward) c.reward = parse_reward_mode(*f.reward);
  if (c.env_kind != EnvKind::taxi && (c.taxi.is_rainy || c.taxi.fickle_passenger)) {
    throw Error("--rainy and --fickle are Taxi options; the weather env has its own road and demand model");
  }
}

void apply_agent_flags(const RunFlags& f, RunConfig& c) {
  AgentConfig& a = c.agent;
  if (f.alpha) a.alpha = Schedule::constant(*f.alpha);
  if (f.gamma) a.gamma = *f.gamma;
  if (f.epsilon_decay) {
    a.epsilon = Schedule::exponential(f.epsilon ? *f.epsilon : a.epsilon.start, *f.epsilon_decay,
                                      f.epsilon_min ? *f.epsilon_min : (a.epsilon.kind == Schedule::Kind::exponential ? a.epsilon.floor : 0.0));
  } else if (f.epsilon) {
    if (a.epsilon.kind == Schedule::Kind::constant) a.epsilon = Schedule::constant(*f.epsilon);
    else a.epsilon.start = *f.epsilon;
  }
  if (f.epsilon_min) {
    if (a.epsilon.kind == Schedule::Kind::constant) {
      throw Error("--epsilon-min is the floor of a decaying epsilon, and this epsilon is constant: add --epsilon-decay");
    }
    a.epsilon.floor = *f.epsilon_min;
  }
  if (f.initial_q) a.initial_q = *f.initial_q;
  if (f.planning_steps) a.planning_steps = *f.planning_steps;
  if (f.explore) a.explore = parse_mask_kind(*f.explore);
  if (f.exploit) a.exploit = parse_mask_kind(*f.exploit);
  if (f.episodes) c.train.episodes = *f.episodes;
  if (f.max_steps) c.train.max_steps = *f.max_steps;
  if (f.start_order) c.train.start_order = parse_start_order(*f.start_order);
  if (f.seed) {
    if (*f.seed > static_cast<std::uint64_t>(INT64_MAX)) throw Error("--seed must be below 2^63");
    c.train.env_seed = *f.seed;
    c.train.agent_seed = *f.seed;
  }
  if (f.checkpoint_every) c.checkpoint_every = *f.checkpoint_every;
  for (const std::string& p : f.params) {
    const auto eq = p.find('=');
    if (eq == std::string::npos || eq == 0) throw Error(fmt::format("--param takes NAME=VALUE, got '{}'", p));
    const std::string name = p.substr(0, eq);
    const std::string text = p.substr(eq + 1);
    std::size_t used = 0;
    double v = 0;
    try {
      v = std::stod(text, &used);
    } catch (const std::exception&) {
      used = 0;
    }
    if (used == 0 || used != text.size()) throw Error(fmt::format("--param {}: '{}' is not a number", name, text));
    c.agent.params[name] = v;  // validate() refuses a name the algorithm does not declare
  }
}

}  // namespace

RunConfig RunFlags::resolve(const std::optional<std::string>& algo_override) const {
  std::string text;
  std::string file_algo, file_preset;
  if (!config_file.empty()) {
    text = read_config_file(config_file);
    try {
      const toml::table doc = toml::parse(guard_toml_text(text, config_file), config_file);
      if (auto v = doc["agent"]["algo"].value<std::string>()) file_algo = *v;
      if (auto v = doc["preset"].value<std::string>()) file_preset = *v;
    } catch (const toml::parse_error& e) {
      throw Error(fmt::format("{}: line {}: {}", config_file, e.source().begin.line, e.description()));
    }
  }
  // The env first (the tuned preset depends on whether it is stochastic).
  RunConfig c;
  if (!text.empty()) apply_toml(c, text, config_file);
  apply_env_flags(*this, c);
  const std::string algo_name_s = algo_override ? *algo_override : algo ? *algo : !file_algo.empty() ? file_algo : "sarsa";
  const std::string a = find_algorithm(algo_name_s).name;
  const std::string preset_name = preset ? *preset : !file_preset.empty() ? file_preset : "tuned";
  if (preset_name != "custom") {
    const Preset p = make_preset(preset_name, a, c.stochastic());
    c.agent = p.agent;
    c.train = p.train;
  }
  c.preset = preset_name;
  // Then the file's own values on top of the preset, then the flags.
  if (!text.empty()) {
    apply_toml(c, text, config_file);
    apply_env_flags(*this, c);
  }
  c.agent.algo = a;
  apply_agent_flags(*this, c);
  c.validate();
  return c;
}

}  // namespace smarttaxi::cli
