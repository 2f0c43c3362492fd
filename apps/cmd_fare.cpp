// fare: documents the tariff and prices one trip.
#include <cstdio>
#include <memory>
#include <string>

#include <fmt/format.h>

#include "cli.hpp"
#include "run_common.hpp"
#include "smarttaxi/error.hpp"
#include "smarttaxi/fare.hpp"

namespace smarttaxi::cli {

namespace {
// A trip of at most 10^6 cells (200,000 miles) and 10^7 steps: its fare stays far inside the cents'
// 64 bits.
constexpr std::int64_t kMaxFareCells = 1'000'000;
constexpr std::int64_t kMaxFareSteps = 10'000'000;
}  // namespace

void add_fare(CLI::App& app) {
  struct Opts {
    long long cells = 0;
    long long steps = -1;
    std::string weather = "sunny";
    BusinessFlags biz;
  };
  auto o = std::make_shared<Opts>();
  CLI::App* cmd = app.add_subcommand(
      "fare",
      "Price one completed trip with the tariff (all amounts in US dollars).\n\n"
      "Tariff (defaults = New York City TLC standard metered fare for yellow cabs, in force since\n"
      "19 December 2022): units are one grid cell = 1/5 mile and one env step = one minute.\n"
      "  flag drop        3.00  initial charge, metered from the pickup, paid only at a successful drop-off\n"
      "  distance         0.70  per cell driven with the passenger aboard (NYC: per 1/5 mile)\n"
      "  time             0.70  per step aboard in which the taxi does not move: a wall bump, a slip in\n"
      "                         place, an illegal pickup/drop-off (NYC: per minute stopped or slow)\n"
      "  weather surcharge      per trip, by the weather of the drop-off: sunny 0.00, rainy 1.00, snowy 2.50\n"
      "  tip                    tip_share x (flag + distance + time), rounded to the cent (default share 0)\n"
      "  operating cost   0.05  per move action (fuel + wear, about 0.25 per mile; AAA 'Your Driving Costs'\n"
      "                         order of magnitude), not paid by the passenger: net = fare - cost\n"
      "A trip of --cells N cells and --steps M steps on board (the pickup's next step to the drop-off,\n"
      "the drop-off included, as the trip ledger counts them) has M - N - 1 idle minutes.\n"
      "Settings come from --config FILE ([fare] table, docs/fares-and-weather.md) and the flags below.\n\n"
      "Example:\n  smart-taxi fare --cells 8 --steps 10 --weather rainy");
  cmd->add_option("--cells", o->cells, "Cells driven with the passenger aboard, in [0, 10^6]")
      ->required()
      ->check(count_check(0, kMaxFareCells, "[0, 10^6]"));
  cmd->add_option("--steps", o->steps,
                  "Steps on board, drop-off included, in [cells + 1, 10^7] (default cells + 1: no idle minute)")
      ->check(count_check(1, kMaxFareSteps, "[1, 10^7]"));
  cmd->add_option("--weather", o->weather, "Weather at the drop-off: sunny, rainy or snowy")->capture_default_str();
  o->biz.add_tariff_options(*cmd);
  cmd->callback([o] {
    const Weather w = parse_weather(o->weather);
    if (o->cells < 0) throw Error(fmt::format("--cells must be >= 0, got {}", o->cells));
    const long long steps = o->steps < 0 ? o->cells + 1 : o->steps;
    if (steps < o->cells + 1) {
      throw Error(fmt::format("--steps must be at least cells + 1 = {} (every cell is a step, plus the drop-off), got {}",
                              o->cells + 1, steps));
    }
    const long long idle = steps - o->cells - 1;
    const Tariff t = o->biz.tariff();
    const FareBreakdown f = price_trip(t, o->cells, idle, w);
    const Cents cost = t.cost_per_move * (steps - 1);
    const double miles = static_cast<double>(o->cells) / 5.0;
    std::string out;
    out += fmt::format("trip: {} cells ({:.1f} miles), {} steps on board ({} idle minutes), weather {}\n", o->cells,
                       miles, steps, idle, weather_name(w));
    out += fmt::format("  flag drop   {:>9}\n", format_dollars(f.flag_drop));
    out += fmt::format("  distance    {:>9}   {} cells x {}\n", format_dollars(f.distance), o->cells,
                       format_dollars(t.per_cell));
    out += fmt::format("  time        {:>9}   {} min x {}\n", format_dollars(f.time), idle,
                       format_dollars(t.per_idle_step));
    out += fmt::format("  surcharge   {:>9}   {}\n", format_dollars(f.surcharge), weather_name(w));
    out += fmt::format("  tip         {:>9}   {:g}% of {}\n", format_dollars(f.tip), t.tip_share * 100.0,
                       format_dollars(f.metered()));
    out += fmt::format("  fare        {:>9}\n", format_dollars(f.total()));
    out += fmt::format("  cost        {:>9}   {} moves aboard x {}\n", format_dollars(-cost), steps - 1,
                       format_dollars(t.cost_per_move));
    out += fmt::format("  net         {:>9}\n", format_dollars(f.total() - cost));
    std::fwrite(out.data(), 1, out.size(), stdout);
  });
}

}  // namespace smarttaxi::cli
