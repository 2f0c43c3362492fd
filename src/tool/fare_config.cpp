// [fare] and [weather] TOML tables (see fare_config.hpp).
#include "smarttaxi/fare_config.hpp"

#include <filesystem>
#include <fstream>
#include <sstream>

#include <fmt/format.h>
// toml++ asserts its parser's own invariants (TOML_ASSERT_ASSUME) where a damaged file can still
// reach: a byte-flipped config.toml aborted a debug build in parse_key, where the parser's next
// lines report a parse error. Release builds (NDEBUG) have no assertion; this makes debug and
// sanitizer builds take the same error path. The same definition wherever toml++ is included.
#ifndef TOML_ASSERT
#define TOML_ASSERT(expr) static_cast<void>(0)
#endif
#include <toml++/toml.h>

#include "smarttaxi/error.hpp"
#include "smarttaxi/run_config_read.hpp"
#include "smarttaxi/toml_text.hpp"

namespace smarttaxi {

namespace {

struct Ctx {
  std::string_view source;
  std::string where(std::string_view table, std::string_view key) const {
    if (key.empty()) return fmt::format("{}: [{}]", source, table);
    return fmt::format("{}: [{}] {}", source, table, key);
  }
};

double number(const Ctx& c, std::string_view table, std::string_view key, const toml::node& n) {
  if (auto v = n.value_exact<double>()) return *v;
  if (auto i = n.value_exact<std::int64_t>()) return static_cast<double>(*i);
  throw Error(fmt::format("{} must be a number", c.where(table, key)));
}

std::string text(const Ctx& c, std::string_view table, std::string_view key, const toml::node& n) {
  if (auto v = n.value_exact<std::string>()) return *v;
  throw Error(fmt::format("{} must be a string", c.where(table, key)));
}

// Re-throws a value error with the file and key in front.
template <class F>
auto with_key(const Ctx& c, std::string_view table, std::string_view key, F&& f) {
  try {
    return f();
  } catch (const Error& e) {
    const std::string msg = e.what();
    if (msg.starts_with(std::string(c.source))) throw;
    throw Error(fmt::format("{}: {}", c.where(table, key), msg));
  }
}

template <class T, class Convert>
void per_weather(const Ctx& c, std::string_view table, std::string_view key, const toml::node& n, PerWeather<T>& out,
                 Convert&& convert) {
  const toml::table* t = n.as_table();
  if (t == nullptr) {
    throw Error(fmt::format("{} must be a table {{ sunny = ..., rainy = ..., snowy = ... }}", c.where(table, key)));
  }
  for (auto&& [k, v] : *t) {
    const std::string full = fmt::format("{}.{}", key, k.str());
    const std::string_view name = k.str();  // clang 14 cannot capture a structured binding
    const Weather w = with_key(c, table, full, [&] { return parse_weather(name); });
    out[static_cast<std::size_t>(weather_index(w))] = convert(full, number(c, table, full, v));
  }
}

void apply_fare(const Ctx& c, const toml::table& t, Tariff& f) {
  constexpr std::string_view T = "fare";
  auto money = [&](std::string_view key, double dollars) { return dollars_to_cents(dollars, c.where(T, key)); };
  for (auto&& [k, v] : t) {
    const std::string_view key = k.str();
    if (key == "flag_drop") {
      f.flag_drop = money(key, number(c, T, key, v));
    } else if (key == "per_cell") {
      f.per_cell = money(key, number(c, T, key, v));
    } else if (key == "per_idle_step") {
      f.per_idle_step = money(key, number(c, T, key, v));
    } else if (key == "weather_surcharge") {
      per_weather(c, T, key, v, f.weather_surcharge, [&](const std::string& full, double x) { return money(full, x); });
    } else if (key == "tip_share") {
      f.tip_share = number(c, T, key, v);
    } else if (key == "cost_per_move") {
      f.cost_per_move = money(key, number(c, T, key, v));
    } else if (key == "illegal_fine") {
      f.illegal_fine = money(key, number(c, T, key, v));
    } else {
      throw Error(fmt::format("{}: unknown key '{}' in [fare] (known: flag_drop, per_cell, per_idle_step, "
                              "weather_surcharge, tip_share, cost_per_move, illegal_fine)",
                              c.source, key));
    }
  }
  with_key(c, T, "", [&] {
    f.validate();
    return 0;
  });
}

// A per-weather inline table of arrays: `closed = { snowy = [[2, 1], [3, 3]] }` (row, col pairs)
// or `passenger_start = { snowy = [1, 1, 2, 1] }` (four weights).
template <class T, class Convert>
void per_weather_array(const Ctx& c, std::string_view table, std::string_view key, const toml::node& n,
                       PerWeather<T>& out, std::string_view shape, Convert&& convert) {
  const toml::table* t = n.as_table();
  if (t == nullptr) {
    throw Error(fmt::format("{} must be a table {{ sunny = {}, ... }}", c.where(table, key), shape));
  }
  for (auto&& [k, v] : *t) {
    const std::string full = fmt::format("{}.{}", key, k.str());
    const std::string_view name = k.str();  // clang 14 cannot capture a structured binding
    const Weather w = with_key(c, table, full, [&] { return parse_weather(name); });
    const toml::array* a = v.as_array();
    if (a == nullptr) throw Error(fmt::format("{} must be an array {}", c.where(table, full), shape));
    out[static_cast<std::size_t>(weather_index(w))] = convert(full, *a);
  }
}

void apply_weather(const Ctx& c, const toml::table& t, WeatherConfig& w) {
  constexpr std::string_view T = "weather";
  auto same = [](const std::string&, double x) { return x; };
  for (auto&& [k, v] : t) {
    const std::string_view key = k.str();
    if (key == "change") {
      const std::string s = text(c, T, key, v);
      w.change = with_key(c, T, key, [&] { return parse_weather_change(s); });
    } else if (key == "fixed") {
      const std::string s = text(c, T, key, v);
      if (s == "none") {
        w.fixed.reset();
      } else {
        w.fixed = with_key(c, T, key, [&] { return parse_weather(s); });
      }
    } else if (key == "transition") {
      const toml::array* rows = v.as_array();
      if (rows == nullptr || rows->size() != 3) {
        throw Error(fmt::format("{} must be an array of 3 rows of 3 numbers", c.where(T, key)));
      }
      for (std::size_t i = 0; i < 3; ++i) {
        const toml::array* row = rows->get(i)->as_array();
        if (row == nullptr || row->size() != 3) {
          throw Error(fmt::format("{} must be an array of 3 rows of 3 numbers", c.where(T, key)));
        }
        for (std::size_t j = 0; j < 3; ++j) w.transition[i][j] = number(c, T, key, *row->get(j));
      }
    } else if (key == "forward") {
      per_weather(c, T, key, v, w.forward, same);
    } else if (key == "fickle") {
      per_weather(c, T, key, v, w.fickle, same);
    } else if (key == "dropoff_bonus") {
      per_weather(c, T, key, v, w.dropoff_bonus, same);
    } else if (key == "closed") {
      per_weather_array(c, T, key, v, w.closed, "[[row, col], ...]", [&](const std::string& full, const toml::array& a) {
        Closures out;
        for (const toml::node& item : a) {
          const toml::array* pair = item.as_array();
          const auto r = pair && pair->size() == 2 ? pair->get(0)->value_exact<std::int64_t>() : std::nullopt;
          const auto col = pair && pair->size() == 2 ? pair->get(1)->value_exact<std::int64_t>() : std::nullopt;
          if (!r || !col || *r < -1000 || *r > 1000 || *col < -1000 || *col > 1000) {
            throw Error(fmt::format("{} must be an array of [row, col] integer pairs", c.where(T, full)));
          }
          out.push_back({static_cast<int>(*r), static_cast<int>(*col)});
        }
        return out;
      });
    } else if (key == "passenger_start") {
      per_weather_array(c, T, key, v, w.passenger_start, "[R, G, Y, B] (four weights)",
                        [&](const std::string& full, const toml::array& a) {
                          if (a.size() != 4) {
                            throw Error(fmt::format("{} must be 4 weights [R, G, Y, B], got {}", c.where(T, full), a.size()));
                          }
                          std::array<double, 4> out{};
                          for (std::size_t i = 0; i < 4; ++i) out[i] = number(c, T, full, *a.get(i));
                          return out;
                        });
    } else {
      throw Error(fmt::format("{}: unknown key '{}' in [weather] (known: change, fixed, transition, forward, "
                              "fickle, dropoff_bonus, closed, passenger_start)",
                              c.source, key));
    }
  }
  with_key(c, T, "", [&] {
    w.validate();
    return 0;
  });
}

}  // namespace

void apply_fare_weather_toml(std::string_view text_in, std::string_view source, Tariff& tariff, WeatherConfig& weather,
                             bool allow_other_tables) {
  const Ctx c{source};
  toml::table doc;
  try {
    doc = toml::parse(guard_toml_text(text_in, source), source);
  } catch (const toml::parse_error& e) {
    throw Error(fmt::format("{}:{}:{}: malformed TOML: {}", source, e.source().begin.line, e.source().begin.column,
                            e.description()));
  }
  Tariff f = tariff;
  WeatherConfig w = weather;
  for (auto&& [k, v] : doc) {
    const std::string_view key = k.str();
    if (key == "fare" || key == "weather") {
      const toml::table* t = v.as_table();
      if (t == nullptr) throw Error(fmt::format("{}: '{}' must be a table ([{}])", source, key, key));
      if (key == "fare") {
        apply_fare(c, *t, f);
      } else {
        apply_weather(c, *t, w);
      }
    } else if (!allow_other_tables && !is_run_config_key(key)) {
      // A run's config.toml is a fare/weather config too: its preset, [env], [agent] and [train] are
      // another command's (fare, rollout and table read its [fare] and [weather]).
      throw Error(fmt::format("{}: unknown top-level key '{}' (expected the tables [fare] and [weather], or a run's "
                              "config.toml)",
                              source, key));
    }
  }
  tariff = f;
  weather = w;
}

void load_fare_weather_toml(const std::string& path, Tariff& tariff, WeatherConfig& weather, bool allow_other_tables) {
  std::error_code ec;
  if (!std::filesystem::exists(path, ec)) throw Error(fmt::format("config file '{}' does not exist", path));
  if (std::filesystem::is_directory(path, ec)) throw Error(fmt::format("config file '{}' is a directory", path));
  std::ifstream in(path, std::ios::binary);
  if (!in) throw Error(fmt::format("cannot read config file '{}'", path));
  std::ostringstream ss;
  ss << in.rdbuf();
  if (in.bad()) throw Error(fmt::format("cannot read config file '{}'", path));
  apply_fare_weather_toml(ss.str(), path, tariff, weather, allow_other_tables);
}

}  // namespace smarttaxi
