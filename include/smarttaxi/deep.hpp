/// @file deep.hpp
/// The deep agents (library smarttaxi::deep, on libtorch; the core and its users never include
/// or link torch): DQN and Double DQN with dueling heads, n-step returns and prioritized replay
/// as options. They register in the core's algorithm registry at run time, so `train --algo dqn`,
/// compare, sweep, eval and play reach them through the one TrainingSession path.
///
/// A program that wants them links smarttaxi::deep and calls `register_deep_algorithms()` before
/// it trains (the CLI loads them as a plugin instead: deep_plugin.hpp). No torch header appears here.
#pragma once

#include <cstdint>
#include <string>
#include <string_view>

#include "smarttaxi/agents/config.hpp"
#include "smarttaxi/agents/qtable.hpp"
#include "smarttaxi/deep_plugin.hpp"
#include "smarttaxi/encoders.hpp"

namespace smarttaxi {

/// Registers kDeepAlgorithms (once: later calls do nothing) and sets libtorch to one intra-op
/// thread (the agents' runs are deterministic on one thread; docs/deep.md).
void register_deep_algorithms();

/// The libtorch version this library was built with, e.g. "1.13.1".
std::string torch_version();

/// The Q table of a saved network (a run folder's network.pt, torch's own archive) for every
/// observation of `encoder`, computed by libtorch's forward pass; `agent` is the run's agent config
/// (its hidden, layers, dueling and encoding). Throws smarttaxi::Error naming `what` for a file
/// that is damaged or holds another network.
QTable network_q_table(std::string_view bytes, const AgentConfig& agent, const ObservationEncoder& encoder,
                       std::uint32_t num_actions, const std::string& what);

}  // namespace smarttaxi
