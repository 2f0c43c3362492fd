// Fuzz target: the run config TOML (apply_toml), as `smart-taxi train --config` and --resume read it.
#include "fuzz_common.hpp"
#include "smarttaxi/run_config_read.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace smarttaxi;
  RunConfig config;
  try {
    apply_toml(config, fuzz::as_text(data, size), "fuzz.toml");
  } catch (const Error& e) {
    fuzz::check_message(e);
    return 0;
  }
  // An accepted config is valid and round-trips through its TOML form unchanged.
  config.validate();
  const std::string once = to_toml(config);
  RunConfig again;
  apply_toml(again, once, "round-trip");
  fuzz::require(to_toml(again) == once, "to_toml(apply_toml(to_toml(c))) == to_toml(c)");
  (void)config.env_id();
  return 0;
}
