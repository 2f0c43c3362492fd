// bench deep: learning at scale (issue 16). Per agent and world, over seeds: env steps until the
// greedy policy is exactly optimal from every start (worlds with a table), or the fraction of
// the exact optimum reached (worlds without one), and the wall time, beside tabular Q-learning
// and Dyna-Q in the same run. The agents are one list (kAgents below): an engineer adding an
// agent adds one entry with its own run function (docs/worlds.md, "Learning at scale").
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <optional>
#include <sstream>
#include <string>
#include <vector>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "cli.hpp"
#include "run_common.hpp"
#include "value_list.hpp"
#include "run_flags.hpp"
#include "smarttaxi/agents.hpp"
#include "smarttaxi/agents/factored_rmax.hpp"
#include "smarttaxi/agents/world_evaluate.hpp"
#include "smarttaxi/env.hpp"
#include "smarttaxi/session.hpp"
#include "smarttaxi/error.hpp"
#include "smarttaxi/progress.hpp"
#include "smarttaxi/taxi.hpp"
#include "smarttaxi/world_env.hpp"
#include "smarttaxi/world_vi.hpp"

namespace smarttaxi::cli {

namespace {

struct DeepFlags {
  std::string worlds = "taxi5x5/1,taxi10x10/1,taxi10x10/3";
  std::string agents = "factored-rmax,dqn,q-learning,dyna-q";
  int seeds = 10;
  std::uint64_t seed_offset = 0;
  std::int64_t budget = 0;  // env steps per run; 0 = the agent's default for the world
  int threads = 2;          // value iteration of the exact optimum (big worlds)
  bool json = false;
  std::vector<std::string> params;      // NAME=VALUE for the agents that declare NAME
  std::uint64_t eval_starts = 10'000;   // big worlds: M sampled starts of the greedy evaluation
  std::int64_t eval_every = 1'000'000;  // big worlds: env steps between evaluations (0 = at the end only)
  double gamma = -1;          // >= 0: every agent's discount instead of its preset's
  double epsilon_floor = -1;  // >= 0: the floor (final value) of every agent's epsilon schedule
};

// A world as the agents see it: the model (with a table where it fits), the exact optimum.
struct World {
  WorldSpec spec;
  TaxiModelPtr model;            // with a table where the world has at most kMaxTableStates states
  std::vector<double> v_star;    // table worlds: V* per state
  std::vector<std::uint32_t> starts;
  WorldSolveResult solved;       // big worlds: V* on the fly
  bool table() const { return model->has_table(); }
  std::string name() const { return fmt::format("{}/{}", spec.map, spec.passengers); }
};

// What one run of one agent on one world gave.
struct RunResult {
  std::int64_t steps_to_optimal = -1;  // table worlds: env steps until exactly optimal (-1: not within budget)
  double fraction = std::nan("");      // big worlds: fraction_of_optimum of the mean greedy return at the end
  std::int64_t steps = 0;              // env steps run
  double seconds = 0;
  std::string note;
  std::vector<std::pair<std::int64_t, double>> curve;  // big worlds: (env steps, fraction) at each evaluation
};

using RunFn = std::function<RunResult(World&, std::uint64_t seed, std::int64_t budget)>;

struct AgentEntry {
  std::string name;
  std::function<std::int64_t(const World&)> default_budget;
  RunFn run;  // empty result note "n/a: ..." where the agent does not run on a world
};

// The progress bar of the row under way (g_row_bar from its construction to its finish): the
// runs of one agent on one world, seeds x budget env steps, drawn from the first step run (none
// for a row of "n/a" or under --json). The runs below add each episode's steps as it ends.
class RowBar;
RowBar* g_row_bar = nullptr;
class RowBar {
 public:
  RowBar(std::int64_t total, std::string label, bool enabled)
      : total_(total), label_(std::move(label)), enabled_(enabled) {
    g_row_bar = this;
  }
  ~RowBar() { finish(); }
  RowBar(const RowBar&) = delete;
  RowBar& operator=(const RowBar&) = delete;
  void add(std::int64_t n) {
    if (!bar_) bar_.emplace(total_, label_, "env steps", enabled_);
    bar_->add(n);
  }
  // After run i (0-based): its share of the total is done (a run exactly optimal before its
  // budget ends early).
  void run_done(int i, std::int64_t budget) {
    if (!bar_) return;
    const std::int64_t share = static_cast<std::int64_t>(i + 1) * budget;
    if (bar_->done() < share) bar_->add(share - bar_->done());
  }
  // Ends the bar's line (before the row is printed) and stops taking steps.
  void finish() {
    if (g_row_bar == this) g_row_bar = nullptr;
    if (bar_) bar_->finish();
  }

