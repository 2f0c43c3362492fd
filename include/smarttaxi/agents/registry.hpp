/// @file registry.hpp
/// The algorithm registry: every algorithm the tool knows, by name. An entry holds a one-line
/// description, its kind (learning agent, planner, heuristic), the parameters it reads (name,
/// help, default, range), its tuned preset (deterministic and stochastic envs), and either a
/// factory for the session's learner (learning agents) or a `solve` function (planners and
/// heuristics). `train`, `compare`, `sweep`, `solve`, `bench learning`, TOML validation and the
/// help texts read it; adding an algorithm is one new file plus one entry
/// (docs/adding-an-algorithm.md).
///
/// Type erasure sits at the episode boundary: a `Learner` is one virtual call per batch of
/// episodes, inside which the templated runner (runner.hpp's `train`) inlines the env step and
/// the agent update into one loop, with no virtual call per step.
#pragma once

#include <cstdint>
#include <functional>
#include <limits>
#include <memory>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "smarttaxi/agents/config.hpp"
#include "smarttaxi/agents/explore.hpp"
#include "smarttaxi/agents/greedy_tracker.hpp"
#include "smarttaxi/agents/planning.hpp"
#include "smarttaxi/agents/qtable.hpp"
#include "smarttaxi/agents/runner.hpp"
#include "smarttaxi/binfile.hpp"
#include "smarttaxi/encoders.hpp"
#include "smarttaxi/metered.hpp"
#include "smarttaxi/taxi.hpp"
#include "smarttaxi/world_env.hpp"

namespace smarttaxi {

struct Preset;  // presets.hpp

/// What an algorithm is.
enum class AlgoKind : std::uint8_t {
  learning,   ///< learns from episodes (train, compare, sweep): a TrainingSession
  planner,    ///< computes its policy from the known table (solve)
  heuristic,  ///< a fixed, non-RL policy (solve)
};
/// "learning agent" / "planner" / "heuristic".
const char* algo_kind_name(AlgoKind k);

/// One parameter an algorithm reads.
struct ParamInfo {
  std::string name;          ///< the [agent] key in a run config
  std::string help;          ///< one line
  std::string default_text;  ///< the default as help texts show it
  std::string range;         ///< the valid values as help texts show them, e.g. "[0, 1]"
  /// True for a parameter of the algorithm's own (not an AgentConfig field): its value lives in
  /// AgentConfig::params under `name`, `default_value` when absent, and must lie in [min, max].
  bool own = false;
  double default_value = 0;
  double min = -std::numeric_limits<double>::infinity();
  double max = std::numeric_limits<double>::infinity();
  /// An own parameter that takes whole numbers only (a count, a size, a 0/1 switch): validate
  /// refuses 64.5; a search (smarttaxi.optuna) draws integers.
  bool whole = false;

