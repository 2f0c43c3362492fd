#include "smarttaxi/config_fields.hpp"

#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <limits>

#include <fmt/format.h>

#include "smarttaxi/agents/registry.hpp"
#include "smarttaxi/error.hpp"
#include "smarttaxi/format.hpp"

namespace smarttaxi {

namespace {

constexpr std::int64_t kI64Max = std::numeric_limits<std::int64_t>::max();

// Bounds of an integer field.
constexpr FieldBounds ints(std::int64_t lo, std::int64_t hi, const char* text) {
  return {static_cast<double>(lo), static_cast<double>(hi), false, false, lo, hi, text};
}
// Bounds of a number field.
constexpr FieldBounds nums(double lo, double hi, const char* text, bool lo_open = false, bool hi_open = false) {
  return {lo, hi, lo_open, hi_open, 0, 0, text};
}
constexpr FieldBounds kNone{};
constexpr FieldBounds kUnit = nums(0.0, 1.0, "[0, 1]");

double as_num(const FieldValue& v) { return std::get<double>(v); }
std::int64_t as_int(const FieldValue& v) { return std::get<std::int64_t>(v); }
bool as_bool(const FieldValue& v) { return std::get<bool>(v); }
const std::string& as_text(const FieldValue& v) { return std::get<std::string>(v); }
int as_i32(const FieldValue& v) { return static_cast<int>(as_int(v)); }  // the bounds keep it in range

// The table. Lambdas without captures convert to the function pointers of ConfigField.
std::vector<ConfigField> make_fields() {
  using T = FieldType;
  std::vector<ConfigField> f;
  // ---- top level
  f.push_back({"", "preset", "--preset",
               "Starting values: tuned (per algorithm, reaches the optimum; default), paper (the study's setup: "
               "SARSA, eps 0.1 x0.99/episode, alpha 0.1, gamma 0.95, 1000 episodes cut at 30 steps) or custom "
               "(the built-in defaults and the --config file only)",
               T::choice, kNone, "paper|tuned|custom", "", [](const RunConfig& c) -> FieldValue { return c.preset; },
               [](RunConfig& c, const FieldValue& v) { c.preset = as_text(v); }});
  // ---- [env]
  f.push_back({"env", "kind", "", "The env: taxi (Gymnasium's Taxi), weather (1,500 states) or weather-blind (the "
               "weather env seen without the weather)",
               T::choice, kNone, "taxi|weather|weather-blind", "",
               [](const RunConfig& c) -> FieldValue { return std::string(env_kind_name(c.env_kind)); },
               [](RunConfig& c, const FieldValue& v) { c.env_kind = parse_env_kind(as_text(v)); }});
  f.push_back({"env", "", "--weather", "The weather env (1,500 states: weather x taxi state)", T::flag, kNone, "", "",
               nullptr, nullptr, [](RunConfig& c, const FieldValue&) { c.env_kind = EnvKind::weather; }});
  f.push_back({"env", "", "--weather-fixed", "The weather env with the weather fixed: sunny, rainy or snowy", T::choice,
               kNone, "sunny|rainy|snowy", "", nullptr, nullptr, [](RunConfig& c, const FieldValue& v) {
                 c.env_kind = EnvKind::weather;
                 c.weather.fixed = parse_weather(as_text(v));
               }});
  f.push_back({"env", "", "--weather-blind", "The weather env seen without the weather (500 observations)", T::flag,
               kNone, "", "", nullptr, nullptr,
               [](RunConfig& c, const FieldValue&) { c.env_kind = EnvKind::weather_blind; }});
  f.push_back({"env", "map", "--map",
               "The world's map (docs/worlds.md): taxi5x5 (Gymnasium's; default), taxi10x10, "
               "city:ROWSxCOLS:STANDS:SEED or a file in Gymnasium's text grammar (config.toml keeps its text). "
               "The taxi env only",
               T::choice, kNone, "", "", [](const RunConfig& c) -> FieldValue { return c.map; },
               [](RunConfig& c, const FieldValue& v) { c.map = resolve_map_spec(as_text(v)); }});
  f.push_back({"env", "passengers", "--passengers",
               "Passengers of the world, in [1, 4] (default 1); runs take 1 for now, solve any",
               T::integer, ints(1, kMaxPassengers, "[1, 4]"), "", "",
               [](const RunConfig& c) -> FieldValue { return std::int64_t{c.passengers}; },
               [](RunConfig& c, const FieldValue& v) { c.passengers = as_i32(v); }});
  f.push_back({"env", "version", "--version", "Taxi version: v3 (Gymnasium 1.2.3; default) or v4 (Gymnasium 1.3+)",
               T::choice, kNone, "v3|v4", "",
               [](const RunConfig& c) -> FieldValue { return std::string(version_name(c.taxi.version)); },
               [](RunConfig& c, const FieldValue& v) { c.taxi.version = parse_version(as_text(v)); }});
  f.push_back({"env", "rainy", "--rainy", "Slippery roads (is_rainy=True): moves may drift sideways", T::boolean, kNone,
               "", "", [](const RunConfig& c) -> FieldValue { return c.taxi.is_rainy; },
               [](RunConfig& c, const FieldValue& v) { c.taxi.is_rainy = as_bool(v); }});
  f.push_back({"env", "fickle", "--fickle",
               "Fickle passenger (fickle_passenger=True): may change destination once", T::boolean, kNone, "", "",
               [](const RunConfig& c) -> FieldValue { return c.taxi.fickle_passenger; },
               [](RunConfig& c, const FieldValue& v) { c.taxi.fickle_passenger = as_bool(v); }});
  f.push_back({"env", "rainy_probability", "--rainy-probability",
               "v4 only: probability a move goes forward when rainy, in [0, 1] (default 0.8)", T::number, kUnit, "", "",
               [](const RunConfig& c) -> FieldValue { return c.taxi.rainy_probability; },
               [](RunConfig& c, const FieldValue& v) { c.taxi.rainy_probability = as_num(v); }});
  f.push_back({"env", "fickle_probability", "--fickle-probability",
               "v4 only: probability a passenger is fickle, in [0, 1] (default 0.3)", T::number, kUnit, "", "",
               [](const RunConfig& c) -> FieldValue { return c.taxi.fickle_probability; },
               [](RunConfig& c, const FieldValue& v) { c.taxi.fickle_probability = as_num(v); }});
  f.push_back({"env", "max_episode_steps", "--max-steps",
               "The env's time limit (Gymnasium's TimeLimit, max_episode_steps) in steps per episode, in [1, 10^6] "
               "(default 200). The exact evaluation, eval and play use it as their horizon: a run has one, since a "
               "greedy policy that loops would never end an episode",
               T::integer, ints(1, kMaxEpisodeSteps, "[1, 10^6]"), "", "",
               [](const RunConfig& c) -> FieldValue { return std::int64_t{c.taxi.max_episode_steps}; },
               [](RunConfig& c, const FieldValue& v) {
                 c.taxi.max_episode_steps = as_i32(v);
                 c.weather.max_episode_steps = as_i32(v);
               }});
  f.push_back({"env", "reward", "--reward", "Reward: gym (Gymnasium's; default) or income (money, weather env)",
               T::choice, kNone, "gym|income", "",
               [](const RunConfig& c) -> FieldValue { return std::string(reward_mode_name(c.reward)); },
               [](RunConfig& c, const FieldValue& v) { c.reward = parse_reward_mode(as_text(v)); }});
  // ---- [agent]
  f.push_back({"agent", "algo", "--algo", "Algorithm: a registered name (default sarsa)", T::choice, kNone, "", "",
               [](const RunConfig& c) -> FieldValue { return c.agent.algo; },
               [](RunConfig& c, const FieldValue& v) { c.agent.algo = find_algorithm(as_text(v)).name; }});
  f.push_back({"agent", "alpha", "--alpha",
               "Step size alpha in (0, 1] (a constant on the command line; in TOML a number or a schedule "
               "{ kind, start, floor, decay, episodes })",
               T::schedule, nums(0.0, 1.0, "(0, 1]", true), "", "alpha",
               [](const RunConfig& c) -> FieldValue { return c.agent.alpha; },
               [](RunConfig& c, const FieldValue& v) { c.agent.alpha = std::get<Schedule>(v); },
               [](RunConfig& c, const FieldValue& v) { c.agent.alpha = Schedule::constant(as_num(v)); }});
  f.push_back({"agent", "epsilon", "--epsilon",
               "Exploration rate epsilon in [0, 1] (at episode 0 if it decays; in TOML a number or a schedule)",
               T::schedule, kUnit, "", "epsilon", [](const RunConfig& c) -> FieldValue { return c.agent.epsilon; },
               [](RunConfig& c, const FieldValue& v) { c.agent.epsilon = std::get<Schedule>(v); },
               [](RunConfig& c, const FieldValue& v) {
                 Schedule& e = c.agent.epsilon;
                 if (e.kind == Schedule::Kind::constant) e = Schedule::constant(as_num(v));
                 else e.start = as_num(v);
               }});
  f.push_back({"agent", "", "--epsilon-decay", "Multiply epsilon by this after each episode, in (0, 1]", T::number,
               nums(0.0, 1.0, "(0, 1]", true), "", "epsilon", nullptr, nullptr, [](RunConfig& c, const FieldValue& v) {
                 Schedule& e = c.agent.epsilon;
                 e = Schedule::exponential(e.start, as_num(v), e.kind == Schedule::Kind::exponential ? e.floor : 0.0);
               }});
  f.push_back({"agent", "", "--epsilon-min", "Floor of the decayed epsilon, in [0, 1]", T::number, kUnit, "", "",
               nullptr, nullptr, [](RunConfig& c, const FieldValue& v) {
                 if (c.agent.epsilon.kind == Schedule::Kind::constant) {
                   throw Error("--epsilon-min is the floor of a decaying epsilon, and this epsilon is constant: add "
                               "--epsilon-decay");
                 }
                 c.agent.epsilon.floor = as_num(v);
               }});
  f.push_back({"agent", "gamma", "--gamma", "Discount gamma in [0, 1]", T::number, kUnit, "", "gamma",
               [](const RunConfig& c) -> FieldValue { return c.agent.gamma; },
               [](RunConfig& c, const FieldValue& v) { c.agent.gamma = as_num(v); }});
  f.push_back({"agent", "initial_q", "--initial-q",
               "Initial value of every Q entry, in [-10^6, 10^6] (optimistic if above the returns)", T::number,
               nums(-kMaxAbsInitialQ, kMaxAbsInitialQ, "[-10^6, 10^6]"), "", "initial_q",
               [](const RunConfig& c) -> FieldValue { return c.agent.initial_q; },
               [](RunConfig& c, const FieldValue& v) { c.agent.initial_q = as_num(v); }});
  f.push_back({"agent", "explore", "--explore",
               "Actions tried when exploring: all, gym (Gymnasium's action_mask) or study", T::choice, kNone,
               "all|gym|study", "",
               [](const RunConfig& c) -> FieldValue { return std::string(mask_kind_name(c.agent.explore)); },
               [](RunConfig& c, const FieldValue& v) { c.agent.explore = parse_mask_kind(as_text(v)); }});
  f.push_back({"agent", "exploit", "--exploit", "Actions the greedy choice ranges over: all, gym or study", T::choice,
               kNone, "all|gym|study", "",
               [](const RunConfig& c) -> FieldValue { return std::string(mask_kind_name(c.agent.exploit)); },
               [](RunConfig& c, const FieldValue& v) { c.agent.exploit = parse_mask_kind(as_text(v)); }});
  f.push_back({"agent", "random_ties", "", "Break argmax ties at random (else the lowest index, as NumPy)", T::boolean,
               kNone, "", "", [](const RunConfig& c) -> FieldValue { return c.agent.random_ties; },
               [](RunConfig& c, const FieldValue& v) { c.agent.random_ties = as_bool(v); }});
  f.push_back({"agent", "planning_steps", "--planning-steps",
               "Dyna-Q / prioritized sweeping: model updates per real step, in [0, 10^5]", T::integer,
               ints(0, kMaxPlanningSteps, "[0, 10^5]"), "", "planning_steps",
               [](const RunConfig& c) -> FieldValue { return std::int64_t{c.agent.planning_steps}; },
               [](RunConfig& c, const FieldValue& v) { c.agent.planning_steps = as_i32(v); }});
  f.push_back({"agent", "model", "", "Dyna-Q / prioritized sweeping: the model learnt, deterministic or counts",
               T::choice, kNone, "deterministic|counts", "",
               [](const RunConfig& c) -> FieldValue { return std::string(model_kind_name(c.agent.model)); },
               [](RunConfig& c, const FieldValue& v) { c.agent.model = parse_model_kind(as_text(v)); }});
  f.push_back({"agent", "kappa", "", "Dyna-Q+: exploration bonus kappa*sqrt(tau) in planning, in [0, 10^6]; 0 = plain "
               "Dyna-Q", T::number, nums(0.0, 1e6, "[0, 10^6]"), "", "",
               [](const RunConfig& c) -> FieldValue { return c.agent.kappa; },
               [](RunConfig& c, const FieldValue& v) { c.agent.kappa = as_num(v); }});
  f.push_back({"agent", "priority_threshold", "",
               "Prioritized sweeping: minimum priority for a pair to enter the queue, in [0, 10^6]", T::number,
               nums(0.0, 1e6, "[0, 10^6]"), "", "",
               [](const RunConfig& c) -> FieldValue { return c.agent.priority_threshold; },
               [](RunConfig& c, const FieldValue& v) { c.agent.priority_threshold = as_num(v); }});
  f.push_back({"agent", "tolerance", "",
               "Value / policy iteration: stop when a sweep changes no value by more than this, in [0, 1]; 0 = the "
               "exact fixed point", T::number, kUnit, "", "",
               [](const RunConfig& c) -> FieldValue { return c.agent.tolerance; },
               [](RunConfig& c, const FieldValue& v) { c.agent.tolerance = as_num(v); }});
  f.push_back({"agent", "lambda", "", "SARSA(lambda) trace decay, in [0, 1); 0 = one-step SARSA", T::number,
               nums(0.0, 1.0, "[0, 1)", false, true), "", "",
               [](const RunConfig& c) -> FieldValue { return c.agent.lambda; },
               [](RunConfig& c, const FieldValue& v) { c.agent.lambda = as_num(v); }});
  // ---- [train]
  f.push_back({"train", "episodes", "--episodes", "Training episodes, in [1, 10^9]", T::integer,
               ints(1, kMaxEpisodes, "[1, 10^9]"), "", "",
               [](const RunConfig& c) -> FieldValue { return c.train.episodes; },
               [](RunConfig& c, const FieldValue& v) { c.train.episodes = as_int(v); }});
  f.push_back({"train", "step_cap", "--step-cap",
               "Training only: cut each training episode after this many steps, below the time limit, in [0, 10^6]; "
               "0 = none (default; the paper preset: 30). Evaluation keeps the time limit (--max-steps)",
               T::integer, ints(0, kMaxEpisodeSteps, "[0, 10^6]"), "", "",
               [](const RunConfig& c) -> FieldValue { return std::int64_t{c.train.step_cap}; },
               [](RunConfig& c, const FieldValue& v) { c.train.step_cap = as_i32(v); }});
  f.push_back({"train", "env_seed", "", "Seed of the env's first reset, in [0, 2^63)", T::integer,
               ints(0, kI64Max, "[0, 2^63)"), "", "",
               [](const RunConfig& c) -> FieldValue { return static_cast<std::int64_t>(c.train.env_seed); },
               [](RunConfig& c, const FieldValue& v) { c.train.env_seed = static_cast<std::uint64_t>(as_int(v)); }});
  f.push_back({"train", "agent_seed", "", "Seed of the agent's generator, in [0, 2^63)", T::integer,
               ints(0, kI64Max, "[0, 2^63)"), "", "",
               [](const RunConfig& c) -> FieldValue { return static_cast<std::int64_t>(c.train.agent_seed); },
               [](RunConfig& c, const FieldValue& v) { c.train.agent_seed = static_cast<std::uint64_t>(as_int(v)); }});
  f.push_back({"train", "", "--seed", "Seed of the env's first reset and of the agent's generator, in [0, 2^63) "
               "(default 0)", T::integer, ints(0, kI64Max, "[0, 2^63)"), "", "", nullptr, nullptr,
               [](RunConfig& c, const FieldValue& v) {
                 c.train.env_seed = static_cast<std::uint64_t>(as_int(v));
                 c.train.agent_seed = static_cast<std::uint64_t>(as_int(v));
               }});
  f.push_back({"train", "start_order", "--start-order",
               "Where training episodes start: env (Gymnasium's random reset) or shuffled (after each reset the episode "
               "moves to the next of a shuffled cycle through the world's start states, each once per cycle: Taxi-v3's 300); default: "
               "the preset's (shuffled for tuned sarsa and q-learning on the deterministic table, else env)",
               T::choice, kNone, "env|shuffled", "",
               [](const RunConfig& c) -> FieldValue { return std::string(start_order_name(c.train.start_order)); },
               [](RunConfig& c, const FieldValue& v) { c.train.start_order = parse_start_order(as_text(v)); }});
  f.push_back({"train", "checkpoint_every", "--checkpoint-every",
               "Write a checkpoint every N episodes, in [0, 10^9]; 0 = never (default 100)", T::integer,
               ints(0, kMaxEpisodes, "[0, 10^9]"), "", "",
               [](const RunConfig& c) -> FieldValue { return c.checkpoint_every; },
               [](RunConfig& c, const FieldValue& v) { c.checkpoint_every = as_int(v); }});
  return f;
}

// "a, b or c" from "a|b|c".
std::string choice_list(std::string_view choices) {
  std::vector<std::string_view> items;
  while (!choices.empty()) {
    const auto bar = choices.find('|');
    items.push_back(choices.substr(0, bar));
    choices = bar == std::string_view::npos ? std::string_view{} : choices.substr(bar + 1);
  }
  std::string out;
  for (std::size_t i = 0; i < items.size(); ++i) {
    if (i) out += i + 1 == items.size() ? " or " : ", ";
    out += items[i];
  }
  return out;
}

bool is_choice(std::string_view choices, std::string_view v) {
  while (!choices.empty()) {
    const auto bar = choices.find('|');
    if (choices.substr(0, bar) == v) return true;
    choices = bar == std::string_view::npos ? std::string_view{} : choices.substr(bar + 1);
  }
  return false;
}

bool in_bounds(const FieldBounds& b, double x) {
  return (b.lo_open ? x > b.lo : x >= b.lo) && (b.hi_open ? x < b.hi : x <= b.hi);
}

}  // namespace

std::string ConfigField::name() const {
  if (*key == '\0') return flag;
  return *table == '\0' ? std::string(key) : fmt::format("{}.{}", table, key);
}

const std::vector<ConfigField>& config_fields() {
  static const std::vector<ConfigField> fields = make_fields();
  return fields;
}

const ConfigField* find_field(std::string_view table, std::string_view key) {
  if (key.empty()) return nullptr;
  for (const ConfigField& f : config_fields()) {
    if (f.table == table && f.key == key) return &f;
  }
  return nullptr;
}

const ConfigField* find_flag(std::string_view flag) {
  if (flag.empty()) return nullptr;
  for (const ConfigField& f : config_fields()) {
    if (f.flag == flag) return &f;
  }
  return nullptr;
}

const ConfigField& flag_field(std::string_view flag) {
  if (const ConfigField* f = find_flag(flag)) return *f;
  throw InternalError(fmt::format("no config field has the flag {}", flag));
}

std::int64_t parse_whole_number(std::string_view text, std::int64_t lo, std::int64_t hi, std::string_view bounds) {
  // Digits only (an optional sign): "1e3", "0x10" and "12abc" are not whole numbers here, and a
  // number beyond 64 bits is out of bounds rather than silently saturated.
  const std::string s(text);
  const std::string why = fmt::format("must be a whole number in {}, got '{}'", bounds, s);
  const std::size_t first = (!s.empty() && (s[0] == '-' || s[0] == '+')) ? 1 : 0;
  if (first == s.size()) throw Error(why);
  for (std::size_t k = first; k < s.size(); ++k) {
    if (s[k] < '0' || s[k] > '9') throw Error(why);
  }
  errno = 0;
  const long long v = std::strtoll(s.c_str(), nullptr, 10);
  if (errno == ERANGE || v < lo || v > hi) throw Error(why);
  return std::int64_t{v};
}

FieldValue parse_field_text(const ConfigField& field, FieldType type, std::string_view text) {
  const FieldBounds& b = field.bounds;
  const std::string s(text);
  switch (type) {
    case FieldType::flag:
    case FieldType::boolean:
      if (s == "true") return true;
      if (s == "false") return false;
      throw Error(fmt::format("must be true or false, got '{}'", s));
    case FieldType::integer: return parse_whole_number(s, b.ilo, b.ihi, b.text);
    case FieldType::number:
    case FieldType::schedule: {
      const std::string why = fmt::format("must be a number in {}, got '{}'", b.text, s);
      char* end = nullptr;
      const double v = s.empty() ? NAN : std::strtod(s.c_str(), &end);
      if (s.empty() || end != s.c_str() + s.size() || !std::isfinite(v) || !in_bounds(b, v)) throw Error(why);
      return v;
    }
    case FieldType::choice:
      if (*field.choices != '\0' && !is_choice(field.choices, s)) {
        throw Error(fmt::format("must be {}, got '{}'", choice_list(field.choices), s));
      }
      return s;
  }
  throw InternalError("unknown field type");
}

void check_field_value(const ConfigField& field, const FieldValue& v, std::string_view name) {
  const FieldBounds& b = field.bounds;
  switch (field.type) {
    case FieldType::integer: {
      const std::int64_t x = std::get<std::int64_t>(v);
      if (x < b.ilo || x > b.ihi) throw Error(fmt::format("{} must be in {}, got {}", name, b.text, x));
      return;
    }
    case FieldType::number: {
      const double x = std::get<double>(v);
      if (!std::isfinite(x) || !in_bounds(b, x)) throw Error(fmt::format("{} must be in {}, got {}", name, b.text, x));
      return;
    }
    case FieldType::schedule: {
      const Schedule& s = std::get<Schedule>(v);
      s.validate(name, b.lo, b.hi, b.lo_open);
      if (s.kind == Schedule::Kind::linear && s.episodes > kMaxEpisodes) {
        throw Error(fmt::format("{} linear schedule needs episodes in [1, 10^9], got {}", name, s.episodes));
      }
      return;
    }
    case FieldType::choice:
      if (*field.choices != '\0' && !is_choice(field.choices, std::get<std::string>(v))) {
        throw Error(fmt::format("{} must be {}, got '{}'", name, choice_list(field.choices), std::get<std::string>(v)));
      }
      return;
    case FieldType::flag:
    case FieldType::boolean: return;
  }
}

void check_fields(const RunConfig& c) {
  for (const ConfigField& f : config_fields()) {
    if (f.get) check_field_value(f, f.get(c), f.name());
  }
}

std::string field_toml(const FieldValue& v) {
  struct Visit {
    std::string operator()(bool b) const { return b ? "true" : "false"; }
    std::string operator()(std::int64_t i) const { return std::to_string(i); }
    std::string operator()(double x) const { return python_float_repr(x); }
    std::string operator()(const std::string& s) const {
      // A TOML basic string: a map's text has newlines (names have nothing to escape).
      std::string out = "\"";
      for (const char ch : s) {
        const auto u = static_cast<unsigned char>(ch);
        if (ch == '"' || ch == '\\') out += fmt::format("\\{}", ch);
        else if (ch == '\n') out += "\\n";
        else if (u < 0x20 || u == 0x7f) out += fmt::format("\\u{:04X}", u);
        else out += ch;
      }
      return out + "\"";
    }
    std::string operator()(const Schedule& s) const {
      return fmt::format("{{ kind = \"{}\", start = {}, floor = {}, decay = {}, episodes = {} }}",
                         schedule_kind_name(s.kind), python_float_repr(s.start), python_float_repr(s.floor),
                         python_float_repr(s.decay), s.episodes);
    }
  };
  return std::visit(Visit{}, v);
}

void check_field_read_by(const ConfigField& f, const std::vector<std::string>& algos, std::string_view as) {
  if (as.empty()) as = f.flag;
  bool read = false;
  const std::string_view param = f.algorithm_param();
  for (const std::string& a : algos) read = read || find_algorithm(a).reads(param);
  if (read) return;
  std::string names;
  for (const std::string& a : algos) names += (names.empty() ? "" : ", ") + a;
  std::string reads;
  for (const ParamInfo& p : find_algorithm(algos.front()).params) reads += (reads.empty() ? "" : ", ") + p.name;
  throw Error(algos.size() == 1
                  ? fmt::format("{}: {} does not read {} (its parameters: {})", as, names, param,
                                reads.empty() ? "none" : reads)
                  : fmt::format("{}: none of {} reads {}", as, names, param));
}

}  // namespace smarttaxi
