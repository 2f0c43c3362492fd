/// @file runner.hpp
/// The one episode loop every learning agent runs in, and the agent concept it needs (the
/// environment concept is environment.hpp's). Templates, so the env step and the agent update inline into one loop: no virtual
/// calls, no allocation per step.
#pragma once

#include <concepts>
#include <cstdint>
#include <functional>
#include <optional>
#include <span>
#include <type_traits>
#include <utility>
#include <vector>

#include "smarttaxi/agents/greedy_table.hpp"
#include "smarttaxi/agents/start_order.hpp"
#include "smarttaxi/environment.hpp"
#include "smarttaxi/error.hpp"
#include "smarttaxi/mdp.hpp"
#include "smarttaxi/rng.hpp"

namespace smarttaxi {

/// A learning agent as the runner drives it.
template <class A>
concept LearningAgent = requires(A& ag, std::uint32_t s, double r, bool b, std::int64_t ep, std::uint64_t seed) {
  ag.seed(seed);                                              // reseed its own generator
  ag.begin_episode(ep);                                       // schedules for episode ep
  { ag.begin(s) } -> std::convertible_to<std::uint32_t>;      // first action
  { ag.step(s, s, r, s, b, b) } -> std::convertible_to<std::uint32_t>;  // learn, next action
  ag.end_episode();
  { ag.epsilon() } -> std::convertible_to<double>;
  { ag.alpha() } -> std::convertible_to<double>;
};

/// Start `episode` of the shuffled order: cycle c = episode / n of the n `starts` is a
/// Fisher–Yates shuffle drawn from a FastRng seeded with splitmix64 of `seed` and c, so any
/// episode's start follows from (seed, episode) alone and a resumed run continues the order.
/// `cycle` (size n) caches the shuffle of `cached_cycle`; pass -1 to force a refill.
std::uint32_t shuffled_start(const std::vector<std::uint32_t>& starts, std::uint64_t seed, std::int64_t episode,
                             std::vector<std::uint32_t>& cycle, std::int64_t& cached_cycle);

/// The shuffled order kept from one `train` call to the next (TrainOptions::shuffled_cache):
/// the env's start states and the shuffle of one cycle, so a caller that trains in many short
/// calls (a session, 100 episodes at a time) shuffles each cycle of the starts once, not once
/// a call. Filled by `train` on first use; one per env and start seed.
struct ShuffledStarts {
  std::vector<std::uint32_t> starts;  ///< the env's start states, in increasing order
  std::vector<std::uint32_t> cycle;   ///< the shuffle of cycle `cached` (shuffled_start's cache)
  std::int64_t cached = -1;
  std::uint64_t seed = 0;             ///< the start seed `cycle` was drawn with
};

/// How `train` runs.
struct TrainOptions {
  std::int64_t episodes = 1000;  ///< episodes to run
  int max_steps = 0;             ///< extra cap on steps per episode (0 = only the env's TimeLimit)
  /// Seed of the first reset; later resets continue the env's generator. nullopt = no seeded
  /// reset at all (for a resumed run).
  std::optional<Seed> env_seed = Seed(0);
  /// Reseed the agent's generator before the first episode; nullopt = keep its state.
  std::optional<std::uint64_t> agent_seed = 0;
  std::int64_t first_episode = 0;  ///< schedule index of the first episode (resumed runs)
  StartOrder start_order = StartOrder::env;  ///< where episodes start
  std::uint64_t start_seed = 0;  ///< seed of the shuffled order (StartOrder::shuffled)
  /// Where the shuffled order is kept across calls (not owned; nullptr: this call's own). The
  /// order is the same either way: it follows from (start_seed, episode).
  ShuffledStarts* shuffled_cache = nullptr;
};

/// What happened in one episode.
struct EpisodeRecord {
  std::int64_t episode = 0;      ///< schedule index
  std::uint32_t start = 0;       ///< start state
  double ret = 0;                ///< undiscounted return
  int steps = 0;                 ///< env steps
  int penalties = 0;             ///< number of −10 rewards (illegal pickup / dropoff)
  bool success = false;          ///< ended by termination (passenger delivered)
  bool truncated = false;        ///< ended by the time limit
  double epsilon = 0;            ///< ε used in the episode
  double alpha = 0;              ///< α used in the episode
  std::int64_t total_steps = 0;  ///< env steps since the start of this `train` call
};

/// Totals of a `train` call.
struct TrainSummary {
  std::int64_t episodes = 0;
  std::int64_t steps = 0;
  bool stopped = false;  ///< the callback asked to stop
};

/// An agent that can step on its own GreedyTable (greedy_table.hpp), the runner's direct path:
/// `greedy_table(m)` is its table for m in step with its Q values, or nullptr where the direct
/// path does not apply (the table does not fit, random ties, traces); after it returned the
/// table, `direct_stepper()` is a small value for one episode whose `step(s, a, e, truncated)` is
/// the agent's `step(s, a, reward(e), e.next, e.terminated(), truncated)` with the greedy action
/// of e.next read from e (keeping the table in step), `entries()` the table's entries, and
/// `finish()` hands its state back to the agent at the end of the episode.
template <class A>
concept DirectAgent = requires(A& ag, const TabularMdp& m, std::uint32_t s, const GreedyEntry& e, bool b) {
  { ag.greedy_table(m) } -> std::same_as<GreedyTable*>;
  { ag.direct_stepper().step(s, s, e, b) } -> std::convertible_to<std::uint32_t>;
  { ag.direct_stepper().entries() } -> std::convertible_to<const GreedyEntry*>;
  { ag.direct_stepper().reward(e) } -> std::convertible_to<double>;
  ag.direct_stepper().finish();
};

/// An env whose episodes may be stepped on the table directly: `direct_table()` is its table
/// when every step of the current episode is that table's single outcome with nothing else drawn
/// or changed (nullptr otherwise); `time_limit()` its TimeLimit (0 = none); after an episode
/// stepped directly, `took_direct_steps(s, a, n)` makes the env what n steps would have made it
/// (state s, last action a, n more elapsed steps, n generator draws skipped). It may observe the
/// direct steps (the fare meter): `begin_direct(s)` gives counts for an episode from s, which
/// the runner keeps in its loop's locals, `observe_direct(counts, s, a, next, terminated,
/// elapsed)` is called on every direct step and `end_direct(counts)` after the last.
template <class E>
concept DirectEnv = Environment<E> && requires(E& e, const E& ce, std::uint32_t s, int n) {
  { ce.direct_table() } -> std::same_as<const TabularMdp*>;
  { ce.time_limit() } -> std::convertible_to<int>;
  e.took_direct_steps(s, s, n);
};

namespace detail {

/// Calls a per-episode callback with the record: its answer where it returns bool (false =
/// stop), true where it returns nothing.
template <class Callback>
bool call_episode_callback(Callback& callback, const EpisodeRecord& r) {
  if constexpr (std::is_same_v<std::invoke_result_t<Callback&, const EpisodeRecord&>, bool>) {
    return callback(r);
  } else {
    callback(r);
    return true;
  }
}

/// The direct-step counts of an env that observes its direct steps (DirectEnv), or an empty
/// struct.
struct NoDirectCounts {};
template <class E>
struct DirectCountsOf {
  using type = NoDirectCounts;
};
template <class E>
  requires requires(const E& e, std::uint32_t s) { e.begin_direct(s); }
struct DirectCountsOf<E> {
  using type = decltype(std::declval<const E&>().begin_direct(0U));
};

/// The direct stepper type of an agent (int for one without).
template <class A>
struct DirectStepperOf {
  using type = int;
};
template <DirectAgent A>
struct DirectStepperOf<A> {
  using type = decltype(std::declval<A&>().direct_stepper());
};
/// Whether a direct stepper's step branches on `truncated` (its `kReadsTruncation`; true if it
/// does not say): the runner then runs the steps before the time limit's with the flag known
/// at compile time. (SARSA's does not read it; for it the split loop measured 2% slower.)
template <class St>
inline constexpr bool kStepperReadsTruncation = [] {
  if constexpr (requires { St::kReadsTruncation; }) {
    return St::kReadsTruncation;
  } else {
    return true;
  }
}();

/// The episodes of one `train` call, as a small state machine: `start` an episode, `step` it
/// until it ends, `finish` it. `train` runs one lane; `train_interleaved` several, one step each
/// in turn. Each episode takes the direct path (DirectAgent on a DirectEnv whose episode allows
/// it) or the general one (env.step_unchecked, agent.step); both give the same results.
template <class Env, class Agent>
class TrainLane {
 public:
  static constexpr bool kDirect = DirectEnv<Env> && DirectAgent<Agent>;
  using Counts = typename DirectCountsOf<Env>::type;
  static constexpr bool kObserved = !std::is_same_v<Counts, NoDirectCounts>;