  /// A parameter that is an AgentConfig field.
  static ParamInfo field(std::string name, std::string help, std::string default_text, std::string range);
  /// An algorithm's own number in [lo, hi] with default `def`; the help shows the default as
  /// `{}` formats it and the range as "[lo, hi]" unless `range_text` is given.
  static ParamInfo own_number(std::string name, std::string help, double def, double lo, double hi,
                              std::string range_text = {});
  /// As own_number, for a whole number (`whole`).
  static ParamInfo own_whole(std::string name, std::string help, double def, double lo, double hi,
                             std::string range_text = {});
};

/// Called by a learner after each episode; return false to stop after it.
using EpisodeCallback = std::function<bool(const EpisodeRecord&)>;

/// Why an agent that steps several envs in lockstep (num_envs() > 1) does not train on a metered
/// env: the session refuses it when it makes the agent, a learner's loop if called so anyway.
inline constexpr const char* kBatchedNeedsAWorldEnv =
    "envs > 1 (batched collection) runs on the worlds without a table (smart-taxi bench deep) for now: "
    "the session's fare meter follows one episode at a time";

/// A learning agent as a session holds it: one virtual call trains a batch of episodes on one
/// of the session's envs (each shown to the fare meter).
class Learner {
 public:
  virtual ~Learner() = default;
  /// Runs runner.hpp's `train(env, agent, options, callback)`; with `touched`, the agent tells it
  /// the row of each state it steps from (an inlined call, for the incremental first-optimal check).
  virtual TrainSummary train(Metered<TaxiEnv>& env, const TrainOptions& options, const EpisodeCallback& callback,
                             GreedyOptimalityTracker* touched = nullptr) = 0;
  virtual TrainSummary train(Metered<WeatherEnv>& env, const TrainOptions& options, const EpisodeCallback& callback,
                             GreedyOptimalityTracker* touched = nullptr) = 0;
  virtual TrainSummary train(Metered<WeatherBlindEnv>& env, const TrainOptions& options,
                             const EpisodeCallback& callback, GreedyOptimalityTracker* touched = nullptr) = 0;
  /// A world without a table (WorldEnv, 10x10 with 3 passengers): the same loop, no meter.
  virtual TrainSummary train(WorldEnv& env, const TrainOptions& options, const EpisodeCallback& callback,
                             GreedyOptimalityTracker* touched = nullptr) = 0;
  /// The table the agent acts greedily on.
  virtual const QTable& q() const = 0;
  /// The greedy action at s (lowest-index ties, exploit mask), the way to read the policy where
  /// the world has no table: an agent that has `greedy_action(s)` computes it (a network's
  /// forward pass), the others take the argmax of q()'s row.
  virtual std::uint32_t greedy_action(std::uint32_t s) const = 0;
  /// The greedy policy (lowest-index ties, exploit mask).
  virtual Policy greedy() const = 0;
  /// The masks the greedy choice ranges over (empty = all actions).
  virtual const ActionMasks& exploit_masks() const = 0;
  /// A table whose best(s) is the greedy action of row s now (GreedyTable: an agent on the
  /// direct path keeps one), or nullptr: what the optimality tracker reads instead of searching
  /// the rows.
  virtual const GreedyTable* greedy_bytes() const { return nullptr; }
  /// The envs it steps in lockstep (batched collection, `train_batched`): 1 for most agents.
  virtual std::uint32_t num_envs() const { return 1; }
  /// Everything that changes while training (for checkpoints).
  virtual void save_state(ByteWriter& w) const = 0;
  /// Reads what save_state wrote. Throws smarttaxi::Error on a damaged payload.
  virtual void load_state(ByteReader& r) = 0;
  /// Files it adds to a run folder beside the Q-table, as (name, bytes): a deep agent's network.
  virtual std::vector<std::pair<std::string, std::string>> files() const { return {}; }
};

/// An agent as the runner drives it, telling the tracker each row it steps from.
template <class Agent>
class Touching {
 public:
  Touching(Agent& agent, GreedyOptimalityTracker& tracker) : agent_(agent), tracker_(tracker) {}
  void seed(std::uint64_t s) { agent_.seed(s); }
  void begin_episode(std::int64_t ep) { agent_.begin_episode(ep); }
  std::uint32_t begin(std::uint32_t s) { return agent_.begin(s); }
  std::uint32_t step(std::uint32_t s, std::uint32_t a, double r, std::uint32_t s2, bool terminated, bool truncated) {
    tracker_.touch(s);
    return agent_.step(s, a, r, s2, terminated, truncated);
  }
  /// The direct path (runner.hpp's DirectAgent), where the agent has it: its stepper, telling
  /// the tracker each row too.
  GreedyTable* greedy_table(const TabularMdp& m)
    requires DirectAgent<Agent>
  {
    return agent_.greedy_table(m);
  }
  template <class Inner>
  struct Stepper {
    Inner inner;
    GreedyOptimalityTracker* tracker;
    const GreedyEntry* entries() const { return inner.entries(); }
    double reward(const GreedyEntry& e) const { return inner.reward(e); }
    template <std::uint32_t A = 0>
    std::uint32_t step(std::uint32_t s, std::uint32_t a, const GreedyEntry& e, bool truncated) {
      tracker->touch(s);
      return inner.template step<A>(s, a, e, truncated);
    }
    void finish() { inner.finish(); }
  };
  auto direct_stepper()
    requires DirectAgent<Agent>
  {
    return Stepper<decltype(agent_.direct_stepper())>{agent_.direct_stepper(), &tracker_};
  }
  void end_episode() { agent_.end_episode(); }
  double epsilon() const { return agent_.epsilon(); }
  double alpha() const { return agent_.alpha(); }

