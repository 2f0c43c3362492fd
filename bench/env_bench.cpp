// Environment step throughput: random actions from a fast generator, auto-reset on
// termination or truncation, Gymnasium-exact env.
#include <benchmark/benchmark.h>

#include <memory>
#include <utility>

#include "smarttaxi/env.hpp"
#include "smarttaxi/taxi.hpp"

namespace {

void run_env_steps(benchmark::State& state, smarttaxi::TaxiModelPtr model) {
  smarttaxi::TaxiEnv env(std::move(model));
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

void run_env_steps(benchmark::State& state, const smarttaxi::TaxiConfig& config) {
  run_env_steps(state, smarttaxi::make_taxi_model(config));
}

void BM_EnvStep_Default(benchmark::State& state) { run_env_steps(state, smarttaxi::TaxiConfig{}); }
void BM_EnvStep_Rainy(benchmark::State& state) {
  smarttaxi::TaxiConfig c;
  c.is_rainy = true;
  run_env_steps(state, c);
}
// The 10x10 Taxi (7,200 states, one passenger) beside the 5x5 one (issue 15: >= 0.5x its rate).
void BM_EnvStep_Taxi10x10(benchmark::State& state) {
  run_env_steps(state, std::make_shared<const smarttaxi::TaxiModel>(smarttaxi::TaxiConfig{},
                                                                    smarttaxi::TaxiMap::taxi10x10()));
}
// Two passengers on the 10x10 map: 640,000 states, a 123 MB table.
void BM_EnvStep_Taxi10x10_2(benchmark::State& state) {
  static const smarttaxi::TaxiModelPtr model = std::make_shared<const smarttaxi::TaxiModel>(
      smarttaxi::TaxiConfig{}, smarttaxi::TaxiMap::taxi10x10(), 2);
  run_env_steps(state, model);
}

BENCHMARK(BM_EnvStep_Default);
BENCHMARK(BM_EnvStep_Rainy);
BENCHMARK(BM_EnvStep_Taxi10x10);
BENCHMARK(BM_EnvStep_Taxi10x10_2);

}  // namespace

BENCHMARK_MAIN();
