// Training throughput: env steps per second of the episode runner with SARSA, Expected SARSA,
// Q-learning, Double Q-learning and Dyna-Q (50 planning updates per step) on the default Taxi-v3
// table, one core, and of a minimal hand-written SARSA loop on the same table as the reference
// for what this machine can do; of K SARSA learners interleaved on one core
// (BM_TrainBatch_Sarsa); and of the whole `train` path for Q-learning (BM_Train_QLearning_Run)
// and of its session's loop alone (BM_Train_QLearning_Session); of a fresh Dyna-Q run as compare
// trains it (BM_Train_DynaQ50_Fresh) and of one run of the README's sweep (BM_Batch_SweepRun).
#include <benchmark/benchmark.h>
#include <stdlib.h>

#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include "smarttaxi/agents.hpp"
#include "smarttaxi/batch.hpp"
#include "smarttaxi/run_folder.hpp"
#include "smarttaxi/session.hpp"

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

// An algorithm's tuned preset at the settings of BM_Train_QLearning and BM_Train_MinimalSarsa
// (α 0.1, γ 0.99, ε 0.1, Q0 0), so the cases compare: ε stays on so episodes stay varied.
AgentConfig reference_config(const char* algo) {
  AgentConfig c = tuned_preset(algo).agent;
  c.epsilon = Schedule::constant(0.1);
  c.alpha = Schedule::constant(0.1);
  c.gamma = 0.99;
  c.initial_q = 0;
  return c;
}
void BM_Train_Sarsa(benchmark::State& state) { run_training<SarsaAgent>(state, reference_config("sarsa"), 100); }
// Expected SARSA and Double Q-learning at the same settings.
void BM_Train_ExpectedSarsa(benchmark::State& state) {
  run_training<ExpectedSarsaAgent>(state, reference_config("expected-sarsa"), 100);
}
void BM_Train_DoubleQ(benchmark::State& state) {
  run_training<DoubleQAgent>(state, reference_config("double-q"), 100);
}

// state.range(0) independent SARSA learners (BM_Train_Sarsa's settings, env seeds and agent
// seeds 0..K-1) trained by train_interleaved on one core, 100 episodes each per iteration,
// state.range(1) of them interleaved (0: the default, kInterleavedLanes); items/s is the
// aggregate env steps/s. /16/0 is the batch case; /16/4 and /16/16 measure the choice.
void BM_TrainBatch_Sarsa(benchmark::State& state) {
  const auto k = static_cast<std::size_t>(state.range(0));
  const AgentConfig c = reference_config("sarsa");
  // One model for all envs, as the tool's batches share it (make_run_taxi_model).
  const TaxiModelPtr model = make_taxi_model(TaxiConfig{});
  std::vector<TaxiEnv> envs;
  envs.reserve(k);
  for (std::size_t i = 0; i < k; ++i) envs.emplace_back(model);
  const ActionMasks masks = gym_masks(envs[0].model());
  std::vector<SarsaAgent> agents;
  agents.reserve(k);
  std::vector<TrainJob<TaxiEnv, SarsaAgent>> jobs(k);
  for (std::size_t i = 0; i < k; ++i) {
    agents.emplace_back(envs[i].num_states(), envs[i].num_actions(), c, masks, masks, i);
    jobs[i].env = &envs[i];
    jobs[i].agent = &agents[i];
    jobs[i].options.episodes = 100;
    jobs[i].options.env_seed = Seed(i);
    jobs[i].options.agent_seed = i;
  }
  std::int64_t steps = 0;
  for (auto _ : state) {
    train_interleaved(std::span(jobs), state.range(1) == 0 ? kInterleavedLanes : static_cast<std::size_t>(state.range(1)));
    for (auto& j : jobs) {
      steps += j.summary.steps;
      j.options.env_seed.reset();  // keep the generators running across iterations
      j.options.agent_seed.reset();
    }
  }
  benchmark::DoNotOptimize(agents[0].q().values().data());
  state.SetItemsProcessed(steps);
}

void BM_Train_SarsaTuned(benchmark::State& state) {
  run_training<SarsaAgent>(state, tuned_preset("sarsa").agent, 100);
}

void BM_Train_QLearning(benchmark::State& state) {
  run_training<QLearningAgent>(state, tuned_preset("q-learning").agent, 100);
}

