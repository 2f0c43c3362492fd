/// @file config_fields.hpp
/// One description per field of a run config (RunConfig): its TOML table and key, its flag, a
/// one-line help (bounds and default included), its type, its bounds, how to get and set it, and
/// whether `sweep` takes it as an axis. Everything that reads or writes a config field goes through
/// this table: the TOML reader (known keys, types, bounds; smarttaxi/run_config_read.hpp), to_toml
/// (one comment per key: the help line), the command-line flags of train, compare, sweep, solve and
/// the env commands (help and checks), sweep's axes, and RunConfig::validate (the bounds).
///
/// Entries without a key are flags that set fields in their own way (--seed sets both seeds,
/// --epsilon-decay makes epsilon decay, --weather picks the env); entries without a flag are TOML
/// keys only. The algorithm's own parameters are the registry's (ParamInfo in registry.hpp), not
/// entries here.
#pragma once

#include <cstdint>
#include <string>
#include <string_view>
#include <variant>
#include <vector>

#include "smarttaxi/agents/schedule.hpp"
#include "smarttaxi/run_config.hpp"

namespace smarttaxi {

/// How a value is written in TOML or typed on the command line.
enum class FieldType : std::uint8_t {
  flag,      ///< command line only: a flag without a value (--rainy)
  boolean,   ///< TOML true / false
  integer,   ///< a whole number
  number,    ///< a finite number
  choice,    ///< one of a few names (`choices`), or a name the setter checks (the algorithm)
  schedule,  ///< TOML: a number (constant) or { kind, start, floor, decay, episodes }
};

/// A field's value.
using FieldValue = std::variant<bool, std::int64_t, double, std::string, Schedule>;

/// The inclusive bounds of a number, an integer or a schedule's start and floor, with the text
/// messages and help lines show ("[1, 10^9]").
struct FieldBounds {
  double lo = 0;
  double hi = 0;
  bool lo_open = false;  ///< lo itself excluded: (0, 1]
  bool hi_open = false;  ///< hi itself excluded: [0, 1)
  std::int64_t ilo = 0;  ///< integers: the bounds, exactly
  std::int64_t ihi = 0;
  const char* text = "";
};

/// One field (or flag) of a run config.
struct ConfigField {
  const char* table;  ///< the TOML table: "" (top level), "env", "agent" or "train"
  const char* key;    ///< the TOML key; "" for a flag that sets fields in its own way
  const char* flag;   ///< the command-line flag ("--episodes"); "" for a TOML key only
  const char* help;   ///< one line: what it is, its bounds, its default
  FieldType type;     ///< its TOML type (a flag only: its command-line type)
  FieldBounds bounds;  ///< integer, number and schedule fields
  const char* choices = "";  ///< choice fields: the names, '|'-separated ("v3|v4"); "" = the setter checks
  /// A sweep axis: the registry parameter (ParamInfo::name) an algorithm must read for `sweep` to
  /// take it (sweep --epsilon-decay sweeps epsilon); "" = not an axis.
  const char* sweep_param = "";
  /// Its value in a config (TOML keys; nullptr for a flag only).
  FieldValue (*get)(const RunConfig&) = nullptr;
  /// Sets it from a TOML value of `type` (TOML keys; nullptr for a flag only).
  void (*set)(RunConfig&, const FieldValue&) = nullptr;
  /// What the flag does with its value (of `flag_type()`); nullptr = `set`.
  void (*apply)(RunConfig&, const FieldValue&) = nullptr;

  /// The registry parameter an algorithm reads when it reads this field: the sweep axis's, else an
  /// [agent] key's own name (lambda, kappa, model, ...); "" for a setting of every run ([env],
  /// [train], the algorithm's name).
  std::string_view algorithm_param() const {
    if (*sweep_param != '\0') return sweep_param;
    return std::string_view(table) == "agent" && std::string_view(key) != "algo" ? std::string_view(key) : std::string_view();
  }
  /// The type the flag's value has: a schedule field's flag takes a number.
  FieldType flag_type() const { return type == FieldType::schedule ? FieldType::number : type; }
  /// "train.episodes" (the TOML name), or the flag for a flag only.
  std::string name() const;
  /// Applies the flag's value (apply, else set).
  void apply_flag(RunConfig& c, const FieldValue& v) const { (apply ? apply : set)(c, v); }
};

/// Every field, in the order to_toml writes them (top level, [env], [agent], [train]).
const std::vector<ConfigField>& config_fields();
/// Throws smarttaxi::Error unless field `f`'s algorithm_param() is read by at least one of
/// `algos`: "AS: q-learning does not read planning_steps (its parameters: ...)", AS being the
/// name the user gave it (`as`; empty = its flag). The CLI's flags and sweep axes, Python's
/// train() keywords.
void check_field_read_by(const ConfigField& f, const std::vector<std::string>& algos, std::string_view as = {});
/// The field of TOML table `table` and key `key`, or nullptr.
const ConfigField* find_field(std::string_view table, std::string_view key);
/// The field of flag `flag` ("--episodes"), or nullptr.
const ConfigField* find_flag(std::string_view flag);
/// As find_flag; throws smarttaxi::InternalError if there is none (a flag the tool adds).
const ConfigField& flag_field(std::string_view flag);

/// Parses `text` as typed for `field`'s flag (or a sweep value): a whole number, a number or a
/// name, checked against the bounds. Throws smarttaxi::Error with the reason, without the name:
/// "must be a whole number in [1, 10^9], got '0'" (also for a number too large for 64 bits).
FieldValue parse_field_text(const ConfigField& field, FieldType type, std::string_view text);
/// `text` as a whole number in [lo, hi] (decimal digits, an optional sign). Throws smarttaxi::Error
/// "must be a whole number in BOUNDS, got 'TEXT'" otherwise, also for a number beyond 64 bits.
std::int64_t parse_whole_number(std::string_view text, std::int64_t lo, std::int64_t hi, std::string_view bounds);
/// Checks `v` (of `field.type`) against the field's bounds and choices; throws smarttaxi::Error
/// "NAME must be in [1, 10^9], got 0" (NAME = `name`).
void check_field_value(const ConfigField& field, const FieldValue& v, std::string_view name);
/// Checks every field of `c` with a key (RunConfig::validate calls it first).
void check_fields(const RunConfig& c);

/// The TOML text of a value ("0.1", "\"sarsa\"", "{ kind = ... }").
std::string field_toml(const FieldValue& v);

}  // namespace smarttaxi
