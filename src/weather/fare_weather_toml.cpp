// The [fare] and [weather] TOML tables, written (see fare_weather_toml.hpp; reading them is the
// tool's, src/tool/fare_config.cpp).
#include "smarttaxi/fare_weather_toml.hpp"

#include <iterator>

#include <fmt/format.h>

namespace smarttaxi {

std::string fare_weather_toml(const Tariff& f, const WeatherConfig& w) {
  auto dollars = [](Cents c) { return format_dollars(c); };
  auto pw_money = [&](const PerWeather<Cents>& v) {
    return fmt::format("{{ sunny = {}, rainy = {}, snowy = {} }}", dollars(v[0]), dollars(v[1]), dollars(v[2]));
  };
  auto pw = [](const PerWeather<double>& v) {
    return fmt::format("{{ sunny = {:.17g}, rainy = {:.17g}, snowy = {:.17g} }}", v[0], v[1], v[2]);
  };
  fmt::memory_buffer out;
  auto put = [&](std::string_view spec, auto&&... args) {
    fmt::format_to(std::back_inserter(out), fmt::runtime(spec), std::forward<decltype(args)>(args)...);
  };
  put("[fare]\n");
  put("flag_drop = {}\nper_cell = {}\nper_idle_step = {}\n", dollars(f.flag_drop), dollars(f.per_cell),
      dollars(f.per_idle_step));
  put("weather_surcharge = {}\n", pw_money(f.weather_surcharge));
  put("tip_share = {:.17g}\ncost_per_move = {}\nillegal_fine = {}\n\n", f.tip_share, dollars(f.cost_per_move),
      dollars(f.illegal_fine));
  put("[weather]\n");
  put("change = \"{}\"\nfixed = \"{}\"\n", weather_change_name(w.change), w.fixed ? weather_name(*w.fixed) : "none");
  put("transition = [");
  for (std::size_t i = 0; i < 3; ++i) {
    put("{}[{:.17g}, {:.17g}, {:.17g}]", i ? ", " : "", w.transition[i][0], w.transition[i][1], w.transition[i][2]);
  }
  put("]\n");
  put("forward = {}\nfickle = {}\ndropoff_bonus = {}\n", pw(w.forward), pw(w.fickle), pw(w.dropoff_bonus));
  put("closed = {{");
  for (std::size_t i = 0; i < 3; ++i) {
    put("{} {} = [", i ? "," : "", weather_name(weather_from_index(static_cast<int>(i))));
    for (std::size_t j = 0; j < w.closed[i].size(); ++j) {
      put("{}[{}, {}]", j ? ", " : "", w.closed[i][j].row, w.closed[i][j].col);
    }
    put("]");
  }
  put(" }}\n");
  put("passenger_start = {{");
  for (std::size_t i = 0; i < 3; ++i) {
    const std::array<double, 4>& p = w.passenger_start[i];
    put("{} {} = [{:.17g}, {:.17g}, {:.17g}, {:.17g}]", i ? "," : "", weather_name(weather_from_index(static_cast<int>(i))),
        p[0], p[1], p[2], p[3]);
  }
  put(" }}\n");
  return fmt::to_string(out);
}

}  // namespace smarttaxi
