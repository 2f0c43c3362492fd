// Every env models the one env interface (environment.hpp), checked at compile time here, in the
// layer that sees every env (in src/env/ these checks made env depend on weather and metered).
#include "smarttaxi/environment.hpp"

#include "smarttaxi/metered.hpp"
#include "smarttaxi/weather.hpp"
#include "smarttaxi/world_env.hpp"

namespace smarttaxi {

static_assert(Environment<TaxiEnv> && StartSettable<TaxiEnv>);
static_assert(Environment<WeatherEnv> && !StartSettable<WeatherEnv>);
static_assert(Environment<WeatherBlindEnv>);
static_assert(Environment<WorldEnv> && !StartSettable<WorldEnv>);
static_assert(Environment<TabularEnv> && StartSettable<TabularEnv>);
static_assert(Environment<Metered<TaxiEnv>> && StartSettable<Metered<TaxiEnv>>);
static_assert(Environment<Metered<WeatherEnv>> && Environment<Metered<WeatherBlindEnv>>);

}  // namespace smarttaxi
