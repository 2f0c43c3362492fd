// Training throughput: env steps per second of the episode runner with SARSA, Q-learning and
// Dyna-Q (50 planning updates per step) on the default Taxi-v3 table, one core.
#include <benchmark/benchmark.h>

#include "smarttaxi/agents.hpp"

namespace {

using namespace smarttaxi;

template <class Agent>
void run_training(benchmark::State& state, AgentConfig cfg, std::int64_t episodes_per_iter) {
  TaxiEnv env;
  const ActionMasks masks = gym_masks(env.model());
  Agent agent(env.num_states(), env.num_actions(), cfg, masks, masks, 1);
  TrainOptions o;
  o.episodes = episodes_per_iter;
  std::int64_t steps = 0;
  bool first = true;
  for (auto _ : state) {
    if (!first) o.env_seed.reset();  // keep the env generator running across iterations
    first = false;
    steps += train(env, agent, o).steps;
  }
  benchmark::DoNotOptimize(agent.q().values().data());
  state.SetItemsProcessed(steps);
}

void BM_Train_Sarsa(benchmark::State& state) {
  AgentConfig c = tuned_preset(Algo::sarsa).agent;
  c.epsilon = Schedule::constant(0.1);  // keep exploring so episodes stay varied
  c.alpha = Schedule::constant(0.1);
  c.initial_q = 0;
  run_training<SarsaAgent>(state, c, 100);
}

void BM_Train_QLearning(benchmark::State& state) {
  run_training<QLearningAgent>(state, tuned_preset(Algo::q_learning).agent, 100);
}

void BM_Train_DynaQ50(benchmark::State& state) {
  AgentConfig c = tuned_preset(Algo::dyna_q).agent;
  c.planning_steps = 50;
  run_training<DynaQAgent>(state, c, 10);
}

BENCHMARK(BM_Train_Sarsa);
BENCHMARK(BM_Train_QLearning);
BENCHMARK(BM_Train_DynaQ50);

}  // namespace
