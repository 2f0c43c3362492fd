/// @file metered.hpp
/// An env that shows every step to a FareMeter: `Metered<Env>` wraps TaxiEnv, WeatherEnv or
/// WeatherBlindEnv and is an Environment itself, so training, sampling (`sample_return`) and
/// playing drive the meter the same way. The meter sees the taxi part of the state and the
/// weather during the step.
#pragma once

#include <concepts>
#include <cstdint>

#include "smarttaxi/env.hpp"
#include "smarttaxi/ledger.hpp"
#include "smarttaxi/weather.hpp"

namespace smarttaxi {

/// Taxi part (0..499) of an env's current state.
inline std::uint32_t metered_taxi_state(const TaxiEnv& e) { return e.state(); }
inline std::uint32_t metered_taxi_state(const WeatherEnv& e) { return e.taxi_state(); }
inline std::uint32_t metered_taxi_state(const WeatherBlindEnv& e) { return e.inner().taxi_state(); }
/// Weather of an env's current state (sunny for Taxi).
inline Weather metered_weather(const TaxiEnv&) { return Weather::sunny; }
inline Weather metered_weather(const WeatherEnv& e) { return e.weather(); }
inline Weather metered_weather(const WeatherBlindEnv& e) { return e.inner().weather(); }
/// Steps since the env's last reset.
inline int metered_elapsed(const TaxiEnv& e) { return e.elapsed_steps(); }
inline int metered_elapsed(const WeatherEnv& e) { return e.elapsed_steps(); }
inline int metered_elapsed(const WeatherBlindEnv& e) { return e.inner().elapsed_steps(); }
/// Weather index (0..2) of an env's current state, -1 for Taxi (no weather).
inline int metered_weather_index(const TaxiEnv&) { return -1; }
inline int metered_weather_index(const WeatherEnv& e) { return weather_index(e.weather()); }
inline int metered_weather_index(const WeatherBlindEnv& e) { return weather_index(e.inner().weather()); }

/// An env that shows every step to the fare meter (an Environment itself). Each reset begins a
/// meter episode (closing the previous one); call `meter.end_episode()` after the last episode.
template <class Env>
class Metered {
 public:
  /// Keeps references to `env` and `meter`, which must outlive the wrapper.
  Metered(Env& env, FareMeter& meter) : env_(env), meter_(meter) {}
  ResetResult reset(const Seed& seed) {
    meter_.begin_episode();
    const ResetResult r = env_.reset(seed);
    start_weather_ = metered_weather_index(env_);
    return r;
  }
  ResetResult reset() {
    meter_.begin_episode();
    const ResetResult r = env_.reset();
    start_weather_ = metered_weather_index(env_);
    return r;
  }
  /// Moves the episode just reset to start state s (envs with `set_start`: TaxiEnv).
  ResetResult set_start(std::uint32_t s)
    requires requires(Env& e) { e.set_start(s); }
  {
    return env_.set_start(s);
  }
  /// Weather at the start of the current episode (-1 without weather).
  int start_weather() const { return start_weather_; }
  StepResult step_unchecked(std::uint32_t a) {
    const std::uint32_t before = metered_taxi_state(env_);
    const Weather w = metered_weather(env_);
    const StepResult r = env_.step_unchecked(a);
    meter_.observe(before, a, metered_taxi_state(env_), r.terminated, w, metered_elapsed(env_));
    return r;
  }
  /// The direct path of the runner (runner.hpp's DirectEnv), for the Taxi env: the inner env's
  /// table, and each direct step shown to the meter as `step_unchecked` shows it.
  const TabularMdp* direct_table() const
    requires std::same_as<Env, TaxiEnv>
  {
    return env_.direct_table();
  }
  int time_limit() const
    requires std::same_as<Env, TaxiEnv>
  {
    return env_.time_limit();
  }
  void took_direct_steps(std::uint32_t s, std::uint32_t a, int n)
    requires std::same_as<Env, TaxiEnv>
  {
    env_.took_direct_steps(s, a, n);
  }
  /// The meter's counts for the direct steps of an episode from state s, which the runner keeps
  /// in its loop's locals: each direct step from s by a to `next`, `elapsed` steps into the
  /// episode, is shown with observe_direct(counts, ...), and end_direct(counts) adds what is left.
  FareMeter::DirectCounts begin_direct(std::uint32_t s) const
    requires std::same_as<Env, TaxiEnv>
  {
    return meter_.begin_direct(s);
  }
  void observe_direct(FareMeter::DirectCounts& c, std::uint32_t s, std::uint32_t a, std::uint32_t next,
                      bool terminated, int elapsed)
    requires std::same_as<Env, TaxiEnv>
  {
    meter_.observe_direct(c, s, a, next, terminated, elapsed);
  }
  void end_direct(FareMeter::DirectCounts& c)
    requires std::same_as<Env, TaxiEnv>
  {
    meter_.end_direct(c);
  }
  std::uint32_t num_states() const { return env_.num_states(); }
  std::uint32_t num_actions() const { return env_.num_actions(); }
  const TabularMdp& mdp() const { return env_.mdp(); }

 private:
  Env& env_;
  FareMeter& meter_;
  int start_weather_ = -1;
};

}  // namespace smarttaxi