// The whole path of `smart-taxi train --algo q-learning` (the tuned preset on Taxi-v3) after its
// setup, 100 episodes per iteration as BM_Train_QLearning: the TrainingSession with its records
// (metrics and trips rows appended to the run's logs in a real folder under /tmp), the
// first-optimal tracking (checked after every episode until the greedy policy is exactly
// optimal) with the exact learning curve of metrics.csv, and a checkpoint every 100 episodes (durable every RunWriter::kDurableEvery); the
// argument is --checkpoint-every (/0: no checkpoints, what they cost).
void BM_Train_QLearning_Run(benchmark::State& state) {
  RunConfig c;
  const Preset p = tuned_preset("q-learning");
  c.agent = p.agent;
  c.train = p.train;
  c.train.episodes = 1'000'000'000;  // never finishes here
  c.checkpoint_every = state.range(0);
  std::string templ = (std::filesystem::temp_directory_path() / "smarttaxi-bench-XXXXXX").string();
  if (mkdtemp(templ.data()) == nullptr) {
    state.SkipWithError("cannot make a folder under /tmp");
    return;
  }
  const std::filesystem::path dir = templ;
  {
    TrainingSession session(c);
    session.track_first_optimal(1);
    session.track_exact_curve();
    RunWriter writer = RunWriter::start(dir);
    for (auto _ : state) writer.train(session, 100);
    benchmark::DoNotOptimize(session.q().values().data());
    state.SetItemsProcessed(session.stats().steps());
    state.counters["first_optimal_episode"] = static_cast<double>(session.first_optimal_episode());
  }
  std::error_code ec;
  std::filesystem::remove_all(dir, ec);
}

// The session's own training loop, what BM_Train_QLearning_Run costs without its records: the
// tuned Q-learning preset through TrainingSession::run (the agent behind the registry's Learner,
// every step shown to the fare meter), no callback, no first-optimal tracking, no logs or
// checkpoints. BM_Train_QLearning_Session / BM_Train_QLearning is what the session's loop costs;
// BM_Train_QLearning_Run / BM_Train_QLearning_Session what the records cost.
void BM_Train_QLearning_Session(benchmark::State& state) {
  RunConfig c;
  const Preset p = tuned_preset("q-learning");
  c.agent = p.agent;
  c.train = p.train;
  c.train.episodes = 1'000'000'000;
  TrainingSession session(c);
  for (auto _ : state) session.run(100);
  benchmark::DoNotOptimize(session.q().values().data());
  state.SetItemsProcessed(session.stats().steps());
}

// One run of the README's 800-run sweep at a time, as `sweep` runs it (run_batch on one thread,
// without a store): the paper preset (SARSA, ε 0.1 ×decay per episode, 1000 episodes cut at 30
// steps) with the first-optimal check after every episode, iteration i taking grid point i mod 80
// of α {0.1, 0.3, 0.5, 0.7, 0.9} × γ {0.9, 0.95, 0.99, 1} × ε-decay {0.9, 0.95, 0.99, 0.999}
// and seed (i / 80) mod 10. Items/s are the runs' env steps per second: what a sweep worker does
// between store writes.
void BM_Batch_SweepRun(benchmark::State& state) {
  const double alphas[] = {0.1, 0.3, 0.5, 0.7, 0.9};
  const double gammas[] = {0.9, 0.95, 0.99, 1.0};
  const double decays[] = {0.9, 0.95, 0.99, 0.999};
  const Preset p = paper_preset("sarsa");
  BatchOptions o;
  o.jobs = 1;
  std::int64_t steps = 0;
  std::int64_t i = 0;
  std::vector<BatchRun> runs(1);
  for (auto _ : state) {
    RunConfig& c = runs[0].config;
    c = RunConfig();
    c.preset = p.name;
    c.agent = p.agent;
    c.train = p.train;
    const std::int64_t point = i % 80;
    c.agent.alpha = Schedule::constant(alphas[point / 16]);
    c.agent.gamma = gammas[(point / 4) % 4];
    c.agent.epsilon = Schedule::exponential(0.1, decays[point % 4], 0.0);
    c.train.env_seed = static_cast<std::uint64_t>((i / 80) % 10);
    c.train.agent_seed = c.train.env_seed;
    runs[0].name = "bench";
    steps += run_batch(runs, o, nullptr).at(0).total_steps;
    ++i;
  }
  state.SetItemsProcessed(steps);
}

void BM_Train_DynaQ50(benchmark::State& state) {
  AgentConfig c = tuned_preset("dyna-q").agent;
  c.planning_steps = 50;
  run_training<DynaQAgent>(state, c, 10);
}

