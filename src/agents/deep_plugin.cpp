// The deep agents' loader (smarttaxi/deep_plugin.hpp): dlopen of smarttaxi-deep.so on first use.
#include "smarttaxi/deep_plugin.hpp"

#include <dlfcn.h>

#include <cstdlib>
#include <filesystem>
#include <string>
#include <vector>

#include <fmt/format.h>

#include "smarttaxi/agents/registry.hpp"
#include "smarttaxi/error.hpp"

namespace smarttaxi {

namespace {

std::string deep_names() {
  std::string s;
  for (const DeepAlgorithm& d : kDeepAlgorithms) s += (s.empty() ? "" : ", ") + std::string(d.name);
  return s;
}

// Where the plugin may be: $SMARTTAXI_DEEP_PLUGIN, else next to the binary holding this code.
std::vector<std::filesystem::path> candidates() {
  if (const char* env = std::getenv("SMARTTAXI_DEEP_PLUGIN"); env != nullptr && *env != '\0') return {env};
  Dl_info info{};
  if (dladdr(reinterpret_cast<void*>(&register_deep_plugin), &info) == 0 || info.dli_fname == nullptr) return {};
  std::error_code ec;
  std::filesystem::path self = std::filesystem::canonical("/proc/self/exe", ec);
  // dli_fname is the shared object's path, or the program's name as started for the program.
  if (const std::filesystem::path so = info.dli_fname; so.is_absolute() && so.extension() == ".so") self = so;
  const std::filesystem::path dir = self.parent_path();
  return {dir / ".." / "lib" / "smarttaxi" / "smarttaxi-deep.so", dir / "smarttaxi-deep.so"};
}

void add_entry(const AlgorithmInfo& info, void*) { register_algorithm(info); }

void load_deep_plugin() {
  const std::vector<std::filesystem::path> paths = candidates();
  const std::filesystem::path* found = nullptr;
  for (const std::filesystem::path& p : paths) {
    std::error_code ec;
    if (std::filesystem::is_regular_file(p, ec)) {
      found = &p;
      break;
    }
  }
  if (found == nullptr) {
    throw Error(fmt::format("{} need the deep agents plugin, which is not at {}: it is built where libtorch is "
                            "installed (apt-get install libtorch-dev, then build again), or set SMARTTAXI_DEEP_PLUGIN",
                            deep_names(), paths.empty() ? std::string("?") : paths.front().lexically_normal().string()));
  }
  void* handle = dlopen(found->c_str(), RTLD_NOW | RTLD_LOCAL);
  if (handle == nullptr) throw Error(fmt::format("cannot load the deep agents plugin {}: {}", found->string(), dlerror()));
  using Entry = const char* (*)(const char*, void (*)(const AlgorithmInfo&, void*), void*);
  const auto entry = reinterpret_cast<Entry>(dlsym(handle, kDeepPluginEntry));
  if (entry == nullptr) throw Error(fmt::format("{} is not the deep agents plugin (no {})", found->string(), kDeepPluginEntry));
  const std::string abi = registry_abi();
  if (const char* err = entry(abi.c_str(), &add_entry, nullptr)) throw Error(fmt::format("{}: {}", found->string(), err));
  // The plugin stays loaded: the registry's entries and the learners they make run its code.
}

}  // namespace

void register_deep_plugin() {
  std::vector<AlgorithmStub> stubs;
  for (const DeepAlgorithm& d : kDeepAlgorithms) {
    stubs.push_back({d.name, std::string(d.description) + " [libtorch plugin, loaded on use]", AlgoKind::learning});
  }
  register_algorithm_loader(std::move(stubs), &load_deep_plugin);
}

}  // namespace smarttaxi
