// The fare meter and trip ledger (see ledger.hpp for the rules).
#include "smarttaxi/ledger.hpp"

#include <fmt/format.h>

#include "smarttaxi/error.hpp"

namespace smarttaxi {

IncomeTotals& IncomeTotals::operator+=(const IncomeTotals& o) {
  steps += o.steps;
  trips += o.trips;
  unpaid_trips += o.unpaid_trips;
  fare += o.fare;
  cost += o.cost;
  return *this;
}

FareMeter::FareMeter(const TaxiModel& model, const Tariff& tariff) : model_(&model), tariff_(tariff) {
  tariff_.validate();
}

void FareMeter::begin_episode() {
  if (in_episode_) end_episode();
  ++episode_index_;
  in_episode_ = true;
  open_ = false;
  episode_ = {};
  last_fare_ = 0;
  last_cost_ = 0;
}

void FareMeter::end_episode() {
  if (!in_episode_) return;
  if (open_) {
    ++episode_.unpaid_trips;
    ++cumulative_.unpaid_trips;
    ++by_weather_[static_cast<std::size_t>(weather_index(last_weather_))].unpaid_trips;
    open_ = false;
  }
  episodes_.push_back({episode_index_, episode_});
  in_episode_ = false;
}

void FareMeter::observe(std::uint32_t s, std::uint32_t a, std::uint32_t next, bool terminated, Weather w, int step) {
  SMARTTAXI_CHECK(in_episode_);
  const TaxiModel& m = *model_;
  IncomeTotals& wt = by_weather_[static_cast<std::size_t>(weather_index(w))];
  last_weather_ = w;
  last_fare_ = 0;
  last_cost_ = a < 4 ? tariff_.cost_per_move : 0;
  ++episode_.steps;
  ++cumulative_.steps;
  ++wt.steps;
  episode_.cost += last_cost_;
  cumulative_.cost += last_cost_;
  wt.cost += last_cost_;

  const bool was_aboard = m.on_board(s);
  const bool is_aboard = m.on_board(next);
  const TaxiMap& map = m.map();
  if (!was_aboard) {
    if (is_aboard) {
      // A pickup: a new trip, or the resumption of one paused by a wrong-letter drop-off.
      if (!open_) {
        open_ = true;
        trip_ = TripRecord{};
        trip_.episode = episode_index_;
        trip_.pickup_step = step;
        trip_.origin = map.loc_letter(m.decode(s).pass);
        trip_.original_destination = map.loc_letter(m.dest(s));
        trip_.pickup_weather = w;
      }
    }
    return;
  }
  // The step started with the passenger aboard.
  SMARTTAXI_CHECK(open_);
  ++trip_.steps_on_board;
  if (terminated) {
    trip_.dropoff_step = step;
    trip_.destination = map.loc_letter(m.dest(next));
    trip_.dropoff_weather = w;
    trip_.fare = price_trip(tariff_, trip_.cells_driven, trip_.idle_steps, w);
    last_fare_ = trip_.fare.total();
    episode_.fare += last_fare_;
    cumulative_.fare += last_fare_;
    wt.fare += last_fare_;
    ++episode_.trips;
    ++cumulative_.trips;
    ++wt.trips;
    ledger_.push_back(trip_);
    open_ = false;
    return;
  }
  if (!is_aboard) {
    ++trip_.interruptions;  // left at a wrong letter: the trip pauses until the next pickup
    return;
  }
  if (a < 4 && m.cell(next) != m.cell(s)) {
    ++trip_.cells_driven;
  } else {
    ++trip_.idle_steps;
  }
}

Cents FareMeter::ledger_fare_total() const {
  Cents total = 0;
  for (const TripRecord& r : ledger_) total += r.fare.total();
  return total;
}

std::string ledger_csv(const std::vector<TripRecord>& ledger) {
  fmt::memory_buffer out;
  fmt::format_to(std::back_inserter(out),
                 "episode,pickup_step,dropoff_step,origin,destination,original_destination,destination_changed,"
                 "cells_driven,steps_on_board,idle_steps,interruptions,pickup_weather,dropoff_weather,flag_drop,"
                 "distance,time,surcharge,tip,fare\n");
  for (const TripRecord& r : ledger) {
    fmt::format_to(std::back_inserter(out), "{},{},{},{},{},{},{:d},{},{},{},{},{},{},{},{},{},{},{},{}\n", r.episode,
                   r.pickup_step, r.dropoff_step, r.origin, r.destination, r.original_destination,
                   r.destination_changed(), r.cells_driven, r.steps_on_board, r.idle_steps, r.interruptions,
                   weather_name(r.pickup_weather), weather_name(r.dropoff_weather), format_dollars(r.fare.flag_drop),
                   format_dollars(r.fare.distance), format_dollars(r.fare.time), format_dollars(r.fare.surcharge),
                   format_dollars(r.fare.tip), format_dollars(r.fare.total()));
  }
  return fmt::to_string(out);
}

namespace {

void put_totals(ByteWriter& w, const IncomeTotals& t) {
  w.put(static_cast<std::int64_t>(t.steps));
  w.put(static_cast<std::int64_t>(t.trips));
  w.put(static_cast<std::int64_t>(t.unpaid_trips));
  w.put(static_cast<std::int64_t>(t.fare));
  w.put(static_cast<std::int64_t>(t.cost));
}

IncomeTotals get_totals(ByteReader& r) {
  IncomeTotals t;
  t.steps = r.get<std::int64_t>();
  t.trips = r.get<std::int64_t>();
  t.unpaid_trips = r.get<std::int64_t>();
  t.fare = r.get<std::int64_t>();
  t.cost = r.get<std::int64_t>();
  return t;
}

}  // namespace

void FareMeter::save_state(ByteWriter& w) const {
  SMARTTAXI_CHECK(!in_episode_ && !open_);
  w.put(static_cast<std::int64_t>(episode_index_));
  w.put(static_cast<std::uint8_t>(weather_index(last_weather_)));
  put_totals(w, episode_);
  put_totals(w, cumulative_);
  for (const IncomeTotals& t : by_weather_) put_totals(w, t);
  w.put(static_cast<std::uint64_t>(ledger_.size()));
  for (const TripRecord& t : ledger_) {
    w.put(static_cast<std::int64_t>(t.episode));
    w.put(static_cast<std::int32_t>(t.pickup_step));
    w.put(static_cast<std::int32_t>(t.dropoff_step));
    w.put(t.origin);
    w.put(t.destination);
    w.put(t.original_destination);
    w.put(static_cast<std::int32_t>(t.cells_driven));
    w.put(static_cast<std::int32_t>(t.steps_on_board));
    w.put(static_cast<std::int32_t>(t.idle_steps));
    w.put(static_cast<std::int32_t>(t.interruptions));
    w.put(static_cast<std::uint8_t>(weather_index(t.pickup_weather)));
    w.put(static_cast<std::uint8_t>(weather_index(t.dropoff_weather)));
    w.put(static_cast<std::int64_t>(t.fare.flag_drop));
    w.put(static_cast<std::int64_t>(t.fare.distance));
    w.put(static_cast<std::int64_t>(t.fare.time));
    w.put(static_cast<std::int64_t>(t.fare.surcharge));
    w.put(static_cast<std::int64_t>(t.fare.tip));
  }
  w.put(static_cast<std::uint64_t>(episodes_.size()));
  for (const EpisodeIncome& e : episodes_) {
    w.put(static_cast<std::int64_t>(e.episode));
    put_totals(w, e.totals);
  }
}

void FareMeter::load_state(ByteReader& r) {
  auto weather_of = [](std::uint8_t i) {
    if (i >= kNumWeathers) throw Error("checkpoint holds a damaged fare meter (weather)");
    return weather_from_index(i);
  };
  episode_index_ = r.get<std::int64_t>();
  last_weather_ = weather_of(r.get<std::uint8_t>());
  episode_ = get_totals(r);
  cumulative_ = get_totals(r);
  for (IncomeTotals& t : by_weather_) t = get_totals(r);
  const auto trips = r.get<std::uint64_t>();
  r.need_items(trips, 50);
  ledger_.clear();
  ledger_.reserve(trips);
  for (std::uint64_t i = 0; i < trips; ++i) {
    TripRecord t;
    t.episode = r.get<std::int64_t>();
    t.pickup_step = r.get<std::int32_t>();
    t.dropoff_step = r.get<std::int32_t>();
    t.origin = r.get<char>();
    t.destination = r.get<char>();
    t.original_destination = r.get<char>();
    t.cells_driven = r.get<std::int32_t>();
    t.steps_on_board = r.get<std::int32_t>();
    t.idle_steps = r.get<std::int32_t>();
    t.interruptions = r.get<std::int32_t>();
    t.pickup_weather = weather_of(r.get<std::uint8_t>());
    t.dropoff_weather = weather_of(r.get<std::uint8_t>());
    t.fare.flag_drop = r.get<std::int64_t>();
    t.fare.distance = r.get<std::int64_t>();
    t.fare.time = r.get<std::int64_t>();
    t.fare.surcharge = r.get<std::int64_t>();
    t.fare.tip = r.get<std::int64_t>();
    ledger_.push_back(t);
  }
  const auto eps = r.get<std::uint64_t>();
  r.need_items(eps, 48);
  episodes_.clear();
  episodes_.reserve(eps);
  for (std::uint64_t i = 0; i < eps; ++i) {
    EpisodeIncome e;
    e.episode = r.get<std::int64_t>();
    e.totals = get_totals(r);
    episodes_.push_back(e);
  }
  in_episode_ = false;
  open_ = false;
  last_fare_ = 0;
  last_cost_ = 0;
  check_loaded();
}

namespace {

// Headroom left by a loaded total: training on from it cannot overflow.
constexpr long long kMaxLoadedTotal = 1LL << 60;

// acc += x for a non-negative x, false on a negative x or an overflow.
template <class T>
bool add_checked(T& acc, T x) {
  return x >= 0 && !__builtin_add_overflow(acc, x, &acc);
}

bool within_bounds(const IncomeTotals& t) {
  auto ok = [](auto v) { return v >= 0 && v <= kMaxLoadedTotal; };
  return ok(t.steps) && ok(t.trips) && ok(t.unpaid_trips) && ok(t.fare) && ok(t.cost);
}

}  // namespace

bool IncomeTotals::add_checked(const IncomeTotals& o) {
  using smarttaxi::add_checked;
  return add_checked(steps, o.steps) && add_checked(trips, o.trips) && add_checked(unpaid_trips, o.unpaid_trips) &&
         add_checked(fare, o.fare) && add_checked(cost, o.cost);
}

void FareMeter::check_loaded() const {
  // What the meter keeps reconciles exactly (every figure non-negative, no sum overflowing):
  // the episode rows and the weathers each add up to the cumulative totals, the ledger to its
  // trips and fares, and the current episode is the last row.
  auto damaged = [](const char* what) { throw Error(fmt::format("checkpoint holds a damaged fare meter ({})", what)); };
  if (!within_bounds(cumulative_)) damaged("totals");
  IncomeTotals rows;
  for (std::size_t i = 0; i < episodes_.size(); ++i) {
    if (episodes_[i].episode != static_cast<long long>(i)) damaged("episode numbers");
    if (!rows.add_checked(episodes_[i].totals)) damaged("episode totals");
  }
  if (rows != cumulative_) damaged("episode totals");
  if (episode_index_ != static_cast<long long>(episodes_.size()) - 1) damaged("episode count");
  if (episode_ != (episodes_.empty() ? IncomeTotals{} : episodes_.back().totals)) damaged("last episode");
  IncomeTotals weathers;
  for (const IncomeTotals& t : by_weather_) {
    if (!weathers.add_checked(t)) damaged("weather totals");
  }
  if (weathers != cumulative_) damaged("weather totals");
  if (static_cast<long long>(ledger_.size()) != cumulative_.trips) damaged("trip count");
  const TaxiMap& map = model_->map();
  auto is_letter = [&](char c) {
    for (int i = 0; i < map.num_locs(); ++i) {
      if (map.loc_letter(i) == c) return true;
    }
    return false;
  };
  Cents fares = 0;
  for (const TripRecord& t : ledger_) {
    const bool sane = t.episode >= 0 && t.episode <= episode_index_ && t.pickup_step >= 1 &&
                      t.dropoff_step > t.pickup_step && is_letter(t.origin) && is_letter(t.destination) &&
                      is_letter(t.original_destination) && t.cells_driven >= 0 && t.idle_steps >= 0 &&
                      t.interruptions >= 0 && t.steps_on_board >= t.cells_driven && t.steps_on_board - t.cells_driven >= t.idle_steps;
    Cents total = 0;
    if (!sane || !add_checked(total, t.fare.flag_drop) || !add_checked(total, t.fare.distance) ||
        !add_checked(total, t.fare.time) || !add_checked(total, t.fare.surcharge) || !add_checked(total, t.fare.tip) ||
        !add_checked(fares, total)) {
      damaged("trip ledger");
    }
  }
  if (fares != cumulative_.fare) damaged("trip ledger");
}

}  // namespace smarttaxi
