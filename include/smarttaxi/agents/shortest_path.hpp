/// @file shortest_path.hpp
/// The "non-RL" baseline: breadth-first search on the Taxi map. Drive the shortest way to the
/// passenger, pick up, drive the shortest way to the destination, drop off. Taxi-specific.
#pragma once

#include "smarttaxi/agents/qtable.hpp"
#include "smarttaxi/taxi.hpp"

namespace smarttaxi {

/// The BFS policy for every state of `model`'s map: Pickup on the waiting passenger's cell,
/// Dropoff aboard on the destination, else the lowest-index move that decreases the BFS distance
/// (through open separators) to the target cell. On the deterministic table it is optimal from
/// every start.
Policy shortest_path_policy(const TaxiModel& model);

}  // namespace smarttaxi
