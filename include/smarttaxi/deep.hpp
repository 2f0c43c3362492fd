/// @file deep.hpp
/// The deep agents (library smarttaxi::deep, on libtorch; the core and its users never include
/// or link torch): DQN and Double DQN with dueling heads, n-step returns and prioritized replay
/// as options. They register in the core's algorithm registry at run time, so `train --algo dqn`,
/// compare, sweep, eval and play reach them through the one TrainingSession path.
///
/// A program that wants them links smarttaxi::deep and calls `register_deep_algorithms()` before
/// it trains (the CLI does at start, when built with Torch). No torch header appears here.
#pragma once

#include <string>

namespace smarttaxi {

/// Registers "dqn" and "double-dqn" (once: later calls do nothing) and sets libtorch to one
/// intra-op thread (the agents' runs are deterministic on one thread; docs/deep.md).
void register_deep_algorithms();

/// The libtorch version this library was built with, e.g. "1.13.1".
std::string torch_version();

}  // namespace smarttaxi
