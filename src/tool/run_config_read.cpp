#include "smarttaxi/run_config_read.hpp"

#include <algorithm>
#include <filesystem>
#include <iterator>
#include <vector>

#include <toml++/toml.h>

#include <fmt/format.h>

#include "smarttaxi/agents/registry.hpp"
#include "smarttaxi/atomic_file.hpp"
#include "smarttaxi/error.hpp"
#include "smarttaxi/fare_config.hpp"
#include "smarttaxi/toml_text.hpp"

namespace smarttaxi {

namespace {

// Typed access to one table of the document, refusing unknown keys and wrong types.
class TableReader {
 public:
  TableReader(const toml::table& t, std::string prefix, std::string_view source)
      : t_(t), prefix_(std::move(prefix)), source_(source) {}

  void known(std::initializer_list<std::string_view> keys) const {
    for (const auto& [k, v] : t_) {
      bool ok = false;
      for (auto key : keys) ok = ok || k.str() == key;
      if (!ok) fail(std::string(k.str()), "is not a known key");
    }
  }
  void get(std::string_view key, bool& out) const {
    if (const auto* n = t_.get(key)) {
      if (!n->is_boolean()) fail(key, "must be true or false");
      out = n->as_boolean()->get();
    }
  }
  void get(std::string_view key, double& out) const {
    if (const auto* n = t_.get(key)) {
      if (n->is_floating_point()) out = n->as_floating_point()->get();
      else if (n->is_integer()) out = static_cast<double>(n->as_integer()->get());
      else fail(key, "must be a number");
    }
  }
  void get(std::string_view key, std::int64_t& out) const {
    if (const auto* n = t_.get(key)) {
      if (!n->is_integer()) fail(key, "must be an integer");
      out = n->as_integer()->get();
    }
  }
  void get(std::string_view key, int& out) const {
    std::int64_t v = out;
    get(key, v);
    if (v < -2147483647 || v > 2147483647) fail(key, "is out of range");
    out = static_cast<int>(v);
  }
  void get(std::string_view key, std::uint64_t& out) const {
    std::int64_t v = static_cast<std::int64_t>(out);
    const bool present = t_.get(key) != nullptr;
    get(key, v);
    if (present && v < 0) fail(key, "must be >= 0");
    out = static_cast<std::uint64_t>(v);
  }
  template <class F>
  void get_str(std::string_view key, F&& apply) const {
    if (const auto* n = t_.get(key)) {
      if (!n->is_string()) fail(key, "must be a string");
      try {
        apply(std::string_view(n->as_string()->get()));
      } catch (const Error& e) {
        fail(key, e.what());
      }
    }
  }
  void get(std::string_view key, Schedule& s) const {
    const auto* n = t_.get(key);
    if (!n) return;
    if (n->is_floating_point() || n->is_integer()) {  // a plain number = constant
      double v = 0;
      get(key, v);
      s = Schedule::constant(v);
      return;
    }
    if (!n->is_table()) fail(key, "must be a number or a table { kind, start, floor, decay, episodes }");
    TableReader sub(*n->as_table(), prefix_ + std::string(key) + ".", source_);
    sub.known({"kind", "start", "floor", "decay", "episodes"});
    sub.get_str("kind", [&](std::string_view v) { s.kind = parse_schedule_kind(v); });
    sub.get("start", s.start);
    sub.get("floor", s.floor);
    sub.get("decay", s.decay);
    sub.get("episodes", s.episodes);
    if (s.kind == Schedule::Kind::constant) s.floor = s.start;
  }
  [[noreturn]] void fail(std::string_view key, std::string_view why) const {
    throw Error(fmt::format("{}: {}{} {}", source_, prefix_, key, why));
  }

