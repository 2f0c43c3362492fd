// Fuzz target: the fare/weather TOML tables (apply_fare_weather_toml), as --config reads them.
#include "fuzz_common.hpp"
#include "smarttaxi/fare_config.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace smarttaxi;
  for (const bool allow_other : {false, true}) {
    Tariff tariff;
    WeatherConfig weather;
    try {
      apply_fare_weather_toml(fuzz::as_text(data, size), "fuzz.toml", tariff, weather, allow_other);
    } catch (const Error& e) {
      fuzz::check_message(e);
      continue;
    }
    // Accepted settings are valid and round-trip through their TOML form.
    tariff.validate();
    weather.validate();
    const std::string once = fare_weather_toml(tariff, weather);
    Tariff t2;
    WeatherConfig w2;
    apply_fare_weather_toml(once, "round-trip", t2, w2);
    fuzz::require(fare_weather_toml(t2, w2) == once, "fare_weather_toml round-trip");
  }
  return 0;
}
