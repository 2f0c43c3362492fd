/// @file weather_masks.hpp
/// The action masks of a kind (all, gym, study) for every env, by one rule
/// (docs/fares-and-weather.md, "Action masks"): Taxi's masks on Taxi; on the weather env, each
/// weather's own road map (a closed segment is a wall there, so the move across it does not change
/// the state and `gym` masks it); on the weather-blind view, an action is allowed in an
/// observation if it is allowed in some weather the env can be in (the agent cannot tell which map
/// applies). Training (TrainingSession: train, compare, sweep, bench weather) and evaluation of a
/// run folder use these, nothing else.
#pragma once

#include "smarttaxi/agents/config.hpp"
#include "smarttaxi/agents/masks.hpp"
#include "smarttaxi/env.hpp"
#include "smarttaxi/weather.hpp"

namespace smarttaxi {

/// The weathers the env can be in: those of positive initial probability (the fixed one if fixed)
/// and, when the weather changes per step, every weather the chain reaches from them.
PerWeather<bool> possible_weathers(const WeatherConfig& config);

/// Masks of kind `k` for the 1,500 weather states: block w is `taxi_masks` of weather w's own
/// map. For `gym`, entry s equals `model.action_mask(s)` (the env's info mask). Empty for `all`.
ActionMasks weather_masks(const WeatherModel& model, MaskKind k);

/// Masks of kind `k` for the 500 weather-blind observations: the union of the blocks of
/// `weather_masks` over `possible_weathers`. Empty for `all`.
ActionMasks weather_blind_masks(const WeatherModel& model, MaskKind k);

/// The masks of kind `k` for the observations of an env (empty = all actions): the one
/// definition, overloaded per env so that a variant of envs can be visited.
ActionMasks env_masks(const TaxiEnv& env, MaskKind k);
ActionMasks env_masks(const WeatherEnv& env, MaskKind k);
ActionMasks env_masks(const WeatherBlindEnv& env, MaskKind k);

}  // namespace smarttaxi