  TrainLane(Env& env, Agent& agent, const TrainOptions& options)
      : env_(env), agent_(agent), o_(options), num_actions_(env.num_actions()) {
    if (o_.agent_seed) agent_.seed(*o_.agent_seed);
    cap_ = o_.max_steps > 0 ? o_.max_steps : 0x7fffffff;
    shuffled_ = o_.start_order == StartOrder::shuffled;
    if (shuffled_) {
      if constexpr (!StartSettable<Env>) {
        throw Error("start order 'shuffled' needs an environment that can set its start state");
      }
      ShuffledStarts& order = shuffled_order();
      if (order.starts.empty()) order.starts = env_.mdp().start_states();
      if (order.seed != o_.start_seed) {
        order.seed = o_.start_seed;
        order.cached = -1;
      }
    }
  }

  /// True while episodes are left (and no callback stopped).
  bool active() const { return !sum_.stopped && sum_.episodes < o_.episodes; }
  const TrainSummary& summary() const { return sum_; }

  /// Starts the next episode: schedules, reset, start state, first action.
  void start() {
    const std::int64_t i = sum_.episodes;
    const std::int64_t ep = o_.first_episode + i;
    agent_.begin_episode(ep);
    s_ = (i == 0 && o_.env_seed) ? env_.reset(*o_.env_seed).obs : env_.reset().obs;
    if constexpr (StartSettable<Env>) {
      if (shuffled_) {
        ShuffledStarts& order = shuffled_order();
        s_ = env_.set_start(shuffled_start(order.starts, o_.start_seed, ep, order.cycle, order.cached)).obs;
      }
    }
    a_ = agent_.begin(s_);
    rec_ = EpisodeRecord{};
    rec_.episode = ep;
    rec_.start = s_;
    rec_.epsilon = agent_.epsilon();
    rec_.alpha = agent_.alpha();
    ret_ = 0;
    steps_ = 0;
    penalties_ = 0;
    table_ = nullptr;
    if constexpr (kDirect) {
      if (const TabularMdp* m = env_.direct_table()) {
        table_ = agent_.greedy_table(*m);
        const int limit = env_.time_limit();
        limit_ = limit > 0 && limit < cap_ ? limit : cap_;
        if constexpr (kObserved) {
          if (table_ != nullptr) counts_ = env_.begin_direct(s_);
        }
      }
    }
  }

