// The fare meter and trip ledger (see ledger.hpp for the rules).
#include "smarttaxi/ledger.hpp"

#include <charconv>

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

FareMeter::FareMeter(const TaxiModel& model, const Tariff& tariff, History history)
    : model_(&model), tariff_(tariff), history_(history) {
  tariff_.validate();
  SMARTTAXI_CHECK(model.has_table());  // on_board() needs it
  const TaxiMap& map = model.map();
  const auto L = static_cast<std::uint32_t>(map.num_locs());
  stand_letter_.resize(model.num_states());
  dest_letter_.resize(model.num_states());
  for (std::uint32_t s = 0; s < model.num_states(); ++s) {
    const std::uint32_t pass = s / L % (L + 1);  // decode(s).pass, without the row and column
    stand_letter_[s] = pass < L ? map.loc_letter(static_cast<int>(pass)) : '?';
    dest_letter_[s] = map.loc_letter(model.dest(s));
  }
}

void FareMeter::close_unpaid_trip() {
  ++episode_.unpaid_trips;
  ++cumulative_.unpaid_trips;
  ++by_weather_[static_cast<std::size_t>(weather_index(last_weather_))].unpaid_trips;
  episode_trips_.pop_back();
  open_ = false;
}

void FareMeter::observe_trip(std::uint32_t s, std::uint32_t a, std::uint32_t next, bool terminated, Weather w,
                             int step) {
  const TaxiModel& m = *model_;
  IncomeTotals& wt = by_weather_[static_cast<std::size_t>(weather_index(w))];
  const bool was_aboard = m.on_board(s);
  const bool is_aboard = m.on_board(next);
  if (!was_aboard) {
    if (is_aboard) {
      // A pickup: a new trip, or the resumption of one paused by a wrong-letter drop-off.
      if (!open_) {
        open_ = true;
        TripRecord& t = episode_trips_.emplace_back();
        t.episode = episode_index_;
        t.pickup_step = step;
        t.origin = stand_letter_[s];
        t.original_destination = dest_letter_[s];
        t.pickup_weather = w;
      }
    }
    return;
  }
  // The step started with the passenger aboard.
  SMARTTAXI_CHECK(open_);
  TripRecord& t = trip();
  ++t.steps_on_board;
  if (terminated) {
    // Completed in place (copying the row just written would wait for its stores).
    t.dropoff_step = step;
    t.destination = dest_letter_[next];
    t.dropoff_weather = w;
    t.fare = price_trip(tariff_, t.cells_driven, t.idle_steps, w);
    last_fare_ = t.fare.total();
    episode_.fare += last_fare_;
    cumulative_.fare += last_fare_;
    wt.fare += last_fare_;
    ++episode_.trips;
    ++cumulative_.trips;
    ++wt.trips;
    if (history_ == History::keep) ledger_.push_back(t);
    open_ = false;
    return;
  }
  if (!is_aboard) {
    ++t.interruptions;  // left at a wrong letter: the trip pauses until the next pickup
    return;
  }
  if (a < 4 && m.cell(next) != m.cell(s)) {
    ++t.cells_driven;
  } else {
    ++t.idle_steps;
  }
}

Cents FareMeter::ledger_fare_total() const {
  Cents total = 0;
  for (const TripRecord& r : ledger_) total += r.fare.total();
  return total;
}

std::string_view ledger_csv_header() {
  return "episode,pickup_step,dropoff_step,origin,destination,original_destination,destination_changed,"
         "cells_driven,steps_on_board,idle_steps,interruptions,pickup_weather,dropoff_weather,flag_drop,"
         "distance,time,surcharge,tip,fare\n";
}

char* write_dollars(char* p, Cents c) {
  // format_dollars: "{}{}.{:02d}" of the sign, the whole dollars and the cents.
  const unsigned long long a = c < 0 ? 0ULL - static_cast<unsigned long long>(c) : static_cast<unsigned long long>(c);
  if (c < 0) *p++ = '-';
  p = write_uint(p, a / 100);
  *p++ = '.';
  std::memcpy(p, detail::kTwoDigits + 2 * (a % 100), 2);
  return p + 2;
}

void append_ledger_csv_row(std::string& out, const TripRecord& r) {
  char buf[kLedgerCsvRowRoom];
  out.append(buf, write_ledger_csv_row(buf, r));
}

namespace {

// The row "{},{},{},{},{},{},{:d},{},{},{},{},{},{},{},{},{},{},{},{}" of ledger_csv (each
// field is at most 24 characters), in three parts: the episode, the next six fields, then the
// rest from cells_driven on (LedgerRowWriter keeps the rest). Inline, so write_int and
// write_dollars are inlined into the callers (perf showed them as calls of their own beside it).
[[gnu::always_inline]] inline char* write_ledger_csv_row_head(char* p, const TripRecord& r) {
  auto num = [&](long long v) {
    p = write_int(p, v);
    *p++ = ',';
  };
  auto chr = [&](char c) {
    *p++ = c;
    *p++ = ',';
  };
  num(r.pickup_step);
  num(r.dropoff_step);
  chr(r.origin);
  chr(r.destination);
  chr(r.original_destination);
  chr(r.destination_changed() ? '1' : '0');
  return p;
}

[[gnu::always_inline]] inline char* write_ledger_csv_row_tail(char* p, const TripRecord& r) {
  auto num = [&](long long v) {
    p = write_int(p, v);
    *p++ = ',';
  };
  auto str = [&](const char* t) {
    while (*t != '\0') *p++ = *t++;
    *p++ = ',';
  };
  num(r.cells_driven);
  num(r.steps_on_board);
  num(r.idle_steps);
  num(r.interruptions);
  str(weather_name(r.pickup_weather));
  str(weather_name(r.dropoff_weather));
  for (Cents c : {r.fare.flag_drop, r.fare.distance, r.fare.time, r.fare.surcharge, r.fare.tip, r.fare.total()}) {
    p = write_dollars(p, c);
    *p++ = ',';
  }
  p[-1] = '\n';
  return p;
}

}  // namespace

