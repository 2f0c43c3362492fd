// Smart Taxi as a library, through its installed CMake package and the core alone: the README's
// "Using the library" snippet, then a short training run (q-learning on Taxi-v3 with the tuned
// settings, 3000 episodes: about 60,000 steps, milliseconds) and the exact evaluation of its
// greedy policy from all 300 starts (the optimum is 7.93).
#include <smarttaxi/smarttaxi.hpp>

#include <exception>

#include <fmt/format.h>

int main() {
  try {
    // The README's snippet.
    smarttaxi::TaxiEnv env(smarttaxi::TaxiConfig{.version = smarttaxi::TaxiVersion::v4, .is_rainy = true});
    auto r = env.reset(smarttaxi::Seed(42));
    auto s = env.step(smarttaxi::kNorth);  // s.obs, s.reward, s.terminated, s.truncated, s.prob, s.action_mask
    fmt::print("reset(seed=42): obs {}\n", r.obs);
    fmt::print("step(North): obs {} reward {} terminated {} truncated {}\n", s.obs, s.reward, s.terminated,
               s.truncated);

    // A training run: q-learning on Taxi-v3 (the default env) with the tuned preset.
    smarttaxi::RunConfig config;
    const smarttaxi::Preset preset = smarttaxi::tuned_preset("q-learning", config.stochastic());
    config.agent = preset.agent;
    config.train = preset.train;
    config.train.episodes = 3000;
    smarttaxi::TrainingSession session(config);
    session.run(config.train.episodes);
    const smarttaxi::Assessment a =
        smarttaxi::assess_policy(config, session.mdp(), session.greedy(), /*sample_episodes=*/0);
    fmt::print("trained {} episodes of {} on {}\n", session.episodes_done(), config.agent.algo,
               config.env_id());
    fmt::print("exact return {:.17g} (optimum {:.17g}), optimal from {} of {} starts\n", a.exact_return, a.optimum,
               a.num_optimal, a.num_starts);
    return 0;
  } catch (const std::exception& e) {
    fmt::print(stderr, "consumer: {}\n", e.what());
    return 1;
  }
}
