// The entry point of the deep agents' plugin (smarttaxi-deep.so, kDeepPluginEntry in deep.hpp): it
// registers the deep algorithms in the plugin's own registry, then hands each entry to the
// program that loaded it, which registers a copy in its own. The entries' factories and the
// learners they make run the plugin's code.
#include "smarttaxi/agents/registry.hpp"
#include "smarttaxi/deep.hpp"
#include "smarttaxi/error.hpp"

extern "C" __attribute__((visibility("default"))) const char* smarttaxi_deep_plugin_register(
    const char* abi, void (*add)(const smarttaxi::AlgorithmInfo&, void*), void* context) {
  static std::string error;
  try {
    const std::string own = smarttaxi::registry_abi();
    if (abi == nullptr || own != abi) {
      error = "the deep agents plugin was built from other sources or with another compiler (" + own + ", the program " +
              (abi ? abi : "?") + "): rebuild both";
      return error.c_str();
    }
    smarttaxi::register_deep_algorithms();
    for (const smarttaxi::DeepAlgorithm& d : smarttaxi::kDeepAlgorithms) add(smarttaxi::find_algorithm(d.name), context);
    return nullptr;
  } catch (const std::exception& e) {
    error = e.what();
    return error.c_str();
  }
}
