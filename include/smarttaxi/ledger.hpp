/// @file ledger.hpp
/// Income tracking: a `FareMeter` watches an episode step by step (taxi state before and after,
/// action, termination, weather) and keeps per-episode, cumulative and per-weather income plus a
/// trip ledger with one row per completed trip. All money is integer cents, so the ledger's totals
/// reconcile exactly with the episode and cumulative totals.
///
/// Meter rules (docs/fares-and-weather.md):
/// * A trip starts at a pickup. Each step that starts with the passenger aboard counts as a step
///   on board. A move that changes the taxi's cell is a cell driven (distance rate); any other step
///   aboard (a wall bump, a slip in place, an illegal pickup or drop-off) is an idle minute (time
///   rate), except the drop-off itself.
/// * The fare (flag drop + distance + time + weather surcharge + tip) is charged only on the
///   successful drop-off, with the weather of that step.
/// * A drop-off at a wrong letter (Gymnasium's -1, the passenger is left there) pauses the trip:
///   the next pickup of that passenger resumes the same trip (same row, same pickup step and
///   origin). A trip still open when the episode ends is unpaid and counted in `unpaid_trips`.
/// * A destination change while aboard (fickle passenger) keeps the trip; the row records the
///   original and the final destination.
/// * Operating cost: `cost_per_move` for every move action (0..3), with or without a passenger.
#pragma once

#include <array>
#include <charconv>
#include <cstdint>
#include <cstring>
#include <limits>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "smarttaxi/binfile.hpp"
#include "smarttaxi/error.hpp"
#include "smarttaxi/fare.hpp"
#include "smarttaxi/taxi.hpp"

namespace smarttaxi {

/// One completed trip.
struct TripRecord {
  long long episode = 0;      ///< episode index (0-based, in the meter's count)
  int pickup_step = 0;        ///< step number (1-based, as the env's elapsed steps) of the first pickup
  int dropoff_step = 0;       ///< step number of the successful drop-off
  char origin = '?';          ///< letter the passenger was first picked up at
  char destination = '?';     ///< letter the passenger was delivered to
  char original_destination = '?';  ///< destination at the first pickup (differs if it changed)
  int cells_driven = 0;       ///< cells driven with the passenger aboard
  int steps_on_board = 0;     ///< steps that started with the passenger aboard
  int idle_steps = 0;         ///< of those, steps charged at the time rate
  int interruptions = 0;      ///< drop-offs at a wrong letter during the trip
  Weather pickup_weather = Weather::sunny;   ///< weather at the first pickup
  Weather dropoff_weather = Weather::sunny;  ///< weather of the drop-off step (surcharge, bonus)
  FareBreakdown fare;         ///< every fare component
  /// True if the destination changed during the trip.
  bool destination_changed() const { return destination != original_destination; }
};

/// Money and counts of a span of steps (an episode, a weather, everything).
struct IncomeTotals {
  long long steps = 0;
  long long trips = 0;         ///< completed trips
  long long unpaid_trips = 0;  ///< trips open when their episode ended
  Cents fare = 0;              ///< fares charged
  Cents cost = 0;              ///< operating costs
  /// Net income.
  Cents net() const { return fare - cost; }
  /// Net income per 100 steps (the taxi's "hourly" view: 100 minutes); 0 if no steps.
  double net_per_100_steps() const {
    return steps == 0 ? 0.0 : static_cast<double>(net()) * 100.0 / static_cast<double>(steps);
  }
  /// Adds another span.
  IncomeTotals& operator+=(const IncomeTotals& o);
  /// Adds another span if every figure of it is non-negative and no sum overflows; returns
  /// false (this partly updated) otherwise. For totals read from a file.
  bool add_checked(const IncomeTotals& o);
  bool operator==(const IncomeTotals&) const = default;
};

/// Per-episode income.
struct EpisodeIncome {
  long long episode = 0;
  IncomeTotals totals;
};

/// The fare meter. Cheap per step: no allocation except one row per completed trip of the
/// current episode (and, keeping its history, one ledger row per trip and one row per episode).
class FareMeter {
 public:
  /// Whether the meter keeps every trip and episode row (`ledger()`, `episodes()`): its memory
  /// then grows with the episodes. Without, it keeps the totals and the current episode's trips.
  enum class History : std::uint8_t { keep, none };
  /// The meter keeps a pointer to `model` (geometry only), which must outlive it.
  FareMeter(const TaxiModel& model, const Tariff& tariff, History history = History::keep);

