#include "smarttaxi/session.hpp"

#include <chrono>
#include <exception>
#include <cmath>
#include <type_traits>
#include <variant>

#include <fmt/format.h>

#include "smarttaxi/agents/evaluate.hpp"
#include "smarttaxi/agents/greedy_tracker.hpp"
#include "smarttaxi/agents/masks.hpp"
#include "smarttaxi/agents/presets.hpp"
#include "smarttaxi/agents/registry.hpp"
#include "smarttaxi/assess.hpp"
#include "smarttaxi/binfile.hpp"
#include "smarttaxi/env.hpp"
#include "smarttaxi/error.hpp"
#include "smarttaxi/metered.hpp"
#include "smarttaxi/weather.hpp"
#include "smarttaxi/weather_masks.hpp"

namespace smarttaxi {

namespace {

using EnvVariant = std::variant<TaxiEnv, WeatherEnv, WeatherBlindEnv>;

EnvVariant make_env(const RunConfig& c) {
  switch (c.env_kind) {
    case EnvKind::taxi:
      if (c.reward != RewardMode::gym) throw Error("--reward income is available on the weather env only for now");
      return EnvVariant(std::in_place_type<TaxiEnv>, make_run_taxi_model(c));
    case EnvKind::weather: return EnvVariant(std::in_place_type<WeatherEnv>, c.weather_env_config());
    case EnvKind::weather_blind: return EnvVariant(std::in_place_type<WeatherBlindEnv>, c.weather_env_config());
  }
  throw InternalError("unknown env kind");
}

const TaxiModel& geometry(const EnvVariant& env) {
  if (const auto* t = std::get_if<TaxiEnv>(&env)) return t->model();
  if (const auto* w = std::get_if<WeatherEnv>(&env)) return w->model().geometry();
  return std::get<WeatherBlindEnv>(env).inner().model().geometry();
}

// Masks of a kind for the env's observations: the one definition (weather_masks.hpp).
ActionMasks masks_for(const EnvVariant& env, MaskKind kind) {
  return std::visit([&](const auto& e) { return env_masks(e, kind); }, env);
}

// The session's learner, from the algorithm's registry entry.
std::unique_ptr<Learner> make_agent(const RunConfig& c, const EnvVariant& env, std::uint32_t S,
                                    const ActionMasks& explore, const ActionMasks& exploit) {
  const AlgorithmInfo& info = find_algorithm(c.agent.algo);
  if (info.kind != AlgoKind::learning) {
    throw Error(fmt::format("{} is a planner or a heuristic, not a learning agent: it has no training episodes",
                            info.name));
  }
  // The env's encoder of the agent's choice (the network agents read features, not ids).
  auto encoder = [&env](Encoding e) {
    if (const auto* t = std::get_if<TaxiEnv>(&env)) return ObservationEncoder::taxi(t->model(), e);
    if (const auto* w = std::get_if<WeatherEnv>(&env)) return ObservationEncoder::weather(w->model(), e);
    return ObservationEncoder::weather(std::get<WeatherBlindEnv>(env).inner().model(), e, true);
  };
  const auto* taxi = std::get_if<TaxiEnv>(&env);
  std::unique_ptr<Learner> agent = info.make(LearnerArgs{S, kNumActions, c.agent, explore, exploit, c.train.agent_seed,
                                                              taxi ? &taxi->model() : nullptr, encoder});
  if (!agent) throw Error(fmt::format("the factory of {} made no agent", info.name));
  // Refused here, before a run folder or the store is touched (the loop would refuse it at its
  // first episode): the session's fare meter follows one episode at a time, N envs interleave.
  if (agent->num_envs() > 1) throw Error(kBatchedNeedsAWorldEnv);
  return agent;
}

constexpr std::string_view kCheckpointTag = "smart-taxi training session v2";

}  // namespace

void EpisodeStats::add(const EpisodeRecord& r) {
  return_sum_ += r.ret;
  steps_ += r.steps;
  successes_ += r.success ? 1 : 0;
  penalties_ += r.penalties;
  tail_[static_cast<std::size_t>(episodes_) % kTail] = r.ret;
  ++episodes_;
}

std::size_t EpisodeStats::tail_size() const {
  return static_cast<std::size_t>(std::min<std::int64_t>(episodes_, static_cast<std::int64_t>(kTail)));
}

double EpisodeStats::tail_sum() const {
  double sum = 0;
  const std::size_t n = tail_size();
  for (std::size_t k = 0; k < n; ++k) {
    sum += tail_[static_cast<std::size_t>(episodes_ - static_cast<std::int64_t>(n) + static_cast<std::int64_t>(k)) % kTail];
  }
  return sum;
}

void EpisodeStats::save_state(ByteWriter& w) const {
  w.put(episodes_);
  w.put(return_sum_);
  w.put(steps_);
  w.put(successes_);
  w.put(penalties_);
  w.put(tail_);  // the ring's doubles, one append (as a put each would write them)
}

void EpisodeStats::load_state(ByteReader& r, const std::string& what) {
  episodes_ = r.get<std::int64_t>();
  return_sum_ = r.get<double>();
  steps_ = r.get<std::int64_t>();
  successes_ = r.get<std::int64_t>();
  penalties_ = r.get<std::int64_t>();
  for (double& x : tail_) x = r.get<double>();
  // Every episode takes at least one step; a penalty is a step; the ring's unused slots are 0.
  bool ok = episodes_ >= 0 && steps_ >= episodes_ && successes_ >= 0 && successes_ <= episodes_ && penalties_ >= 0 &&
            penalties_ <= steps_ && std::isfinite(return_sum_);
  for (std::size_t k = 0; k < kTail; ++k) {
    ok = ok && std::isfinite(tail_[k]) && (static_cast<std::int64_t>(k) < episodes_ || tail_[k] == 0.0);
  }
  if (!ok) throw Error(fmt::format("{} is corrupt (episode sums)", what));
}

namespace {

}  // namespace

struct TrainingSession::Impl {
  EnvVariant env;
  ActionMasks explore, exploit;  // as the agent got them (empty = all actions)
  std::unique_ptr<Learner> agent;
  FareMeter meter;
  EpisodeStats stats;
  EpisodeMetrics last;
  mutable std::string config_toml;  // the config as checkpoints hold it (made by the first checkpoint)
  bool seeded = false;
  double seconds = 0;
  // First exact optimum (track_first_optimal): checked every `check_every` episodes, 0 = off.
  int check_every = 0;
  std::int64_t first_optimal = -1;
  std::int64_t steps_to_optimal = -1;
  std::unique_ptr<GreedyOptimalityTracker> tracker;
  ShuffledStarts shuffled;  // the shuffled start order across run_while calls
  // The exact learning curve (track_exact_curve): at each check until the first optimum, then
  // every `exact_every` episodes (on stochastic envs always every `exact_every`; 0 = never).
  bool exact_curve = false;
  std::int64_t exact_every = 0;
  bool rows_only = false;  // the algorithm's updates change the visited rows only
  // Timing the caller's callbacks (which train_seconds leaves out) on a sample of the episodes:
  // reading the clock costs about as much as a short episode's training here (30-100 ns on a
  // VM). The callback of one episode in about 32, drawn at random (no aliasing with callers
  // that do something every N episodes), is timed and stands for the episodes since the
  // previously timed one; the tracker's checks are timed whenever they run.
  std::uint64_t timing_rng = 0x5EED0F7157A11CEULL;
  std::int64_t timing_left = 1;    // episodes until the next timed callback (this one included)
  std::int64_t timing_weight = 1;  // episodes the next timed callback stands for

