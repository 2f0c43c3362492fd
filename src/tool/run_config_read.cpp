#include "smarttaxi/run_config_read.hpp"

#include <algorithm>
#include <filesystem>
#include <iterator>
#include <vector>

// toml++ asserts its parser's own invariants (TOML_ASSERT_ASSUME) where a damaged file can still
// reach: a byte-flipped config.toml aborted a debug build in parse_key, where the parser's next
// lines report a parse error. Release builds (NDEBUG) have no assertion; this makes debug and
// sanitizer builds take the same error path. The same definition wherever toml++ is included.
#ifndef TOML_ASSERT
#define TOML_ASSERT(expr) static_cast<void>(0)
#endif
#include <toml++/toml.h>

#include <fmt/format.h>

#include "smarttaxi/agents/registry.hpp"
#include "smarttaxi/atomic_file.hpp"
#include "smarttaxi/config_fields.hpp"
#include "smarttaxi/error.hpp"
#include "smarttaxi/fare_config.hpp"
#include "smarttaxi/toml_text.hpp"

namespace smarttaxi {

namespace {

// The key train.step_cap had before --max-steps became the time limit everywhere.
constexpr std::string_view kOldStepCapKey = "max_steps";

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
    const Schedule::Kind before = s.kind;
    sub.get_str("kind", [&](std::string_view v) { s.kind = parse_schedule_kind(v); });
    sub.get("start", s.start);
    sub.get("floor", s.floor);
    sub.get("decay", s.decay);
    sub.get("episodes", s.episodes);
    const auto* t = n->as_table();
    if (const char* need = s.missing_after_kind_change(before, t->get("floor") != nullptr, t->get("decay") != nullptr,
                                                       t->get("episodes") != nullptr)) {
      fail(key, fmt::format("is {} here and the preset's is not: give its {} too (a kind of its own takes none of the "
                            "preset's settings)",
                            s.kind == Schedule::Kind::exponential ? "exponential" : "linear", need));
    }
    if (s.kind == Schedule::Kind::constant) s.floor = s.start;
  }
  // Reads field `f` from key `key` (default: its own) if present: its type, then its bounds.
  void read(const ConfigField& f, RunConfig& c, std::string_view key = {}) const {
    if (key.empty()) key = f.key;
    const auto* n = t_.get(key);
    if (!n) return;
    FieldValue v = f.get(c);
    switch (f.type) {
      case FieldType::flag:
      case FieldType::boolean: get(key, std::get<bool>(v)); break;
      case FieldType::integer: get(key, std::get<std::int64_t>(v)); break;
      case FieldType::number: get(key, std::get<double>(v)); break;
      case FieldType::schedule: get(key, std::get<Schedule>(v)); break;
      case FieldType::choice:
        if (!n->is_string()) fail(key, "must be a string");
        v = std::string(n->as_string()->get());
        break;
    }
    try {
      check_field_value(f, v, "");
      f.set(c, v);
    } catch (const Error& e) {
      std::string why = e.what();
      if (!why.empty() && why[0] == ' ') why.erase(0, 1);  // check_field_value's "NAME must ..." with NAME empty
      fail(key, why);
    }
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

bool is_run_config_key(std::string_view key) {
  return key == "preset" || key == "env" || key == "agent" || key == "train" || key == "fare" || key == "weather";
}

void apply_toml(RunConfig& c, std::string_view text, std::string_view source, RunConfig::Use use) {
  toml::table doc;
  try {
    doc = toml::parse(guard_toml_text(text, source), source);
  } catch (const toml::parse_error& e) {
    throw Error(fmt::format("{}: line {}: {}", source, e.source().begin.line, e.description()));
  }
  for (const auto& [k, v] : doc) {
    const auto key = k.str();
    if (!is_run_config_key(key)) {
      throw Error(fmt::format("{}: '{}' is not a known key or table (expected preset, [env], [agent], [train], [fare], "
                              "[weather])",
                              source, key));
    }
  }
  // Every key of the field table (config_fields.hpp), by table; [agent] also takes the own
  // parameters (ParamInfo::own) of every registered algorithm, [train] the old name of step_cap.
  // A config of an algorithm a loader provides (the deep agents' plugin) loads it first, so that
  // its own parameters are known keys.
  if (const auto algo = doc["agent"]["algo"].value<std::string>()) (void)is_registered_algorithm(*algo);
  std::vector<std::string> own;
  for (const AlgorithmInfo* info : algorithms()) {
    for (const ParamInfo& p : info->params) {
      if (p.own) own.push_back(p.name);
    }
  }
  for (const std::string_view table : {"", "env", "agent", "train"}) {
    const toml::table& t = table.empty() ? doc : sub_table(doc, table, source);
    const TableReader r(t, table.empty() ? std::string() : std::string(table) + ".", source);
    if (!table.empty()) {
      for (const auto& [k, v] : t) {
        const std::string_view key = k.str();
        const bool known = find_field(table, key) != nullptr ||
                           (table == "agent" && std::find(own.begin(), own.end(), key) != own.end()) ||
                           (table == "train" && key == kOldStepCapKey);
        if (!known) r.fail(key, "is not a known key");
      }
    }
    for (const ConfigField& f : config_fields()) {
      if (f.table == table && f.set) r.read(f, c);
    }
    if (table == "agent") {
      for (const std::string& name : own) {
        if (!t.get(name)) continue;
        double value = 0;
        r.get(name, value);
        c.agent.params[name] = value;
      }
    }
    if (table == "train" && t.get(kOldStepCapKey)) {
      // Files written before step_cap had its name: the same meaning (the training cut).
      if (t.get("step_cap")) r.fail(kOldStepCapKey, "is the old name of train.step_cap: give only step_cap");
      r.read(*find_field("train", "step_cap"), c, kOldStepCapKey);
    }
  }

  if (doc.get("fare") || doc.get("weather")) {
    apply_fare_weather_toml(text, source, c.tariff, c.weather, /*allow_other_tables=*/true);
  }
  try {
    c.validate(use);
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