  /// Runs the episode started to its end. Flattened, so the step inlines into one loop.
  [[gnu::flatten]] void run() {
    if constexpr (kDirect) {
      if (table_ != nullptr) {
        // Locals, so the loop keeps them in registers.
        if (num_actions_ == 6) {
          run_direct<6>();  // Taxi: s·6 + a by shifts and adds on the critical path
        } else {
          run_direct<0>();
        }
        return;
      }
    }
    while (!general_step(s_, a_, ret_, steps_, penalties_)) {
    }
  }

  /// The direct episode with its state in locals (so the loop keeps them in registers); A = the
  /// number of actions as a constant, or 0 for num_actions_.
  template <std::uint32_t A>
  void run_direct() {
    Stepper st = agent_.direct_stepper();
    std::uint32_t s = s_;
    std::uint32_t a = a_;
    double ret = 0;
    int steps = 0;
    int penalties = 0;
    Counts counts = counts_;
    const int limit = limit_;
    if constexpr (kStepperReadsTruncation<Stepper>) {
      // The steps before the limit's are not truncated, which the step then knows at compile
      // time (no truncation test in it); the limit's own step (if reached) is truncated.
      bool ended = false;
      while (steps < limit - 1) {
        if (direct_step<A, Trunc::no>(st, s, a, ret, steps, penalties, counts, limit)) {
          ended = true;
          break;
        }
      }
      if (!ended) direct_step<A, Trunc::yes>(st, s, a, ret, steps, penalties, counts, limit);
    } else {
      while (!direct_step<A, Trunc::at_limit>(st, s, a, ret, steps, penalties, counts, limit)) {
      }
    }
    st.finish();
    counts_ = counts;
    s_ = s;
    a_ = a;
    ret_ = ret;
    steps_ = steps;
    penalties_ = penalties;
  }

