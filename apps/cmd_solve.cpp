// smart-taxi solve: the optimum of an environment by value or policy iteration on its exact
// table, and the optimal policy as a CSV file.
#include <algorithm>
#include <chrono>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <limits>
#include <cmath>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include <fmt/format.h>

#include "cli.hpp"
#include "run_common.hpp"
#include "run_flags.hpp"
#include "smarttaxi/agents/evaluate.hpp"
#include "smarttaxi/agents/world_evaluate.hpp"
#include "smarttaxi/agents/planning.hpp"
#include "smarttaxi/agents/registry.hpp"
#include "smarttaxi/assess.hpp"
#include "smarttaxi/atomic_file.hpp"
#include "smarttaxi/binfile.hpp"
#include "smarttaxi/error.hpp"
#include "smarttaxi/format.hpp"
#include "smarttaxi/progress.hpp"
#include "smarttaxi/taxi.hpp"
#include "smarttaxi/world_vi.hpp"

namespace smarttaxi::cli {

namespace {

// x, or 0 where it would print as -0.0... with `digits` decimals (a difference of two equal
// figures that rounding left a hair below zero).
double shown_zero(double x, int digits) { return std::fabs(x) < 0.5 * std::pow(10.0, -digits) ? 0.0 : x; }


struct SolveOpts {
  RunFlags env;  // only the env flags are registered (see add_solve)
  std::string algo = "value-iteration";
  double gamma = 1.0;
  std::string out;
  std::string q_out;
  bool json = false;
  // A world (docs/worlds.md): --map and/or --passengers (the field table's) select value
  // iteration on the fly.
  int threads = 2;
  std::string precision = "auto";
  std::uint64_t eval_starts = 10'000;
  bool quiet = false;
};

// The policy file: one row per state, the state decoded as Gymnasium's `decode` does
// (passenger 0..3 waiting at R, G, Y, B; 4 in the taxi), and the weather on weather envs.
std::string policy_csv(const RunEnv& env, const PlanningResult& p) {
  const WeatherEnv* w = std::get_if<WeatherEnv>(&env);
  const TaxiModel& geometry = run_geometry(env);
  fmt::memory_buffer out;
  fmt::format_to(std::back_inserter(out), "s,action,v,row,col,passenger,destination{}\n", w ? ",weather" : "");
  for (std::uint32_t s = 0; s < p.policy.size(); ++s) {
    const std::uint32_t taxi = w ? w->model().taxi_state(s) : s;
    const TaxiState t = geometry.decode(taxi);
    fmt::format_to(std::back_inserter(out), "{},{},{},{},{},{},{}", s, p.policy[s], python_float_repr(p.v[s]), t.row,
                   t.col, t.pass, t.dest);
    if (w) fmt::format_to(std::back_inserter(out), ",{}", weather_name(w->model().weather(s)));
    out.push_back('\n');
  }
  return fmt::to_string(out);
}

// solve --map/--passengers: value iteration in place with the transitions computed from the
// factored state (solve_world), for worlds of any size up to 2^32 states.
void solve_world_main(const SolveOpts& o, const RunConfig& c) {
  const int passengers = c.passengers;  // --passengers, else the --config file's [env] passengers
  constexpr const char* kWhat = "a world solved on the fly (--map, --passengers or its config)";
  if (c.env_kind != EnvKind::taxi || c.reward != RewardMode::gym) {
    throw Error(fmt::format("{}: only the taxi env with Gymnasium's rewards for now (no --weather, no income)", kWhat));
  }
  if (o.algo != "value-iteration") throw Error(fmt::format("{}: value-iteration only for now", kWhat));
  if (!o.out.empty() || !o.q_out.empty()) throw Error(fmt::format("{}: --out and --q-out are not available yet", kWhat));
  const std::string map_name = map_label(c.map);
  const TaxiMap map = load_map(c.map);
  const auto t_model = std::chrono::steady_clock::now();
  const TaxiModel model(c.taxi, map, passengers, /*with_table=*/false);
  WorldSolveOptions wo;
  wo.threads = o.threads;
  wo.gamma = o.gamma;
  wo.precision = o.precision == "f32"   ? ValuePrecision::f32
                 : o.precision == "f64" ? ValuePrecision::f64
                                        : ValuePrecision::automatic;
  Progress progress(model.num_states(), "value iteration", "states settled", !o.quiet && !o.json);
  wo.on_sweep = settle_bar(progress, model.num_states());
  const auto t0 = std::chrono::steady_clock::now();
  const WorldSolveResult r = solve_world(model, wo);
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  const double model_seconds = std::chrono::duration<double>(t0 - t_model).count();
  progress.finish();
  // Below gamma 1: what the discount costs. The discounted optimum's greedy policy, rolled out
  // undiscounted, against the undiscounted optimum over the same starts (world_evaluate.hpp:
  // every start where --eval-starts covers them, else that many sampled with seed 0, as bench
  // deep's evaluation). A deterministic world only (the rollouts are exact).
  std::optional<WorldEvaluation> ceiling;
  int rollout_limit = 0;
  if (o.gamma != 1.0 && !c.taxi.is_rainy) {
    WorldSolveOptions w1 = wo;
    w1.gamma = 1.0;
    Progress bar1(model.num_states(), "undiscounted value iteration", "states settled", !o.quiet && !o.json);
    w1.on_sweep = settle_bar(bar1, model.num_states());
    const WorldSolveResult star = solve_world(model, w1);
    bar1.finish();
    WorldEvalOptions eo;
    eo.samples = o.eval_starts;
    eo.seed = 0;
    // The rollouts are compared with the optimum without a time limit, so they are not cut
    // before the optimum's own tours end: at twice the longest (Gymnasium's rewards: a tour of
    // T steps that delivers P passengers returns 21 P - T), or the world's limit if longer. On
    // a map whose tours exceed the limit a cut rollout had read above the optimum.
    const double longest = 21.0 * passengers - star.min;
    rollout_limit = std::max(c.taxi.max_episode_steps, static_cast<int>(std::min(2 * std::ceil(longest), 1e9)));
    eo.max_steps = rollout_limit;
    ceiling = evaluate_solved_greedy(model, r, star, eo);
  }
  const std::string world = fmt::format("{} ({}x{}, {} stands), {} passenger{}, {}{}{}", map_name, map.rows(), map.cols(),
                                        map.num_locs(), passengers, passengers == 1 ? "" : "s",
                                        version_name(c.taxi.version), c.taxi.is_rainy ? " rainy" : "",
                                        c.taxi.fickle_passenger ? " (fickle ignored: VI plans on the table)" : "");
  if (o.json) {
    nlohmann::json j;
    j["map"] = map_name;
    j["rows"] = map.rows();
    j["cols"] = map.cols();
    j["stands"] = map.num_locs();
    j["passengers"] = passengers;
    j["env"] = c.env_id();
    j["states"] = model.num_states();
    j["start_states"] = r.start_states;
    j["mean"] = r.mean;
    j["min"] = r.min;
    j["max"] = r.max;
    j["sweeps"] = r.sweeps;
    j["converged"] = r.converged;
    j["residual"] = r.residual;
    j["values"] = r.float32 ? "float32" : "float64";
    j["value_bytes"] = r.value_bytes();
    j["threads"] = o.threads;
    j["seconds"] = seconds;
    j["gamma"] = o.gamma;
    if (ceiling) {
      const WorldEvaluation& e = *ceiling;
      j["greedy_undiscounted"] = {{"starts", e.starts},           {"exact", e.exact},
                                  {"mean_return", e.mean_return}, {"half_width", e.half_width},
                                  {"optimal_mean", e.optimal_mean}, {"fraction", e.fraction},
                                  {"fraction_lo", e.fraction_lo}, {"fraction_hi", e.fraction_hi},
                                  {"optimal_starts", e.optimal_starts}, {"cut", e.cut},
                                  {"rollout_limit", rollout_limit}};
    }
    fmt::print("{}\n", j.dump(2));
    return;
  }
  auto row = [](std::string_view k, const std::string& v) { fmt::print("  {:<30} {}\n", k, v); };
  fmt::print("value iteration (in place, transitions on the fly) on {}{}\n", world,
             o.gamma == 1.0 ? "" : fmt::format(", gamma {}", o.gamma));
  row("states", fmt::format("{} ({} start states)", model.num_states(), r.start_states));
  row(o.gamma == 1.0 ? "optimum: mean return" : "optimum: mean discounted return",
      fmt::format("{:.6f} over the start states (each equally likely)", r.mean));
  // Whole numbers as they are, others at the mean's precision (a rainy world's 65.9999999999998).
  const auto at_mean_precision = [&](double x) {
    return r.integer_values ? number_repr(x) : fmt::format("{:.6f}", x);
  };
  row("optimum: min / max over starts", fmt::format("{} / {}", at_mean_precision(r.min), at_mean_precision(r.max)));
  row("sweeps", fmt::format("{} ({}, last max |dV| {})", r.sweeps, r.converged ? "converged" : "NOT converged",
                            number_repr(r.residual)));
  row("values", fmt::format("{} ({:.1f} MB)",
                            !r.float32         ? "float64"
                            : r.integer_values ? "float32 (exact: integer values below 2^24)"
                                       : "float32 (rounded: the values are not integers)",
                            static_cast<double>(r.value_bytes()) / 1e6));
  row("time", fmt::format("{} ({} thread{}; model {})", format_seconds(seconds), o.threads, o.threads == 1 ? "" : "s", format_seconds(model_seconds)));
  if (ceiling) {
    const WorldEvaluation& e = *ceiling;
    const std::string over =
        e.exact ? fmt::format("every start ({})", e.starts) : fmt::format("{} sampled starts (seed 0)", e.starts);
    row("its greedy policy, undiscounted",
        e.exact ? fmt::format("mean return {:.6f} over {}", e.mean_return, over)
                : fmt::format("mean return {:.4f} +- {:.4f} over {}", e.mean_return, e.half_width, over));
    row("undiscounted optimum", fmt::format("{:.6f} over the same starts: {:.4f} per episode above the greedy's; "
                                            "fraction {:.4f}{}", e.optimal_mean, shown_zero(e.optimal_mean - e.mean_return, 4), e.fraction,
                                            e.exact ? "" : fmt::format(" (95% [{:.4f}, {:.4f}])", e.fraction_lo, e.fraction_hi)));
    row("greedy exactly optimal from",
        fmt::format("{} of {} starts ({} cut at the rollouts' {}-step limit{})", e.optimal_starts, e.starts, e.cut,
                    rollout_limit,
                    rollout_limit > c.taxi.max_episode_steps
                        ? fmt::format(": twice the longest optimal tour, past the world's {}", c.taxi.max_episode_steps)
                        : ""));
  } else if (o.gamma != 1.0) {
    row("its greedy policy, undiscounted", "not evaluated (a rainy world: the rollouts are not exact)");
  }
}

void solve_main(const SolveOpts& o) {
  if (!o.out.empty() && !o.q_out.empty() &&
      std::filesystem::weakly_canonical(o.out) == std::filesystem::weakly_canonical(o.q_out)) {
    throw Error(fmt::format("--out and --q-out name the same file '{}': the Q table would replace the policy", o.out));
  }
  // A new file in a run's folder is the user's to add; one of its files is not replaced (solve
  // --out RUN/config.toml left the run unreadable).
  for (const auto& [flag, file] : {std::pair<const char*, const std::string&>{"--out", o.out}, {"--q-out", o.q_out}}) {
    std::error_code ec;
    if (!file.empty() && std::filesystem::exists(file, ec)) {
      refuse_output_in_run_folder(flag, file, std::filesystem::path(file).parent_path());
    }
  }
  // The config once, checked for solving (a run's check refuses several passengers and worlds
  // past a table's size). A world is solved on the fly: --map/--passengers, or a --config of
  // several passengers or more states than a table holds; the table path below takes the other
  // configs, with --out, --q-out and policy iteration.
  const RunConfig c = o.env.resolve(o.algo, RunConfig::Use::solve_world);
  if (o.env.given.count("--map") > 0 || o.env.given.count("--passengers") > 0 || c.passengers > 1 ||
      (c.env_kind == EnvKind::taxi && c.world_states() > kMaxTableStates)) {
    solve_world_main(o, c);
    return;
  }
  if (c.env_kind == EnvKind::weather_blind) {
    throw Error("the weather-blind env has no table over its observations: solve the weather env (--weather)");
  }
  const RunEnv env = make_run_env(c);
  const TabularMdp& mdp = std::visit([](const auto& e) -> const TabularMdp& { return e.mdp(); }, env);

  const AlgorithmInfo& planner = find_algorithm(o.algo);
  if (planner.kind != AlgoKind::planner) {
    throw Error(fmt::format("{} is a {}, not a planner: solve takes {}", planner.name, algo_kind_name(planner.kind),
                            algorithm_names(AlgoKind::planner)));
  }
  AgentConfig ac;
  ac.algo = planner.name;
  ac.gamma = o.gamma;
  const auto t0 = std::chrono::steady_clock::now();
  const PlanningResult p = planner.solve(SolveArgs{mdp, ac, &run_geometry(env)});
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();

  const std::vector<std::uint32_t> starts = mdp.start_states();
  double lo = std::numeric_limits<double>::infinity();
  double hi = -lo;
  for (std::uint32_t s : starts) {
    lo = std::min(lo, p.v[s]);
    hi = std::max(hi, p.v[s]);
  }
  const double mean = initial_mean(mdp, p.v);
  // Below gamma 1: what the discount costs. The greedy policy's undiscounted expected return
  // within the time limit (exact: that many backups of policy evaluation) against the
  // undiscounted optimum.
  double greedy_return = 0, undiscounted_optimum = 0;
  if (o.gamma != 1.0) {
    PolicyEvalOptions pe;
    pe.horizon = c.taxi.max_episode_steps;  // 0: no limit, to convergence
    greedy_return = expected_return(mdp, p.policy, pe);
    AgentConfig u = ac;
    u.gamma = 1.0;
    undiscounted_optimum = initial_mean(mdp, planner.solve(SolveArgs{mdp, u, &run_geometry(env)}).v);
  }

  // The fickle env: Gymnasium's P (planned on above) has no change of mind; its exact effect is
  // the assessment's (assess.hpp: the settled and pending states).
  std::optional<Assessment> fickle;
  if (c.env_kind == EnvKind::taxi && c.taxi.fickle_passenger) fickle = assess_policy(c, mdp, p.policy, 0);

  if (!o.out.empty()) write_file_atomic(o.out, policy_csv(env, p));
  if (!o.q_out.empty()) {
    // The argmax-safe view: actions tied within the planner's tolerance share the row's best
    // value, so the lowest-index argmax of each row is the --out policy.
    const QTable view = planner_view(p.q, p.optimal_actions);
    write_file_atomic(o.q_out, encode_qtable_csv(view.num_states(), view.num_actions(), view.values()));
  }

  if (o.json) {
    nlohmann::json j;
    j["algo"] = o.algo;
    j["env"] = c.env_id();
    j["gamma"] = o.gamma;
    j["states"] = mdp.num_states;
    j["start_states"] = starts.size();
    j["mean"] = mean;
    j["min"] = lo;
    j["max"] = hi;
    j["iterations"] = p.iterations;
    j["converged"] = p.converged;
    j["residual"] = p.residual;
    j["seconds"] = seconds;
    j["deterministic_env"] = is_deterministic(mdp) && !fickle;
    if (fickle) j["fickle"] = {{"policy_exact_return", fickle->exact_return}, {"optimum", fickle->optimum}};
    if (o.gamma != 1.0) {
      j["greedy_undiscounted"] = {{"mean_return", greedy_return}, {"optimal_mean", undiscounted_optimum}};
    }
    if (!o.out.empty()) j["policy_file"] = o.out;
    if (!o.q_out.empty()) j["q_file"] = o.q_out;
    fmt::print("{}\n", j.dump(2));
    return;
  }
  auto row = [](std::string_view k, const std::string& v) { fmt::print("  {:<30} {}\n", k, v); };
  std::string label = planner.name;
  std::replace(label.begin(), label.end(), '-', ' ');
  fmt::print("{} on {} (gamma {}, {} states, {})\n", label,
             c.env_id(), o.gamma, mdp.num_states,
             fickle ? "Gymnasium's table, which has no change of mind" : is_deterministic(mdp) ? "deterministic" : "stochastic");
  row(o.gamma == 1.0 ? "optimum: mean return" : "optimum: mean discounted return",
      fmt::format("{:.4f} over the start distribution ({} start states)", mean, starts.size()));
  row("optimum: min / max over starts", fmt::format("{:.4f} / {:.4f}", lo, hi));  // the mean's precision
  row(o.algo == "value-iteration"    ? "iterations (sweeps)"
      : o.algo == "policy-iteration" ? "iterations (improvement rounds)"
                                     : "iterations",
      fmt::format("{} ({}, last max |dV| {})", p.iterations, p.converged ? "converged" : "NOT converged",
                  number_repr(p.residual)));
  row("time", format_seconds(seconds));
  if (fickle) {
    row("on the fickle env", fmt::format("its policy's exact expected return {:.4f}, the optimum {:.4f} (the passenger's "
                                         "change of mind included, within the {}-step limit)",
                                         fickle->exact_return, fickle->optimum, c.taxi.max_episode_steps));
  }
  if (o.gamma != 1.0 && !fickle) {  // (on the fickle env the row above says it, with the change of mind)
    row("its greedy policy, undiscounted",
        fmt::format("expected return {:.4f} {}", greedy_return,
                    c.taxi.max_episode_steps > 0 ? fmt::format("within the {}-step limit", c.taxi.max_episode_steps)
                                                 : std::string("(no time limit)")));
    row("undiscounted optimum", fmt::format("{:.4f} ({:.4f} per episode above the greedy's)", undiscounted_optimum,
                                            shown_zero(undiscounted_optimum - greedy_return, 4)));
  }
  if (!o.out.empty()) {
    fmt::print("wrote {} ({} rows: s,action,v,row,col,passenger,destination{})\n", o.out, p.policy.size(),
               std::holds_alternative<WeatherEnv>(env) ? ",weather" : "");
  }
  if (!o.q_out.empty()) fmt::print("wrote {} (Q*, the q_table.csv format)\n", o.q_out);
}

}  // namespace

void add_solve(CLI::App& app) {
  auto o = std::make_shared<SolveOpts>();
  CLI::App* cmd = app.add_subcommand(
      "solve",
      "The optimum of an environment: value iteration (S&B 4.4) or policy iteration (S&B 4.3) on its\n"
      "exact transition table, undiscounted by default (terminal outcomes end the return). Prints the\n"
      "optimal expected return (mean over the start distribution, min and max over the start states),\n"
      "the iterations and the time; --out writes the optimal policy (lowest-index action among the\n"
      "optimal ones) as CSV, --q-out the optimal Q-table. The env flags are train's, but for\n"
      "--max-steps (solve plans without a time limit) and --weather-blind (solve the weather env).\n\n"
      "Examples:\n"
      "  smart-taxi solve                                   # Taxi-v3: mean 7.93, min 3, max 15\n"
      "  smart-taxi solve --version v4 --rainy --out policy_rainy.csv\n"
      "  smart-taxi solve --weather --algo policy-iteration --q-out q_star.csv\n"
      "  smart-taxi solve --config runs/rainy/config.toml --gamma 0.99\n"
      "  smart-taxi solve --map taxi10x10                   # 7,200 states: mean -1.636071 (docs/worlds.md)\n"
      "  smart-taxi solve --map taxi10x10 --passengers 3    # 51.2 million states, in place on the fly\n"
      "  smart-taxi solve --map taxi10x10 --passengers 3 --gamma 0.99   # what the discount costs its greedy policy\n"
      "  smart-taxi solve --map city:32x32:8:1 --passengers 2");
  o->env.add_to(*cmd, /*with_algo=*/false);
  // solve needs only the env part of a run's flags: drop the agent and training ones.
  for (const char* name : {"--preset", "--episodes", "--max-steps", "--step-cap", "--alpha", "--gamma", "--epsilon",
                           "--epsilon-decay", "--epsilon-min", "--initial-q", "--planning-steps", "--explore",
                           "--exploit", "--seed", "--start-order", "--checkpoint-every", "--weather-blind", "--param"}) {
    if (CLI::Option* opt = cmd->get_option_no_throw(name)) cmd->remove_option(opt);
  }
  std::vector<std::string> planners;
  for (const AlgorithmInfo* a : algorithms()) {
    if (a->kind == AlgoKind::planner) planners.push_back(a->name);
  }
  cmd->add_option("--algo", o->algo, "Planner:\n" + algorithm_help(AlgoKind::planner))
      ->capture_default_str()
      ->check(CLI::IsMember(planners));
  cmd->add_option("--gamma", o->gamma,
                  "Discount in [0, 1] (1: the undiscounted optimum that train and eval report). Below 1 solve also "
                  "prints what the discount costs: the discounted optimum's greedy policy, its undiscounted return "
                  "against the undiscounted optimum")
      ->capture_default_str()
      ->check(CLI::Range(0.0, 1.0));
  cmd->add_option("--out", o->out,
                  "Write the optimal policy here as CSV: s,action,v,row,col,passenger,destination[,weather] "
                  "(passenger 4 = in the taxi), written whole or not at all")->check(non_empty_check());
  cmd->add_option("--q-out", o->q_out,
                  "Write Q* here in the q_table.csv format (s,q0,...,q5); actions within the tie tolerance (1e-9) "
                  "of a row's best are written as the best, so the lowest-index argmax of each row is the --out "
                  "policy")->check(non_empty_check());
  cmd->add_flag("--json", o->json, "Print one JSON object instead of the table");
  cmd->add_option("--threads", o->threads, "Worker threads of --map/--passengers value iteration (the result does not depend on them)")
      ->capture_default_str()
      ->check(CLI::Range(1, 64));
  cmd->add_option("--precision", o->precision,
                  "Values of --map/--passengers value iteration: auto (float32 on deterministic worlds, where the values "
                  "are integers and exact, float64 on rainy ones and below --gamma 1), f32 or f64")
      ->capture_default_str()
      ->check(CLI::IsMember({"auto", "f32", "f64"}));
  cmd->add_option("--eval-starts", o->eval_starts,
                  "--map/--passengers with --gamma below 1: starts of the undiscounted rollouts of the discounted "
                  "optimum's greedy policy (every start where they cover them, else sampled with seed 0)")
      ->capture_default_str()
      ->check(CLI::Range(std::uint64_t{1}, std::uint64_t{100'000'000}));
  cmd->add_flag("--quiet,-q", o->quiet, "No progress bar");
  cmd->callback([o] { solve_main(*o); });
}

}  // namespace smarttaxi::cli