  /// Starts an episode (closing the previous one if still open). Inline, as end_episode: both
  /// come once an episode.
  void begin_episode() {
    if (in_episode_) end_episode();
    ++episode_index_;
    in_episode_ = true;
    open_ = false;
    episode_ = {};
    episode_trips_.clear();
    last_fare_ = 0;
    last_cost_ = 0;
  }
  /// Observes one step: taxi states (0..taxi states-1) before and after, the action, whether it
  /// terminated, and the weather during the step. `step` is the env's step count after the step.
  void observe(std::uint32_t s, std::uint32_t a, std::uint32_t next, bool terminated, Weather w, int step) {
    // Inline: every step's count and cost, and the steps of a trip under way; the rest (a
    // pickup, a drop-off) out of line. A step counts in the open span (the steps since the
    // weather last changed or the episode began), which fold_span adds to the episode,
    // cumulative and weather totals: two sums a step instead of six.
    SMARTTAXI_CHECK(in_episode_);
    if (w != last_weather_) [[unlikely]] {
      fold_span();
      last_weather_ = w;
    }
    last_fare_ = 0;
    last_cost_ = a < 4 ? tariff_.cost_per_move : 0;
    ++span_steps_;
    span_cost_ += last_cost_;
    const bool was_aboard = model_->on_board(s);
    const bool is_aboard = model_->on_board(next);
    if (!was_aboard && !is_aboard) return;
    if (was_aboard && is_aboard && !terminated) [[likely]] {
      // A step of a trip under way (as observe_trip counts it): a cell driven or an idle minute.
      SMARTTAXI_CHECK(open_);
      ++trip().steps_on_board;
      if (a < 4 && model_->cell(next) != model_->cell(s)) {
        ++trip().cells_driven;
      } else {
        ++trip().idle_steps;
      }
      return;
    }
    observe_trip(s, a, next, terminated, w, step);  // a pickup, a drop-off or a wrong-letter drop-off
  }
  /// The moves of a run of direct steps, counted where a loop keeps them in registers (the
  /// meter's own fields would be loaded and stored every step): begin_direct, observe_direct
  /// with it on each step, end_direct at the end.
  struct DirectCounts {
    std::uint32_t moves = 0;   ///< move actions (0..3) not yet added to the meter
    std::uint32_t driven = 0;  ///< of those, with the passenger aboard, to another cell
    std::uint32_t idle = 0;    ///< of those, with the passenger aboard, into a wall
    bool aboard = false;       ///< the passenger is aboard now
  };
  /// Counts for direct steps from state s.
  DirectCounts begin_direct(std::uint32_t s) const {
    DirectCounts c;
    c.aboard = model_->on_board(s);
    return c;
  }
  /// `observe_direct(s, a, next, terminated, step)` below, a move counted in `c` only: the same
  /// totals once end_direct(c) has added them. A pickup or a drop-off (a >= 4) adds the moves
  /// before it and is observed at once.
  void observe_direct(DirectCounts& c, std::uint32_t s, std::uint32_t a, std::uint32_t next, bool terminated,
                      int step) {
    if (a < 4) [[likely]] {
      // A move never picks up, drops off or ends the episode: aboard before is aboard after.
      ++c.moves;
      if (c.aboard) {
        if (next != s) {
          ++c.driven;
        } else {
          ++c.idle;
        }
      }
      return;
    }
    end_direct(c);
    observe_direct(s, a, next, terminated, step);
    c.aboard = model_->on_board(next);
  }
  /// Adds the moves counted in `c` (and empties it), as observe_direct would have one by one.
  void end_direct(DirectCounts& c) {
    if (c.moves == 0) return;
    SMARTTAXI_CHECK(in_episode_);
    if (last_weather_ != Weather::sunny) [[unlikely]] {
      fold_span();
      last_weather_ = Weather::sunny;
    }
    span_steps_ += c.moves;
    span_cost_ += static_cast<Cents>(c.moves) * tariff_.cost_per_move;
    last_fare_ = 0;
    last_cost_ = tariff_.cost_per_move;  // the last step observed was a move
    if (c.driven + c.idle > 0) {
      SMARTTAXI_CHECK(open_);
      TripRecord& t = trip();
      t.steps_on_board += static_cast<int>(c.driven + c.idle);
      t.cells_driven += static_cast<int>(c.driven);
      t.idle_steps += static_cast<int>(c.idle);
    }
    c.moves = c.driven = c.idle = 0;
  }
  /// `observe` of a step of the runner's direct path (runner.hpp) on an env without weather
  /// (sunny throughout) where a step changes nothing but what its table says (no fickle
  /// passenger), so a move that changed the state moved the taxi to another cell: the same counts
  /// as `observe(s, a, next, terminated, Weather::sunny, step)`, with one lookup a move.
  void observe_direct(std::uint32_t s, std::uint32_t a, std::uint32_t next, bool terminated, int step) {
    SMARTTAXI_CHECK(in_episode_);
    if (last_weather_ != Weather::sunny) [[unlikely]] {
      fold_span();
      last_weather_ = Weather::sunny;
    }
    last_fare_ = 0;
    ++span_steps_;
    if (a < 4) [[likely]] {
      // A move never picks up, drops off or ends the episode: aboard before is aboard after.
      last_cost_ = tariff_.cost_per_move;
      span_cost_ += tariff_.cost_per_move;
      if (model_->on_board(s)) {
        SMARTTAXI_CHECK(open_);
        ++trip().steps_on_board;
        if (next != s) {
          ++trip().cells_driven;
        } else {
          ++trip().idle_steps;
        }
      }
      return;
    }
    last_cost_ = 0;
    if (model_->on_board(s) || model_->on_board(next)) observe_trip(s, a, next, terminated, Weather::sunny, step);
  }
  /// Ends the current episode: an open trip becomes unpaid; the episode row is stored.
  void end_episode() {
    if (!in_episode_) return;
    fold_span();
    if (open_) [[unlikely]] close_unpaid_trip();
    if (history_ == History::keep) episodes_.push_back({episode_index_, episode_});
    in_episode_ = false;
  }

