// What the binding files of smarttaxi._core share.
#pragma once

#include <cstdint>
#include <string>

#include "smarttaxi/taxi.hpp"

namespace smarttaxi::python {

/// The TaxiConfig of the Python constructors' arguments, validated (smarttaxi::Error otherwise).
TaxiConfig taxi_config(const std::string& version, bool is_rainy, bool fickle, double rainy_probability,
                       double fickle_probability, int max_episode_steps);

/// An action mask (bit a = action a) as Gymnasium's info["action_mask"] row: 6 int8 of 0/1.
inline void write_mask_row(std::int8_t* row, std::uint8_t mask) {
  for (unsigned a = 0; a < 6; ++a) row[a] = static_cast<std::int8_t>((mask >> a) & 1U);
}

}  // namespace smarttaxi::python
