/// @file deep_plugin.hpp
/// The deep agents as a plugin: the CLI and the Python package list `dqn` and `double-dqn` with the
/// other algorithms but load them (the shared module smarttaxi-deep.so, on libtorch) only when one is asked for, since
/// linking libtorch costs every start of the program, whatever it does, 0.4 s of CPU and 166 MB
/// (docs/deep.md). The module holds its own copy of the core, with every symbol but its entry
/// point hidden, and hands the CLI the registry entries of its algorithms; both sides check that
/// they were built alike (registry_abi(): the version, the compiler, the sizes of what crosses).
#pragma once

namespace smarttaxi {

/// The deep algorithms (deep.hpp), as the registry lists them before they are loaded.
struct DeepAlgorithm {
  const char* name;
  const char* description;
};
inline constexpr DeepAlgorithm kDeepAlgorithms[] = {
    {"dqn", "DQN: a Q network trained from replay with a target network (Mnih et al. 2015)"},
    {"double-dqn", "Double DQN: DQN whose targets let the online net pick the action (van Hasselt et al. 2016)"},
};

/// The name of the entry point of the deep agents' plugin (src/deep/plugin/):
/// `const char* (const char* abi, void (*add)(const AlgorithmInfo&, void*), void* context)`; it
/// compares `abi` with its own registry_abi(), then calls `add` with each of kDeepAlgorithms'
/// registry entries, and returns nullptr, or the reason it refused.
inline constexpr const char* kDeepPluginEntry = "smarttaxi_deep_plugin_register";

/// Registers the deep algorithms' loader (register_algorithm_loader): the first lookup of
/// `dqn` or `double-dqn` loads the plugin. The plugin is the file $SMARTTAXI_DEEP_PLUGIN names,
/// else smarttaxi-deep.so in ../lib/smarttaxi/ or in the folder of the program (or shared
/// object) this library is linked into. Its absence or a plugin of another build is one
/// smarttaxi::Error at that lookup, saying so. Call once, at start.
void register_deep_plugin();

}  // namespace smarttaxi