 private:
  Agent& agent_;
  GreedyOptimalityTracker& tracker_;
};

/// True for an env a fare meter wraps (the session's).
template <class Env>
inline constexpr bool is_metered = false;
template <class Env>
inline constexpr bool is_metered<Metered<Env>> = true;

/// The first reset's seed of env i >= 1 of a batched run: from the run's env seed and i (a
/// SplitMix64 step of the first word of its SeedSequence state, plus i), or, where the call has
/// no env seed (a resumed run), from its first episode and i.
inline Seed batch_env_seed(const std::optional<Seed>& env_seed, std::int64_t first_episode, std::uint32_t i) {
  std::uint64_t x = env_seed ? seed_sequence_state(*env_seed, 1)[0] : static_cast<std::uint64_t>(first_episode);
  x += i;
  return Seed(splitmix64(x));
}

/// The `Learner` of any LearningAgent type with q(), greedy(), save_state() and load_state().
template <class Agent>
class LearnerOf final : public Learner {
 public:
  template <class... Args>
  explicit LearnerOf(Args&&... args) : agent_(std::forward<Args>(args)...) {}
  TrainSummary train(Metered<TaxiEnv>& env, const TrainOptions& o, const EpisodeCallback& cb,
                     GreedyOptimalityTracker* touched) override {
    return run(env, o, cb, touched);
  }
  TrainSummary train(Metered<WeatherEnv>& env, const TrainOptions& o, const EpisodeCallback& cb,
                     GreedyOptimalityTracker* touched) override {
    return run(env, o, cb, touched);
  }
  TrainSummary train(Metered<WeatherBlindEnv>& env, const TrainOptions& o, const EpisodeCallback& cb,
                     GreedyOptimalityTracker* touched) override {
    return run(env, o, cb, touched);
  }
  TrainSummary train(WorldEnv& env, const TrainOptions& o, const EpisodeCallback& cb,
                     GreedyOptimalityTracker* touched) override {
    return run(env, o, cb, touched);
  }
  const QTable& q() const override { return agent_.q(); }
  std::uint32_t greedy_action(std::uint32_t s) const override {
    if constexpr (requires(const Agent& a) { a.greedy_action(s); }) {
      return agent_.greedy_action(s);
    } else {
      const QTable& q = agent_.q();
      const ActionMasks& m = exploit_masks();
      return argmax_masked(q.row(s), q.num_actions(), m.empty() ? full_mask(q.num_actions()) : m[s]);
    }
  }
  Policy greedy() const override { return agent_.greedy(); }
  const ActionMasks& exploit_masks() const override {
    if constexpr (requires(const Agent& a) { a.policy().exploit; }) {
      return agent_.policy().exploit;
    } else if constexpr (requires(const Agent& a) { a.exploit_masks(); }) {
      return agent_.exploit_masks();
    } else {
      static const ActionMasks all;
      return all;
    }
  }
  const GreedyTable* greedy_bytes() const override {
    if constexpr (requires(const Agent& a) { a.greedy_bytes(); }) {
      return agent_.greedy_bytes();
    } else {
      return nullptr;
    }
  }
  std::uint32_t num_envs() const override {
    if constexpr (BatchAgent<Agent>) {
      return agent_.num_envs();
    } else {
      return 1;
    }
  }
  void save_state(ByteWriter& w) const override { agent_.save_state(w); }
  void load_state(ByteReader& r) override { agent_.load_state(r); }
  std::vector<std::pair<std::string, std::string>> files() const override {
    if constexpr (requires(const Agent& a) { a.files(); }) {
      return agent_.files();
    } else {
      return {};
    }
  }
  Agent& agent() { return agent_; }

