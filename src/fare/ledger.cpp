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

}  // namespace smarttaxi
