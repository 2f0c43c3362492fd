// bench: performance and learning benchmarks. `bench learning` trains every algorithm over many
// seeds and measures, exactly, how fast each reaches the optimum. Other engineers add their own
// sub-subcommands to the CLI::App returned by add_bench.
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <limits>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "cli.hpp"
#include "run_common.hpp"
#include "value_list.hpp"
#include "run_flags.hpp"
#include "smarttaxi/agents.hpp"
#include "smarttaxi/env.hpp"
#include "smarttaxi/error.hpp"
#include "smarttaxi/progress.hpp"
#include "smarttaxi/session.hpp"

namespace smarttaxi::cli {

namespace {

struct LearningFlags {
  int seeds = 30;
  std::string algos =
      "paper,sarsa,expected-sarsa,q-learning,double-q,dyna-q,dyna-q-n10,prioritized-sweeping,random,shortest-path,"
      "value-iteration,policy-iteration";
  std::string rainy_algos = "dyna-q,prioritized-sweeping,q-learning,expected-sarsa,sarsa";
  std::int64_t episodes = 0;
  std::uint64_t seed_offset = 0;
  bool json = false;
  bool no_rainy = false;
  bool algos_given = false;        // --algos was given
  bool rainy_algos_given = false;  // --rainy-algos was given
  std::string start_order;       // empty: each preset's own
  std::string map = "taxi5x5";  // --map: the world (one passenger), as a run config keeps it
};

// One entry of --algos: an algorithm name, "paper" (the study's SARSA), or a model-based
// algorithm with "-n<k>" planning steps.
struct Entry {
  std::string label;
  Preset preset;
};

// The algorithms that read planning_steps (the ones "-n<k>" applies to), "a, b and c".
std::string planning_algo_names() {
  std::vector<std::string> names;
  for (const AlgorithmInfo* a : algorithms()) {
    for (const ParamInfo& p : a->params) {
      if (p.name == "planning_steps") names.push_back(a->name);
    }
  }
  std::string s;
  for (std::size_t i = 0; i < names.size(); ++i) {
    if (i > 0) s += i + 1 == names.size() ? " and " : ", ";
    s += names[i];
  }
  return s;
}

bool reads_planning_steps(const std::string& algo) {
  for (const ParamInfo& p : find_algorithm(algo).params) {
    if (p.name == "planning_steps") return true;
  }
  return false;
}

Entry parse_entry(const std::string& name, bool stochastic) {
  if (name == "paper") return {name, paper_preset("sarsa")};
  std::string base = name;
  int n = -1;
  const auto pos = name.rfind("-n");
  if (pos != std::string::npos && pos + 2 < name.size() &&
      name.find_first_not_of("0123456789", pos + 2) == std::string::npos) {
    base = name.substr(0, pos);
    const std::string digits = name.substr(pos + 2);
    if (digits.size() > 6 || std::stol(digits) > kMaxPlanningSteps) {
      throw Error(fmt::format("'{}': the planning steps after -n must be in [0, 10^5]", name));
    }
    n = static_cast<int>(std::stol(digits));
  }
  Entry e{name, tuned_preset(base, stochastic)};
  if (n >= 0) {
    if (!reads_planning_steps(e.preset.agent.algo)) {
      throw Error(fmt::format("'{}': -n<steps> applies to {} only", name, planning_algo_names()));
    }
    e.preset.agent.planning_steps = n;
    if (n == 10 && e.preset.agent.algo == "dyna-q" && !stochastic) e.preset.train.episodes = 1000;
  }
  return e;
}

template <class T>
double median(std::vector<T> v) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  const std::size_t n = v.size();
  return n % 2 == 1 ? static_cast<double>(v[n / 2]) : 0.5 * (static_cast<double>(v[n / 2 - 1]) + static_cast<double>(v[n / 2]));
}

// The median over all `seeds` runs when `reached` holds the figures of the runs that got there
// and the others count as beyond the budget: nullopt if the median falls on such a run.
std::optional<double> censored_median(std::vector<std::int64_t> reached, int seeds) {
  if (seeds <= 0 || static_cast<int>(reached.size()) > seeds) return std::nullopt;
  std::sort(reached.begin(), reached.end());
  const auto n = static_cast<std::size_t>(seeds);
  const std::size_t hi = n / 2;                   // the upper middle element (0-based)
  const std::size_t lo = n % 2 == 1 ? hi : hi - 1;
  if (hi >= reached.size()) return std::nullopt;  // the median needs a run that did not get there
  return 0.5 * (static_cast<double>(reached[lo]) + static_cast<double>(reached[hi]));
}

struct Stats {
  std::string label;
  std::string env;
  int seeds = 0;
  int seeds_optimal = 0;
  std::vector<std::int64_t> steps_to_opt;     // runs that got there only
  std::vector<std::int64_t> episodes_to_opt;  // runs that got there only
  std::vector<double> final_return;
  std::vector<double> train_mean_return;
  std::vector<std::int64_t> train_steps;      // env steps of each run
  int horizon = 0;                            // rainy: the TimeLimit the returns are computed within
  double optimum = 0;
  std::int64_t total_steps = 0;
  double total_seconds = 0;
  std::int64_t budget_episodes = 0;
  int max_steps = 0;
  StartOrder start_order = StartOrder::env;
};

// One run of a bench entry.
struct Trained {
  Policy policy;
  std::int64_t episodes = 0;
  std::int64_t steps = 0;
  double return_sum = 0;                   // of the training episodes
  double seconds = 0;                      // training time, checks excluded
  std::int64_t first_optimal_episode = -1;  // track_optimal: the session's first exact optimum
  std::int64_t steps_to_optimal = -1;
};

// A learning entry through the one training path (the TrainingSession `train` runs), on Taxi
// with `taxi`; `track_optimal`: check after every episode whether the greedy policy is exactly
// optimal from all starts.
Trained train_on_taxi(const Preset& p, const TaxiConfig& taxi, const std::string& map, bool track_optimal) {
  RunConfig c;
  c.preset = p.name;
  c.taxi = taxi;
  c.map = map;
  c.agent = p.agent;
  c.train = p.train;
  TrainingSession session(c);
  if (track_optimal) session.track_first_optimal(1);
  Trained t;
  session.run(c.train.episodes, [&](const EpisodeMetrics& m) {
    t.return_sum += m.rec.ret;
    t.steps += m.rec.steps;
    ++t.episodes;
  });
  t.policy = session.greedy();
  t.seconds = session.train_seconds();
  t.first_optimal_episode = session.first_optimal_episode();
  t.steps_to_optimal = session.steps_to_optimal();
  return t;
}

// A planner or heuristic entry through its registry entry's solve.
Trained solve_on_taxi(const AlgorithmInfo& algo, const Preset& p, const TaxiEnv& env) {
  const auto t0 = std::chrono::steady_clock::now();
  Trained t;
  t.policy = algo.solve(SolveArgs{env.mdp(), p.agent, &env.model()}).policy;
  t.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return t;
}

// Default table: train each seed, checking after every episode whether the greedy policy is
// exactly optimal from all starts.
// `progress`: a bar of the entry's seeds on stderr (not under --json).
Stats run_default(const Entry& e, int seeds, std::int64_t episodes_override, std::uint64_t offset,
                  std::optional<StartOrder> order, const std::string& map, bool progress) {
  const TaxiEnv env(make_taxi_model(TaxiConfig{}, map, 1));
  const TabularMdp& mdp = env.mdp();
  const PlanningResult vi = value_iteration(mdp);
  const std::vector<std::uint32_t> starts = mdp.start_states();
  Stats st;
  st.label = e.label;
  st.env = map == "taxi5x5" ? "v3" : fmt::format("{} v3", map_label(map));
  st.optimum = initial_mean(mdp, vi.v);
  Preset p = e.preset;
  if (order) p.train.start_order = *order;
  st.start_order = p.train.start_order;
  // The tuned budgets grow with the world (world_budget), as `train --map` has them.
  if (e.preset.name == "tuned" && map != "taxi5x5") p.train.episodes = world_budget(p.train.episodes, mdp.num_states);
  if (episodes_override > 0) p.train.episodes = episodes_override;
  st.budget_episodes = p.train.episodes;
  st.max_steps = p.train.step_cap;
  const AlgorithmInfo& algo = find_algorithm(p.agent.algo);
  const bool learning = algo.kind == AlgoKind::learning;
  const int runs = learning ? seeds : 1;
  Progress bar(runs, fmt::format("{} on {}", st.label, st.env), "seeds", progress);
  for (int i = 0; i < runs; ++i) {
    const std::uint64_t seed = offset + static_cast<std::uint64_t>(i);
    p.train.env_seed = seed;
    p.train.agent_seed = seed + 1000;
    std::int64_t first_steps = -1;
    std::int64_t first_episodes = -1;
    const Trained r = learning ? train_on_taxi(p, TaxiConfig{}, map, /*track_optimal=*/true) : solve_on_taxi(algo, p, env);
    const GreedyEvaluation ev = evaluate_deterministic(mdp, r.policy, vi.v);
    if (learning && r.first_optimal_episode >= 0) {
      first_steps = r.steps_to_optimal;
      first_episodes = r.first_optimal_episode + 1;
    }
    if (!learning && ev.optimal()) {
      first_steps = 0;
      first_episodes = 0;
    }
    ++st.seeds;
    if (first_steps >= 0) {
      ++st.seeds_optimal;
      st.steps_to_opt.push_back(first_steps);
      st.episodes_to_opt.push_back(first_episodes);
    }
    st.final_return.push_back(ev.mean_return);
    st.train_mean_return.push_back(r.episodes == 0 ? 0 : r.return_sum / static_cast<double>(r.episodes));
    st.train_steps.push_back(r.steps);
    st.total_steps += r.steps;
    st.total_seconds += r.seconds;
    bar.add();
  }
  bar.finish();
  return st;
}

// Rainy table: the learned greedy policy's exact expected return (undiscounted) within the env's
// TimeLimit (200 steps, as the env runs an episode and as `assess` evaluates it: an improper
// policy gets a finite value) against the optimum under the same horizon (finite-horizon value
// iteration; it agrees with the infinite-horizon 4.4349 / 3.9546 to better than 1e-6).
Stats run_rainy(const Entry& e, TaxiVersion version, int seeds, std::int64_t episodes_override, std::uint64_t offset,
                std::optional<StartOrder> order, const std::string& map, bool progress) {
  TaxiConfig c;
  c.version = version;
  c.is_rainy = true;
  const TaxiEnv env(make_taxi_model(c, map, 1));
  const TabularMdp& mdp = env.mdp();
  ValueIterationOptions vo;
  vo.gamma = 1.0;
  vo.horizon = c.max_episode_steps;
  const PlanningResult vi = value_iteration(mdp, vo);
  PolicyEvalOptions po;
  po.gamma = 1.0;
  po.horizon = c.max_episode_steps;
  Stats st;
  st.label = e.label;
  st.env = fmt::format("{}{}-rainy", map == "taxi5x5" ? "" : map_label(map) + " ", version_name(version));
  st.optimum = initial_mean(mdp, vi.v);
  st.horizon = c.max_episode_steps;
  Preset p = e.preset;
  if (order) p.train.start_order = *order;
  st.start_order = p.train.start_order;
  // The budgets as in the default table: grown with the world, or --episodes.
  if (e.preset.name == "tuned" && map != "taxi5x5") p.train.episodes = world_budget(p.train.episodes, mdp.num_states);
  if (episodes_override > 0) p.train.episodes = episodes_override;
  st.budget_episodes = p.train.episodes;
  st.max_steps = p.train.step_cap;
  const AlgorithmInfo& algo = find_algorithm(p.agent.algo);
  Progress bar(seeds, fmt::format("{} on {}", st.label, st.env), "seeds", progress);
  for (int i = 0; i < seeds; ++i) {
    const std::uint64_t seed = offset + static_cast<std::uint64_t>(i);
    p.train.env_seed = seed;
    p.train.agent_seed = seed + 1000;
    const Trained r =
        algo.kind == AlgoKind::learning ? train_on_taxi(p, c, map, /*track_optimal=*/false) : solve_on_taxi(algo, p, env);
    const double ret = expected_return(mdp, r.policy, po);
    ++st.seeds;
    // 99% of the optimum as fraction_of_optimum counts it (ret >= 0.99 * optimum counted no seed
    // on a world whose optimum is negative, the optimum itself included).
    if (fraction_of_optimum(ret, st.optimum) >= 0.99) ++st.seeds_optimal;
    st.final_return.push_back(ret);
    st.train_steps.push_back(r.steps);
    st.total_steps += r.steps;
    st.total_seconds += r.seconds;
    bar.add();
  }
  bar.finish();
  return st;
}

// "median [min..max]" over all runs; a run that did not get there counts as beyond the budget
// (">B"): the median is ">B" when it falls on such a run, the max is ">B" when any run failed.
std::string range_str(const std::vector<std::int64_t>& v, int seeds, const std::string& beyond) {
  if (v.empty()) return fmt::format("{} [-]", beyond);
  const auto [lo, hi] = std::minmax_element(v.begin(), v.end());
  const std::optional<double> med = censored_median(v, seeds);
  const std::string m = med ? fmt::format("{:.0f}", *med) : beyond;
  const std::string mx = static_cast<int>(v.size()) < seeds ? beyond : fmt::format("{}", *hi);
  return fmt::format("{} [{}..{}]", m, *lo, mx);
}

// JSON number or null.
nlohmann::json opt_json(const std::optional<double>& x) { return x ? nlohmann::json(*x) : nlohmann::json(nullptr); }

void print_row(const Stats& s, bool json) {
  const double sps = s.total_seconds > 0 ? static_cast<double>(s.total_steps) / s.total_seconds : 0.0;
  const bool rainy = s.env.find("rainy") != std::string::npos;
  const double fin_min = s.final_return.empty() ? 0.0 : *std::min_element(s.final_return.begin(), s.final_return.end());
  if (json) {
    nlohmann::json j;
    j["algo"] = s.label;
    j["env"] = s.env;
    j["seeds"] = s.seeds;
    j["start_order"] = start_order_name(s.start_order);
    j["seeds_optimal"] = s.seeds_optimal;
    j["optimum"] = s.optimum;
    j["budget_episodes"] = s.budget_episodes;
    if (!rainy && !s.steps_to_opt.empty()) {
      // Medians over all seeds (a seed that did not get there counts as beyond the budget; null
      // if the median falls on one); min / max over the seeds that got there (max null unless all did).
      const bool all = static_cast<int>(s.steps_to_opt.size()) == s.seeds;
      j["steps_to_optimal_median"] = opt_json(censored_median(s.steps_to_opt, s.seeds));
      j["steps_to_optimal_min"] = *std::min_element(s.steps_to_opt.begin(), s.steps_to_opt.end());
      j["steps_to_optimal_max"] =
          all ? nlohmann::json(*std::max_element(s.steps_to_opt.begin(), s.steps_to_opt.end())) : nlohmann::json(nullptr);
      j["episodes_to_optimal_median"] = opt_json(censored_median(s.episodes_to_opt, s.seeds));
      j["episodes_to_optimal_min"] = *std::min_element(s.episodes_to_opt.begin(), s.episodes_to_opt.end());
      j["episodes_to_optimal_max"] = all ? nlohmann::json(*std::max_element(s.episodes_to_opt.begin(), s.episodes_to_opt.end()))
                                         : nlohmann::json(nullptr);
    } else {
      j["steps_to_optimal_median"] = nullptr;
    }
    j["final_exact_return_median"] = median(s.final_return);
    j["final_exact_return_min"] = fin_min;
    if (rainy) {
      j["horizon"] = s.horizon;
      j["final_fraction_of_optimum_median"] = fraction_of_optimum(median(s.final_return), s.optimum);
      j["final_fraction_of_optimum_min"] = fraction_of_optimum(fin_min, s.optimum);
      j["train_steps_median"] = median(s.train_steps);
    }
    if (!s.train_mean_return.empty()) j["train_mean_return_median"] = median(s.train_mean_return);
    j["steps_per_second"] = sps;
    fmt::print("{}\n", j.dump());
    return;
  }
  if (rainy) {
    fmt::print("{:<24} {:<9} {:>5}/{:<3} {:>10.4f} {:>10.4f} {:>8.2f}% {:>8.2f}% {:>9} {:>11.0f} {:>10.2f}M\n", s.label, s.env,
               s.seeds_optimal, s.seeds, median(s.final_return), s.optimum,
               100.0 * fraction_of_optimum(median(s.final_return), s.optimum), 100.0 * fraction_of_optimum(fin_min, s.optimum),
               s.budget_episodes, median(s.train_steps), sps / 1e6);
    return;
  }
  const std::string beyond = fmt::format(">{}", s.budget_episodes);
  const std::string label = s.start_order == StartOrder::shuffled ? s.label + " (shuffled)" : s.label;
  fmt::print("{:<24} {:>5}/{:<3} {:>26} {:>20} {:>9.4f} {:>9.2f} {:>8} {:>10.2f}M\n", label, s.seeds_optimal, s.seeds,
             range_str(s.steps_to_opt, s.seeds, ">B"), range_str(s.episodes_to_opt, s.seeds, beyond), median(s.final_return),
             s.train_mean_return.empty() ? 0.0 : median(s.train_mean_return), s.budget_episodes, sps / 1e6);
}

void run_learning(const LearningFlags& f) {
  if (f.seeds < 1) throw Error(fmt::format("--seeds must be >= 1, got {}", f.seeds));
  check_seed_range("--seed-offset", f.seed_offset, f.seeds, 1000);
  // --start-order forces one order on every entry; without it each preset trains with its own.
  std::optional<StartOrder> order;
  if (!f.start_order.empty()) order = parse_start_order(f.start_order);
  const std::string map = resolve_map_spec(f.map);
  const std::uint64_t starts = TaxiModel(TaxiConfig{}, load_map(map), 1, /*with_table=*/false).num_start_states();
  std::vector<Entry> entries;
  for (const std::string& n : split_list(f.algos, "--algos")) entries.push_back(parse_entry(n, false));
  std::vector<Entry> rainy;
  if (!f.no_rainy) {
    // --algos alone names the algorithms of both parts (the learning ones in the rainy part).
    const std::string& names = f.algos_given && !f.rainy_algos_given ? f.algos : f.rainy_algos;
    for (const std::string& n : split_list(names, f.algos_given && !f.rainy_algos_given ? "--algos" : "--rainy-algos")) {
      Entry e = parse_entry(n, true);
      if (!is_learning_algo(e.preset.agent.algo)) continue;
      rainy.push_back(std::move(e));
    }
  }
  if (!f.json) {
    fmt::print("Learning benchmark on {} (deterministic): {} seeds (env seed {}+i, agent seed 1000+{}+i), tuned\n"
               "presets ('paper' = the study's SARSA). Optimal = greedy policy's undiscounted return equals V* from all\n"
               "{} starts (checked after every episode). Medians over all seeds: a seed that did not get there counts\n"
               "as beyond the budget ('>B' in steps, '>N' in episodes for a budget of N); ranges: fastest .. slowest seed.\n"
               "steps/s = training env steps per second on one core, evaluation checks excluded.\n{}\n",
               map == "taxi5x5" ? std::string("Taxi-v3") : map_label(map) + " (v3 rules)", f.seeds, f.seed_offset,
               f.seed_offset, starts,
               order == StartOrder::shuffled
                   ? fmt::format("Training starts: shuffled cycles through the {0} start states (each once per {0} "
                                 "episodes), not\nGymnasium's random reset.\n",
                                 starts)
               : order ? std::string()
                       : fmt::format("'(shuffled)': the preset trains with shuffled starts (each of the {0} start "
                                     "states once per {0}\nepisodes), not Gymnasium's random reset; the others with "
                                     "Gymnasium's reset.\n",
                                     starts));
    fmt::print("{:<24} {:>9} {:>26} {:>20} {:>9} {:>9} {:>8} {:>11}\n", "algo", "optimal", "steps to opt: med [range]",
               "episodes: med [rng]", "final", "train", "budget", "steps/s");
    std::fflush(stdout);  // before the rows' bars on stderr
  }
  for (const Entry& e : entries) {
    print_row(run_default(e, f.seeds, f.episodes, f.seed_offset, order, map, !f.json), f.json);
    std::fflush(stdout);
  }
  if (rainy.empty()) return;
  if (!f.json) {
    fmt::print("\nRainy: exact expected return (undiscounted, within the 200-step TimeLimit) of the learned greedy\n"
               "policy against the optimum under the same limit; '>=99%' = seeds reaching 99% of the optimum; 'med %' /\n"
               "'worst %' = the median / lowest seed as % of the optimum (its fraction 1 - (optimum - return) / |optimum|,\n"
               "return / optimum where the optimum is positive); 'env steps' = training steps per seed (median).\n\n");
    fmt::print("{:<24} {:<9} {:>9} {:>10} {:>10} {:>9} {:>9} {:>9} {:>11} {:>11}\n", "algo", "env", ">=99%", "median",
               "optimum", "med %", "worst %", "budget", "env steps", "steps/s");
    std::fflush(stdout);
  }
  for (const TaxiVersion v : {TaxiVersion::v3, TaxiVersion::v4}) {
    for (const Entry& e : rainy) {
      print_row(run_rainy(e, v, f.seeds, f.episodes, f.seed_offset, order, map, !f.json), f.json);
      std::fflush(stdout);
    }
  }
}

}  // namespace