  /// One step of the episode started; true when it ended.
  [[gnu::always_inline]] bool step() {
    if constexpr (kDirect) {
      if (table_ != nullptr) {
        if (!stepper_) stepper_.emplace(agent_.direct_stepper());
        return direct_step<0, Trunc::at_limit>(*stepper_, s_, a_, ret_, steps_, penalties_, counts_, limit_);
      }
    }
    return general_step(s_, a_, ret_, steps_, penalties_);
  }

  /// Closes the episode that ended and calls the callback; false if it asks to stop.
  template <class Callback>
  bool finish(Callback& callback) {
    // The record first: the callback copies it whole, and a copy's wide loads of fields stored
    // just before wait for the stores (perf showed the session's copy stalling there).
    sum_.steps += steps_;
    ++sum_.episodes;
    rec_.ret = ret_;
    rec_.steps = steps_;
    rec_.penalties = penalties_;
    rec_.total_steps = sum_.steps;
    if constexpr (kDirect) {
      if (table_ != nullptr) {
        env_.took_direct_steps(s_, a_, steps_);
        if constexpr (kObserved) env_.end_direct(counts_);
      }
      if (stepper_) {
        stepper_->finish();
        stepper_.reset();
      }
    }
    agent_.end_episode();
    if (!call_episode_callback(callback, rec_)) {
      sum_.stopped = true;
      return false;
    }
    return true;
  }

 private:
  /// One step through the env and the agent's `step`. On the last step s and a stay the
  /// episode's last state and action.
  bool general_step(std::uint32_t& s, std::uint32_t& a, double& ret, int& steps, int& penalties) {
    const StepResult x = env_.step_unchecked(a);
    ret += x.reward;
    penalties += x.reward == -10.0 ? 1 : 0;
    ++steps;
    const bool trunc = x.truncated || steps >= cap_;
    const std::uint32_t a2 = agent_.step(s, a, x.reward, x.obs, x.terminated, trunc);
    if (x.terminated || trunc) {
      rec_.success = x.terminated;
      rec_.truncated = trunc;
      return true;
    }
    s = x.obs;
    a = a2;
    return false;
  }