 private:
  const toml::table& t_;
  std::string prefix_;
  std::string_view source_;
};

const toml::table& sub_table(const toml::table& doc, std::string_view name, std::string_view source) {
  static const toml::table empty;
  const auto* n = doc.get(name);
  if (!n) return empty;
  if (!n->is_table()) throw Error(fmt::format("{}: [{}] must be a table", source, name));
  return *n->as_table();
}

}  // namespace

void apply_toml(RunConfig& c, std::string_view text, std::string_view source) {
  toml::table doc;
  try {
    doc = toml::parse(guard_toml_text(text, source), source);
  } catch (const toml::parse_error& e) {
    throw Error(fmt::format("{}: line {}: {}", source, e.source().begin.line, e.description()));
  }
  for (const auto& [k, v] : doc) {
    const auto key = k.str();
    if (key != "preset" && key != "env" && key != "agent" && key != "train" && key != "fare" && key != "weather") {
      throw Error(fmt::format("{}: '{}' is not a known key or table (expected preset, [env], [agent], [train], [fare], "
                              "[weather])",
                              source, key));
    }
  }
  TableReader top(doc, "", source);
  top.get_str("preset", [&](std::string_view v) { c.preset = std::string(v); });

  TableReader env(sub_table(doc, "env", source), "env.", source);
  env.known({"kind", "version", "rainy", "fickle", "rainy_probability", "fickle_probability", "max_episode_steps", "reward"});
  env.get_str("kind", [&](std::string_view v) { c.env_kind = parse_env_kind(v); });
  env.get_str("version", [&](std::string_view v) { c.taxi.version = parse_version(v); });
  env.get("rainy", c.taxi.is_rainy);
  env.get("fickle", c.taxi.fickle_passenger);
  env.get("rainy_probability", c.taxi.rainy_probability);
  env.get("fickle_probability", c.taxi.fickle_probability);
  env.get("max_episode_steps", c.taxi.max_episode_steps);
  env.get_str("reward", [&](std::string_view v) { c.reward = parse_reward_mode(v); });

  const toml::table& agent_table = sub_table(doc, "agent", source);
  TableReader ag(agent_table, "agent.", source);
  // The AgentConfig fields, and the own parameters (ParamInfo::own) of every registered algorithm.
  std::vector<std::string> own;
  for (const AlgorithmInfo* info : algorithms()) {
    for (const ParamInfo& p : info->params) {
      if (p.own) own.push_back(p.name);
    }
  }
  for (const auto& [k, v] : agent_table) {
    static constexpr std::string_view kFields[] = {"algo",  "alpha",          "epsilon", "gamma", "initial_q",
                                                   "explore", "exploit",      "random_ties", "planning_steps",
                                                   "model", "kappa", "priority_threshold", "tolerance", "lambda"};
    const std::string_view key = k.str();
    if (std::find(std::begin(kFields), std::end(kFields), key) == std::end(kFields) &&
        std::find(own.begin(), own.end(), key) == own.end()) {
      ag.fail(key, "is not a known key");
    }
  }
  AgentConfig& a = c.agent;
  ag.get_str("algo", [&](std::string_view v) { a.algo = find_algorithm(v).name; });
  for (const std::string& name : own) {
    if (!agent_table.get(name)) continue;
    double value = 0;
    ag.get(name, value);
    a.params[name] = value;
  }
  ag.get("alpha", a.alpha);
  ag.get("epsilon", a.epsilon);
  ag.get("gamma", a.gamma);
  ag.get("initial_q", a.initial_q);
  ag.get_str("explore", [&](std::string_view v) { a.explore = parse_mask_kind(v); });
  ag.get_str("exploit", [&](std::string_view v) { a.exploit = parse_mask_kind(v); });
  ag.get("random_ties", a.random_ties);
  ag.get("planning_steps", a.planning_steps);
  ag.get_str("model", [&](std::string_view v) { a.model = parse_model_kind(v); });
  ag.get("kappa", a.kappa);
  ag.get("priority_threshold", a.priority_threshold);
  ag.get("tolerance", a.tolerance);
  ag.get("lambda", a.lambda);

  TableReader tr(sub_table(doc, "train", source), "train.", source);
  tr.known({"episodes", "max_steps", "env_seed", "agent_seed", "start_order", "checkpoint_every"});
  tr.get("episodes", c.train.episodes);
  tr.get("max_steps", c.train.max_steps);
  tr.get("env_seed", c.train.env_seed);
  tr.get("agent_seed", c.train.agent_seed);
  tr.get_str("start_order", [&](std::string_view v) { c.train.start_order = parse_start_order(v); });
  tr.get("checkpoint_every", c.checkpoint_every);

  if (doc.get("fare") || doc.get("weather")) {
    apply_fare_weather_toml(text, source, c.tariff, c.weather, /*allow_other_tables=*/true);
  }
  try {
    c.validate();
  } catch (const Error& e) {
    throw Error(fmt::format("{}: {}", source, e.what()));
  }
}

std::string read_config_file(const std::string& path) {
  std::error_code ec;
  // An ifstream opens a directory and reads nothing: say so instead of running with defaults.
  if (std::filesystem::is_directory(path, ec)) throw Error(fmt::format("config file '{}' is a directory", path));
  try {
    return read_file(path);
  } catch (const Error&) {
    throw Error(fmt::format("cannot read config file '{}': no such file or not readable", path));
  }
}

void load_toml(RunConfig& config, const std::string& path) { apply_toml(config, read_config_file(path), path); }

void load_complete_toml(RunConfig& config, const std::string& path) {
  const std::string text = read_config_file(path);
  toml::table doc;
  try {
    doc = toml::parse(guard_toml_text(text, path), path);
  } catch (const toml::parse_error& e) {
    throw Error(fmt::format("{}: line {}: {}", path, e.source().begin.line, e.description()));
  }
  // The tables to_toml writes, in its order.
  static const toml::table written = toml::parse(to_toml(RunConfig{}));
  for (const auto& [k, v] : written) {
    if (v.is_table() && !doc.get(k.str())) {
      throw Error(fmt::format("{}: no [{}] table: a run folder's config.toml holds every table (this one is cut short "
                              "or edited)",
                              path, k.str()));
    }
  }
  apply_toml(config, text, path);
}

}  // namespace smarttaxi
