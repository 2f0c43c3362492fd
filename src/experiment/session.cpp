#include "smarttaxi/session.hpp"

#include <chrono>
#include <cmath>
#include <variant>

#include <fmt/format.h>

#include "smarttaxi/agents/dyna.hpp"
#include "smarttaxi/agents/evaluate.hpp"
#include "smarttaxi/agents/masks.hpp"
#include "smarttaxi/agents/presets.hpp"
#include "smarttaxi/agents/tabular.hpp"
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
using AgentVariant = std::variant<SarsaAgent, ExpectedSarsaAgent, QLearningAgent, DoubleQAgent, DynaQAgent,
                                  PrioritizedSweepingAgent, RandomAgent>;

WeatherConfig weather_config(const RunConfig& c) {
  WeatherConfig w = c.weather;
  w.tariff = c.tariff;
  w.reward = c.reward;
  return w;
}

EnvVariant make_env(const RunConfig& c) {
  switch (c.env_kind) {
    case EnvKind::taxi:
      if (c.reward != RewardMode::gym) throw Error("--reward income is available on the weather env only for now");
      return EnvVariant(std::in_place_type<TaxiEnv>, c.taxi);
    case EnvKind::weather: return EnvVariant(std::in_place_type<WeatherEnv>, weather_config(c));
    case EnvKind::weather_blind: return EnvVariant(std::in_place_type<WeatherBlindEnv>, weather_config(c));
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

AgentVariant make_agent(const RunConfig& c, std::uint32_t S, const ActionMasks& explore, const ActionMasks& exploit) {
  const AgentConfig& a = c.agent;
  const std::uint64_t seed = c.train.agent_seed;
  constexpr std::uint32_t A = kNumActions;
  switch (a.algo) {
    case Algo::sarsa: return AgentVariant(std::in_place_type<SarsaAgent>, S, A, a, explore, exploit, seed);
    case Algo::expected_sarsa:
      return AgentVariant(std::in_place_type<ExpectedSarsaAgent>, S, A, a, explore, exploit, seed);
    case Algo::q_learning: return AgentVariant(std::in_place_type<QLearningAgent>, S, A, a, explore, exploit, seed);
    case Algo::double_q: return AgentVariant(std::in_place_type<DoubleQAgent>, S, A, a, explore, exploit, seed);
    case Algo::dyna_q: return AgentVariant(std::in_place_type<DynaQAgent>, S, A, a, explore, exploit, seed);
    case Algo::prioritized_sweeping:
      return AgentVariant(std::in_place_type<PrioritizedSweepingAgent>, S, A, a, explore, exploit, seed);
    case Algo::random: return AgentVariant(std::in_place_type<RandomAgent>, S, A, a, explore, exploit, seed);
    default: break;
  }
  throw Error(fmt::format("{} is a planner or a heuristic, not a learning agent: it has no training episodes",
                          algo_name(a.algo)));
}

constexpr std::string_view kCheckpointTag = "smart-taxi training session v1";

// Env steps of all the episodes.
std::int64_t total_steps(const std::vector<EpisodeMetrics>& episodes) {
  std::int64_t n = 0;
  for (const EpisodeMetrics& m : episodes) n += m.rec.steps;
  return n;
}

// An episode's record in a checkpoint, field by field (a struct's padding would carry
// whatever bytes were in memory).
void put_metrics(ByteWriter& w, const EpisodeMetrics& m) {
  w.put(static_cast<std::int64_t>(m.rec.episode));
  w.put(static_cast<std::uint32_t>(m.rec.start));
  w.put(m.rec.ret);
  w.put(static_cast<std::int32_t>(m.rec.steps));
  w.put(static_cast<std::int32_t>(m.rec.penalties));
  w.put(static_cast<std::uint8_t>(m.rec.success));
  w.put(static_cast<std::uint8_t>(m.rec.truncated));
  w.put(m.rec.epsilon);
  w.put(m.rec.alpha);
  w.put(static_cast<std::int64_t>(m.rec.total_steps));
  w.put(static_cast<std::int64_t>(m.fare));
  w.put(static_cast<std::int64_t>(m.cost));
  w.put(static_cast<std::int32_t>(m.weather));
}
// Bytes of one record as put_metrics writes it.
std::size_t metrics_bytes() {
  static const std::size_t n = [] {
    ByteWriter w;
    put_metrics(w, EpisodeMetrics{});
    return w.bytes().size();
  }();
  return n;
}

// Reads what put_metrics wrote for episode `index` of a run on `num_states` states, refusing a
// record that no run could have written.
EpisodeMetrics get_metrics(ByteReader& r, std::int64_t index, std::uint32_t num_states, const std::string& what) {
  EpisodeMetrics m;
  m.rec.episode = r.get<std::int64_t>();
  m.rec.start = r.get<std::uint32_t>();
  m.rec.ret = r.get<double>();
  m.rec.steps = r.get<std::int32_t>();
  m.rec.penalties = r.get<std::int32_t>();
  const auto success = r.get<std::uint8_t>();
  const auto truncated = r.get<std::uint8_t>();
  m.rec.epsilon = r.get<double>();
  m.rec.alpha = r.get<double>();
  m.rec.total_steps = r.get<std::int64_t>();
  m.fare = r.get<std::int64_t>();
  m.cost = r.get<std::int64_t>();
  m.weather = r.get<std::int32_t>();
  m.rec.success = success != 0;
  m.rec.truncated = truncated != 0;
  auto in_unit = [](double x) { return x >= 0.0 && x <= 1.0; };  // false for NaN
  if (m.rec.episode != index || m.rec.start >= num_states || !std::isfinite(m.rec.ret) || m.rec.steps < 0 ||
      m.rec.penalties < 0 || m.rec.penalties > m.rec.steps || success > 1 || truncated > 1 ||
      !in_unit(m.rec.epsilon) || !in_unit(m.rec.alpha) || m.rec.total_steps < m.rec.steps || m.fare < 0 || m.cost < 0 ||
      m.weather < -1 || m.weather >= static_cast<int>(kNumWeathers)) {
    throw Error(fmt::format("{} is corrupt (the record of episode {})", what, index));
  }
  return m;
}

}  // namespace

struct TrainingSession::Impl {
  EnvVariant env;
  ActionMasks explore, exploit;  // as the agent got them (empty = all actions)
  AgentVariant agent;
  FareMeter meter;
  std::vector<EpisodeMetrics> episodes;
  bool seeded = false;
  double seconds = 0;
  // First exact optimum (track_first_optimal): checked every `check_every` episodes, 0 = off.
  int check_every = 0;
  std::int64_t first_optimal = -1;
  std::int64_t steps_to_optimal = -1;
  std::vector<double> v_star;
  std::vector<std::uint32_t> starts;

  Impl(const RunConfig& c, EnvVariant e)
      : env(std::move(e)),
        explore(masks_for(env, c.agent.explore)),
        exploit(masks_for(env, c.agent.exploit)),
        agent(make_agent(c, std::visit([](const auto& x) { return x.num_states(); }, env), explore, exploit)),
        meter(geometry(env), c.tariff) {}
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
  if (im.check_every > 0 && im.v_star.empty()) {
    im.v_star = optimum_for(config_, mdp()).v;
    im.starts = mdp().start_states();
  }
}

std::int64_t TrainingSession::first_optimal_episode() const { return impl_->first_optimal; }
std::int64_t TrainingSession::steps_to_optimal() const { return impl_->steps_to_optimal; }

std::int64_t TrainingSession::episodes_done() const { return static_cast<std::int64_t>(impl_->episodes.size()); }
double TrainingSession::train_seconds() const { return impl_->seconds; }
const std::vector<EpisodeMetrics>& TrainingSession::episodes() const { return impl_->episodes; }
const FareMeter& TrainingSession::meter() const { return impl_->meter; }
const ActionMasks& TrainingSession::explore_masks() const { return impl_->explore; }
const ActionMasks& TrainingSession::exploit_masks() const { return impl_->exploit; }

const QTable& TrainingSession::q() const {
  return std::visit([](const auto& a) -> const QTable& { return a.q(); }, impl_->agent);
}

Policy TrainingSession::greedy() const {
  return std::visit([](const auto& a) { return a.greedy(); }, impl_->agent);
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
  o.max_steps = config_.train.max_steps;
  o.first_episode = episodes_done();
  o.start_order = config_.train.start_order;
  o.start_seed = config_.train.env_seed;
  if (!im.seeded) {
    o.env_seed = Seed(config_.train.env_seed);
    o.agent_seed = config_.train.agent_seed;
  } else {
    o.env_seed = std::nullopt;
    o.agent_seed = std::nullopt;
  }
  using Clock = std::chrono::steady_clock;
  Clock::duration in_callback{};
  const auto t0 = Clock::now();
  std::visit(
      [&](auto& env, auto& agent) {
        Metered metered(env, im.meter);
        train(metered, agent, o, [&](const EpisodeRecord& rec) {
          im.meter.end_episode();
          EpisodeMetrics m;
          m.rec = rec;
          m.fare = im.meter.episode().fare;
          m.cost = im.meter.episode().cost;
          m.weather = metered.start_weather();
          im.episodes.push_back(m);
          const auto c0 = Clock::now();
          if (im.check_every > 0 && im.first_optimal < 0 && (rec.episode + 1) % im.check_every == 0 &&
              is_exactly_optimal(env.mdp(), agent.greedy(), im.v_star, im.starts, config_.taxi.max_episode_steps)) {
            im.first_optimal = rec.episode;
            im.steps_to_optimal = total_steps(im.episodes);
          }
          const bool go = !keep_going || keep_going(im.episodes.back());
          in_callback += Clock::now() - c0;
          return go;
        });
      },
      im.env, im.agent);
  im.seeded = true;
  im.seconds += std::chrono::duration<double>(Clock::now() - t0 - in_callback).count();
  return episodes_done() - o.first_episode;
}

std::string TrainingSession::checkpoint() const {
  const Impl& im = *impl_;
  ByteWriter w;
  w.put_string(kCheckpointTag);
  w.put_string(to_toml(config_));
  w.put(static_cast<std::uint8_t>(im.seeded));
  w.put(im.seconds);
  std::visit([&](const auto& env) { env.save_state(w); }, im.env);
  std::visit([&](const auto& agent) { agent.save_state(w); }, im.agent);
  im.meter.save_state(w);
  w.put(static_cast<std::uint64_t>(im.episodes.size()));
  for (const EpisodeMetrics& m : im.episodes) put_metrics(w, m);
  w.put(im.first_optimal);
  w.put(im.steps_to_optimal);
  return encode_binfile({BinKind::checkpoint, config_.env_id(), num_states(), kNumActions}, w.bytes());
}

TrainingSession TrainingSession::resume(const RunConfig& config, std::string_view bytes, const std::string& what) {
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
  if (r.get_string() != to_toml(s.config_)) {
    throw Error(fmt::format("{} was written by a run with another config", what));
  }
  Impl& im = *s.impl_;
  im.seeded = r.get<std::uint8_t>() != 0;
  im.seconds = r.get<double>();
  if (!std::isfinite(im.seconds) || im.seconds < 0) throw Error(fmt::format("{} is corrupt (training time)", what));
  std::visit([&](auto& env) { env.load_state(r); }, im.env);
  std::visit([&](auto& agent) { agent.load_state(r); }, im.agent);
  im.meter.load_state(r);
  const auto n = r.get<std::uint64_t>();
  if (n > static_cast<std::uint64_t>(config.train.episodes)) throw Error(fmt::format("{} holds too many episodes", what));
  r.need_items(n, metrics_bytes());
  im.episodes.reserve(n);
  // The records add up to the meter's totals (checked sums: later sums of them cannot overflow).
  IncomeTotals sums;
  for (std::uint64_t i = 0; i < n; ++i) {
    const EpisodeMetrics& m = im.episodes.emplace_back(get_metrics(r, static_cast<std::int64_t>(i), s.num_states(), what));
    IncomeTotals e;
    e.steps = m.rec.steps;
    e.fare = m.fare;
    e.cost = m.cost;
    if (!sums.add_checked(e)) throw Error(fmt::format("{} is corrupt (episode totals)", what));
  }
  const IncomeTotals& metered = im.meter.cumulative();
  if (static_cast<std::uint64_t>(im.meter.episodes().size()) != n || sums.steps != metered.steps ||
      sums.fare != metered.fare || sums.cost != metered.cost) {
    throw Error(fmt::format("{} is corrupt (the episodes do not match the fare meter)", what));
  }
  im.first_optimal = r.get<std::int64_t>();
  im.steps_to_optimal = r.get<std::int64_t>();
  if (im.first_optimal < -1 || im.first_optimal >= static_cast<std::int64_t>(n) || im.steps_to_optimal < -1 ||
      im.steps_to_optimal > sums.steps || (im.first_optimal < 0) != (im.steps_to_optimal < 0)) {
    throw Error(fmt::format("{} is corrupt (first optimal episode)", what));
  }
  if (!r.at_end()) throw Error(fmt::format("{} has unexpected trailing data", what));
  return s;
}

}  // namespace smarttaxi
