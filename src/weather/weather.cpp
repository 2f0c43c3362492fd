// The weather environment (see weather.hpp and docs/fares-and-weather.md).
#include "smarttaxi/weather.hpp"

#include <array>
#include <optional>

#include <charconv>
#include <cmath>
#include <limits>

#include <fmt/format.h>

#include "smarttaxi/error.hpp"
#include "smarttaxi/fare.hpp"

namespace smarttaxi {

WeatherChange parse_weather_change(std::string_view text) {
  if (text == "step") return WeatherChange::per_step;
  if (text == "episode") return WeatherChange::per_episode;
  throw Error(fmt::format("unknown weather change '{}': expected step or episode", text));
}

const char* weather_change_name(WeatherChange c) { return c == WeatherChange::per_step ? "step" : "episode"; }

PerWeather<Closures> default_closures() {
  PerWeather<Closures> c;
  c[2] = {{2, 1}};  // snow: the middle-row crossing between columns 1 and 2
  return c;
}

TaxiMap close_segments(const TaxiMap& map, const Closures& closed) {
  std::vector<std::string> lines = map.lines();
  for (const ClosedSegment& seg : closed) {
    if (seg.row < 0 || seg.row >= map.rows() || seg.col < 0 || seg.col + 1 >= map.cols()) {
      throw Error(fmt::format("closed segment ({}, {}) is outside the map: row 0..{}, column 0..{} (the street "
                              "between column col and col + 1)",
                              seg.row, seg.col, map.rows() - 1, map.cols() - 2));
    }
    char& sep = lines[static_cast<std::size_t>(1 + seg.row)][static_cast<std::size_t>(2 * seg.col + 2)];
    if (sep != ':') {
      throw Error(fmt::format("closed segment ({}, {}): there is no open street east of that cell (already a wall)",
                              seg.row, seg.col));
    }
    sep = '|';
  }
  TaxiMap out(lines);
  const std::vector<std::uint16_t> d = road_distances(out);
  for (std::uint16_t x : d) {
    if (x == std::numeric_limits<std::uint16_t>::max()) {
      throw Error(fmt::format("closed segments {} cut the map in two: every cell must stay reachable",
                              closures_string(closed)));
    }
  }
  return out;
}

Closures parse_closures(std::string_view text) {
  Closures out;
  std::size_t i = 0;
  auto is_sep = [](char ch) { return ch == ' ' || ch == ';' || ch == '\t'; };
  auto bad = [&] {
    return Error(fmt::format("bad closed segments '{}': expected row,col pairs such as \"2,1 3,3\"", text));
  };
  auto read_int = [&](int& v) {
    const char* b = text.data() + i;
    const char* e = text.data() + text.size();
    const auto [ptr, ec] = std::from_chars(b, e, v);
    if (ec != std::errc() || ptr == b) throw bad();
    i += static_cast<std::size_t>(ptr - b);
  };
  for (;;) {
    while (i < text.size() && is_sep(text[i])) ++i;
    if (i == text.size()) break;
    ClosedSegment seg;
    read_int(seg.row);
    if (i == text.size() || text[i] != ',') throw bad();
    ++i;
    read_int(seg.col);
    if (i < text.size() && !is_sep(text[i])) throw bad();
    out.push_back(seg);
  }
  return out;
}

std::string closures_string(const Closures& closed) {
  std::string out;
  for (const ClosedSegment& seg : closed) out += fmt::format("{}{},{}", out.empty() ? "" : " ", seg.row, seg.col);
  return out;
}

void WeatherConfig::validate() const {
  // The name is formatted only for the error (validate runs once per run of a batch).
  auto check_prob = [](const auto& name, double p) {
    if (!(p >= 0.0 && p <= 1.0)) throw Error(fmt::format("weather {} must be in [0, 1], got {}", name(), p));
  };
  for (int i = 0; i < kNumWeathers; ++i) {
    const auto ui = static_cast<std::size_t>(i);
    const char* wn = weather_name(weather_from_index(i));
    double sum = 0;
    for (int j = 0; j < kNumWeathers; ++j) {
      check_prob([&] { return fmt::format("transition[{}][{}]", wn, weather_name(weather_from_index(j))); },
                 transition[ui][static_cast<std::size_t>(j)]);
      sum += transition[ui][static_cast<std::size_t>(j)];
    }
    if (!(std::fabs(sum - 1.0) <= 1e-12)) {
      throw Error(fmt::format("weather transition row '{}' sums to {:.17g}, not 1 (within 1e-12)", wn, sum));
    }
    check_prob([&] { return fmt::format("forward.{}", wn); }, forward[ui]);
    check_prob([&] { return fmt::format("fickle.{}", wn); }, fickle[ui]);
    if (!(dropoff_bonus[ui] >= 0.0 && std::isfinite(dropoff_bonus[ui]))) {
      throw Error(fmt::format("weather dropoff_bonus.{} must be a finite number >= 0, got {}", wn, dropoff_bonus[ui]));
    }
    double weights = 0;
    for (double x : passenger_start[ui]) {
      if (!(x >= 0.0 && std::isfinite(x))) {
        throw Error(fmt::format("weather passenger_start.{} weights must be finite numbers >= 0, got {}", wn, x));
      }
      weights += x;
    }
    if (!(weights > 0.0)) throw Error(fmt::format("weather passenger_start.{} weights must not all be 0", wn));
    // The closures last found valid on this thread are not checked again (every run of a batch
    // validates the same ones, and the check builds the map and its road distances).
    thread_local std::array<std::optional<Closures>, kNumWeathers> valid;
    if (valid[ui] != closed[ui]) {
      try {
        (void)close_segments(TaxiMap::gymnasium(), closed[ui]);
      } catch (const Error& e) {
        throw Error(fmt::format("weather closed.{}: {}", wn, e.what()));
      }
      valid[ui] = closed[ui];
    }
  }
  tariff.validate();
  if (max_episode_steps < 0) {
    throw Error(fmt::format("max_episode_steps must be >= 0 (0 = no limit), got {}", max_episode_steps));
  }
}

PerWeather<double> stationary_distribution(const std::array<PerWeather<double>, kNumWeathers>& p) {
  // Power iteration from uniform; the 3x3 chain converges quickly, and 1e5 rounds of a
  // doubly-squared matrix are far more than enough. Squaring keeps it exact to rounding.
  std::array<PerWeather<double>, kNumWeathers> m = p;
  for (int round = 0; round < 60; ++round) {
    std::array<PerWeather<double>, kNumWeathers> sq{};
    for (std::size_t i = 0; i < 3; ++i)
      for (std::size_t j = 0; j < 3; ++j)
        for (std::size_t k = 0; k < 3; ++k) sq[i][j] += m[i][k] * m[k][j];
    m = sq;
  }
  PerWeather<double> pi{};
  for (std::size_t j = 0; j < 3; ++j) pi[j] = (m[0][j] + m[1][j] + m[2][j]) / 3.0;
  const double total = pi[0] + pi[1] + pi[2];
  for (double& x : pi) x /= total;
  return pi;
}

PerWeather<double> WeatherConfig::initial_distribution() const {
  if (fixed) {
    PerWeather<double> d{};
    d[static_cast<std::size_t>(weather_index(*fixed))] = 1.0;
    return d;
  }
  return stationary_distribution(transition);
}

// ---------------------------------------------------------------------------------------------
// Model

WeatherModel::WeatherModel(const WeatherConfig& config) : config_(config) {
  config_.validate();
  for (int w = 0; w < kNumWeathers; ++w) {
    const double p = config_.forward[static_cast<std::size_t>(w)];
    TaxiConfig tc;
    tc.max_episode_steps = config_.max_episode_steps;
    if (p < 1.0) {
      tc.version = TaxiVersion::v4;  // Gymnasium 1.3+'s corrected rainy model
      tc.is_rainy = true;
      tc.rainy_probability = p;
    }
    const TaxiMap map = close_segments(TaxiMap::gymnasium(), config_.closed[static_cast<std::size_t>(w)]);
    taxi_[static_cast<std::size_t>(w)] = std::make_shared<const TaxiModel>(tc, map);
  }
  const TaxiModel& geo = *taxi_[0];
  taxi_states_ = geo.num_states();
  const auto L = static_cast<std::uint32_t>(geo.map().num_locs());
  const std::uint32_t S = taxi_states_ * kNumWeathers;

  const PerWeather<double> w0 = config_.initial_distribution();
  double run = 0;
  for (std::size_t w = 0; w < 3; ++w) {
    run += w0[w];
    weather_cum_[w] = run;
  }

  // Weather transition used by a step: the chain (per step, not fixed) or the identity.
  const bool chain = config_.change == WeatherChange::per_step && !config_.fixed;
  MdpBuilder b(S, kNumActions);
  for (std::uint32_t s = 0; s < S; ++s) {
    const std::uint32_t wi = s / taxi_states_;
    const std::uint32_t ts = s % taxi_states_;
    const TaxiModel& road = *taxi_[wi];
    const double f = config_.fickle[wi];
    const double bonus = config_.dropoff_bonus[wi];
    for (std::uint32_t a = 0; a < kNumActions; ++a) {
      b.next_pair();
      for (const Outcome& o : road.mdp().at(ts, a)) {
        const double reward = o.reward + (o.terminated ? bonus : 0.0);
        // Destination change: only on a move that changes the taxi's cell with the passenger aboard.
        const bool can_change = f > 0.0 && a < 4 && geo.on_board(ts) && geo.cell(o.next) != geo.cell(ts);
        const int old_dest = geo.dest(ts);
        for (int variant = -1; variant < static_cast<int>(L); ++variant) {
          double p_dest = 0;
          std::uint32_t tn = o.next;
          if (variant < 0) {
            p_dest = can_change ? 1.0 - f : 1.0;
          } else {
            if (!can_change || variant == old_dest) continue;
            p_dest = f / static_cast<double>(L - 1);
            tn = geo.with_dest(o.next, variant);
          }
          if (p_dest <= 0.0) continue;
          for (std::uint32_t wn = 0; wn < static_cast<std::uint32_t>(kNumWeathers); ++wn) {
            const double p_w = chain ? config_.transition[wi][wn] : (wn == wi ? 1.0 : 0.0);
            if (p_w <= 0.0) continue;
            b.add(o.prob * p_dest * p_w, wn * taxi_states_ + tn, reward, o.terminated);
          }
        }
      }
    }
  }
  // Start states: Gymnasium's distribution, or re-weighted by the passenger's letter.
  const std::vector<double>& base_init = geo.mdp().initial;
  PerWeather<std::vector<double>> start;
  for (std::size_t w = 0; w < 3; ++w) {
    const std::array<double, 4>& wt = config_.passenger_start[w];
    const bool even = wt[0] == wt[1] && wt[1] == wt[2] && wt[2] == wt[3];
    if (even || L != 4) {
      start[w] = base_init;
      start_cum_[w] = geo.mdp().initial_cum;
      continue;
    }
    const double total = wt[0] + wt[1] + wt[2] + wt[3];
    const double cells = static_cast<double>(geo.map().rows() * geo.map().cols());
    start[w].assign(taxi_states_, 0.0);
    start_cum_[w].assign(taxi_states_, 0.0);
    double acc = 0;
    for (std::uint32_t ts = 0; ts < taxi_states_; ++ts) {
      // Gymnasium's start: any cell, passenger at a letter, destination another letter (uniform).
      if (base_init[ts] > 0.0) {
        const TaxiState t = geo.decode(ts);
        start[w][ts] = wt[static_cast<std::size_t>(t.pass)] / total / (static_cast<double>(L - 1) * cells);
      }
      acc += start[w][ts];
      start_cum_[w][ts] = acc;
    }
  }
  for (std::size_t w = 0; w < 3; ++w) start_index_[w] = CumulativeIndex(start_cum_[w]);
  std::vector<double> initial(S, 0.0);
  for (std::uint32_t s = 0; s < S; ++s) initial[s] = w0[s / taxi_states_] * start[s / taxi_states_][s % taxi_states_];
  mask_.resize(S);
  for (std::uint32_t s = 0; s < S; ++s) mask_[s] = taxi_[s / taxi_states_]->action_mask(s % taxi_states_);
  TabularMdp gym = b.finish(std::move(initial));
  metered_ = money_table(gym, geo, config_.tariff, /*metered=*/true);
  mdp_ = config_.reward == RewardMode::income ? money_table(gym, geo, config_.tariff) : std::move(gym);
}

void WeatherModel::check_state(std::uint64_t s) const {
  if (s >= num_states()) {
    throw Error(fmt::format("state {} is out of range: states are 0..{}", s, num_states() - 1));
  }
}

WeatherModelPtr make_weather_model(const WeatherConfig& config) { return std::make_shared<const WeatherModel>(config); }

// ---------------------------------------------------------------------------------------------
// Env

WeatherEnv::WeatherEnv(const WeatherConfig& config) : WeatherEnv(make_weather_model(config)) {}

WeatherEnv::WeatherEnv(WeatherModelPtr model) : model_(std::move(model)) {
  if (model_ == nullptr) throw Error("WeatherEnv needs a model, not a null pointer");
  sim_.mdp = &model_->mdp();
  geometry_ = &model_->geometry();
  taxi_states_ = model_->taxi_states();
  sim_.max_steps = model_->config().max_episode_steps;
}

ResetResult WeatherEnv::reset(const Seed& seed) {
  rng_ = Pcg64(seed);
  has_rng_ = true;
  return start_episode();
}

ResetResult WeatherEnv::reset() {
  ensure_generator();
  return start_episode();
}

void WeatherEnv::seed_from_entropy() {
  // Gymnasium seeds from OS entropy when reset() or np_random comes first without a seed.
  rng_ = Pcg64(Seed::from_entropy());
  has_rng_ = true;
}

ResetResult WeatherEnv::start_episode() {
  std::uint32_t w = 0;
  const WeatherConfig& c = model_->config();
  if (c.fixed) {
    w = static_cast<std::uint32_t>(weather_index(*c.fixed));
  } else {
    const double u = rng_.random();
    const PerWeather<double>& cum = model_->weather_cum();
    w = 0;
    while (w < 3 && !(cum[w] > u)) ++w;
    if (w == 3) w = 0;  // Gymnasium's categorical_sample fallback
  }
  const Weather weather = weather_from_index(static_cast<int>(w));
  const std::uint32_t ts = model_->start_index(weather).sample53(model_->start_cum(weather), rng_.random53());
  sim_.start(w * taxi_states_ + ts);
  last_action_ = -1;
  has_reset_ = true;
  return {sim_.state, 1.0, model_->action_mask(sim_.state)};
}

void WeatherEnv::throw_bad_action(int action) {
  throw Error(fmt::format("invalid action {}: actions are 0..5 (South, North, East, West, Pickup, Dropoff)", action));
}

void WeatherEnv::throw_reset_needed() { throw Error("step() called before reset(): reset the environment first"); }

std::vector<std::uint32_t> lift_blind_policy(const std::vector<std::uint32_t>& blind, const WeatherModel& model) {
  SMARTTAXI_CHECK(blind.size() == model.taxi_states());
  std::vector<std::uint32_t> out(model.num_states());
  for (std::uint32_t s = 0; s < model.num_states(); ++s) out[s] = blind[model.taxi_state(s)];
  return out;
}

void WeatherEnv::save_state(ByteWriter& w) const {
  save_pcg64(w, rng_.get_state());
  w.put(sim_.state);
  w.put(static_cast<std::int32_t>(last_action_));
  w.put(static_cast<std::int32_t>(sim_.elapsed));
  w.put(static_cast<std::uint8_t>(has_reset_));
  w.put(static_cast<std::uint8_t>(has_rng_));
}

void WeatherEnv::load_state(ByteReader& r) {
  const Pcg64::State rng = load_pcg64(r);
  const auto state = r.get<std::uint32_t>();
  const auto last = r.get<std::int32_t>();
  const auto elapsed = r.get<std::int32_t>();
  const bool has_reset = r.get<std::uint8_t>() != 0;
  const bool has_rng = r.get<std::uint8_t>() != 0;
  model_->check_state(state);
  if (last < -1 || last >= static_cast<int>(kNumActions) || elapsed < 0) {
    throw Error("checkpoint holds an invalid weather env state");
  }
  rng_.set_state(rng);
  sim_.state = state;
  last_action_ = last;
  sim_.elapsed = elapsed;
  has_reset_ = has_reset;
  has_rng_ = has_rng;
}

}  // namespace smarttaxi
