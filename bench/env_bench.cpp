// Environment step throughput: random actions from a fast generator, auto-reset on
// termination or truncation, Gymnasium-exact env.
#include <benchmark/benchmark.h>

#include "smarttaxi/env.hpp"

namespace {

void run_env_steps(benchmark::State& state, const smarttaxi::TaxiConfig& config) {
  smarttaxi::TaxiEnv env(config);
  smarttaxi::FastRng actions(123);
  env.reset(smarttaxi::Seed(0));
  std::uint64_t sum = 0;
  for (auto _ : state) {
    for (int i = 0; i < 1024; ++i) {
      const auto r = env.step_unchecked(actions.below(6));
      sum += r.obs;
      if (r.terminated || r.truncated) env.reset();
    }
  }
  benchmark::DoNotOptimize(sum);
  state.SetItemsProcessed(static_cast<std::int64_t>(state.iterations()) * 1024);
}

void BM_EnvStep_Default(benchmark::State& state) { run_env_steps(state, {}); }
void BM_EnvStep_Rainy(benchmark::State& state) {
  smarttaxi::TaxiConfig c;
  c.is_rainy = true;
  run_env_steps(state, c);
}

BENCHMARK(BM_EnvStep_Default);
BENCHMARK(BM_EnvStep_Rainy);

}  // namespace

BENCHMARK_MAIN();
