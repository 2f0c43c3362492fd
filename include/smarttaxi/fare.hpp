/// @file fare.hpp
/// The taxi business on top of the environment: weather names, the tariff (a typed config modelled
/// on New York City's metered yellow-cab fare), money in integer cents, road distances on the map,
/// and the two money reward tables (`income` for learning, `metered` for exact evaluation).
/// See docs/fares-and-weather.md for the units, the defaults and why the two tables differ.
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include "smarttaxi/mdp.hpp"
#include "smarttaxi/taxi.hpp"

namespace smarttaxi {

/// Money in integer US cents: sums of fares reconcile exactly (no rounding drift).
using Cents = std::int64_t;
/// The largest amount of any one tariff entry: $10,000. A trip of 10^6 cells and 10^7 steps
/// then costs at most about 10^13 cents, and a run's totals stay far inside 64 bits.
inline constexpr Cents kMaxTariffCents = 1'000'000;

/// Weather, in the order of the weather state (state = weather * 500 + taxi state).
enum class Weather : std::uint8_t { sunny = 0, rainy = 1, snowy = 2 };
/// Number of weathers.
inline constexpr int kNumWeathers = 3;
/// A value per weather, indexed by `static_cast<int>(Weather)`.
template <class T>
using PerWeather = std::array<T, kNumWeathers>;

/// "sunny", "rainy", "snowy".
const char* weather_name(Weather w);
/// Parses "sunny" / "rainy" / "snowy". Throws smarttaxi::Error on anything else.
Weather parse_weather(std::string_view text);
/// Weather from its index 0..2.
inline Weather weather_from_index(int i) { return static_cast<Weather>(i); }
/// Index 0..2 of a weather.
inline int weather_index(Weather w) { return static_cast<int>(w); }

/// Cents as dollars with two decimals: 370 -> "3.70", -5 -> "-0.05".
std::string format_dollars(Cents c);
/// `c` as money for people: "$12.30", "-$4.05" (the sign before the dollar sign).
std::string format_money(Cents c);
/// Dollars (as a config file or a flag writes them) to cents. Throws smarttaxi::Error if the
/// value is not finite or not a whole number of cents; `what` names the setting in the message.
Cents dollars_to_cents(double dollars, std::string_view what);

/// The tariff and the taxi's costs. Units: one grid cell = 1/5 mile, one step = one minute.
///
/// Defaults: New York City TLC standard metered fare for yellow cabs, in force since
/// 19 December 2022 (published by the NYC Taxi & Limousine Commission, 2023 rate card):
/// $3.00 initial charge, $0.70 per 1/5 mile, $0.70 per minute in slow traffic or stopped.
/// NYC's own surcharges (improvement, congestion, rush hour, MTA tax) are left out; in their place
/// there is a per-trip weather surcharge of our own. The operating cost is about 25 cents per mile
/// for fuel plus maintenance, repair and tires (order of magnitude of AAA's "Your Driving Costs",
/// 2023 edition, for a medium sedan; a rounded figure, configurable), i.e. 5 cents per cell.
struct Tariff {
  Cents flag_drop = 300;       ///< initial charge, metered from the pickup, paid at the drop-off
  Cents per_cell = 70;         ///< distance rate: per cell (1/5 mile) driven with the passenger aboard
  Cents per_idle_step = 70;    ///< time rate: per step (minute) aboard in which the taxi does not move
  PerWeather<Cents> weather_surcharge = {0, 100, 250};  ///< per completed trip, by drop-off weather
  double tip_share = 0.0;      ///< tip as a share of the metered fare (flag + distance + time), in [0, 1]
  Cents cost_per_move = 5;     ///< operating cost (fuel + wear) per move action (0..3), moved or not
  Cents illegal_fine = 1000;   ///< income reward only: fine for an illegal pickup or drop-off (-10 in Gymnasium)
  /// Throws smarttaxi::Error for a negative amount or a tip share outside [0, 1].
  void validate() const;
  /// Tip on a metered fare: round(tip_share * metered) to the nearest cent (halves up).
  Cents tip_on(Cents metered) const;
  bool operator==(const Tariff&) const = default;
};

/// The components of one trip's fare (all in cents).
struct FareBreakdown {
  Cents flag_drop = 0;
  Cents distance = 0;   ///< per_cell * cells driven aboard
  Cents time = 0;       ///< per_idle_step * idle steps aboard
  Cents surcharge = 0;  ///< weather surcharge
  Cents tip = 0;
  /// flag + distance + time (what the tip is computed on).
  Cents metered() const { return flag_drop + distance + time; }
  /// Everything the passenger pays.
  Cents total() const { return metered() + surcharge + tip; }
};

namespace detail {
/// price_trip's error for negative counts.
[[noreturn]] void throw_bad_trip(long long cells, long long idle_steps);
}  // namespace detail

/// Prices a completed trip: `cells` driven aboard, `idle_steps` aboard without moving, dropped off
/// in weather `w`. Throws smarttaxi::Error for negative counts. Inline: the meter prices a trip
/// straight into its row.
inline FareBreakdown price_trip(const Tariff& t, long long cells, long long idle_steps, Weather w) {
  if (cells < 0 || idle_steps < 0) [[unlikely]] detail::throw_bad_trip(cells, idle_steps);
  FareBreakdown f;
  f.flag_drop = t.flag_drop;
  f.distance = t.per_cell * cells;
  f.time = t.per_idle_step * idle_steps;
  f.surcharge = t.weather_surcharge[static_cast<std::size_t>(weather_index(w))];
  f.tip = t.tip_on(f.metered());
  return f;
}

/// How the env's reward is defined.
enum class RewardMode : std::uint8_t {
  gym,     ///< Gymnasium's rewards (plus the weather env's bad-weather bonus)
  income,  ///< money in dollars: upfront fare (see IncomeRewards), minus costs and fines
};
/// "gym" / "income". Throws smarttaxi::Error otherwise.
RewardMode parse_reward_mode(std::string_view text);
const char* reward_mode_name(RewardMode m);

/// Shortest road distance in cells between map cells, by breadth-first search over the
/// deterministic moves (walls respected). Indexed [from_cell * cells + to_cell].
std::vector<std::uint16_t> road_distances(const TaxiMap& map);

/// Money rewards of a Taxi transition, as exact functions of (state, action, next state, weather).
///
/// `income` (for learning): the distance part of the fare is paid as the passenger gets closer to
/// the destination: each step pays `per_cell * (D(s) - D(s'))` where D = road distance from the
/// passenger (in the taxi or waiting) to its destination. This is a potential-based term, so it sums
/// to `per_cell * D(origin)` over a completed trip (the upfront, shortest-route fare) whatever the
/// route, and to zero around any cycle: no policy can earn by driving in circles or idling with the
/// passenger aboard (paying the meter's per-cell and per-minute rates as rewards would make the
/// undiscounted optimum unbounded). A successful drop-off pays flag drop + weather surcharge; the
/// tip share applies to flag drop and distance. Every move action costs `cost_per_move`; an illegal
/// pickup or drop-off (Gymnasium's -10) costs `illegal_fine`.
///
/// `metered` (for exact evaluation only, never to optimise): the meter's charges as they accrue
/// (per cell driven aboard, per idle step aboard, flag drop + surcharge at the drop-off) minus
/// operating costs. Its expected total under a policy that completes the trip with probability one
/// equals the FareMeter's expected net income (exactly when tip_share is 0).
class IncomeRewards {
 public:
  IncomeRewards(const TaxiModel& model, const Tariff& tariff);
  /// `income` reward in dollars.
  double income(std::uint32_t s, std::uint32_t a, std::uint32_t next, bool terminated, Weather w) const;
  /// `metered` reward in dollars.
  double metered(std::uint32_t s, std::uint32_t a, std::uint32_t next, bool terminated, Weather w) const;
  /// D(s): road distance from the passenger to its destination, in cells.
  int distance_to_go(std::uint32_t s) const { return dist_[s]; }
  const Tariff& tariff() const { return tariff_; }

 private:
  const TaxiModel* model_;
  Tariff tariff_;
  std::vector<std::uint16_t> dist_;
};

/// A copy of `table` (a Taxi model's table over its states, or a weather table where weather of
/// state s is `s / taxi_states`) with every reward replaced by `IncomeRewards::income` (or
/// `metered` if `metered`); probabilities, next states and order are unchanged.
TabularMdp money_table(const TabularMdp& table, const TaxiModel& model, const Tariff& tariff, bool metered = false);

}  // namespace smarttaxi
