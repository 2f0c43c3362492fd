// rollout, render, table: the environment as a process that scripts can drive.
#include <unistd.h>

#include <cstdio>
#include <iostream>
#include <memory>
#include <string>

#include <fmt/format.h>

#include "cli.hpp"
#include "run_common.hpp"
#include "run_flags.hpp"
#include "smarttaxi/env.hpp"
#include "smarttaxi/error.hpp"
#include "smarttaxi/format.hpp"
#include "smarttaxi/render.hpp"
#include "smarttaxi/rollout.hpp"

namespace smarttaxi::cli {

namespace {

void run_rollout(const EnvFlags& flags) {
  TaxiEnv env(flags.model());
  smarttaxi::run_rollout(env, std::cin, std::cout);
}

}  // namespace

void print_transition_table(const TabularMdp& m) {
  fmt::memory_buffer out;
  fmt::format_to(std::back_inserter(out), "s,a,prob,next_s,reward,terminated\n");
  for (std::uint32_t s = 0; s < m.num_states; ++s) {
    for (std::uint32_t a = 0; a < m.num_actions; ++a) {
      for (const Outcome& o : m.at(s, a)) {
        fmt::format_to(std::back_inserter(out), "{},{},{},{},{},{:d}\n", s, a, python_float_repr(o.prob), o.next,
                       number_repr(o.reward), o.terminated);
      }
    }
  }
  std::fwrite(out.data(), 1, out.size(), stdout);
}

void add_rollout(CLI::App& app) {
  auto flags = std::make_shared<EnvFlags>();
  CLI::App* cmd = app.add_subcommand(
      "rollout",
      "Drive the environment from standard input, one command a line, and write CSV to standard output.\n"
      "Commands: 'reset SEED' (new generator from SEED, as reset(seed=SEED)), 'reset' (the generator\n"
      "continues), or an action 0..5 (0 South, 1 North, 2 East, 3 West, 4 Pickup, 5 Dropoff).\n"
      "Blank lines are skipped. Output header: t,action,obs,reward,terminated,truncated,prob,action_mask\n"
      "(reset rows have t 0 and action -1; action_mask is six 0/1 characters, action 0 first: read it\n"
      "as text, e.g. pandas' dtype={\"action_mask\": str}). With --weather the columns go on with\n"
      "weather (the weather of obs, after the step), and with any weather, reward or tariff flag or\n"
      "--config with fare,income (dollars: this step's fare and fare minus operating cost). A\n"
      "malformed line stops the run with its line number on stderr and exit status 1; rows already\n"
      "written stay valid.\n\n"
      "Example:\n  printf 'reset 0\\n3\\n1\\n' | smart-taxi rollout --version v4 --rainy");
  flags->add_to(*cmd);
  auto biz = std::make_shared<BusinessFlags>();
  biz->add_env_options(*cmd);
  biz->add_tariff_options(*cmd);
  cmd->callback([flags, biz] {
    if (biz->active()) {
      run_business_rollout(*flags, *biz);  // adds the columns weather (with --weather), fare, income
    } else {
      run_rollout(*flags);
    }
  });
}

void add_render(CLI::App& app) {
  struct Opts {
    long long state = -1;
    int last_action = -1;
    std::string color = "auto";
    std::string map = "taxi5x5";
  };
  auto o = std::make_shared<Opts>();
  CLI::App* cmd = app.add_subcommand(
      "render",
      "Print Gymnasium's ANSI render of a state (byte-exact with render() in 'ansi' mode with\n"
      "--color always; the same text without escape codes with --color never).\n\n"
      "Example:\n  smart-taxi render --state 328 --last-action 1 --color always");
  cmd->add_option("--state", o->state, "State id (0..499 on taxi5x5)")
      ->required()
      ->check(count_check(0, INT64_MAX, "[0, the map's states)"));  // as typed: a 20-digit id was shown clamped
  cmd->add_option("--last-action", o->last_action, "Last action 0..5 (-1 or absent: none, as after reset)")
      ->capture_default_str();
  cmd->add_option("--color", o->color, "Colour codes: auto (when stdout is a terminal), always, never")
      ->check(CLI::IsMember({"auto", "always", "never"}))
      ->capture_default_str();
  add_field_option(*cmd, "--map", o->map)->capture_default_str();
  cmd->callback([o] {
    const TaxiModel model(TaxiConfig{}, load_map(resolve_map_spec(o->map)), 1);
    if (o->state < 0) {
      throw Error(fmt::format("state {} is out of range: states are 0..{}", o->state, model.num_states() - 1));
    }
    model.check_state(static_cast<std::uint64_t>(o->state));
    const bool color = o->color == "always" || (o->color == "auto" && isatty(STDOUT_FILENO));
    const std::string text = render_ansi(model, static_cast<std::uint32_t>(o->state), o->last_action, color);
    std::fwrite(text.data(), 1, text.size(), stdout);
  });
}

void add_table(CLI::App& app) {
  auto flags = std::make_shared<EnvFlags>();
  CLI::App* cmd = app.add_subcommand(
      "table",
      "Print the transition table P as CSV: s,a,prob,next_s,reward,terminated, one row per entry of\n"
      "Gymnasium's P[s][a] list, in its order (the format of P_default.csv / P_rainy.csv).\n\n"
      "Example:\n  smart-taxi table --version v4 --rainy > P_rainy_v4.csv");
  flags->add_to(*cmd, /*with_fickle=*/false, /*with_time_limit=*/false);
  auto biz = std::make_shared<BusinessFlags>();
  biz->add_env_options(*cmd);
  biz->add_tariff_options(*cmd);
  cmd->callback([flags, biz] {
    if (biz->active()) {
      run_business_table(*flags, *biz);
      return;
    }
    print_transition_table(flags->model()->mdp());
  });
}

}  // namespace smarttaxi::cli