 private:
  // Flattened: everything the loop calls is inlined into it, as in a loop written for one agent
  // and env. Without it GCC, instantiating every learner for every env in the registry's file,
  // left the agent's step, its argmax and the metered env step as calls there:
  // BM_Train_QLearning_Session ran at 0.36-0.5x BM_Train_QLearning's steps/s, with it 0.65x.
  template <class Env>
  [[gnu::flatten]] TrainSummary run(Env& env, const TrainOptions& o, const EpisodeCallback& cb,
                                    GreedyOptimalityTracker* touched) {
    auto each = [&cb](const EpisodeRecord& r) -> bool { return !cb || cb(r); };
    if constexpr (BatchAgent<Agent>) {
      // Batched collection: the agent's N envs in lockstep (env 0 is the session's).
      if (agent_.num_envs() > 1) {
        SMARTTAXI_CHECK(touched == nullptr);
        if constexpr (is_metered<Env>) {
          // The session's fare meter follows one episode at a time; N envs interleave theirs.
          throw Error(kBatchedNeedsAWorldEnv);
        }
        using Copy = Env;
        std::vector<Copy> rest(agent_.num_envs() - 1, env);
        std::vector<std::optional<Seed>> seeds(agent_.num_envs());
        seeds[0] = o.env_seed;
        for (std::uint32_t i = 1; i < agent_.num_envs(); ++i) seeds[i] = batch_env_seed(o.env_seed, o.first_episode, i);
        return train_batched(EnvBatch<Env, Copy>{&env, std::span<Copy>(rest)}, std::span<const std::optional<Seed>>(seeds),
                             agent_, o, each);
      }
    }
    if (touched) {
      Touching<Agent> t(agent_, *touched);
      return smarttaxi::train(env, t, o, each);
    }
    return smarttaxi::train(env, agent_, o, each);
  }
  Agent agent_;
};

/// What a learner factory gets.
struct LearnerArgs {
  std::uint32_t num_states = 0;
  std::uint32_t num_actions = 0;
  const AgentConfig& config;
  const ActionMasks& explore;  ///< empty = all actions
  const ActionMasks& exploit;  ///< empty = all actions
  std::uint64_t seed = 0;      ///< the agent's generator
  const TaxiModel* taxi = nullptr;  ///< the Taxi world (nullptr on the weather envs), for factored agents
  /// The env's observation encoder for an encoding (for function approximation); the session
  /// sets it, empty where no env is known.
  std::function<ObservationEncoder(Encoding)> encoder = {};
};

/// The factory of an agent constructed as Agent(S, A, config, explore, exploit, seed), as every
/// built-in learner is.
template <class Agent>
std::unique_ptr<Learner> make_learner(const LearnerArgs& a) {
  return std::make_unique<LearnerOf<Agent>>(a.num_states, a.num_actions, a.config, a.explore, a.exploit, a.seed);
}

/// What a planner's or heuristic's `solve` gets.
struct SolveArgs {
  const TabularMdp& mdp;
  const AgentConfig& config;      ///< gamma, tolerance, ...
  const TaxiModel* taxi = nullptr;  ///< the Taxi map (nullptr on other envs)
};

/// One registered algorithm.
struct AlgorithmInfo {
  std::string name;         ///< as --algo and the [agent] algo key take it
  std::string description;  ///< one line for help texts
  AlgoKind kind = AlgoKind::learning;
  std::vector<ParamInfo> params;  ///< the parameters it reads
  /// The tuned preset: applied on top of the settings every tuned preset shares (gym masks,
  /// gamma 0.99, alpha and epsilon 0.1 constant, the env's time limit); `stochastic` = for a
  /// rainy, fickle or weather env. Empty = the shared settings as they are.
  std::function<void(Preset& p, bool stochastic)> tune;
  /// What the tuned preset reaches, as measured (`smart-taxi bench learning`, seeds 0-29): one
  /// line for help texts; empty = not stated.
  std::string reaches;
  /// Learning agents: the session's learner.
  std::function<std::unique_ptr<Learner>(const LearnerArgs&)> make;
  /// Planners and heuristics: the policy (and, for planners, V and Q) of the env's table.
  std::function<PlanningResult(const SolveArgs&)> solve;
  /// True if it needs the Taxi map (SolveArgs::taxi), i.e. works on the taxi env only.
  bool taxi_only = false;
  /// Learning agents: true if an update changes only the Q row of the state it steps from (no
  /// planning), so an incremental check of the greedy policy may look at the visited rows only.
  bool updates_visited_rows_only = false;