[[gnu::flatten]] char* write_ledger_csv_row(char* p, const TripRecord& r) {
  p = write_int(p, r.episode);
  *p++ = ',';
  return write_ledger_csv_row_tail(write_ledger_csv_row_head(p, r), r);
}

[[gnu::flatten]] char* LedgerRowWriter::write(char* p, const TripRecord& r) {
  const Key k{r.cells_driven, r.steps_on_board, r.idle_steps, r.interruptions,
              static_cast<std::int32_t>(r.pickup_weather), static_cast<std::int32_t>(r.dropoff_weather),
              r.fare.flag_drop, r.fare.distance, r.fare.time, r.fare.surcharge, r.fare.tip};
  const auto u = [](std::int32_t v) { return static_cast<std::uint32_t>(v); };  // no signed overflow
  Entry& e = kept_[(u(k.cells_driven) + 5 * u(k.idle_steps) + 11 * u(k.interruptions) + 13 * u(k.dropoff_weather)) %
                   kEntries];
  p = episode_.write(p, r.episode);
  *p++ = ',';
  if (e.size != 0 && e.key == k) {
    // The same text as write_ledger_csv_row from cells_driven on: the first seven fields, then it.
    char* q = write_ledger_csv_row_head(p, r);
    std::memcpy(q, e.text.data(), e.text.size());
    return q + e.size;
  }
  char* q = write_ledger_csv_row_head(p, r);
  char* end = write_ledger_csv_row_tail(q, r);
  const auto n = static_cast<std::size_t>(end - q);
  if (n <= e.text.size()) {
    e.key = k;
    e.size = static_cast<std::uint8_t>(n);
    std::memcpy(e.text.data(), q, n);
  }
  return end;
}

std::string ledger_csv(const std::vector<TripRecord>& ledger) {
  std::string out(ledger_csv_header());
  for (const TripRecord& r : ledger) append_ledger_csv_row(out, r);
  return out;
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
  SMARTTAXI_CHECK(!in_episode_ && !open_ && history_ == History::none);
  w.put(static_cast<std::int64_t>(episode_index_));
  w.put(static_cast<std::uint8_t>(weather_index(last_weather_)));
  put_totals(w, episode_);
  put_totals(w, cumulative_);
  for (const IncomeTotals& t : by_weather_) put_totals(w, t);
}

void FareMeter::load_state(ByteReader& r) {
  SMARTTAXI_CHECK(history_ == History::none);
  episode_index_ = r.get<std::int64_t>();
  const auto w = r.get<std::uint8_t>();
  if (w >= kNumWeathers) throw Error("checkpoint holds a damaged fare meter (weather)");
  last_weather_ = weather_from_index(w);
  episode_ = get_totals(r);
  cumulative_ = get_totals(r);
  for (IncomeTotals& t : by_weather_) t = get_totals(r);
  ledger_.clear();
  episodes_.clear();
  episode_trips_.clear();
  in_episode_ = false;
  open_ = false;
  last_fare_ = 0;
  last_cost_ = 0;
  span_steps_ = 0;
  span_cost_ = 0;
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
  // What the meter keeps reconciles exactly (every figure non-negative and bounded, no sum
  // overflowing): the weathers add up to the cumulative totals, the last episode is part of
  // them, and every closed episode took at least one step.
  auto damaged = [](const char* what) { throw Error(fmt::format("checkpoint holds a damaged fare meter ({})", what)); };
  if (!within_bounds(cumulative_)) damaged("totals");
  if (episode_index_ < -1 || episode_index_ >= kMaxLoadedTotal) damaged("episode count");
  if (cumulative_.steps < episode_index_ + 1) damaged("episode count");
  if (!within_bounds(episode_) || episode_.steps > cumulative_.steps || episode_.trips > cumulative_.trips ||
      episode_.unpaid_trips > cumulative_.unpaid_trips || episode_.fare > cumulative_.fare ||
      episode_.cost > cumulative_.cost || (episode_index_ < 0 ? episode_ != IncomeTotals{} : episode_.steps < 1)) {
    damaged("last episode");
  }
  IncomeTotals weathers;
  for (const IncomeTotals& t : by_weather_) {
    if (!weathers.add_checked(t)) damaged("weather totals");
  }
  if (weathers != cumulative_) damaged("weather totals");
}

}  // namespace smarttaxi
