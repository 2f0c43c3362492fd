// Fuzz target: the rollout command stream (`smart-taxi rollout`). The first byte picks the env
// (v3/v4, rainy, fickle); the rest is the stream. Every row written is one CSV line of 8 fields.
#include <sstream>

#include "fuzz_common.hpp"
#include "smarttaxi/env.hpp"
#include "smarttaxi/rng.hpp"
#include "smarttaxi/rollout.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace smarttaxi;
  if (size == 0) return 0;
  TaxiConfig config;
  config.version = (data[0] & 1) ? TaxiVersion::v4 : TaxiVersion::v3;
  config.is_rainy = (data[0] & 2) != 0;
  config.fickle_passenger = (data[0] & 4) != 0;
  config.max_episode_steps = (data[0] & 8) ? 0 : 200;
  TaxiEnv env(config);
  // A reset without a seed draws on a fixed generator, not OS entropy, so that an input runs the
  // same way every time (CI's fuzz stage replays the same inputs); a step before any reset is
  // still refused.
  TaxiEnv::Snapshot fixed = env.snapshot();
  fixed.rng = Pcg64(Seed(0)).get_state();
  fixed.has_rng = true;
  env.restore(fixed);
  std::istringstream in(std::string(fuzz::as_text(data + 1, size - 1)));
  std::ostringstream out;
  try {
    run_rollout(env, in, out);
  } catch (const Error& e) {
    fuzz::check_message(e);
  }
  const std::string csv = out.str();
  fuzz::require(csv.starts_with(kRolloutHeader), "output starts with the header");
  std::size_t pos = 0;
  while (pos < csv.size()) {
    const std::size_t end = csv.find('\n', pos);
    fuzz::require(end != std::string::npos, "every row ends with a newline");
    std::size_t commas = 0;
    for (std::size_t i = pos; i < end; ++i) commas += csv[i] == ',';
    fuzz::require(commas == 7, "every row has 8 fields");
    pos = end + 1;
  }
  return 0;
}
