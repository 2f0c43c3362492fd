/// @file deep_plugin.hpp
/// The deep agents as a plugin: the CLI lists `dqn` and `double-dqn` with the other algorithms but
/// loads them (the shared module smarttaxi-deep.so, on libtorch) only when one is asked for, since
/// linking libtorch costs every start of the program, whatever it does, 0.4 s of CPU and 166 MB
/// (docs/deep.md). The module holds its own copy of the core, with every symbol but its entry
/// point hidden, and hands the CLI the registry entries of its algorithms; both sides check that
/// they were built alike (registry_abi(): the version, the compiler, the sizes of what crosses).
#pragma once

#include <string>

namespace smarttaxi {

/// Registers the deep algorithms' loader (register_algorithm_loader): the first lookup of
/// `dqn` or `double-dqn` loads the plugin. The plugin is the file $SMARTTAXI_DEEP_PLUGIN names,
/// else smarttaxi-deep.so in ../lib/smarttaxi/ or in the folder of the program (or shared
/// object) this library is linked into. Its absence or a plugin of another build is one
/// smarttaxi::Error at that lookup, saying so. Call once, at start.
void register_deep_plugin();

}  // namespace smarttaxi
