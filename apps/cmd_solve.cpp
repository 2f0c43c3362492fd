// smart-taxi solve: the optimum of an environment by value or policy iteration on its exact
// table, and the optimal policy as a CSV file.
#include <algorithm>
#include <chrono>
#include <cstdint>
#include <limits>
#include <memory>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include <fmt/format.h>

#include "cli.hpp"
#include "run_common.hpp"
#include "run_flags.hpp"
#include "smarttaxi/agents/evaluate.hpp"
#include "smarttaxi/agents/planning.hpp"
#include "smarttaxi/agents/registry.hpp"
#include "smarttaxi/atomic_file.hpp"
#include "smarttaxi/binfile.hpp"
#include "smarttaxi/error.hpp"
#include "smarttaxi/format.hpp"

namespace smarttaxi::cli {

namespace {

struct SolveOpts {
  RunFlags env;  // only the env flags are registered (see add_solve)
  std::string algo = "value-iteration";
  double gamma = 1.0;
  std::string out;
  std::string q_out;
  bool json = false;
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

void solve_main(const SolveOpts& o) {
  const RunConfig c = o.env.resolve(o.algo);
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
    j["deterministic_env"] = is_deterministic(mdp);
    if (!o.out.empty()) j["policy_file"] = o.out;
    if (!o.q_out.empty()) j["q_file"] = o.q_out;
    fmt::print("{}\n", j.dump(2));
    return;
  }
  auto row = [](std::string_view k, const std::string& v) { fmt::print("  {:<30} {}\n", k, v); };
  std::string label = planner.name;
  std::replace(label.begin(), label.end(), '-', ' ');
  fmt::print("{} on {} (gamma {}, {} states, {})\n", label,
             c.env_id(), o.gamma, mdp.num_states, is_deterministic(mdp) ? "deterministic" : "stochastic");
  row(o.gamma == 1.0 ? "optimum: mean return" : "optimum: mean discounted return",
      fmt::format("{:.4f} over the start distribution ({} start states)", mean, starts.size()));
  row("optimum: min / max over starts", fmt::format("{} / {}", number_repr(lo), number_repr(hi)));
  row(o.algo == "value-iteration"    ? "iterations (sweeps)"
      : o.algo == "policy-iteration" ? "iterations (improvement rounds)"
                                     : "iterations",
      fmt::format("{} ({}, last max |dV| {})", p.iterations, p.converged ? "converged" : "NOT converged",
                  number_repr(p.residual)));
  row("time", format_seconds(seconds));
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
      "optimal ones) as CSV, --q-out the optimal Q-table. The env flags are those of 'train'.\n\n"
      "Examples:\n"
      "  smart-taxi solve                                   # Taxi-v3: mean 7.93, min 3, max 15\n"
      "  smart-taxi solve --version v4 --rainy --out policy_rainy.csv\n"
      "  smart-taxi solve --weather --algo policy-iteration --q-out q_star.csv\n"
      "  smart-taxi solve --config runs/rainy/config.toml --gamma 0.99");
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
  cmd->add_option("--gamma", o->gamma, "Discount in [0, 1] (1: the undiscounted optimum that train and eval report)")
      ->capture_default_str()
      ->check(CLI::Range(0.0, 1.0));
  cmd->add_option("--out", o->out,
                  "Write the optimal policy here as CSV: s,action,v,row,col,passenger,destination[,weather] "
                  "(passenger 4 = in the taxi), written whole or not at all");
  cmd->add_option("--q-out", o->q_out,
                  "Write Q* here in the q_table.csv format (s,q0,...,q5); actions within the tie tolerance (1e-9) "
                  "of a row's best are written as the best, so the lowest-index argmax of each row is the --out "
                  "policy");
  cmd->add_flag("--json", o->json, "Print one JSON object instead of the table");
  cmd->callback([o] { solve_main(*o); });
}

}  // namespace smarttaxi::cli