 private:
  std::int64_t total_;
  std::string label_;
  bool enabled_;
  std::optional<Progress> bar_;
};
void add_steps(std::int64_t n) {
  if (g_row_bar != nullptr) g_row_bar->add(n);
}

double seconds_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

// factored-rmax on a table world: the session agent, stepped here so that the greedy policy is
// checked after every plan (it changes only then).
RunResult factored_on_table(World& w, std::uint64_t seed, std::int64_t budget) {
  RunResult out;
  const auto t0 = std::chrono::steady_clock::now();
  TaxiEnv env(w.model);
  FactoredRmaxAgent agent(*w.model, tuned_preset("factored-rmax").agent, seed);
  std::uint64_t plans = 0;
  for (std::int64_t ep = 0; out.steps < budget && out.steps_to_optimal < 0; ++ep) {
    const std::int64_t before = out.steps;
    std::uint32_t s = ep == 0 ? env.reset(Seed(seed)).obs : env.reset().obs;
    std::uint32_t a = agent.begin(s);
    for (;;) {
      const StepResult x = env.step_unchecked(a);
      ++out.steps;
      const std::uint32_t a2 = agent.step(s, a, x.reward, x.obs, x.terminated, x.truncated);
      if (agent.plans() != plans) {
        plans = agent.plans();
        if (is_exactly_optimal(w.model->mdp(), agent.greedy(), w.v_star, w.starts)) {
          out.steps_to_optimal = out.steps;
          break;
        }
      }
      if (x.terminated || x.truncated || out.steps >= budget) break;
      s = x.obs;
      a = a2;
    }
    add_steps(out.steps - before);
  }
  out.seconds = seconds_since(t0);
  return out;
}

// The plan of a learnt model that predicts as `key` does: value iteration on it gives the same
// values, so it runs once per distinct model (with its check against the truth).
struct BigPlan {
  double mean = 0;     // mean of the plan's values over the start states
  bool exact = false;  // the values equal V* at every state and the model's predictions the truth
  std::string note;
};
std::map<std::string, BigPlan>& plan_cache() {
  static std::map<std::string, BigPlan> cache;
  return cache;
}

// factored-rmax on a world without a table (FactoredRmaxWorldAgent on WorldEnv): runs until the
// agent has a plan at the start of an episode (nothing unknown reachable; or the budget), then measures
// the plan: its mean value over the starts against the optimum; the greedy policy's exact
// return equals that mean when the plan equals V* everywhere and every prediction the policy
// follows is the true outcome, which is checked pair by pair against TaxiModel::outcomes.
RunResult factored_on_big(World& w, std::uint64_t seed, std::int64_t budget) {
  RunResult out;
  const auto t0 = std::chrono::steady_clock::now();
  WorldEnv env(w.model);
  FactoredRmaxWorldAgent agent(*w.model, tuned_preset("factored-rmax").agent, seed);
  // Until the agent has a plan at the start of an episode: nothing unknown is reachable from a
  // start any more (mid-episode, what is left may only be unreachable from where it is).
  for (std::int64_t ep = 0; out.steps < budget; ++ep) {
    const std::int64_t before = out.steps;
    std::uint32_t s = ep == 0 ? env.reset(Seed(seed)).obs : env.reset().obs;
    std::uint32_t a = agent.begin(s);
    if (agent.planned()) break;
    for (;;) {
      const StepResult x = env.step_unchecked(a);
      ++out.steps;
      const std::uint32_t a2 = agent.step(s, a, x.reward, x.obs, x.terminated, x.truncated);
      if (x.terminated || x.truncated || out.steps >= budget) break;
      s = x.obs;
      a = a2;
    }
    add_steps(out.steps - before);
  }
  const std::string key = agent.model().prediction_key();
  auto it = plan_cache().find(key);
  if (it == plan_cache().end()) {
    if (!agent.planned()) agent.plan();  // budget spent: plan on what it knows
    const std::vector<float>& v = agent.values();
    BigPlan p;
    // The states an episode can be in: at most one passenger aboard, none waiting at its own
    // destination, not all delivered. They are closed under the dynamics and hold every start,
    // so V* there depends only on them (the other encodings are never reached).
    const int N = w.model->map().num_locs();
    auto reachable = [&](std::uint32_t s) {
      const WorldState ws = w.model->decode_world(s);
      int aboard = 0;
      for (int i = 0; i < w.model->passengers(); ++i) {
        const auto k = static_cast<std::size_t>(i);
        aboard += ws.loc[k] == N ? 1 : 0;
        if (ws.loc[k] == ws.dest[k]) return false;
      }
      return aboard <= 1 && !w.model->all_delivered(s);
    };
    double sum = 0;
    std::uint64_t n = 0, differ = 0, wrong = 0, unknown = 0, states = 0;
    Outcome pr[FactoredTaxiModel::kMaxOutcomes];
    Outcome tr[TaxiModel::kMaxOutcomes];
    for (std::uint32_t s = 0; s < w.model->num_states(); ++s) {
      if (!reachable(s)) continue;
      ++states;
      if (w.solved.value(s) != static_cast<double>(v[s])) ++differ;
      if (w.model->is_start(s)) {
        sum += v[s];
        ++n;
      }
      for (std::uint32_t a = 0; a < kNumActions; ++a) {
        const std::uint32_t k = agent.model().predict(s, a, pr);
        if (k == 0) {
          ++unknown;
          continue;
        }
        const std::uint32_t m = w.model->outcomes(s, a, tr);
        if (k != m || pr[0].next != tr[0].next || pr[0].reward != tr[0].reward ||
            pr[0].terminated != tr[0].terminated) {
          ++wrong;
        }
      }
    }
    p.mean = sum / static_cast<double>(n);
    p.exact = differ == 0 && wrong == 0 && unknown == 0;
    p.note = fmt::format("plan: {} sweeps; of the {} states an episode can reach: value differs from V* in {}, "
                         "pairs predicted wrong {}, unknown {}",
                         agent.last_sweeps(), states, differ, wrong, unknown);
    it = plan_cache().emplace(key, p).first;
  }
  out.fraction = it->second.exact ? fraction_of_optimum(it->second.mean, w.solved.mean) : std::nan("");
  out.note = it->second.note + (it->second.exact ? "" : " (not exact: no fraction)");
  out.seconds = seconds_since(t0);
  return out;
}

// --gamma and --epsilon-floor, which reach every listed agent (a constant epsilon, its own floor,
// becomes the floor).
void apply_overrides(const DeepFlags& f, AgentConfig& agent) {
  if (f.gamma >= 0) agent.gamma = f.gamma;
  if (f.epsilon_floor >= 0) {
    if (agent.epsilon.kind == Schedule::Kind::constant) agent.epsilon = Schedule::constant(f.epsilon_floor);
    agent.epsilon.floor = f.epsilon_floor;
  }
  agent.validate();
}

// A tabular learner of the registry (its tuned preset, --gamma and --epsilon-floor) through runner.hpp's loop; the greedy
// policy is checked every `every` episodes (so steps to optimal are rounded up to a check).
template <class Agent>
RunResult tabular_on_table(World& w, const DeepFlags& f, const std::string& algo, std::uint64_t seed, std::int64_t budget,
                           int every) {
  RunResult out;
  const auto t0 = std::chrono::steady_clock::now();
  Preset p = tuned_preset(algo);
  apply_overrides(f, p.agent);
  const ActionMasks explore = taxi_masks(*w.model, p.agent.explore);
  const ActionMasks exploit = taxi_masks(*w.model, p.agent.exploit);
  TaxiEnv env(w.model);
  Agent agent(w.model->num_states(), kNumActions, p.agent, explore, exploit, seed);
  TrainOptions o;
  o.episodes = 1LL << 40;
  o.env_seed = Seed(seed);
  o.agent_seed = seed;
  std::int64_t episodes = 0;
  train(env, agent, o, [&](const EpisodeRecord& r) -> bool {
    out.steps += r.steps;
    add_steps(r.steps);
    ++episodes;
    if (episodes % every == 0 &&
        is_exactly_optimal(w.model->mdp(), greedy_policy(agent.q(), exploit), w.v_star, w.starts)) {
      out.steps_to_optimal = out.steps;
      return false;
    }
    return out.steps < budget;
  });
  out.seconds = seconds_since(t0);
  return out;
}

// The agent's own parameters given with --param (NAME=VALUE), those its registry entry declares,
// and --gamma, --epsilon-floor.
void apply_params(const DeepFlags& f, const std::string& algo, AgentConfig& agent) {
  const AlgorithmInfo& info = find_algorithm(algo);
  for (const std::string& p : f.params) {
    const std::pair<std::string, double> param = parse_param(p);
    if (info.find_own(param.first) != nullptr) agent.params[param.first] = param.second;
  }
  apply_overrides(f, agent);
}

// A learner of the registry (its tuned preset) through the TrainingSession `train` runs, on a
// world with a table: the greedy policy is checked exactly after every `every` episodes. The way
// the deep agents run here (the registry loads their plugin on first use).
RunResult session_on_table(World& w, const DeepFlags& f, const std::string& algo, std::uint64_t seed, std::int64_t budget,
                           int every) {
  RunResult out;
  const auto t0 = std::chrono::steady_clock::now();
  RunConfig c;
  Preset p = tuned_preset(algo);
  apply_params(f, algo, p.agent);
  c.agent = p.agent;
  c.train = p.train;
  c.train.episodes = 1'000'000'000;  // the largest allowed: the budget ends the run
  c.train.env_seed = seed;
  c.train.agent_seed = seed;
  c.map = w.spec.map;
  c.passengers = w.spec.passengers;
  TrainingSession session(c);
  session.track_first_optimal(every);
  session.run_while(1'000'000'000, [&](const EpisodeMetrics& m) {
    add_steps(m.rec.steps);
    return session.first_optimal_episode() < 0 && session.stats().steps() < budget;
  });
  out.steps = session.stats().steps();
  if (session.first_optimal_episode() >= 0) out.steps_to_optimal = session.steps_to_optimal();
  out.seconds = seconds_since(t0);
  return out;
}

// The sampled greedy evaluation of a world without a table (world_evaluate.hpp): M starts drawn
// with seed 0, the same for every agent and seed, each rolled out exactly through the model.
WorldEvaluation evaluate_big(const World& w, const DeepFlags& f, const std::function<std::uint32_t(std::uint32_t)>& greedy) {
  WorldEvalOptions o;
  o.samples = f.eval_starts;
  o.seed = 0;
  return evaluate_world_greedy(*w.model, greedy, [&w](std::uint32_t s) { return w.solved.value(s); }, o);
}

// A learner of the registry (its tuned preset and --param) on a world without a table: trained
// on WorldEnv through runner.hpp's loop for `budget` env steps (the episode under way at the
// budget is finished), its greedy policy evaluated every --eval-every steps and at the end.
// `mask_tables`: the tabular agents get their masks as per-state tables (their Q table is one
// anyway); the deep agents compute them per state from the model (no table at all).
RunResult learner_on_big(World& w, const DeepFlags& f, const std::string& algo, bool mask_tables, std::uint64_t seed,
                         std::int64_t budget) {
  RunResult out;
  const auto t0 = std::chrono::steady_clock::now();
  Preset p = tuned_preset(algo);
  apply_params(f, algo, p.agent);
  ActionMasks explore, exploit;
  if (mask_tables) {
    explore.resize(w.model->num_states());
    exploit.resize(w.model->num_states());
    for (std::uint32_t s = 0; s < w.model->num_states(); ++s) {
      explore[s] = world_mask(*w.model, p.agent.explore, s);
      exploit[s] = world_mask(*w.model, p.agent.exploit, s);
    }
  }
  const TaxiModelPtr model = w.model;
  auto encoder = [model](Encoding e) { return ObservationEncoder::world(model, e); };
  std::unique_ptr<Learner> learner =
      find_algorithm(algo).make(LearnerArgs{w.model->num_states(), kNumActions, p.agent, explore, exploit, seed, w.model.get(), encoder});
  const auto greedy = [&learner](std::uint32_t s) { return learner->greedy_action(s); };
  WorldEnv env(w.model);
  TrainOptions o;
  o.episodes = 1LL << 40;
  o.env_seed = Seed(seed);
  o.agent_seed = seed;
  std::int64_t next_eval = f.eval_every > 0 ? f.eval_every : budget;
  learner->train(env, o, [&](const EpisodeRecord& r) -> bool {
    out.steps += r.steps;
    add_steps(r.steps);
    if (out.steps >= next_eval && out.steps < budget) {
      out.curve.emplace_back(out.steps, evaluate_big(w, f, greedy).fraction);
      next_eval += f.eval_every;
    }
    return out.steps < budget;
  });
  const WorldEvaluation e = evaluate_big(w, f, greedy);
  out.curve.emplace_back(out.steps, e.fraction);
  out.fraction = e.fraction;
  out.note = fmt::format("greedy over {} sampled starts: mean return {:.4f} +- {:.4f} (V* {:.4f} over the same starts), "
                         "fraction 95% [{:.4f}, {:.4f}], optimal from {}, cut at the time limit {}",
                         e.starts, e.mean_return, e.half_width, e.optimal_mean, e.fraction_lo, e.fraction_hi,
                         e.optimal_starts, e.cut);
  out.seconds = seconds_since(t0);
  return out;
}

RunResult not_available(const char* why) {
  RunResult r;
  r.note = why;
  return r;
}

std::vector<AgentEntry> agent_list(const DeepFlags& f) {
  std::vector<AgentEntry> v;
  v.push_back({"factored-rmax", [](const World& w) -> std::int64_t { return w.table() ? 100'000 : 100'000; },
               [](World& w, std::uint64_t seed, std::int64_t budget) {
                 return w.table() ? factored_on_table(w, seed, budget) : factored_on_big(w, seed, budget);
               }});
  v.push_back({"q-learning", [](const World& w) -> std::int64_t { return w.model->num_states() <= 500 ? 2'000'000 : 5'000'000; },
               [&f](World& w, std::uint64_t seed, std::int64_t budget) {
                 // Worlds without a table: its Q table alone (51.2M states x 6 doubles = 2.4 GB).
                 if (!w.table()) return learner_on_big(w, f, "q-learning", true, seed, budget);
                 return tabular_on_table<QLearningAgent>(w, f, "q-learning", seed, budget, 10);
               }});
  for (const char* deep : {"dqn", "double-dqn"}) {
    v.push_back({deep,
                 [](const World& w) -> std::int64_t {
                   return w.model->num_states() <= 500 ? 300'000 : w.table() ? 2'000'000 : 5'000'000;
                 },
                 [deep, &f](World& w, std::uint64_t seed, std::int64_t budget) {
                   if (!w.table()) return learner_on_big(w, f, deep, false, seed, budget);
                   return session_on_table(w, f, deep, seed, budget, 1);
                 }});
  }
  v.push_back({"dyna-q", [](const World& w) -> std::int64_t { return w.model->num_states() <= 500 ? 200'000 : 1'000'000; },
               [&f](World& w, std::uint64_t seed, std::int64_t budget) {
                 if (!w.table()) return not_available("n/a: no table");
                 return tabular_on_table<DynaQAgent>(w, f, "dyna-q", seed, budget, 1);
               }});
  return v;
}

World make_world(const WorldSpec& spec, int threads, bool bars) {
  World w;
  w.spec = spec;
  const TaxiMap map = load_map(spec.map);
  const TaxiModel probe(TaxiConfig{}, map, spec.passengers, /*with_table=*/false);
  const bool table = probe.num_states() <= kMaxTableStates;
  w.model = std::make_shared<const TaxiModel>(TaxiConfig{}, map, spec.passengers, table);
  if (table && spec.passengers == 1) {
    w.v_star = value_iteration(w.model->mdp()).v;
    w.starts = w.model->mdp().start_states();
  } else if (table) {
    // Several passengers: the table's states where every passenger is delivered are never
    // reached and have no way out, so the table's value iteration never settles there (10^6
    // sweeps: hours on taxi10x10/2); the world's own (solve --passengers) handles them.
    WorldSolveOptions o;
    o.threads = threads;
    const WorldSolveResult r = solve_world(*w.model, o);
    w.v_star.resize(w.model->num_states());
    for (std::uint32_t s = 0; s < w.model->num_states(); ++s) w.v_star[s] = r.value(s);
    w.starts = w.model->mdp().start_states();
  } else {
    WorldSolveOptions o;
    o.threads = threads;
    Progress bar(w.model->num_states(), fmt::format("value iteration of {}", w.name()), "states settled", bars);
    o.on_sweep = settle_bar(bar, w.model->num_states());
    w.solved = solve_world(*w.model, o);
  }
  return w;
}

// Env steps per second over all seeds, "12.3k" (the checks' time included).
std::string rate(double steps, const std::vector<double>& secs) {
  double total = 0;
  for (double x : secs) total += x;
  if (!(total > 0)) return "-";
  const double r = steps / total;
  return r >= 1e6 ? fmt::format("{:.1f}M", r / 1e6) : r >= 1e3 ? fmt::format("{:.1f}k", r / 1e3) : fmt::format("{:.0f}", r);
}

double median(std::vector<double> x) {
  std::sort(x.begin(), x.end());
  const std::size_t n = x.size();
  return n % 2 == 1 ? x[n / 2] : 0.5 * (x[n / 2 - 1] + x[n / 2]);
}

void run_deep(const DeepFlags& f) {
  check_seed_range("--seed-offset", f.seed_offset, f.seeds);
  const std::vector<WorldSpec> specs = parse_world_list(f.worlds);
  const std::vector<AgentEntry> all = agent_list(f);
  std::vector<const AgentEntry*> agents;
  for (const std::string& name : split_list(f.agents, "--agents")) {
    const auto it = std::find_if(all.begin(), all.end(), [&](const AgentEntry& e) { return e.name == name; });
    if (it == all.end()) {
      std::string known;
      for (const AgentEntry& e : all) known += (known.empty() ? "" : ", ") + e.name;
      throw Error(fmt::format("--agents: unknown agent '{}': expected one of {}", name, known));
    }
    agents.push_back(&*it);
  }
  // Every --param must be NAME=VALUE with a number, and one a listed agent declares (a misspelt
  // name is an error, not ignored): checked before anything is printed.
  for (const std::string& p : f.params) {
    const std::string pname = parse_param(p).first;
    const bool known = std::any_of(agents.begin(), agents.end(),
                                   [&](const AgentEntry* e) { return find_algorithm(e->name).find_own(pname) != nullptr; });
    if (!known) throw Error(fmt::format("--param {}: none of the listed agents ({}) declares it", pname, f.agents));
  }
  if (!f.json) {
    fmt::print("bench deep: {} seeds from {}; steps to optimal = env steps until the greedy policy is exactly optimal from\n"
               "every start (its exact evaluation equals value iteration's optimum); fraction = 1 - (optimum - mean greedy\n"
               "return) / |optimum| (mean / optimum where the optimum is positive; 1 = optimal either way)\n",
               f.seeds, f.seed_offset);
    fmt::print("{:<15} {:<14} {:>6} {:>9} {:>14} {:>12} {:>10} {:>8} {:>9}\n", "agent", "world", "seeds", "budget",
               "median steps", "reached", "fraction", "median s", "steps/s");
  }
  for (const WorldSpec& spec : specs) {
    World w = make_world(spec, f.threads, !f.json);
    for (const AgentEntry* a : agents) {
      const std::int64_t budget = f.budget > 0 ? f.budget : a->default_budget(w);
      std::vector<double> steps, fractions, secs;
      double steps_run = 0;  // over all seeds, for steps/s
      int reached = 0;
      std::string note;
      std::vector<std::string> seed_notes;  // big worlds, learners: one line per seed under the row
      RowBar bar(static_cast<std::int64_t>(f.seeds) * budget, fmt::format("{} on {}", a->name, w.name()), !f.json);
      for (int i = 0; i < f.seeds; ++i) {
        const std::uint64_t seed = f.seed_offset + static_cast<std::uint64_t>(i);
        const RunResult r = a->run(w, seed, budget);
        bar.run_done(i, budget);
        note = r.note;
        if (!r.curve.empty()) {
          std::string c;
          for (const auto& [at, fraction] : r.curve) c += fmt::format("{}{}: {:.4f}", c.empty() ? "" : ", ", at, fraction);
          seed_notes.push_back(fmt::format("  seed {}: {}; fraction by env steps: {}", seed, r.note, c));
        }
        if (r.note.rfind("n/a", 0) == 0) break;
        secs.push_back(r.seconds);
        steps_run += static_cast<double>(r.steps);
        if (r.steps_to_optimal >= 0) ++reached;
        // A run that never got there counts as the budget (+1): the median is then an upper bound.
        steps.push_back(r.steps_to_optimal >= 0 ? static_cast<double>(r.steps_to_optimal) : static_cast<double>(budget + 1));
        if (!std::isnan(r.fraction)) fractions.push_back(r.fraction);
        if (f.json) {
          nlohmann::json j;
          j["agent"] = a->name;
          j["world"] = w.name();
          j["seed"] = seed;
          j["budget"] = budget;
          j["steps"] = r.steps;
          if (w.table()) j["steps_to_optimal"] = r.steps_to_optimal;
          if (!std::isnan(r.fraction)) j["fraction_of_optimum"] = r.fraction;
          if (!r.curve.empty()) j["curve"] = r.curve;
          j["seconds"] = r.seconds;
          if (!r.note.empty()) j["note"] = r.note;
          fmt::print("{}\n", j.dump());
          std::fflush(stdout);
        }
        if (!w.table()) steps.back() = static_cast<double>(r.steps);
      }
      bar.finish();
      if (f.json) continue;
      if (secs.empty()) {
        fmt::print("{:<15} {:<14} {:>6} {:>9} {:>14} {:>12} {:>10} {:>8} {:>9}   {}\n", a->name, w.name(), "-", "-", "-", "-",
                   "-", "-", "-", note);
      } else if (w.table()) {
        const double m = median(steps);
        fmt::print("{:<15} {:<14} {:>6} {:>9} {:>14} {:>12} {:>10} {:>8.2f} {:>9}\n", a->name, w.name(), secs.size(), budget,
                   m > static_cast<double>(budget) ? fmt::format("> {}", budget) : fmt::format("{:.0f}", m),
                   fmt::format("{}/{}", reached, secs.size()), "-", median(secs), rate(steps_run, secs));
      } else {
        fmt::print("{:<15} {:<14} {:>6} {:>9} {:>14} {:>12} {:>10} {:>8.2f} {:>9}   {}\n", a->name, w.name(), secs.size(),
                   budget, fmt::format("{:.0f} run", median(steps)), "-",
                   fractions.empty() ? std::string("-") : fmt::format("{:.6f}", median(fractions)), median(secs),
                   rate(steps_run, secs), seed_notes.empty() ? note : std::string());
        for (const std::string& line : seed_notes) fmt::print("{}\n", line);
      }
      std::fflush(stdout);
    }
  }
  if (!f.json) {
    fmt::print("table worlds: median steps = median over seeds of the env steps until exactly optimal (a run that is\n"
               "not within the budget counts as budget+1; q-learning checks every 10 episodes, dyna-q, dqn and\n"
               "double-dqn every episode, factored-rmax after every plan); steps/s = env steps run over all seeds / their\n"
               "wall time, the checks included; big worlds: factored-rmax: env steps run until the agent planned on a\n"
               "model with nothing unknown reachable, and the exact fraction of the optimum of its greedy policy;\n"
               "dqn, double-dqn, q-learning: env steps run (the budget), and the fraction of the optimum of the greedy\n"
               "policy over --eval-starts sampled starts (against the mean V* over the same starts; per seed below)\n");
  }
}

}  // namespace

void add_bench_deep(CLI::App& bench) {
  auto f = std::make_shared<DeepFlags>();
  CLI::App* cmd = bench.add_subcommand(
      "deep",
      "Learning at scale (docs/worlds.md): per agent and world (MAP/K), over seeds, the median env steps until the\n"
      "greedy policy is exactly optimal from every start (worlds with a table) or the fraction of the exact optimum\n"
      "its greedy policy reaches (worlds without one), beside tabular Q-learning and Dyna-Q.\n\n"
      "Example:\n  smart-taxi bench deep --worlds taxi5x5/1,taxi10x10/1 --agents factored-rmax --seeds 10");
  cmd->add_option("--worlds", f->worlds, "Comma-separated MAP/K entries (MAP as solve --map)")->capture_default_str();
  cmd->add_option("--agents", f->agents, "Comma-separated agents")->capture_default_str();
  cmd->add_option("--seeds", f->seeds, "Seeds per agent and world")->capture_default_str()->check(CLI::Range(1, 10000));
  cmd->add_option("--seed-offset", f->seed_offset, "First seed, in [0, 2^63)")->capture_default_str()->check(seed_check());
  cmd->add_option("--budget", f->budget, "Env steps per run (0 = each agent's default for the world)")
      ->capture_default_str()
      ->check(CLI::Range(static_cast<std::int64_t>(0), static_cast<std::int64_t>(1'000'000'000'000)));
  cmd->add_option("--threads", f->threads, "Value iteration threads for the exact optimum of big worlds")
      ->capture_default_str()
      ->check(CLI::Range(1, 64));
  cmd->add_flag("--json", f->json, "One JSON object per run per line");
  cmd->add_option("--param", f->params,
                  "NAME=VALUE: an agent's own parameter (repeatable), given to each listed agent that declares it")
      ->take_all();
  // Both in [0, 1]: the field table's check of --gamma, so that a bad value reads as in every
  // other command ("--gamma: must be a number in [0, 1], got 'x'").
  const CLI::Validator unit = field_check(flag_field("--gamma"));
  cmd->add_option("--gamma", f->gamma, "Every listed agent's discount instead of its tuned preset's")
      ->check(unit)
      ->type_name("NUM");
  cmd->add_option("--epsilon-floor", f->epsilon_floor,
                  "The floor (final value) of every listed agent's epsilon schedule instead of its tuned preset's (a constant epsilon becomes it)")
      ->check(unit)
      ->type_name("NUM");
  cmd->add_option("--eval-starts", f->eval_starts,
                  "Worlds without a table: starts of the sampled greedy evaluation (drawn with seed 0)")
      ->capture_default_str()
      ->check(CLI::Range(static_cast<std::uint64_t>(1), static_cast<std::uint64_t>(100'000'000)));
  cmd->add_option("--eval-every", f->eval_every, "Worlds without a table: env steps between evaluations (0 = at the end)")
      ->capture_default_str()
      ->check(CLI::Range(static_cast<std::int64_t>(0), static_cast<std::int64_t>(1'000'000'000'000)));
  cmd->callback([f] { run_deep(*f); });
}

}  // namespace smarttaxi::cli