  /// One step on the agent's table: the env is not stepped (took_direct_steps catches it up at
  /// the end). On the last step s becomes the final state (for took_direct_steps), a stays the
  /// last action.
  /// Whether direct_step's step is truncated: not, yes, or where it reaches `limit`.
  enum class Trunc : std::uint8_t { no, yes, at_limit };
  template <std::uint32_t A, Trunc T, class St>
  bool direct_step(St& st, std::uint32_t& s, std::uint32_t& a, double& ret, int& steps, int& penalties,
                   [[maybe_unused]] Counts& counts, [[maybe_unused]] int limit) {
    if constexpr (kDirect) {
      const GreedyEntry e = st.entries()[s * (A != 0 ? A : num_actions_) + a];
      ret += st.reward(e);
      penalties += e.penalty();
      ++steps;
      const bool term = e.terminated();
      const bool trunc = T == Trunc::at_limit ? steps >= limit : T == Trunc::yes;
      if constexpr (kObserved) env_.observe_direct(counts, s, a, e.next, term, steps);
      const std::uint32_t a2 = st.template step<A>(s, a, e, trunc);
      s = e.next;
      if (term || trunc) {
        rec_.success = term;
        rec_.truncated = trunc;
        return true;
      }
      a = a2;
      return false;
    } else {
      return general_step(s, a, ret, steps, penalties);
    }
  }

