#include "run_flags.hpp"

#include <algorithm>
#include <exception>
#include <string>

// toml++ asserts its parser's own invariants (TOML_ASSERT_ASSUME) where a damaged file can still
// reach: a byte-flipped config.toml aborted a debug build in parse_key, where the parser's next
// lines report a parse error. Release builds (NDEBUG) have no assertion; this makes debug and
// sanitizer builds take the same error path. The same definition wherever toml++ is included.
#ifndef TOML_ASSERT
#define TOML_ASSERT(expr) static_cast<void>(0)
#endif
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

CLI::Validator field_check(const ConfigField& field, std::optional<FieldType> type) {
  const FieldType t = type ? *type : field.flag_type();
  return CLI::Validator(
      [&field, t](std::string& s) -> std::string {
        try {
          (void)parse_field_text(field, t, s);
        } catch (const Error& e) {
          return e.what();
        }
        return {};
      },
      "");
}

const char* field_type_name(const ConfigField& field) {
  switch (field.flag_type()) {
    case FieldType::integer: return "INT";
    case FieldType::number:
    case FieldType::schedule: return "NUM";
    case FieldType::choice: return "NAME";
    case FieldType::flag:
    case FieldType::boolean: return "";
  }
  return "";
}

void RunFlags::add_to(CLI::App& cmd, bool with_algo, bool with_hyper) {
  for (const ConfigField& f : config_fields()) {
    if (*f.flag == '\0') continue;
    const std::string flag = f.flag;
    if (flag == "--algo" && !with_algo) continue;
    if (*f.sweep_param != '\0' && !with_hyper) continue;
    if (f.flag_type() == FieldType::flag || f.flag_type() == FieldType::boolean) {
      cmd.add_flag_callback(flag, [this, flag] { given[flag] = "true"; }, f.help);
      continue;
    }
    std::string help = f.help;
    if (flag == "--algo") {
      help += "; the planners are in 'smart-taxi solve', shortest-path in 'smart-taxi bench learning':\n" +
              algorithm_help(AlgoKind::learning);
    }
    cmd.add_option_function<std::string>(flag, [this, flag](const std::string& v) { given[flag] = v; }, help)
        ->check(field_check(f))
        ->type_name(field_type_name(f));
  }
  cmd.add_option("--param", params,
                 "NAME=VALUE: a parameter of the algorithm's own, one its registry entry declares (repeatable; "
                 "written to [agent] in config.toml)")
      ->take_all();
  cmd.add_option("--config", config_file,
                 "A run config (TOML: [env], [agent], [train], [fare], [weather]); a run folder's config.toml "
                 "reproduces that run bit for bit. Flags override it.")->check(non_empty_check());
}

std::uint64_t RunFlags::seed_or(std::uint64_t otherwise) const {
  const auto it = given.find("--seed");
  if (it == given.end()) return otherwise;
  return static_cast<std::uint64_t>(std::get<std::int64_t>(parse_field_text(flag_field("--seed"), FieldType::integer, it->second)));
}

namespace {

// Applies the given flags of the field table whose table is in `tables` (in the table's order),
// --algo and --preset aside (resolve reads those itself).
void apply_given(const RunFlags& flags, RunConfig& c, std::initializer_list<std::string_view> tables) {
  for (const ConfigField& f : config_fields()) {
    if (*f.flag == '\0' || std::find(tables.begin(), tables.end(), std::string_view(f.table)) == tables.end()) continue;
    const std::string_view flag = f.flag;
    if (flag == "--algo" || flag == "--preset") continue;
    const auto it = flags.given.find(flag);
    if (it == flags.given.end()) continue;
    const FieldType t = f.flag_type() == FieldType::flag ? FieldType::boolean : f.flag_type();
    f.apply_flag(c, parse_field_text(f, t, it->second));
  }
}

bool has(const RunFlags& f, std::string_view flag) { return f.given.count(flag) > 0; }

void apply_env_flags(const RunFlags& f, RunConfig& c) {
  if (has(f, "--weather") && has(f, "--weather-blind")) throw Error("--weather and --weather-blind exclude each other");
  apply_given(f, c, {"env"});
  if ((has(f, "--rainy-probability") || has(f, "--fickle-probability")) && c.taxi.version != TaxiVersion::v4 &&
      c.env_kind == EnvKind::taxi) {  // (the weather env refuses them all: RunConfig::validate)
    throw Error("--rainy-probability and --fickle-probability exist only in Taxi-v4 (add --version v4)");
  }
}

void apply_agent_flags(const RunFlags& f, RunConfig& c) {
  apply_given(f, c, {"agent", "train"});
  for (const std::string& p : f.params) {
    const auto [name, v] = parse_param(p);
    c.agent.params[name] = v;  // validate() refuses a name the algorithm does not declare
  }
}

}  // namespace

std::pair<std::string, double> parse_param(const std::string& p) {
  const auto eq = p.find('=');
  if (eq == std::string::npos || eq == 0) throw Error(fmt::format("--param takes NAME=VALUE, got '{}'", p));
  std::string name = p.substr(0, eq);
  const std::string text = p.substr(eq + 1);
  std::size_t used = 0;
  double v = 0;
  try {
    v = std::stod(text, &used);
  } catch (const std::exception&) {
    used = 0;
  }
  if (used == 0 || used != text.size()) throw Error(fmt::format("--param {}: '{}' is not a number", name, text));
  return {std::move(name), v};
}

RunConfig RunFlags::resolve(const std::optional<std::string>& algo_override, RunConfig::Use use) const {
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
  if (!text.empty()) apply_toml(c, text, config_file, use);
  apply_env_flags(*this, c);
  const auto algo = given.find("--algo");
  const auto preset = given.find("--preset");
  const std::string algo_name_s = algo_override                  ? *algo_override
                                  : algo != given.end()          ? algo->second
                                  : !file_algo.empty()           ? file_algo
                                                                 : "sarsa";
  const std::string a = find_algorithm(algo_name_s).name;
  const std::string preset_name = preset != given.end() ? preset->second : !file_preset.empty() ? file_preset : "tuned";
  if (preset_name != "custom") {
    const Preset p = make_preset(preset_name, a, c.stochastic());
    c.agent = p.agent;
    c.train = p.train;
    // The tuned budgets are for Gymnasium's world: a bigger world gets more episodes.
    c.train.episodes = c.preset_episodes(preset_name, a);
  }
  c.preset = preset_name;
  // Then the file's own values on top of the preset, then the flags.
  if (!text.empty()) {
    apply_toml(c, text, config_file, use);
    apply_env_flags(*this, c);
  }
  c.agent.algo = a;
  if (algo_override && !file_algo.empty() && find_algorithm(file_algo).name != a) {
    // A run's config read for another algorithm (solve --config runs/NAME/config.toml: value
    // iteration on a factored R-max or DQN run's env): the run's own parameters are its
    // algorithm's, not this one's.
    const AlgorithmInfo& info = find_algorithm(a);
    std::erase_if(c.agent.params, [&](const auto& kv) { return info.find_own(kv.first) == nullptr; });
  }
  apply_agent_flags(*this, c);
  c.validate(use);
  if (use == RunConfig::Use::run) c.check_new_run();
  return c;
}

void RunFlags::check_read_by(const std::vector<std::string>& algos) const {
  for (const ConfigField& f : config_fields()) {
    if (!f.algorithm_param().empty() && *f.flag != '\0' && given.count(std::string_view(f.flag)) > 0) check_field_read_by(f, algos);
  }
}

}  // namespace smarttaxi::cli
