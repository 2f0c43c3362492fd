// Tariff, money helpers, road distances and the money reward tables (see fare.hpp).
#include "smarttaxi/fare.hpp"

#include <cmath>
#include <cstdlib>
#include <limits>

#include <fmt/format.h>

#include "smarttaxi/error.hpp"

namespace smarttaxi {

const char* weather_name(Weather w) {
  switch (w) {
    case Weather::sunny: return "sunny";
    case Weather::rainy: return "rainy";
    case Weather::snowy: return "snowy";
  }
  return "?";
}

Weather parse_weather(std::string_view text) {
  if (text == "sunny") return Weather::sunny;
  if (text == "rainy") return Weather::rainy;
  if (text == "snowy") return Weather::snowy;
  throw Error(fmt::format("unknown weather '{}': expected sunny, rainy or snowy", text));
}

std::string format_dollars(Cents c) {
  const Cents a = c < 0 ? -c : c;
  return fmt::format("{}{}.{:02d}", c < 0 ? "-" : "", a / 100, a % 100);
}

std::string format_money(Cents c) {
  const std::string d = format_dollars(c);
  return c < 0 ? "-$" + d.substr(1) : "$" + d;
}

Cents dollars_to_cents(double dollars, std::string_view what) {
  if (!std::isfinite(dollars) || std::fabs(dollars) > 1e12) {
    throw Error(fmt::format("{} must be a finite amount of dollars, got {}", what, dollars));
  }
  const double c = dollars * 100.0;
  const double r = std::round(c);
  if (std::fabs(c - r) > 1e-6) {
    throw Error(fmt::format("{} must be a whole number of cents, got {}", what, dollars));
  }
  return static_cast<Cents>(r);
}

void Tariff::validate() const {
  // Bounded above too: a rate times a trip's cells or steps, and a run's totals over its trips,
  // stay inside the cents' 64 bits (a rate of 10^11 dollars overflowed `fare` into negative fares).
  auto nonneg = [](const char* name, Cents v) {
    if (v < 0) throw Error(fmt::format("fare {} must be >= 0, got {}", name, format_dollars(v)));
    if (v > kMaxTariffCents) {
      throw Error(fmt::format("fare {} must be at most {} dollars, got {}", name, format_dollars(kMaxTariffCents),
                              format_dollars(v)));
    }
  };
  nonneg("flag_drop", flag_drop);
  nonneg("per_cell", per_cell);
  nonneg("per_idle_step", per_idle_step);
  for (int w = 0; w < kNumWeathers; ++w) {
    const Cents v = weather_surcharge[static_cast<std::size_t>(w)];
    if (v < 0 || v > kMaxTariffCents) {
      throw Error(fmt::format("fare weather_surcharge.{} must be in [0, {}] dollars, got {}",
                              weather_name(weather_from_index(w)), format_dollars(kMaxTariffCents), format_dollars(v)));
    }
  }
  if (!(tip_share >= 0.0 && tip_share <= 1.0)) {
    throw Error(fmt::format("fare tip_share must be in [0, 1], got {}", tip_share));
  }
  nonneg("cost_per_move", cost_per_move);
  nonneg("illegal_fine", illegal_fine);
}

Cents Tariff::tip_on(Cents metered) const {
  if (tip_share == 0.0) return 0;
  return static_cast<Cents>(std::floor(tip_share * static_cast<double>(metered) + 0.5));
}

void detail::throw_bad_trip(long long cells, long long idle_steps) {
  throw Error(fmt::format("a trip needs cells >= 0 and steps >= 0, got {} and {}", cells, idle_steps));
}

RewardMode parse_reward_mode(std::string_view text) {
  if (text == "gym") return RewardMode::gym;
  if (text == "income") return RewardMode::income;
  throw Error(fmt::format("unknown reward mode '{}': expected gym or income", text));
}

const char* reward_mode_name(RewardMode m) { return m == RewardMode::gym ? "gym" : "income"; }

std::vector<std::uint16_t> road_distances(const TaxiMap& map) {
  const int R = map.rows(), C = map.cols(), N = R * C;
  constexpr std::uint16_t kFar = std::numeric_limits<std::uint16_t>::max();
  std::vector<std::uint16_t> d(static_cast<std::size_t>(N) * static_cast<std::size_t>(N), kFar);
  std::vector<int> queue(static_cast<std::size_t>(N));  // breadth first: each cell enters once
  for (int from = 0; from < N; ++from) {
    std::uint16_t* row = d.data() + static_cast<std::size_t>(from) * static_cast<std::size_t>(N);
    std::size_t head = 0, tail = 0;
    queue[tail++] = from;
    row[from] = 0;
    while (head < tail) {
      const int x = queue[head++];
      const int r = x / C, c = x % C;
      int nb[4];
      int n = 0;
      if (r + 1 < R) nb[n++] = x + C;
      if (r > 0) nb[n++] = x - C;
      if (c + 1 < C && map.open_east(r, c)) nb[n++] = x + 1;
      if (c > 0 && map.open_west(r, c)) nb[n++] = x - 1;
      for (int i = 0; i < n; ++i) {
        if (row[nb[i]] == kFar) {
          row[nb[i]] = static_cast<std::uint16_t>(row[x] + 1);
          queue[tail++] = nb[i];
        }
      }
    }
  }
  return d;
}

IncomeRewards::IncomeRewards(const TaxiModel& model, const Tariff& tariff)
    : model_(&model), tariff_(tariff) {
  tariff_.validate();
  const TaxiMap& map = model.map();
  const std::vector<std::uint16_t> road = road_distances(map);
  const auto N = static_cast<std::size_t>(map.rows() * map.cols());
  const int L = map.num_locs();
  dist_.resize(model.num_states());
  for (std::uint32_t s = 0; s < model.num_states(); ++s) {
    const TaxiState t = model.decode(s);
    const auto [dr, dc] = map.loc(t.dest);
    std::size_t from = 0;
    if (t.pass == L) {
      from = model.cell(s);
    } else {
      const auto [pr, pc] = map.loc(t.pass);
      from = static_cast<std::size_t>(pr * map.cols() + pc);
    }
    dist_[s] = road[from * N + static_cast<std::size_t>(dr * map.cols() + dc)];
  }
}

namespace {

// The outcome kinds that decide every money reward.
bool is_move(std::uint32_t a) { return a < 4; }

}  // namespace

double IncomeRewards::income(std::uint32_t s, std::uint32_t a, std::uint32_t next, bool terminated, Weather w) const {
  const Tariff& t = tariff_;
  const double tip = 1.0 + t.tip_share;
  double cents = 0;
  if (is_move(a)) {
    cents -= static_cast<double>(t.cost_per_move);
    cents += tip * static_cast<double>(t.per_cell) * (static_cast<double>(dist_[s]) - static_cast<double>(dist_[next]));
  } else if (next == s && !terminated) {
    // Gymnasium's -10 cases: the action changed nothing.
    cents -= static_cast<double>(t.illegal_fine);
  } else if (terminated) {
    cents += tip * static_cast<double>(t.flag_drop) +
             static_cast<double>(t.weather_surcharge[static_cast<std::size_t>(weather_index(w))]);
  }
  return cents / 100.0;
}

double IncomeRewards::metered(std::uint32_t s, std::uint32_t a, std::uint32_t next, bool terminated, Weather w) const {
  const Tariff& t = tariff_;
  Cents cents = 0;
  if (is_move(a)) cents -= t.cost_per_move;
  if (model_->on_board(s)) {
    if (terminated) {
      cents += t.flag_drop + t.weather_surcharge[static_cast<std::size_t>(weather_index(w))];
    } else if (is_move(a) && model_->cell(next) != model_->cell(s)) {
      cents += t.per_cell;
    } else if (model_->on_board(next)) {
      cents += t.per_idle_step;  // a minute aboard without moving (bump, slip in place, failed action)
    }
  }
  return static_cast<double>(cents) / 100.0;
}

TabularMdp money_table(const TabularMdp& table, const TaxiModel& model, const Tariff& tariff, bool metered) {
  const IncomeRewards rewards(model, tariff);
  const std::uint32_t taxi_states = model.num_states();
  SMARTTAXI_CHECK(table.num_states % taxi_states == 0 && table.num_states / taxi_states <= kNumWeathers);
  TabularMdp out = table;
  for (std::uint32_t s = 0; s < out.num_states; ++s) {
    const Weather w = weather_from_index(static_cast<int>(s / taxi_states));
    const std::uint32_t ts = s % taxi_states;
    for (std::uint32_t a = 0; a < out.num_actions; ++a) {
      const std::uint32_t k = s * out.num_actions + a;
      for (std::uint32_t i = out.begin[k]; i < out.begin[k + 1]; ++i) {
        Outcome& o = out.outcomes[i];
        const std::uint32_t tn = o.next % taxi_states;
        o.reward = metered ? rewards.metered(ts, a, tn, o.terminated, w) : rewards.income(ts, a, tn, o.terminated, w);
      }
    }
  }
  return out;
}

}  // namespace smarttaxi
