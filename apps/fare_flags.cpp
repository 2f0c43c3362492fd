// Fare, weather and reward flags, and the rollout/table variants they select.
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <string>

#include <fmt/format.h>
#include <toml++/toml.h>

#include "cli.hpp"
#include "run_common.hpp"
#include "smarttaxi/atomic_file.hpp"
#include "smarttaxi/env.hpp"
#include "smarttaxi/error.hpp"
#include "smarttaxi/fare_config.hpp"
#include "smarttaxi/format.hpp"
#include "smarttaxi/ledger.hpp"
#include "smarttaxi/run_config.hpp"
#include "smarttaxi/run_config_read.hpp"
#include "smarttaxi/toml_text.hpp"

namespace smarttaxi::cli {

void BusinessFlags::add_env_options(CLI::App& cmd) {
  cmd.add_flag("--weather", weather,
               "Weather env: state = weather*500 + taxi state (1,500 states); weather sets road conditions, "
               "fickleness, fare surcharge and a drop-off bonus (docs/fares-and-weather.md)");
  cmd.add_option("--weather-fixed", weather_fixed, "Keep the weather fixed: sunny, rainy or snowy (implies --weather)")
      ->check(CLI::IsMember({"sunny", "rainy", "snowy"}));
  cmd.add_option("--weather-change", weather_change,
                 "When the weather changes: step (Markov chain after every step, default) or episode (drawn at "
                 "reset from the chain's stationary distribution); implies --weather")
      ->check(CLI::IsMember({"step", "episode"}));
  cmd.add_option("--reward", reward,
                 "Reward: gym (Gymnasium's, plus the weather bonus) or income (money in dollars: upfront fare at "
                 "drop-off minus operating cost and fines)")
      ->check(CLI::IsMember({"gym", "income"}))
      ->capture_default_str()
      ->each([this](const std::string&) { reward_set = true; });
  if (!config_added_) {
    // No CLI::ExistingFile check: a missing file is reported by the reader (one line, exit 1).
    cmd.add_option("--config", config_file, "TOML file with [fare] and [weather] tables (flags override it)")
        ->check(non_empty_check());
    config_added_ = true;
  }
}

void BusinessFlags::add_tariff_options(CLI::App& cmd) {
  if (!config_added_) {
    // No CLI::ExistingFile check: a missing file is reported by the reader (one line, exit 1).
    cmd.add_option("--config", config_file, "TOML file with [fare] and [weather] tables (flags override it)")
        ->check(non_empty_check());
    config_added_ = true;
  }
  cmd.add_option("--flag-drop", flag_drop, "Initial charge in dollars (default 3.00)")->check(decimal_check());
  cmd.add_option("--per-cell", per_cell, "Distance rate in dollars per cell (1/5 mile) aboard (default 0.70)")->check(decimal_check());
  cmd.add_option("--per-idle-step", per_idle_step,
                 "Time rate in dollars per step (minute) aboard without moving (default 0.70)")->check(decimal_check());
  cmd.add_option("--surcharge-rainy", surcharge_rainy, "Weather surcharge per trip in rain, dollars (default 1.00)")->check(decimal_check());
  cmd.add_option("--surcharge-snowy", surcharge_snowy, "Weather surcharge per trip in snow, dollars (default 2.50)")->check(decimal_check());
  cmd.add_option("--tip-share", tip_share, "Tip as a share of the metered fare, in [0, 1] (default 0)")->check(decimal_check());
  cmd.add_option("--cost-per-move", cost_per_move, "Operating cost in dollars per move action (default 0.05)")->check(decimal_check());
  cmd.add_option("--illegal-fine", illegal_fine,
                 "Income reward: fine in dollars for an illegal pickup or drop-off (default 10.00)")->check(decimal_check());
}

Tariff BusinessFlags::tariff() const {
  Tariff t;
  WeatherConfig w;
  if (!config_file.empty()) load_fare_weather_toml(config_file, t, w);
  auto money = [](const std::optional<double>& v, const char* flag, Cents& out) {
    if (!v) return;
    out = dollars_to_cents(*v, flag);
    if (out < 0 || out > kMaxTariffCents) {
      throw Error(fmt::format("{}: must be in [0, {}] dollars, got {}", flag, format_dollars(kMaxTariffCents), *v));
    }
  };
  money(flag_drop, "--flag-drop", t.flag_drop);
  money(per_cell, "--per-cell", t.per_cell);
  money(per_idle_step, "--per-idle-step", t.per_idle_step);
  money(surcharge_rainy, "--surcharge-rainy", t.weather_surcharge[1]);
  money(surcharge_snowy, "--surcharge-snowy", t.weather_surcharge[2]);
  money(cost_per_move, "--cost-per-move", t.cost_per_move);
  money(illegal_fine, "--illegal-fine", t.illegal_fine);
  if (tip_share) {
    if (!(*tip_share >= 0.0 && *tip_share <= 1.0)) throw Error(fmt::format("--tip-share: must be in [0, 1], got {}", *tip_share));
    t.tip_share = *tip_share;
  }
  t.validate();
  return t;
}

WeatherConfig BusinessFlags::weather_config(int max_steps) const {
  Tariff t;
  WeatherConfig w;
  if (!config_file.empty()) load_fare_weather_toml(config_file, t, w);
  w.tariff = tariff();
  if (!weather_fixed.empty() && !weather_change.empty()) {
    // Said, not ignored: a fixed weather never changes, at steps or at resets.
    throw Error(fmt::format("--weather-change {} has nothing to change with --weather-fixed {}: give one of them",
                            weather_change, weather_fixed));
  }
  if (!weather_fixed.empty()) w.fixed = parse_weather(weather_fixed);
  if (!weather_change.empty()) w.change = parse_weather_change(weather_change);
  w.reward = reward_mode();
  w.max_episode_steps = max_steps;
  w.validate();
  return w;
}

namespace {

std::string_view trim(std::string_view s) {
  while (!s.empty() && (s.front() == ' ' || s.front() == '\t' || s.front() == '\r')) s.remove_prefix(1);
  while (!s.empty() && (s.back() == ' ' || s.back() == '\t' || s.back() == '\r')) s.remove_suffix(1);
  return s;
}

bool weather_on(const BusinessFlags& b) { return b.weather || !b.weather_fixed.empty() || !b.weather_change.empty(); }

void check_weather_combination(const EnvFlags& env) {
  if (env.rainy || env.fickle) {
    throw Error(
        "--rainy and --fickle do not apply with --weather: the weather sets the road conditions and the "
        "passenger's fickleness (see [weather] in --config)");
  }
  if (env.map != "taxi5x5") {
    throw Error(fmt::format("--map {} does not apply with --weather: the weather env is built on taxi5x5", env.map));
  }
  if (env.version != "v3" || env.rainy_probability_set || env.fickle_probability_set) {
    throw Error("--version, --rainy-probability and --fickle-probability do not apply with --weather "
                "(its slips follow Taxi-v4's corrected model; set [weather] forward in --config)");
  }
}

Weather env_weather(const WeatherEnv& e) { return e.weather(); }
Weather env_weather(const TaxiEnv&) { return Weather::sunny; }

// The rollout loop over either env: `reward(s, a, result, weather)` gives the reward column; the
// meter adds the fare and income columns.
template <class Env, class Reward>
void rollout_loop(Env& env, const TaxiModel& geometry, const Tariff& tariff, bool show_weather, Reward&& reward) {
  FareMeter meter(geometry, tariff, FareMeter::History::none);
  fmt::memory_buffer out;
  auto flush = [&] {
    std::fwrite(out.data(), 1, out.size(), stdout);
    std::fflush(stdout);
    out.clear();
  };
  fmt::format_to(std::back_inserter(out), "t,action,obs,reward,terminated,truncated,prob,action_mask{},fare,income\n",
                 show_weather ? ",weather" : "");
  auto weather_col = [&](Weather w) { return show_weather ? fmt::format(",{}", weather_name(w)) : std::string(); };
  std::string line;
  long line_no = 0;
  try {
    while (std::getline(std::cin, line)) {
      ++line_no;
      const std::string_view cmd = trim(line);
      if (cmd.empty()) continue;
      if (cmd == "reset" || cmd.starts_with("reset ") || cmd.starts_with("reset\t")) {
        const std::string_view arg = trim(cmd.substr(5));
        const ResetResult r = arg.empty() ? env.reset() : env.reset(Seed::parse(arg));
        meter.begin_episode();
        fmt::format_to(std::back_inserter(out), "0,-1,{},0,0,0,{},{}{},0.00,0.00\n", r.obs, python_float_repr(r.prob),
                       mask_string(r.action_mask), weather_col(env_weather(env)));
      } else {
        const int a = parse_action(cmd);
        if (!env.has_reset()) env.step(a);  // throws the env's own "reset first" error
        const std::uint32_t s = env.state();
        const Weather w = env_weather(env);
        const StepResult r = env.step(a);
        const double rew = reward(s, static_cast<std::uint32_t>(a), r, w);
        meter.observe(s % geometry.num_states(), static_cast<std::uint32_t>(a), r.obs % geometry.num_states(),
                      r.terminated, w, env.elapsed_steps());
        fmt::format_to(std::back_inserter(out), "{},{},{},{},{:d},{:d},{},{}{},{},{}\n", env.elapsed_steps(), a, r.obs,
                       number_repr(rew), r.terminated, r.truncated, python_float_repr(r.prob),
                       mask_string(r.action_mask), weather_col(env_weather(env)), format_dollars(meter.last_fare()),
                       format_dollars(meter.last_net()));
      }
      // Each answer out once no further command is waiting (a program drives it step by step).
      if (out.size() > (1U << 16) || std::cin.rdbuf()->in_avail() <= 0) flush();
    }
  } catch (const Error& e) {
    flush();
    throw Error(fmt::format("line {}: {}", line_no, e.what()));
  }
  flush();
}

// A run's config.toml given to rollout or table: they read its [fare] and [weather] only, so an
// env it names that the flags do not (the weather env, income rewards, Taxi-v4 and its
// probabilities, rain, the map, rollout's fickle passenger and time limit) was silently another
// env. Refused, naming the flags that make the run's env. `rollout`: the command has --fickle and
// --max-steps (table has neither: its P is the same with a fickle passenger and has no time limit).
void check_run_config_env(const EnvFlags& flags, const BusinessFlags& biz, bool rollout) {
  std::error_code ec;
  if (biz.config_file.empty() || !std::filesystem::is_regular_file(biz.config_file, ec)) return;  // (the reader says why)
  const std::string text = read_file(biz.config_file);
  toml::table doc;
  try {
    doc = toml::parse(text, biz.config_file);
  } catch (const toml::parse_error&) {
    return;  // the fare/weather reader says what is wrong with it
  }
  if (!doc.contains("env")) return;
  RunConfig run;
  apply_toml(run, text, biz.config_file);
  std::string need;
  auto want = [&need](bool differs, const std::string& flag) {
    if (differs) need += (need.empty() ? "" : " ") + flag;
  };
  const bool weather = run.env_kind != EnvKind::taxi;
  want(weather != weather_on(biz), weather ? "--weather" : "(no --weather)");
  want(run.reward != biz.reward_mode(), fmt::format("--reward {}", reward_mode_name(run.reward)));
  if (!weather) {
    const TaxiConfig& t = run.taxi;
    const bool v4 = t.version == TaxiVersion::v4;
    want(t.version != parse_version(flags.version), fmt::format("--version {}", version_name(t.version)));
    want(t.is_rainy != flags.rainy, t.is_rainy ? "--rainy" : "(no --rainy)");
    want(v4 && t.is_rainy && t.rainy_probability != flags.rainy_probability,
         fmt::format("--rainy-probability {}", t.rainy_probability));
    // A map given as a file is kept as its text: named by the file it came from, which is not known here.
    want(run.map != resolve_map_spec(flags.map),
         run.map.find('\n') == std::string::npos ? fmt::format("--map {}", run.map)
                                                 : fmt::format("--map FILE (the {} map its config.toml holds as text)", map_label(run.map)));
    if (rollout) {
      want(t.fickle_passenger != flags.fickle, t.fickle_passenger ? "--fickle" : "(no --fickle)");
      want(v4 && t.fickle_passenger && t.fickle_probability != flags.fickle_probability,
           fmt::format("--fickle-probability {}", t.fickle_probability));
    }
  }
  // The time limit of either env (the weather env's too: rollout builds it with --max-steps).
  want(rollout && run.taxi.max_episode_steps != flags.max_steps, fmt::format("--max-steps {}", run.taxi.max_episode_steps));
  if (!need.empty()) {
    throw Error(fmt::format("{} is a run's config.toml of {}: this command reads its [fare] and [weather] only; give "
                            "{} for its env",
                            biz.config_file, run.env_id(), need));
  }
}

}  // namespace

void run_business_rollout(const EnvFlags& flags, const BusinessFlags& biz) {
  check_run_config_env(flags, biz, /*rollout=*/true);
  if (weather_on(biz)) {
    check_weather_combination(flags);
    WeatherEnv env(biz.weather_config(flags.max_steps));
    rollout_loop(env, env.model().geometry(), env.model().config().tariff, true,
                 [](std::uint32_t, std::uint32_t, const StepResult& r, Weather) { return r.reward; });
    return;
  }
  TaxiEnv env(flags.model());
  const Tariff tariff = biz.tariff();
  const IncomeRewards income(env.model(), tariff);
  const bool money = biz.reward_mode() == RewardMode::income;
  rollout_loop(env, env.model(), tariff, false, [&](std::uint32_t s, std::uint32_t a, const StepResult& r, Weather w) {
    return money ? income.income(s, a, r.obs, r.terminated, w) : r.reward;
  });
}

void run_business_table(const EnvFlags& flags, const BusinessFlags& biz) {
  check_run_config_env(flags, biz, /*rollout=*/false);
  if (weather_on(biz)) {
    check_weather_combination(flags);
    const WeatherModel model(biz.weather_config(200));
    print_transition_table(model.mdp());
    return;
  }
  const TaxiModelPtr model = flags.model();
  const Tariff tariff = biz.tariff();  // validated (a bad --config is an error here too)
  if (biz.reward_mode() == RewardMode::income) {
    print_transition_table(money_table(model->mdp(), *model, tariff));
    return;
  }
  // Gymnasium's rewards: the tariff prices nothing in this table (rollout's fare column uses it).
  if (biz.tariff_flag_given()) throw Error("the tariff flags change the table only with --reward income (or --weather)");
  print_transition_table(model->mdp());
}

}  // namespace smarttaxi::cli