  Impl(const RunConfig& c, EnvVariant e)
      : env(std::move(e)),
        explore(masks_for(env, c.agent.explore)),
        exploit(masks_for(env, c.agent.exploit)),
        agent(make_agent(c, env, std::visit([](const auto& x) { return x.num_states(); }, env), explore, exploit)),
        meter(geometry(env), c.tariff, FareMeter::History::none),
        rows_only(find_algorithm(c.agent.algo).updates_visited_rows_only) {}
};

TrainingSession::TrainingSession(const RunConfig& config) : config_(config) {
  config_.validate();
  impl_ = std::make_unique<Impl>(config_, make_env(config_));
}

TrainingSession::TrainingSession(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
TrainingSession::~TrainingSession() = default;
TrainingSession::TrainingSession(TrainingSession&&) noexcept = default;
TrainingSession& TrainingSession::operator=(TrainingSession&&) noexcept = default;

void TrainingSession::track_first_optimal(int every) {
  Impl& im = *impl_;
  im.check_every = every > 0 && !config_.stochastic() ? every : 0;
  if (im.check_every > 0 && !im.tracker) {
    im.tracker = std::make_unique<GreedyOptimalityTracker>(mdp(), optimum_for(config_, mdp()).v, mdp().start_states(),
                                                           config_.taxi.max_episode_steps);
  }
  // Rows updated while it was off went untold: the next check starts from scratch.
  if (im.tracker) im.tracker->reset();
}

void TrainingSession::track_exact_curve() {
  Impl& im = *impl_;
  const std::int64_t n = config_.train.episodes;
  im.exact_curve = true;
  im.exact_every = !config_.stochastic() ? (n + 999) / 1000 : num_states() <= 500 ? (n + 19) / 20 : 0;
}

std::int64_t TrainingSession::first_optimal_episode() const { return impl_->first_optimal; }
std::int64_t TrainingSession::steps_to_optimal() const { return impl_->steps_to_optimal; }

const EpisodeStats& TrainingSession::stats() const { return impl_->stats; }
double TrainingSession::train_seconds() const { return impl_->seconds; }
const EpisodeMetrics& TrainingSession::last_episode() const { return impl_->last; }
const FareMeter& TrainingSession::meter() const { return impl_->meter; }
const ActionMasks& TrainingSession::explore_masks() const { return impl_->explore; }
const ActionMasks& TrainingSession::exploit_masks() const { return impl_->exploit; }

const QTable& TrainingSession::q() const { return impl_->agent->q(); }

Policy TrainingSession::greedy() const { return impl_->agent->greedy(); }

std::vector<std::pair<std::string, std::string>> TrainingSession::learner_files() const {
  return impl_->agent->files();
}

const TabularMdp& TrainingSession::mdp() const {
  return std::visit([](const auto& e) -> const TabularMdp& { return e.mdp(); }, impl_->env);
}

std::uint32_t TrainingSession::num_states() const {
  return std::visit([](const auto& e) { return e.num_states(); }, impl_->env);
}

std::int64_t TrainingSession::run(std::int64_t max_episodes, const std::function<void(const EpisodeMetrics&)>& on_episode) {
  return run_while(max_episodes, [&](const EpisodeMetrics& m) {
    if (on_episode) on_episode(m);
    return true;
  });
}

std::int64_t TrainingSession::run_while(std::int64_t max_episodes,
                                        const std::function<bool(const EpisodeMetrics&)>& keep_going) {
  const std::int64_t left = config_.train.episodes - episodes_done();
  const std::int64_t n = std::min(left, max_episodes);
  if (n <= 0) return 0;
  Impl& im = *impl_;
  TrainOptions o;
  o.episodes = n;
  o.max_steps = config_.train.step_cap;
  o.first_episode = episodes_done();
  o.start_order = config_.train.start_order;
  o.start_seed = config_.train.env_seed;
  o.shuffled_cache = &im.shuffled;
  if (!im.seeded) {
    o.env_seed = Seed(config_.train.env_seed);
    o.agent_seed = config_.train.agent_seed;
  } else {
    o.env_seed = std::nullopt;
    o.agent_seed = std::nullopt;
  }
  using Clock = std::chrono::steady_clock;
  Clock::duration excluded{};  // the checks and callbacks as their sample estimates them, the exact curve's evaluations
  Clock::duration measured{};  // what of it was measured: the timed episodes' checks and callbacks, the evaluations
  // 1 + the next episode of the exact curve's every-`exact_every` points (a count, not a 64-bit
  // division an episode).
  std::int64_t exact_due = im.exact_every > 0 ? (o.first_episode / im.exact_every + 1) * im.exact_every : -1;
  // The tracker's check of the agent's greedy policy (its greedy bytes where it keeps them in
  // step); `all`: every changed start rolled out, for the exact mean return.
  const auto check_tracker = [&im](bool all) {
    const Learner& ag = *im.agent;
    return all ? im.tracker->check_all(ag.q(), ag.exploit_masks(), ag.greedy_bytes())
               : im.tracker->check(ag.q(), ag.exploit_masks(), ag.greedy_bytes());
  };
  std::exception_ptr callback_error;
  const auto t0 = Clock::now();
  std::visit(
      [&](auto& env) {
        // Rows-only agents report each row they update, so the check looks at those again only.
        const bool tracking = im.check_every > 0 && im.first_optimal < 0;
        Metered metered(env, im.meter);
        im.agent->train(metered, o, [&](const EpisodeRecord& rec) {
          im.meter.end_episode();
          EpisodeMetrics& m = im.last;
          m.rec = rec;
          m.fare = im.meter.episode().fare;
          m.cost = im.meter.episode().cost;
          m.weather = metered.start_weather();
          im.stats.add(rec);
          m.greedy_exact = std::numeric_limits<double>::quiet_NaN();
          const bool exact_point = rec.episode + 1 == exact_due;  // (rec.episode + 1) % exact_every == 0
          if (exact_point) [[unlikely]] exact_due += im.exact_every;
          // This episode's checks and callback are timed, standing for the `timing_weight`
          // episodes of its stride (two clock reads an episode cost more than a check of a few
          // rows); the exact curve's rare, long evaluations are timed on their own.
          const bool timed = --im.timing_left <= 0;
          const auto t_episode = timed ? Clock::now() : Clock::time_point{};
          Clock::duration evaluated{};  // the exact curve's evaluation in this episode
          if (im.check_every > 0 && im.first_optimal < 0 && (rec.episode + 1) % im.check_every == 0) [[unlikely]] {
            // Until the first optimum: every start whose greedy path changed is rolled out again,
            // which gives the exact mean return too.
            if (!im.rows_only) im.tracker->touch_all();
            const bool optimal = check_tracker(im.exact_curve);
            if (optimal) {
              im.first_optimal = rec.episode;
              im.steps_to_optimal = im.stats.steps();
            }
            if (im.exact_curve) m.greedy_exact = im.tracker->mean_return();
          } else if (exact_point && (im.check_every == 0 || im.first_optimal >= 0)) [[unlikely]] {
            const auto c0 = Clock::now();
            if (im.tracker) {
              // After the first optimum the rows are no longer reported: all may have changed.
              im.tracker->touch_all();
              check_tracker(true);
              m.greedy_exact = im.tracker->mean_return();
            } else {
              m.greedy_exact = assess_policy(config_, mdp(), im.agent->greedy(), 0).exact_return;
            }
            evaluated = Clock::now() - c0;
            excluded += evaluated;
            measured += evaluated;
          }
          // A callback that throws stops the training after this episode, as one that returns
          // false, and its exception is rethrown once the session is whole again (it escaped
          // through the agent's loop before, leaving the session unseeded and its checkpoint
          // at odds with the fare meter).
          bool go = false;
          try {
            go = !keep_going || keep_going(m);
          } catch (...) {
            callback_error = std::current_exception();
          }
          if (timed) [[unlikely]] {
            const Clock::duration took = Clock::now() - t_episode - evaluated;
            excluded += took * im.timing_weight;
            measured += took;
            // The next stride: 1..63 episodes, uniform (mean 32).
            im.timing_weight = im.timing_left = 1 + static_cast<std::int64_t>(splitmix64(im.timing_rng) % 63);
          }
          return go;
        }, tracking && im.rows_only ? im.tracker.get() : nullptr);
      },
      im.env);
  im.seeded = true;
  // The estimate of the callbacks' time may exceed the wall time by chance (a slow callback
  // standing for many: a short run's 1000 episodes showed "0 us"); then only what was measured
  // is left out, the checks and the timed callbacks: an upper bound, never below zero.
  const Clock::duration wall = Clock::now() - t0;
  im.seconds += std::max(0.0, std::chrono::duration<double>(excluded <= wall ? wall - excluded : wall - measured).count());
  if (callback_error) std::rethrow_exception(callback_error);
  return episodes_done() - o.first_episode;
}

std::string TrainingSession::checkpoint(const LogPositions& logs) const {
  std::string out;
  checkpoint_to(out, logs);
  return out;
}

void TrainingSession::checkpoint_to(std::string& out, const LogPositions& logs) const {
  const Impl& im = *impl_;
  SMARTTAXI_CHECK(!logs.kept || (logs.metrics.rows == static_cast<std::uint64_t>(episodes_done()) &&
                                 logs.trips.rows == static_cast<std::uint64_t>(im.meter.cumulative().trips)));
  SMARTTAXI_CHECK(logs.kept || logs == LogPositions{});
  const std::size_t payload_at = begin_binfile(out, {BinKind::checkpoint, config_.env_id(), num_states(), kNumActions});
  ByteWriter w(std::move(out));
  w.put_string(kCheckpointTag);
  if (im.config_toml.empty()) im.config_toml = to_toml(config_);
  w.put_string(im.config_toml);
  w.put(static_cast<std::uint8_t>(im.seeded));
  w.put(im.seconds);
  std::visit([&](const auto& env) { env.save_state(w); }, im.env);
  im.agent->save_state(w);
  im.meter.save_state(w);
  im.stats.save_state(w);
  w.put(im.first_optimal);
  w.put(im.steps_to_optimal);
  w.put(static_cast<std::uint8_t>(logs.kept));
  w.put(logs.metrics.bytes);
  w.put(logs.metrics.rows);
  w.put(logs.trips.bytes);
  w.put(logs.trips.rows);
  if (logs.kept) {
    SMARTTAXI_CHECK(logs.metrics.has_crc && logs.trips.has_crc);
    w.put(logs.metrics.crc);
    w.put(logs.trips.crc);
  }
  out = w.release();
  end_binfile(out, payload_at);
}

TrainingSession TrainingSession::resume(const RunConfig& config, std::string_view bytes, const std::string& what,
                                        LogPositions* logs) {
  TrainingSession s(config);
  BinHeader h;
  const std::string payload = decode_binfile(bytes, what, h);
  if (h.kind != BinKind::checkpoint) throw Error(fmt::format("{} is not a checkpoint", what));
  if (h.env_id != config.env_id() || h.num_states != s.num_states() || h.num_actions != kNumActions) {
    throw Error(fmt::format("{} is a checkpoint for environment '{}' ({} states), not '{}' ({} states)", what, h.env_id,
                            h.num_states, config.env_id(), s.num_states()));
  }
  ByteReader r(payload, what);
  if (r.get_string() != kCheckpointTag) throw Error(fmt::format("{} is a checkpoint of another format", what));
  Impl& im = *s.impl_;
  im.config_toml = to_toml(s.config_);
  if (r.get_string() != im.config_toml) throw Error(fmt::format("{} was written by a run with another config (or by an older smart-taxi, whose config text differs): "
                            "train it anew under another --out", what));
  const auto seeded = r.get<std::uint8_t>();
  if (seeded > 1) throw Error(fmt::format("{} is corrupt (seeded flag)", what));
  im.seeded = seeded != 0;
  im.seconds = r.get<double>();
  if (!std::isfinite(im.seconds) || im.seconds < 0) throw Error(fmt::format("{} is corrupt (training time)", what));
  std::visit([&](auto& env) { env.load_state(r); }, im.env);
  im.agent->load_state(r);
  im.meter.load_state(r);
  im.stats.load_state(r, what);
  const std::int64_t n = im.stats.episodes();
  if (n > config.train.episodes) throw Error(fmt::format("{} holds too many episodes", what));
  // The sums agree with the fare meter's counts; a run that trained has seeded its generators.
  const IncomeTotals& metered = im.meter.cumulative();
  if (im.meter.episodes_closed() != n || metered.steps != im.stats.steps() || im.seeded != (n > 0)) {
    throw Error(fmt::format("{} is corrupt (the episodes do not match the fare meter)", what));
  }
  im.first_optimal = r.get<std::int64_t>();
  im.steps_to_optimal = r.get<std::int64_t>();
  if (im.first_optimal < -1 || im.first_optimal >= n || im.steps_to_optimal < -1 ||
      im.steps_to_optimal > im.stats.steps() || (im.first_optimal < 0) != (im.steps_to_optimal < 0) ||
      (im.first_optimal >= 0 && im.steps_to_optimal < im.first_optimal + 1)) {
    throw Error(fmt::format("{} is corrupt (first optimal episode)", what));
  }
  LogPositions at;
  const auto kept = r.get<std::uint8_t>();
  at.kept = kept == 1;
  at.metrics.bytes = r.get<std::uint64_t>();
  at.metrics.rows = r.get<std::uint64_t>();
  at.trips.bytes = r.get<std::uint64_t>();
  at.trips.rows = r.get<std::uint64_t>();
  // A log holds a header line and at least one byte per row; its rows are the episodes and the trips.
  const bool logs_ok =
      kept <= 1 && (at.kept ? at.metrics.rows == static_cast<std::uint64_t>(n) &&
                                  at.trips.rows == static_cast<std::uint64_t>(metered.trips) &&
                                  at.metrics.bytes > at.metrics.rows && at.trips.bytes > at.trips.rows &&
                                  at.metrics.bytes <= (std::uint64_t{1} << 62) && at.trips.bytes <= (std::uint64_t{1} << 62)
                            : at == LogPositions{});
  if (!logs_ok) throw Error(fmt::format("{} is corrupt (log positions)", what));
  if (at.kept && !r.at_end()) {  // (a checkpoint of before 2026-12-25 ends here)
    at.metrics.crc = r.get<std::uint32_t>();
    at.trips.crc = r.get<std::uint32_t>();
    at.metrics.has_crc = at.trips.has_crc = true;
  }
  if (!r.at_end()) throw Error(fmt::format("{} has unexpected trailing data", what));
  if (logs != nullptr) *logs = at;
  return s;
}

}  // namespace smarttaxi
