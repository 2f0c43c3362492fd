// The weather environment (see weather.hpp and docs/fares-and-weather.md).
#include "smarttaxi/weather.hpp"

#include <cmath>
#include <random>

#include <fmt/format.h>

#include "smarttaxi/error.hpp"

namespace smarttaxi {

WeatherChange parse_weather_change(std::string_view text) {
  if (text == "step") return WeatherChange::per_step;
  if (text == "episode") return WeatherChange::per_episode;
  throw Error(fmt::format("unknown weather change '{}': expected step or episode", text));
}

const char* weather_change_name(WeatherChange c) { return c == WeatherChange::per_step ? "step" : "episode"; }

void WeatherConfig::validate() const {
  auto check_prob = [](const std::string& name, double p) {
    if (!(p >= 0.0 && p <= 1.0)) throw Error(fmt::format("weather {} must be in [0, 1], got {}", name, p));
  };
  for (int i = 0; i < kNumWeathers; ++i) {
    const auto ui = static_cast<std::size_t>(i);
    const char* wn = weather_name(weather_from_index(i));
    double sum = 0;
    for (int j = 0; j < kNumWeathers; ++j) {
      check_prob(fmt::format("transition[{}][{}]", wn, weather_name(weather_from_index(j))),
                 transition[ui][static_cast<std::size_t>(j)]);
      sum += transition[ui][static_cast<std::size_t>(j)];
    }
    if (!(std::fabs(sum - 1.0) <= 1e-12)) {
      throw Error(fmt::format("weather transition row '{}' sums to {:.17g}, not 1 (within 1e-12)", wn, sum));
    }
    check_prob(fmt::format("forward.{}", wn), forward[ui]);
    check_prob(fmt::format("fickle.{}", wn), fickle[ui]);
    if (!(dropoff_bonus[ui] >= 0.0 && std::isfinite(dropoff_bonus[ui]))) {
      throw Error(fmt::format("weather dropoff_bonus.{} must be a finite number >= 0, got {}", wn, dropoff_bonus[ui]));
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
    taxi_[static_cast<std::size_t>(w)] = make_taxi_model(tc);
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
  std::vector<double> initial(S, 0.0);
  const std::vector<double>& base_init = geo.mdp().initial;
  for (std::uint32_t s = 0; s < S; ++s) initial[s] = w0[s / taxi_states_] * base_init[s % taxi_states_];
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
  SMARTTAXI_CHECK(model_ != nullptr);
  mdp_ = &model_->mdp();
  geometry_ = &model_->geometry();
  taxi_states_ = model_->taxi_states();
  max_steps_ = model_->config().max_episode_steps;
}

ResetResult WeatherEnv::reset(const Seed& seed) {
  rng_ = Pcg64(seed);
  has_rng_ = true;
  return start_episode();
}

ResetResult WeatherEnv::reset() {
  if (!has_rng_) {
    std::random_device rd;
    const std::uint64_t entropy = (static_cast<std::uint64_t>(rd()) << 32) | rd();
    rng_ = Pcg64(Seed(entropy));
    has_rng_ = true;
  }
  return start_episode();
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
  const std::uint32_t ts = sample_cumulative(geometry_->mdp().initial_cum, rng_.random());
  state_ = w * taxi_states_ + ts;
  last_action_ = -1;
  elapsed_ = 0;
  has_reset_ = true;
  return {state_, 1.0, geometry_->action_mask(ts)};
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

}  // namespace smarttaxi
