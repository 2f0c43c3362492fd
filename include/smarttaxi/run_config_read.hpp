/// @file run_config_read.hpp
/// Reading a run config from TOML (tomlplusplus): part of smarttaxi::tool. The config itself and
/// writing it (to_toml) are in the core (smarttaxi/run_config.hpp).
#pragma once

#include <string>
#include <string_view>

#include "smarttaxi/run_config.hpp"

namespace smarttaxi {

/// Applies a TOML document on top of `config` (keys not written keep their value) and validates
/// it for `use` (a run's, or solve's of a world). `source` names the document in messages.
void apply_toml(RunConfig& config, std::string_view text, std::string_view source,
                RunConfig::Use use = RunConfig::Use::run);

/// True for the top-level keys of a run's config.toml: preset, [env], [agent], [train], [fare]
/// and [weather] (apply_toml refuses any other; a fare/weather config passes the rest over).
bool is_run_config_key(std::string_view key);
/// Reads and applies a config file. Throws smarttaxi::Error if it is missing, a directory or bad.
void load_toml(RunConfig& config, const std::string& path);
/// As load_toml, for a config that must be complete (a run folder's config.toml, which to_toml
/// wrote): also throws smarttaxi::Error, naming the file and the table, if a table that to_toml
/// writes ([env], [agent], [train], [fare], [weather]) is missing (a file cut short).
void load_complete_toml(RunConfig& config, const std::string& path);
/// The text of the config file `path`. Throws smarttaxi::Error (one line naming it) if it does
/// not exist, is a directory or cannot be read.
std::string read_config_file(const std::string& path);

}  // namespace smarttaxi