CLI::App* add_bench(CLI::App& app) {
  CLI::App* bench = app.add_subcommand("bench",
                                       "Benchmarks of learning and speed (see the sub-subcommands; `make bench` runs them "
                                       "with the Google Benchmark cases).\n\nExample:\n  smart-taxi bench learning --seeds 30");
  bench->require_subcommand(1);
  auto f = std::make_shared<LearningFlags>();
  CLI::App* learning = bench->add_subcommand(
      "learning",
      "Train every algorithm over N seeds on Taxi-v3 and report, exactly, how fast each reaches the optimum:\n"
      "median and range of env steps and episodes until the greedy policy's return equals V* from all 300\n"
      "starts, seeds that got there within the budget, the exact mean return at the end, the mean training\n"
      "return, and training env steps per second. Then the rainy tables (v3 and v4): the learned policy's exact\n"
      "expected return against the optimum.\n"
      "Entries: an algorithm name, 'paper' (the study's SARSA setup) or dyna-q-n<K> /\n"
      "prioritized-sweeping-n<K> (K planning steps). The algorithms:\n" +
          algorithm_help(AlgoKind::learning) + algorithm_help(AlgoKind::heuristic) + algorithm_help(AlgoKind::planner) +
          "\n"
      "Example:\n  smart-taxi bench learning --seeds 10 --algos dyna-q,q-learning --json");
  learning->add_option("--seeds", f->seeds, "Seeds per algorithm (env seed i, agent seed 1000+i), in [1, 10^4]")
      ->capture_default_str()
      ->check(count_check(1, kMaxSeeds, "[1, 10^4]"));
  CLI::Option* algos_opt =
      learning->add_option("--algos", f->algos, "Comma-separated entries for the deterministic table (and, without "
                                                "--rainy-algos, the learning ones of them for the rainy tables)")
          ->capture_default_str();
  CLI::Option* rainy_opt = learning->add_option("--rainy-algos", f->rainy_algos, "Comma-separated entries for the rainy tables")
                               ->capture_default_str();
  learning->add_option("--episodes", f->episodes, "Override every preset's episode budget, in [0, 10^9] (0 = preset's)")
      ->check(count_check(0, kMaxEpisodes, "[0, 10^9]"));
  learning->add_option("--seed-offset", f->seed_offset,
                       "First seed: run i uses env seed OFFSET+i and agent seed 1000+OFFSET+i (to check a preset on seeds it "
                       "was not tuned on), in [0, 2^63)")
      ->capture_default_str()
      ->check(seed_check());
  learning->add_flag("--no-rainy", f->no_rainy, "Skip the rainy runs");
  add_field_option(*learning, "--start-order", f->start_order);  // its help says the default: the preset's
  add_field_option(*learning, "--map", f->map)->capture_default_str();
  learning->add_flag("--json", f->json, "One JSON object per algorithm per line instead of the table");
  learning->callback([f, algos_opt, rainy_opt] {
    f->algos_given = algos_opt->count() > 0;
    f->rainy_algos_given = rainy_opt->count() > 0;
    run_learning(*f);
  });
  return bench;
}

}  // namespace smarttaxi::cli