  /// Fare charged on the last observed step (0 unless it was a successful drop-off).
  Cents last_fare() const { return last_fare_; }
  /// Net income of the last observed step (fare minus operating cost).
  Cents last_net() const { return last_fare_ - last_cost_; }
  /// Totals of the current (or last) episode.
  IncomeTotals episode() const { return with_span(episode_); }
  /// Totals over every observed step.
  IncomeTotals cumulative() const { return with_span(cumulative_); }
  /// Totals by weather (steps and costs by the step's weather, fares and trips by drop-off weather,
  /// unpaid trips by the weather at the episode's end).
  PerWeather<IncomeTotals> by_weather() const {
    PerWeather<IncomeTotals> b = by_weather_;
    const auto w = static_cast<std::size_t>(weather_index(last_weather_));
    b[w] = with_span(b[w]);
    return b;
  }
  /// Trips completed in the current (or last) episode, in order.
  std::span<const TripRecord> episode_trips() const {
    return {episode_trips_.data(), episode_trips_.size() - (open_ ? 1 : 0)};
  }
  /// Episodes closed so far.
  long long episodes_closed() const { return episode_index_ + (in_episode_ ? 0 : 1); }
  /// Completed trips, in order (History::keep; empty otherwise).
  const std::vector<TripRecord>& ledger() const { return ledger_; }
  /// Closed episodes, in order (History::keep; empty otherwise).
  const std::vector<EpisodeIncome>& episodes() const { return episodes_; }
  /// Sum of the ledger rows' fares (for reconciliation; History::keep).
  Cents ledger_fare_total() const;
  const Tariff& tariff() const { return tariff_; }
  /// A trip is open (passenger aboard or paused after a wrong-letter drop-off).
  bool trip_open() const { return open_; }

  /// Appends the meter (its totals: a History::none meter has no rows to save) to a checkpoint
  /// payload. Only between episodes (after end_episode), when no trip is open.
  void save_state(ByteWriter& w) const;
  /// Reads what save_state wrote (History::none). Throws smarttaxi::Error on a damaged payload.
  void load_state(ByteReader& r);

