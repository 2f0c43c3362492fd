/// @file start_order.hpp
/// Where the episodes of `train` (runner.hpp) start.
#pragma once

#include <cstdint>

namespace smarttaxi {

/// Where training episodes start.
enum class StartOrder : std::uint8_t {
  env,       ///< the env's own reset: Gymnasium's draw from the initial distribution
  shuffled,  ///< stratified starts: after the env's reset (its generator advances as usual) the
             ///< episode is moved to the next state of a shuffled cycle through all start states,
             ///< so each start begins one episode in every cycle (a form of exploring starts,
             ///< S&B §5.3). Needs an env with `set_start` (TaxiEnv, TabularEnv, Metered<TaxiEnv>).
};

}  // namespace smarttaxi
