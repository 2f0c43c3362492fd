/// @file agents.hpp
/// Umbrella header of the agents: tabular learners, model-based learners, planners, exact
/// evaluation and presets.
#pragma once

#include "smarttaxi/agents/config.hpp"
#include "smarttaxi/agents/dyna.hpp"
#include "smarttaxi/agents/evaluate.hpp"
#include "smarttaxi/agents/explore.hpp"
#include "smarttaxi/agents/masks.hpp"
#include "smarttaxi/agents/planning.hpp"
#include "smarttaxi/agents/presets.hpp"
#include "smarttaxi/agents/qtable.hpp"
#include "smarttaxi/agents/runner.hpp"
#include "smarttaxi/agents/schedule.hpp"
#include "smarttaxi/agents/shortest_path.hpp"
#include "smarttaxi/agents/tabular.hpp"
