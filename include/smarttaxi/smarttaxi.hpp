/// @file smarttaxi.hpp
/// Umbrella header of the core library (smarttaxi::core): everything public in it. The tool's
/// headers (configs read from TOML, run folders, the store, plots) are in smarttaxi/tool.hpp.
#pragma once

#include "smarttaxi/agents.hpp"
#include "smarttaxi/assess.hpp"
#include "smarttaxi/binfile.hpp"
#include "smarttaxi/crc32.hpp"
#include "smarttaxi/env.hpp"
#include "smarttaxi/error.hpp"
#include "smarttaxi/fare.hpp"
#include "smarttaxi/fare_weather_toml.hpp"
#include "smarttaxi/format.hpp"
#include "smarttaxi/ledger.hpp"
#include "smarttaxi/mdp.hpp"
#include "smarttaxi/metered.hpp"
#include "smarttaxi/render.hpp"
#include "smarttaxi/rng.hpp"
#include "smarttaxi/rollout.hpp"
#include "smarttaxi/run_config.hpp"
#include "smarttaxi/session.hpp"
#include "smarttaxi/taxi.hpp"
#include "smarttaxi/weather.hpp"
