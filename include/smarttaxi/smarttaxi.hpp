/// @file smarttaxi.hpp
/// Umbrella header: everything public in Smart Taxi.
#pragma once

#include "smarttaxi/env.hpp"
#include "smarttaxi/error.hpp"
#include "smarttaxi/fare.hpp"
#include "smarttaxi/fare_config.hpp"
#include "smarttaxi/format.hpp"
#include "smarttaxi/ledger.hpp"
#include "smarttaxi/mdp.hpp"
#include "smarttaxi/render.hpp"
#include "smarttaxi/rng.hpp"
#include "smarttaxi/taxi.hpp"
#include "smarttaxi/weather.hpp"