 private:
  /// Throws smarttaxi::Error unless what load_state read reconciles.
  void check_loaded() const;
  /// Adds the open span's steps and cost to the episode, cumulative and weather totals.
  void fold_span() {
    for (IncomeTotals* t : {&episode_, &cumulative_, &by_weather_[static_cast<std::size_t>(weather_index(last_weather_))]}) {
      t->steps += span_steps_;
      t->cost += span_cost_;
    }
    span_steps_ = 0;
    span_cost_ = 0;
  }
  /// `t` with the open span's steps and cost.
  IncomeTotals with_span(IncomeTotals t) const {
    t.steps += span_steps_;
    t.cost += span_cost_;
    return t;
  }
  /// end_episode's part for a trip still open: it becomes unpaid.
  void close_unpaid_trip();
  /// The part of observe around a trip (a passenger aboard before or after the step).
  void observe_trip(std::uint32_t s, std::uint32_t a, std::uint32_t next, bool terminated, Weather w, int step);

  const TaxiModel* model_;
  // Per state of the model's table: the letter of the passenger's stand ('?' aboard) and of the
  // destination, what a trip row names (one load at a pickup or a drop-off, not two divisions
  // and the map's text).
  std::vector<char> stand_letter_;
  std::vector<char> dest_letter_;
  Tariff tariff_;
  History history_;
  long long episode_index_ = -1;
  bool in_episode_ = false;
  bool open_ = false;
  /// The open trip (open_): the last row of episode_trips_, completed there at its drop-off.
  TripRecord& trip() { return episode_trips_.back(); }
  Weather last_weather_ = Weather::sunny;
  Cents last_fare_ = 0;
  Cents last_cost_ = 0;
  long long span_steps_ = 0;  // steps of the open span (all in last_weather_)
  Cents span_cost_ = 0;       // their operating cost
  IncomeTotals episode_;
  IncomeTotals cumulative_;
  PerWeather<IncomeTotals> by_weather_{};
  std::vector<TripRecord> episode_trips_;  ///< the episode's trips, and last the open one
  std::vector<TripRecord> ledger_;
  std::vector<EpisodeIncome> episodes_;
};

/// The ledger as CSV (header + one row per trip); money in dollars with two decimals.
std::string ledger_csv(const std::vector<TripRecord>& ledger);
/// ledger_csv's header line (with its line break).
std::string_view ledger_csv_header();
/// Appends one ledger_csv row (with its line break) to `out`: the same text, fast (no
/// allocation once `out` has room), for logs written as trips end.
void append_ledger_csv_row(std::string& out, const TripRecord& r);
/// Room `write_ledger_csv_row` needs at its pointer: a row's 19 fields of at most 24 characters
/// each, and the scratch bytes the number writers may store past a row's end.
inline constexpr std::size_t kLedgerCsvRowRoom = 512;
/// Writes append_ledger_csv_row's row at `p` (room for kLedgerCsvRowRoom bytes); returns its end.
/// For a buffer the rows go straight into.
char* write_ledger_csv_row(char* p, const TripRecord& r);

/// Writes `c` as format_dollars writes it ("-1.05", "12.30") at `p` (room for 24 characters);
/// returns the end.
char* write_dollars(char* p, Cents c);

namespace detail {
/// "00" to "99".
inline constexpr char kTwoDigits[] =
    "00010203040506070809101112131415161718192021222324252627282930313233343536373839"
    "40414243444546474849505152535455565758596061626364656667686970717273747576777879"
    "8081828384858687888990919293949596979899";

/// 0..999 in decimal: entry v is its digits, left-aligned, and in the last byte their count.
struct DecimalDigits3 {
  std::array<std::array<char, 4>, 1000> unpadded{};  ///< "7", "42", "512" (then the count)
  std::array<std::array<char, 4>, 1000> padded{};    ///< "007", "042", "512" (count 3)
};
inline constexpr DecimalDigits3 kDigits3 = [] {
  DecimalDigits3 t;
  for (int v = 0; v < 1000; ++v) {
    const char d[3] = {static_cast<char>('0' + v / 100), static_cast<char>('0' + v / 10 % 10),
                       static_cast<char>('0' + v % 10)};
    const int n = v >= 100 ? 3 : v >= 10 ? 2 : 1;
    for (int i = 0; i < n; ++i) t.unpadded[static_cast<std::size_t>(v)][static_cast<std::size_t>(i)] = d[3 - n + i];
    t.unpadded[static_cast<std::size_t>(v)][3] = static_cast<char>(n);
    for (int i = 0; i < 3; ++i) t.padded[static_cast<std::size_t>(v)][static_cast<std::size_t>(i)] = d[i];
    t.padded[static_cast<std::size_t>(v)][3] = 3;
  }
  return t;
}();
}  // namespace detail

/// Writes `v` in decimal as std::to_chars does at `p` (room for 20 characters); returns the
/// end. Fast for the small numbers of the logs' rows (steps, cells, cents, episodes): a number
/// below 1000 is one table load and one 4-byte store (the byte after the digits is scratch, which
/// the caller's next write covers), with no branch on its digit count to mispredict; up to
/// 999,999,999 one more load and store per three digits.
inline char* write_uint(char* p, std::uint64_t v) {
  const auto put = [](char* q, const std::array<char, 4>& e) {
    std::memcpy(q, e.data(), 4);
    return q + e[3];
  };
  if (v < 1000) [[likely]] return put(p, detail::kDigits3.unpadded[v]);
  if (v < 1000000) {
    p = put(p, detail::kDigits3.unpadded[v / 1000]);
    return put(p, detail::kDigits3.padded[v % 1000]);
  }
  if (v < 1000000000) {
    p = put(p, detail::kDigits3.unpadded[v / 1000000]);
    p = put(p, detail::kDigits3.padded[v / 1000 % 1000]);
    return put(p, detail::kDigits3.padded[v % 1000]);
  }
  return std::to_chars(p, p + 20, v).ptr;
}
/// The same for a signed value.
inline char* write_int(char* p, long long v) {
  if (v < 0) {
    *p++ = '-';
    return write_uint(p, 0ULL - static_cast<unsigned long long>(v));
  }
  return write_uint(p, static_cast<std::uint64_t>(v));
}

/// The decimal text of a count that mostly goes up by one from one call to the next (the
/// episode column of the logs): `write(p, v)` writes what write_int(p, v) writes (room for 24
/// characters at p); when v is the previous value plus one, by adding one to the text kept
/// from the previous call, digit by digit, instead of dividing.
class DecimalCounter {
 public:
  DecimalCounter() { digits_.fill('0'); }
  char* write(char* p, long long v) {
    if (v < 0) [[unlikely]] return write_int(p, v);
    if (v != next_) [[unlikely]] {
      set(static_cast<std::uint64_t>(v));
    } else {
      // Plus one: trailing 9s become 0s, the digit before them goes up (a '0' before the
      // number's first digit becomes its new first digit, a '1').
      std::size_t i = kEnd - 1;
      while (digits_[i] == '9') digits_[i--] = '0';
      ++digits_[i];
      if (i < kEnd - size_) size_ = kEnd - i;
    }
    next_ = v < std::numeric_limits<long long>::max() ? v + 1 : -1;
    std::memcpy(p, digits_.data() + kEnd - size_, 20);  // the digits, then scratch the caller overwrites
    return p + size_;
  }

