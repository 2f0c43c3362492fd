// smart-taxi eval RUN: the greedy policy of a trained run, measured exactly against the optimum,
// with a sampled estimate (95% CI) and the fares and income of sampled episodes.
#include <cstdint>
#include <memory>
#include <string>

#include <nlohmann/json.hpp>

#include <fmt/format.h>

#include "cli.hpp"
#include "run_common.hpp"
#include "smarttaxi/agents/evaluate.hpp"
#include "smarttaxi/assess.hpp"
#include "smarttaxi/error.hpp"
#include "smarttaxi/metered.hpp"

namespace smarttaxi::cli {

namespace {

/// The sample seed of train's summary (assess_policy's default), so that eval with no --seed
/// reproduces the sampled figure of summary.json.
constexpr std::uint64_t kDefaultSampleSeed = 20261214;

struct EvalOpts {
  std::string run;
  std::int64_t episodes = 1000;
  std::uint64_t seed = kDefaultSampleSeed;
  bool json = false;
};

void eval_main(const EvalOpts& o) {
  if (o.seed > static_cast<std::uint64_t>(INT64_MAX)) throw Error("--seed must be below 2^63");
  const LoadedRun run = load_run(o.run);
  const RunConfig& c = run.config;
  RunEnv env = make_run_env(c);
  const TabularMdp& mdp = std::visit([](const auto& e) -> const TabularMdp& { return e.mdp(); }, env);

  // Exact: every start on a deterministic table, policy evaluation on a stochastic one.
  RunSummary s;
  s.exact = assess_policy(c, mdp, run.policy, 0);

  // Sampled episodes on the real env, watched by the fare meter (its totals only: a ledger of
  // every trip would grow with the episodes).
  FareMeter meter(run_geometry(env), c.tariff, FareMeter::History::none);
  const SampledEstimate est = std::visit(
      [&](auto& e) {
        Metered metered(e, meter);
        return sample_return(metered, run.policy, o.episodes, Seed(o.seed));
      },
      env);
  meter.end_episode();
  s.exact.sampled = est;
  s.income = meter.cumulative();
  s.income_by_weather = meter.by_weather();

  if (o.json) {
    nlohmann::json j;
    j["run"] = o.run;
    j["folder"] = run.dir.string();
    j["algo"] = c.agent.algo;
    j["preset"] = c.preset;
    j["env"] = c.env_id();
    j["train_episodes"] = c.train.episodes;
    // The objects of summary.json, from the library's own writer (the sampled figures apart).
    j["exact_evaluation"] = nlohmann::json::parse(exact_evaluation_json(s.exact));
    j["sampled"] = {{"episodes", est.episodes},
                    {"seed", o.seed},
                    {"mean_return", est.mean},
                    {"ci95_half_width", est.half_width}};
    j["income"] = nlohmann::json::parse(income_json(c, s));
    fmt::print("{}\n", j.dump(2));
    return;
  }
  print_summary(stdout, c, s,
                fmt::format("{} ({} preset, {} training episodes) on {}: {}", c.agent.algo, c.preset,
                            c.train.episodes, c.env_id(), run.dir.string()));
  if (s.exact.deterministic) {
    // print_summary shows the sampled estimate for stochastic envs only.
    fmt::print("  {:<28} {:.3f} +/- {:.3f} (95% CI, {} episodes)\n", "greedy policy, sampled", est.mean,
               est.half_width, est.episodes);
  }
  fmt::print("\nsampled: {} episodes of the greedy policy from seed {} (fares and income are theirs)\n", est.episodes,
             o.seed);
}

}  // namespace

void add_eval(CLI::App& app) {
  auto o = std::make_shared<EvalOpts>();
  CLI::App* cmd = app.add_subcommand(
      "eval",
      "Evaluate the greedy policy of a trained run (its config.toml and q_table.bin). Exact on the\n"
      "deterministic env: the return from each of the 300 starts against value iteration's optimum\n"
      "(mean, starts where it is optimal, gap). On stochastic envs (rainy, fickle, weather): the\n"
      "exact expected return by policy evaluation on the env's table (with the fickle passenger's\n"
      "change of mind: Gymnasium's P has none), the optimum and the gap. On\n"
      "every env, --episodes sampled episodes on the real env give a mean return with a 95%\n"
      "confidence interval and, through the fare meter, the fares and income of the policy.\n"
      "Nothing in the run folder is changed.\n\n"
      "Examples:\n"
      "  smart-taxi eval runs/sarsa-taxi-v3-seed0-2026-12-14T01-02-03\n"
      "  smart-taxi eval rainy --episodes 10000 --seed 7      # runs/rainy\n"
      "  smart-taxi eval runs/rainy --json | jq .exact_evaluation.gap");
  cmd->add_option("RUN", o->run, "The run: a run folder, or a run name under runs/")->required();
  cmd->add_option("--episodes", o->episodes, "Sampled episodes for the estimate and the income, in [1, 10^9]")
      ->capture_default_str()
      ->check(count_check(1, kMaxEvalEpisodes, "[1, 10^9]"));
  cmd->add_option("--seed", o->seed,
                  "Seed of the first sampled reset (later resets continue its generator; the default is the "
                  "seed of train's summary, so the figures agree)")
      ->capture_default_str()
      ->check(seed_check());
  cmd->add_flag("--json", o->json, "Print one JSON object instead of the table");
  cmd->callback([o] { eval_main(*o); });
}

}  // namespace smarttaxi::cli
