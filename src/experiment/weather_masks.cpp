// The action masks of every env, one rule (see weather_masks.hpp and docs/fares-and-weather.md).
#include "smarttaxi/weather_masks.hpp"

#include "smarttaxi/agents/presets.hpp"

namespace smarttaxi {

PerWeather<bool> possible_weathers(const WeatherConfig& config) {
  const PerWeather<double> initial = config.initial_distribution();
  PerWeather<bool> out{};
  for (std::size_t w = 0; w < out.size(); ++w) out[w] = initial[w] > 0.0;
  if (config.fixed || config.change != WeatherChange::per_step) return out;
  // Close the set under the chain's transitions (three weathers: two rounds reach everything).
  for (int round = 0; round < kNumWeathers; ++round) {
    for (std::size_t w = 0; w < out.size(); ++w) {
      if (!out[w]) continue;
      for (std::size_t n = 0; n < out.size(); ++n) out[n] = out[n] || config.transition[w][n] > 0.0;
    }
  }
  return out;
}

ActionMasks weather_masks(const WeatherModel& model, MaskKind k) {
  if (k == MaskKind::all) return {};
  ActionMasks out;
  out.reserve(model.num_states());
  for (int w = 0; w < kNumWeathers; ++w) {
    const ActionMasks m = taxi_masks(model.taxi(weather_from_index(w)), k);
    out.insert(out.end(), m.begin(), m.end());
  }
  return out;
}

ActionMasks weather_blind_masks(const WeatherModel& model, MaskKind k) {
  if (k == MaskKind::all) return {};
  const PerWeather<bool> possible = possible_weathers(model.config());
  ActionMasks out(model.taxi_states(), 0);
  for (int w = 0; w < kNumWeathers; ++w) {
    if (!possible[static_cast<std::size_t>(w)]) continue;
    const ActionMasks m = taxi_masks(model.taxi(weather_from_index(w)), k);
    for (std::size_t s = 0; s < out.size(); ++s) out[s] = static_cast<std::uint8_t>(out[s] | m[s]);
  }
  return out;
}

ActionMasks env_masks(const TaxiEnv& env, MaskKind k) { return taxi_masks(env.model(), k); }
ActionMasks env_masks(const WeatherEnv& env, MaskKind k) { return weather_masks(env.model(), k); }
ActionMasks env_masks(const WeatherBlindEnv& env, MaskKind k) { return weather_blind_masks(env.inner().model(), k); }

}  // namespace smarttaxi
