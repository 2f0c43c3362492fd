/// @file fare_config.hpp
/// Fare and weather settings from TOML (tomlplusplus): a `[fare]` and a `[weather]` table.
/// Money is written in dollars (`flag_drop = 3.00`), per-weather values as inline tables
/// (`forward = { sunny = 1.0, rainy = 0.8, snowy = 0.6 }`), the chain as three rows
/// (`transition = [[0.98, 0.015, 0.005], [0.03, 0.96, 0.01], [0.02, 0.02, 0.96]]`).
/// Keys not written keep the value they had. Unknown keys, wrong types and bad values are
/// refused with one smarttaxi::Error naming the file, the key and the reason.
/// See docs/fares-and-weather.md for every key. Part of smarttaxi::tool; writing the tables
/// (fare_weather_toml) is the core's, in smarttaxi/fare_weather_toml.hpp.
#pragma once

#include <string>
#include <string_view>

#include "smarttaxi/fare.hpp"
#include "smarttaxi/fare_weather_toml.hpp"
#include "smarttaxi/weather.hpp"

namespace smarttaxi {

/// Applies the `[fare]` and `[weather]` tables of a TOML document to `tariff` and `weather`
/// (`weather.tariff` is not touched; the caller decides which tariff the env uses).
/// `source` names the document in messages. With `allow_other_tables` false, another top-level
/// key than a run config's (preset, [env], [agent], [train]: a run's config.toml is read for its fare
/// and weather) is an error; with true, other tables are left to the caller (the run config of
/// the tool). Validates both structs at the end.
void apply_fare_weather_toml(std::string_view text, std::string_view source, Tariff& tariff, WeatherConfig& weather,
                             bool allow_other_tables = false);

/// Reads `path` and applies it as `apply_fare_weather_toml`. Throws smarttaxi::Error if the
/// file is missing or unreadable.
void load_fare_weather_toml(const std::string& path, Tariff& tariff, WeatherConfig& weather,
                            bool allow_other_tables = false);

}  // namespace smarttaxi
