// Fuzz target: the rollout command stream (`smart-taxi rollout`). The first byte picks the env
// (v3/v4, rainy, fickle); the rest is the stream. Every row written is one CSV line of 8 fields,
// and obeys the env's rules: a reset row is step 0 with the state's own action mask; a step row
// counts the steps of its episode, is an outcome of the env's table from the previous row's state
// under its action (next state, reward, termination and probability; not with the fickle
// passenger, whose change lives outside the table), is truncated exactly at the time limit, and
// carries its new state's action mask.
#include <cstdlib>
#include <sstream>
#include <string>
#include <vector>

#include "fuzz_common.hpp"
#include "smarttaxi/env.hpp"
#include "smarttaxi/format.hpp"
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
  bool header = true;
  long long prev_obs = -1;
  long long prev_t = 0;
  while (pos < csv.size()) {
    const std::size_t end = csv.find('\n', pos);
    fuzz::require(end != std::string::npos, "every row ends with a newline");
    std::size_t commas = 0;
    for (std::size_t i = pos; i < end; ++i) commas += csv[i] == ',';
    fuzz::require(commas == 7, "every row has 8 fields");
    const std::string row = csv.substr(pos, end - pos);
    pos = end + 1;
    if (header) {
      header = false;
      continue;
    }
    std::vector<std::string> f;
    std::size_t b = 0;
    for (;;) {
      const std::size_t c = row.find(',', b);
      f.push_back(row.substr(b, c == std::string::npos ? std::string::npos : c - b));
      if (c == std::string::npos) break;
      b = c + 1;
    }
    const long long t = std::strtoll(f[0].c_str(), nullptr, 10);
    const long long action = std::strtoll(f[1].c_str(), nullptr, 10);
    const long long obs = std::strtoll(f[2].c_str(), nullptr, 10);
    const double reward = std::strtod(f[3].c_str(), nullptr);
    const bool terminated = f[4] == "1";
    const bool truncated = f[5] == "1";
    const double prob = std::strtod(f[6].c_str(), nullptr);
    fuzz::require(obs >= 0 && obs < static_cast<long long>(env.num_states()), "obs is a state");
    const auto s2 = static_cast<std::uint32_t>(obs);
    fuzz::require(f[7] == mask_string(env.model().action_mask(s2)), "the mask is the new state's action mask");
    if (action == -1) {  // a reset
      fuzz::require(t == 0 && reward == 0 && !terminated && !truncated, "a reset row is step 0 without reward");
    } else {
      fuzz::require(action >= 0 && action < 6, "an action of the env");
      fuzz::require(prev_obs >= 0, "a step follows a reset");
      fuzz::require(t == prev_t + 1, "a step counts the steps of its episode");
      if (config.max_episode_steps > 0) {
        fuzz::require(truncated == (t >= config.max_episode_steps), "truncated exactly at the time limit");
      } else {
        fuzz::require(!truncated, "no time limit, no truncation");
      }
      if (!config.fickle_passenger) {
        bool found = false;
        for (const Outcome& o : env.mdp().at(static_cast<std::uint32_t>(prev_obs), static_cast<std::uint32_t>(action))) {
          found = found || (o.next == s2 && o.reward == reward && o.terminated == terminated && o.prob == prob);
        }
        fuzz::require(found, "a step is an outcome of the env's table");
      }
    }
    prev_obs = obs;
    prev_t = t;
  }
  return 0;
}