 private:
  static constexpr std::size_t kEnd = 20;  ///< digits_[kEnd - size_, kEnd) is the text
  void set(std::uint64_t v) {
    digits_.fill('0');
    std::size_t i = kEnd;
    do {
      digits_[--i] = static_cast<char>('0' + v % 10);
      v /= 10;
    } while (v != 0);
    size_ = kEnd - i;
  }
  std::array<char, kEnd + 20> digits_{};
  std::size_t size_ = 1;
  long long next_ = -1;  ///< the value that the kept text plus one stands for (-1: none kept)
};

/// write_ledger_csv_row for a log of many trips, the same text faster: the row's text from
/// cells_driven on (the counts, the weathers and the fare: 12 of its 19 fields) is kept for
/// recent trips in a small table and copied when a trip has the same values, as the trips of a
/// policy that has learnt mostly do.
class LedgerRowWriter {
 public:
  /// Writes r's row at `p` (room for kLedgerCsvRowRoom bytes); returns its end.
  char* write(char* p, const TripRecord& r);

 private:
  /// The values the kept text is made of (no padding: compared bytewise).
  struct Key {
    std::int32_t cells_driven, steps_on_board, idle_steps, interruptions;
    std::int32_t pickup_weather, dropoff_weather;
    Cents flag_drop, distance, time, surcharge, tip;
    bool operator==(const Key&) const = default;
  };
  struct Entry {
    Key key;
    std::uint8_t size = 0;  ///< bytes of text, 0 = empty
    std::array<char, 103> text;
  };
  static constexpr std::size_t kEntries = 32;
  std::array<Entry, kEntries> kept_{};
  DecimalCounter episode_;
};

}  // namespace smarttaxi