  Env& env_;
  Agent& agent_;
  const TrainOptions& o_;
  std::uint32_t num_actions_;
  int cap_ = 0x7fffffff;
  bool shuffled_ = false;
  ShuffledStarts own_order_;  ///< the shuffled order without a cache of the caller's
  ShuffledStarts& shuffled_order() { return o_.shuffled_cache != nullptr ? *o_.shuffled_cache : own_order_; }
  TrainSummary sum_;
  using Stepper = typename DirectStepperOf<Agent>::type;
  std::optional<Stepper> stepper_;  ///< `step`'s stepper of the episode under way (direct path)
  // The episode under way.
  GreedyTable* table_ = nullptr;  ///< the direct path's table, nullptr = the general path
  int limit_ = 0;  ///< direct path: the step that truncates (TimeLimit or cap)
  Counts counts_{};  ///< direct path: the env's counts of the episode's steps (kObserved)
  std::uint32_t s_ = 0;
  std::uint32_t a_ = 0;
  double ret_ = 0;
  int steps_ = 0;
  int penalties_ = 0;
  EpisodeRecord rec_;
};

}  // namespace detail

/// Runs `options.episodes` episodes of `agent` on `env`. After each episode `callback(record)`
/// is called; if it returns false (a bool-returning callback), training stops.
/// Truncation (time limit or `max_steps`) is passed to the agent as `truncated`, which
/// bootstraps from the next state; only termination cuts the return (S&B §3.4, time limits
/// are not part of the task).
/// Episodes of a DirectAgent on a DirectEnv whose episode allows it (a deterministic table, no
/// fickle change pending) run on the agent's GreedyTable (greedy_table.hpp) without stepping the
/// env; the env is caught up after each such episode. The results are the same either way.
template <Environment Env, LearningAgent Agent, class Callback>
TrainSummary train(Env& env, Agent& agent, const TrainOptions& options, Callback&& callback) {
  detail::TrainLane<Env, Agent> lane(env, agent, options);
  while (lane.active()) {
    lane.start();
    lane.run();
    if (!lane.finish(callback)) break;
  }
  return lane.summary();
}

/// One learner of `train_interleaved`: its env and agent (not owned, one job each), its
/// options and its per-episode callback (empty = none; false = stop this job). `summary` is
/// what `train` would have returned.
template <class Env, class Agent>
struct TrainJob {
  Env* env = nullptr;
  Agent* agent = nullptr;
  TrainOptions options;
  std::function<bool(const EpisodeRecord&)> callback;
  TrainSummary summary;
};

/// How many learners `train_interleaved` steps in turn on one thread by default: 1, one after
/// another. Measured (bench/train_bench.cpp's BM_TrainBatch_Sarsa, docs/agents.md): a step of
/// the direct path is bound by its instructions and mispredicted branches, not by the latency of
/// its loads, so interleaving only adds the switching (16 lanes: about half the speed of one).
inline constexpr std::size_t kInterleavedLanes = 1;

/// Trains several independent learners on one thread, `lanes` of them at a time with their
/// steps interleaved (one step of each in turn; a finished job's lane takes the next job), so
/// that the dependent loads of one learner's step could overlap with the others'. Every job ends
/// exactly as `train(*job.env, *job.agent, job.options, job.callback)` run alone would leave it
/// (Q table, generators, env state, records, its callback's calls in order); only the order of
/// calls across jobs differs. Jobs must not share an env or an agent. lanes = 1 runs `train` on
/// each job in turn.
template <Environment Env, LearningAgent Agent>
[[gnu::flatten]] void train_interleaved(std::span<TrainJob<Env, Agent>> jobs, std::size_t lanes = kInterleavedLanes) {
  const auto callback_of = [](TrainJob<Env, Agent>& j) {
    return [&cb = j.callback](const EpisodeRecord& r) -> bool { return !cb || cb(r); };
  };
  if (lanes <= 1) {
    for (TrainJob<Env, Agent>& j : jobs) j.summary = train(*j.env, *j.agent, j.options, callback_of(j));
    return;
  }
  std::vector<detail::TrainLane<Env, Agent>> state;
  state.reserve(jobs.size());  // never reallocated: the loop below holds references
  for (TrainJob<Env, Agent>& j : jobs) state.emplace_back(*j.env, *j.agent, j.options);
  std::vector<std::size_t> live;
  std::size_t next = 0;  // the next job to admit
  const auto admit = [&] {
    while (live.size() < lanes && next < jobs.size()) {
      const std::size_t j = next++;
      if (state[j].active()) {
        state[j].start();
        live.push_back(j);
      }
    }
  };
  admit();
  while (!live.empty()) {
    for (std::size_t i = 0; i < live.size();) {
      detail::TrainLane<Env, Agent>& lane = state[live[i]];
      if (lane.step()) [[unlikely]] {
        auto each = callback_of(jobs[live[i]]);
        if (lane.finish(each) && lane.active()) {
          lane.start();
        } else {
          live[i] = live.back();  // done: the others go on, and the next job takes the lane
          live.pop_back();
          admit();
          continue;
        }
      }
      ++i;
    }
  }
  for (std::size_t i = 0; i < jobs.size(); ++i) jobs[i].summary = state[i].summary();
}

/// An agent that acts on N envs at once (`train_batched`): `begin_episode_of(i, ep)` when env i
/// starts episode `ep`, `act_batch(envs, states, actions)` the actions of the envs `envs[k]` at
/// observations `states[k]` in one batched pass, `step_of(i, s, a, r, s2, terminated, truncated)`
/// env i's step (learning), `epsilon_of(i)` env i's current ε.
template <class A>
concept BatchAgent = requires(A& ag, const A& cag, std::uint32_t i, std::int64_t ep, std::span<const std::uint32_t> s,
                              std::span<std::uint32_t> a, double r, bool b) {
  ag.seed(std::uint64_t{0});
  ag.begin_episode_of(i, ep);
  ag.act_batch(s, s, a);
  ag.step_of(i, i, i, r, i, b, b);
  ag.end_episode();
  { cag.num_envs() } -> std::convertible_to<std::uint32_t>;
  { cag.epsilon_of(i) } -> std::convertible_to<double>;
  { cag.alpha() } -> std::convertible_to<double>;
};

/// The envs of `train_batched`: env 0 and the copies 1..N-1 (another type where env 0 wraps
/// one, e.g. Metered<TaxiEnv> and TaxiEnv: only env 0 is shown to the fare meter).
template <class Env, class Copy>
struct EnvBatch {
  Env* first = nullptr;
  std::span<Copy> rest;
  std::size_t size() const { return 1 + rest.size(); }
  ResetResult reset(std::size_t i, const std::optional<Seed>& seed) {
    if (i == 0) return seed ? first->reset(*seed) : first->reset();
    return seed ? rest[i - 1].reset(*seed) : rest[i - 1].reset();
  }
  StepResult step(std::size_t i, std::uint32_t a) {
    return i == 0 ? first->step_unchecked(a) : rest[i - 1].step_unchecked(a);
  }
};

/// Runs `options.episodes` episodes of a BatchAgent over N envs in lockstep (batched
/// collection): each round, one `act_batch` over the observations of the envs whose episode is
/// under way, then one step of each of them, in env order; an env whose episode ended starts the
/// next one at once (its reset: the autoreset), so every episode is one env's and the agent sees
/// its steps in order (`step_of(i, ...)`). Env i's first reset takes `seeds[i]` (nullopt: an
/// unseeded reset). Episodes are numbered in the order they start (from options.first_episode);
/// once `episodes` have started (or the callback returned false) no env starts another, and the
/// call returns when every started episode has ended. Truncation as in `train`; the start order
/// is the env's own (`shuffled` is refused).
template <class Env, class Copy, BatchAgent Agent, class Callback>
TrainSummary train_batched(EnvBatch<Env, Copy> envs, std::span<const std::optional<Seed>> seeds, Agent& agent,
                           const TrainOptions& o, Callback&& callback) {
  if (o.start_order == StartOrder::shuffled) throw Error("start order 'shuffled' is not available with several envs");
  const std::size_t n = envs.size();
  SMARTTAXI_CHECK(seeds.size() == n);
  if (o.agent_seed) agent.seed(*o.agent_seed);
  const int cap = o.max_steps > 0 ? o.max_steps : 0x7fffffff;
  struct Lane {
    bool live = false;
    EpisodeRecord rec;
  };
  std::vector<Lane> lanes(n);
  std::vector<std::uint32_t> obs(n), live_envs, live_obs, actions(n);
  TrainSummary sum;
  std::int64_t started = 0;
  auto start = [&](std::size_t i, bool first) {
    Lane& l = lanes[i];
    l.live = !sum.stopped && started < o.episodes;
    if (!l.live) return;
    const std::int64_t ep = o.first_episode + started++;
    agent.begin_episode_of(static_cast<std::uint32_t>(i), ep);
    obs[i] = envs.reset(i, first ? seeds[i] : std::nullopt).obs;
    l.rec = EpisodeRecord{};
    l.rec.episode = ep;
    l.rec.start = obs[i];
    l.rec.epsilon = agent.epsilon_of(static_cast<std::uint32_t>(i));
    l.rec.alpha = agent.alpha();
  };
  for (std::size_t i = 0; i < n; ++i) start(i, true);
  for (;;) {
    live_envs.clear();
    live_obs.clear();
    for (std::size_t i = 0; i < n; ++i) {
      if (!lanes[i].live) continue;
      live_envs.push_back(static_cast<std::uint32_t>(i));
      live_obs.push_back(obs[i]);
    }
    if (live_envs.empty()) break;
    agent.act_batch(live_envs, live_obs, std::span<std::uint32_t>(actions.data(), live_envs.size()));
    for (std::size_t k = 0; k < live_envs.size(); ++k) {
      const std::uint32_t i = live_envs[k], a = actions[k];
      Lane& l = lanes[i];
      const StepResult x = envs.step(i, a);
      l.rec.ret += x.reward;
      l.rec.penalties += x.reward == -10.0 ? 1 : 0;
      ++l.rec.steps;
      const bool trunc = x.truncated || l.rec.steps >= cap;
      agent.step_of(i, obs[i], a, x.reward, x.obs, x.terminated, trunc);
      obs[i] = x.obs;
      if (!x.terminated && !trunc) continue;
      l.rec.success = x.terminated;
      l.rec.truncated = trunc;
      agent.end_episode();
      sum.steps += l.rec.steps;
      ++sum.episodes;
      l.rec.total_steps = sum.steps;
      if (!detail::call_episode_callback(callback, l.rec)) sum.stopped = true;
      start(i, false);
    }
  }
  return sum;
}

/// `train` without a callback.
template <Environment Env, LearningAgent Agent>
TrainSummary train(Env& env, Agent& agent, const TrainOptions& options) {
  return train(env, agent, options, [](const EpisodeRecord&) {});
}

}  // namespace smarttaxi