  /// True if it reads parameter `param` (one of `params`, a shared field's or its own).
  bool reads(std::string_view param) const {
    for (const ParamInfo& p : params) {
      if (p.name == param) return true;
    }
    return false;
  }
  /// Its own parameter `name` (ParamInfo::own), or nullptr if it declares none of that name.
  const ParamInfo* find_own(std::string_view param) const {
    for (const ParamInfo& p : params) {
      if (p.own && p.name == param) return &p;
    }
    return nullptr;
  }
};

/// Adds an algorithm (a program's own, at run time). Throws smarttaxi::Error if the name is
/// taken or empty, or the entry lacks the factory (learning) or `solve` (planner, heuristic)
/// its kind needs. Not thread-safe: register before training starts.
void register_algorithm(AlgorithmInfo info);
/// The algorithm called `name`. Throws smarttaxi::Error ("unknown algorithm 'x': expected one of
/// ...", listing every registered name) otherwise; never returns null.
const AlgorithmInfo& find_algorithm(std::string_view name);
/// True if `name` is registered (loading it first if a loader provides it).
bool is_registered_algorithm(std::string_view name);

/// An algorithm a loader provides, as listed before it is loaded.
struct AlgorithmStub {
  std::string name;
  std::string description;
  AlgoKind kind = AlgoKind::learning;
};
/// Algorithms registered on first use by `load` (a plugin: the CLI loads the deep agents with
/// dlopen only when one of them is asked for, as libtorch costs every start 0.4 s). Their names
/// and descriptions are listed with the registered ones (algorithm_names, algorithm_help); the
/// first find_algorithm or is_registered_algorithm of one of them runs `load`, which must
/// register them all. If it throws, that lookup and every later one of its names throws the same
/// smarttaxi::Error. Throws smarttaxi::Error if a name is taken. Not thread-safe: call it at start.
void register_algorithm_loader(std::vector<AlgorithmStub> stubs, std::function<void()> load);
/// What a program and a plugin that registers algorithms in it compare first: the project
/// version, the compiler and build type, and the sizes of the types that cross between them.
std::string registry_abi();
/// Every registered algorithm, built-ins first, in registration order (the pointers stay valid).
std::vector<const AlgorithmInfo*> algorithms();
/// The names, comma separated: all of them, or those of one kind.
std::string algorithm_names();
std::string algorithm_names(AlgoKind kind);
/// One line per algorithm of `kind`: "  name  description" (for --help).
std::string algorithm_help(AlgoKind kind);
/// True if the registered algorithm `name` learns from episodes; throws for an unknown name.
bool is_learning_algo(std::string_view name);
/// The algorithm's own parameter `param` (ParamInfo::own): AgentConfig::params' value or the
/// registered default. Throws smarttaxi::Error if the algorithm declares no such parameter.
double own_param(const AgentConfig& config, std::string_view param);

}  // namespace smarttaxi
