/// @file fare_weather_toml.hpp
/// The fare and weather settings written as TOML `[fare]` and `[weather]` tables (fmt only, no
/// TOML library). Reading them is the tool's: smarttaxi/fare_config.hpp.
#pragma once

#include <string>

#include "smarttaxi/fare.hpp"
#include "smarttaxi/weather.hpp"

namespace smarttaxi {

/// The settings as a TOML document with `[fare]` and `[weather]` tables (round-trips through
/// `apply_fare_weather_toml`).
std::string fare_weather_toml(const Tariff& tariff, const WeatherConfig& weather);

}  // namespace smarttaxi
