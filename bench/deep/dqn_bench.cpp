// Training throughput of the DQN agents through the one training path (TrainingSession on
// Taxi-v3): env steps per second of collection (acting with the online net, ε-greedy) plus one
// gradient update of a batch every `train_every` env steps, on one thread. The counters say what
// was measured: env_steps/s and updates/s over the timed episodes (the replay is filled with
// `learning_starts` steps before timing starts).
#include <benchmark/benchmark.h>

#include <string>

#include "smarttaxi/agents/presets.hpp"
#include "smarttaxi/deep.hpp"
#include "smarttaxi/session.hpp"

namespace {

using smarttaxi::RunConfig;

RunConfig config(const char* algo) {
  smarttaxi::register_deep_algorithms();
  RunConfig c;
  const smarttaxi::Preset p = smarttaxi::tuned_preset(algo);
  c.agent = p.agent;
  c.train = p.train;
  c.train.episodes = 100'000'000;
  c.agent.epsilon = smarttaxi::Schedule::constant(0.1);
  return c;
}

// state.range(0): env steps per update (train_every; 0 = collection only, no updates);
// range(1): 1 = dueling head; range(2): hidden units.
void run(benchmark::State& state, const char* algo) {
  RunConfig c = config(algo);
  const auto every = state.range(0);
  c.agent.params["train_every"] = every > 0 ? static_cast<double>(every) : 1e6;
  c.agent.params["dueling"] = static_cast<double>(state.range(1));
  c.agent.params["hidden"] = static_cast<double>(state.range(2));
  smarttaxi::TrainingSession s(c);
  while (s.stats().steps() < 1000) s.run(1);  // learning_starts: the replay holds a batch
  const std::int64_t steps0 = s.stats().steps();
  for (auto _ : state) s.run(1);
  const auto steps = static_cast<double>(s.stats().steps() - steps0);
  state.counters["env_steps/s"] = benchmark::Counter(steps, benchmark::Counter::kIsRate);
  state.counters["updates/s"] = benchmark::Counter(every > 0 ? steps / static_cast<double>(every) : 0,
                                                   benchmark::Counter::kIsRate);
}

void BM_Dqn(benchmark::State& state) { run(state, "dqn"); }
void BM_DoubleDqn(benchmark::State& state) { run(state, "double-dqn"); }

// {train_every, dueling, hidden}: the tuned preset (4, 0, 64); collection alone; a dueling head;
// a wider net.
BENCHMARK(BM_Dqn)->Args({4, 0, 64})->Args({0, 0, 64})->Args({4, 1, 64})->Args({4, 0, 256})->Unit(benchmark::kMillisecond)->MinTime(3.0);
BENCHMARK(BM_DoubleDqn)->Args({4, 0, 64})->Unit(benchmark::kMillisecond)->MinTime(3.0);

}  // namespace

BENCHMARK_MAIN();
