// What the binding files of smarttaxi._core share.
#pragma once

#include <string>

#include "smarttaxi/taxi.hpp"

namespace smarttaxi::python {

/// The TaxiConfig of the Python constructors' arguments, validated (smarttaxi::Error otherwise).
TaxiConfig taxi_config(const std::string& version, bool is_rainy, bool fickle, double rainy_probability,
                       double fickle_probability, int max_episode_steps);

}  // namespace smarttaxi::python
