/// @file tool.hpp
/// Umbrella header of the tool library (smarttaxi::tool, on top of the core): configs read from
/// TOML, run folders, batches, the store (SQLite), plots and pictures (gnuplot), progress lines,
/// atomic files. Includes the core's umbrella, smarttaxi/smarttaxi.hpp.
#pragma once

#include "smarttaxi/smarttaxi.hpp"

#include "smarttaxi/atomic_file.hpp"
#include "smarttaxi/batch.hpp"
#include "smarttaxi/fare_config.hpp"
#include "smarttaxi/picture.hpp"
#include "smarttaxi/plot.hpp"
#include "smarttaxi/progress.hpp"
#include "smarttaxi/run_config_read.hpp"
#include "smarttaxi/run_folder.hpp"
#include "smarttaxi/store.hpp"
#include "smarttaxi/toml_text.hpp"