// Dyna-Q's tuned preset as a compare run trains it: a fresh agent each iteration, 1000 episodes
// from Q0 = 20 (BM_Train_DynaQ50 runs one agent on and on, whose long-trained rows and masks
// come in patterns the branch predictor learns; a fresh run's do not).
void BM_Train_DynaQ50_Fresh(benchmark::State& state) {
  const AgentConfig c = tuned_preset("dyna-q").agent;
  TaxiEnv env;
  const ActionMasks masks = gym_masks(env.model());
  std::int64_t steps = 0;
  std::uint64_t seed = 0;
  for (auto _ : state) {
    DynaQAgent agent(env.num_states(), env.num_actions(), c, masks, masks, seed);
    TrainOptions o;
    o.episodes = 1000;
    o.env_seed = Seed(seed);
    o.agent_seed = seed;
    ++seed;
    steps += train(env, agent, o).steps;
  }
  state.SetItemsProcessed(steps);
}

// The reference the issue compares with: a minimal hand-written SARSA loop on the same table
// (next state, reward and termination in flat arrays, Q0 = 0, α 0.1, γ 0.99, ε 0.1 over all six
// actions, argmax over all six, a uniform start among the 300 from a SplitMix64 draw, the
// 200-step limit) with none of the runner's work: no Gymnasium generator, masks, episode records
// or callbacks. BM_Train_Sarsa / BM_Train_MinimalSarsa on one machine is what the runner costs.
void BM_Train_MinimalSarsa(benchmark::State& state) {
  const TaxiEnv env;
  const TabularMdp& m = env.mdp();
  const std::size_t n = static_cast<std::size_t>(m.num_states) * m.num_actions;
  std::vector<std::uint32_t> next(n);
  std::vector<double> reward(n);
  std::vector<std::uint8_t> done(n);
  for (std::size_t k = 0; k < n; ++k) {
    const Outcome& o = m.outcomes[m.begin[k]];
    next[k] = o.next;
    reward[k] = o.reward;
    done[k] = o.terminated ? 1 : 0;
  }
  const std::vector<std::uint32_t> starts = m.start_states();
  std::vector<double> q(n, 0.0);
  std::uint64_t rng = 1;
  const double alpha = 0.1;
  const double gamma = 0.99;
  const auto explore_below = static_cast<std::uint64_t>(0.1 * 0x1p53);
  const auto argmax = [&](std::uint32_t s) {
    const double* row = q.data() + static_cast<std::size_t>(s) * 6;
    std::uint32_t best = 0;
    for (std::uint32_t a = 1; a < 6; ++a) best = row[a] > row[best] ? a : best;
    return best;
  };
  std::int64_t steps = 0;
  for (auto _ : state) {
    for (int ep = 0; ep < 100; ++ep) {
      std::uint32_t s = starts[((splitmix64(rng) >> 32) * starts.size()) >> 32];
      std::uint32_t a = argmax(s);
      for (int t = 0; t < 200; ++t) {
        const std::uint32_t k = s * 6 + a;
        const std::uint32_t s2 = next[k];
        ++steps;
        const std::uint32_t a2 = (splitmix64(rng) >> 11) < explore_below
                                     ? static_cast<std::uint32_t>(((splitmix64(rng) >> 32) * 6) >> 32)
                                     : argmax(s2);
        const double target = done[k] != 0 ? reward[k] : reward[k] + gamma * q[s2 * 6 + a2];
        q[k] += alpha * (target - q[k]);
        if (done[k] != 0) break;
        s = s2;
        a = a2;
      }
    }
  }
  benchmark::DoNotOptimize(q.data());
  state.SetItemsProcessed(steps);
}

BENCHMARK(BM_Train_Sarsa);
BENCHMARK(BM_Train_SarsaTuned);
BENCHMARK(BM_Train_MinimalSarsa);
BENCHMARK(BM_Train_QLearning);
BENCHMARK(BM_Train_ExpectedSarsa);
BENCHMARK(BM_Train_DoubleQ);
BENCHMARK(BM_TrainBatch_Sarsa)->Args({16, 0})->Args({16, 4})->Args({16, 16});
BENCHMARK(BM_Train_QLearning_Run)->Arg(100)->Arg(0);
BENCHMARK(BM_Train_QLearning_Session);
BENCHMARK(BM_Train_DynaQ50);
BENCHMARK(BM_Train_DynaQ50_Fresh);
BENCHMARK(BM_Batch_SweepRun);

}  // namespace
