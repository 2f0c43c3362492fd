// The algorithm registry and its built-in entries (one explicit list: static registration from
// a static library would be dropped by the linker). Each entry's tuned preset is documented here
// and in docs/agents.md.
#include "smarttaxi/agents/registry.hpp"

#include <algorithm>
#include <deque>

#include <fmt/format.h>

#include "smarttaxi/agents/dyna.hpp"
#include "smarttaxi/agents/factored_rmax.hpp"
#include "smarttaxi/agents/presets.hpp"
#include "smarttaxi/agents/shortest_path.hpp"
#include "smarttaxi/agents/tabular.hpp"
#include "smarttaxi/error.hpp"

namespace smarttaxi {

ParamInfo ParamInfo::field(std::string name, std::string help, std::string default_text, std::string range) {
  ParamInfo p;
  p.name = std::move(name);
  p.help = std::move(help);
  p.default_text = std::move(default_text);
  p.range = std::move(range);
  return p;
}

ParamInfo ParamInfo::own_number(std::string name, std::string help, double def, double lo, double hi,
                                std::string range_text) {
  ParamInfo p = field(std::move(name), std::move(help), fmt::format("{}", def),
                      range_text.empty() ? fmt::format("[{}, {}]", lo, hi) : std::move(range_text));
  p.own = true;
  p.default_value = def;
  p.min = lo;
  p.max = hi;
  return p;
}

ParamInfo ParamInfo::own_whole(std::string name, std::string help, double def, double lo, double hi,
                               std::string range_text) {
  ParamInfo p = own_number(std::move(name), std::move(help), def, lo, hi, std::move(range_text));
  p.whole = true;
  return p;
}

namespace {

// The parameters every tabular learner reads.
std::vector<ParamInfo> td_param_list() {
  return {
      ParamInfo::field("alpha", "step size per episode (a number or a schedule table)", "0.1", "(0, 1]"),
      ParamInfo::field("epsilon", "exploration rate per episode (a number or a schedule table)", "0.1", "[0, 1]"),
      ParamInfo::field("gamma", "discount", "0.99", "[0, 1]"),
      ParamInfo::field("initial_q", "initial value of every Q entry (optimistic if above the returns)", "0", "[-10^6, 10^6]"),
      ParamInfo::field("explore", "actions drawn when exploring", "all", "all, gym, study"),
      ParamInfo::field("exploit", "actions the greedy choice and the targets range over", "all", "all, gym, study"),
      ParamInfo::field("random_ties", "break argmax ties at random (else the lowest index)", "false", "true, false"),
  };
}

std::vector<ParamInfo> params_with(std::vector<ParamInfo> base, std::initializer_list<ParamInfo> more) {
  base.insert(base.end(), more);
  return base;
}

std::vector<ParamInfo> model_param_list() {
  return params_with(td_param_list(), {
                               ParamInfo::field("planning_steps", "model updates per real step", "50", "[0, 10^5]"),
                               ParamInfo::field("model", "the model learnt", "deterministic", "deterministic, counts"),
                           });
}

std::vector<ParamInfo> planner_param_list() {
  return {ParamInfo::field("gamma", "discount", "1 (tuned)", "[0, 1]"),
          ParamInfo::field("tolerance", "stop when the largest change of a sweep is <= this (0 = exact fixed point)", "1e-12", "[0, 1]")};
}

// Settings shared by the planners and the heuristic.
void tune_solver_preset(Preset& p, bool) {
  p.agent.gamma = 1.0;
  p.agent.explore = MaskKind::all;
  p.agent.exploit = MaskKind::all;
  p.train.episodes = 1;
}

std::deque<AlgorithmInfo> builtin_algorithms() {
  std::deque<AlgorithmInfo> v;
  AlgorithmInfo a;

  a = {};
  a.name = "sarsa";
  a.reaches = "Taxi-v3: 29/30 seeds exactly optimal within its 1000 episodes, with shuffled starts (Gymnasium's reset: 8/30); rainy: 93% of the optimum";
  a.description = "SARSA, on-policy TD control (S&B 6.4); SARSA(lambda) with lambda > 0 (S&B 12.7)";
  a.params = params_with(td_param_list(), {ParamInfo::field("lambda", "trace decay of SARSA(lambda), replacing traces; 0 = one-step", "0", "[0, 1)")});
  a.tune = [](Preset& p, bool stochastic) {
    // Greedy SARSA with optimistic initial values (S&B §2.6): Q0 = 20 is above every return,
    // so untried actions are tried systematically; α = 1 suits the deterministic table.
    // Stochastic envs: α 0.1, ε 0.1 decayed to a 0.001 floor, Q0 = 0.
    // Deterministic table: shuffled starts (each start once per 300 episodes). With Gymnasium's
    // reset only 8/30 seeds are exactly optimal within 1000 episodes (the last starts wait to be
    // drawn); shuffled, 29/30 (`bench learning`, docs/agents.md).
    AgentConfig& ag = p.agent;
    ag.alpha = Schedule::constant(stochastic ? 0.1 : 1.0);
    ag.epsilon = stochastic ? Schedule::exponential(0.1, 0.999, 0.001) : Schedule::constant(0.0);
    ag.initial_q = stochastic ? 0.0 : 20.0;
    ag.gamma = 1.0;
    p.train.episodes = stochastic ? 20000 : 1000;
    if (!stochastic) p.train.start_order = StartOrder::shuffled;
  };
  a.make = make_learner<SarsaAgent>;
  a.updates_visited_rows_only = true;
  v.push_back(a);

  a = {};
  a.name = "expected-sarsa";
  a.reaches = "Taxi-v3: 30/30 seeds exactly optimal within its 4000 episodes (median 2130); rainy: 97% of the optimum";
  a.description = "Expected SARSA: the target averages over the epsilon-greedy policy (S&B 6.6)";
  a.params = td_param_list();
  a.tune = [](Preset& p, bool stochastic) {
    AgentConfig& ag = p.agent;
    ag.alpha = Schedule::constant(stochastic ? 0.1 : 1.0);
    ag.epsilon = Schedule::constant(0.1);
    ag.initial_q = stochastic ? 0.0 : 20.0;
    p.train.episodes = stochastic ? 20000 : 4000;
  };
  a.make = make_learner<ExpectedSarsaAgent>;
  a.updates_visited_rows_only = true;
  v.push_back(a);

  a = {};
  a.name = "q-learning";
  a.reaches = "Taxi-v3: 30/30 seeds exactly optimal within its 10000 episodes (median 2036), with shuffled starts (Gymnasium's reset: 28/30); rainy: 97%";
  a.description = "Q-learning, off-policy TD control (S&B 6.5)";
  a.params = td_param_list();
  a.tune = [](Preset& p, bool stochastic) {
    // The reference settings: α 0.1, γ 0.99, ε 0.1 (constant), Q0 = 0. Deterministic
    // table: shuffled starts; with Gymnasium's reset 2 of 30 seeds still miss one start after
    // 10000 episodes, shuffled all 30 get there by 2343 (`bench learning`).
    p.train.episodes = stochastic ? 20000 : 10000;
    if (!stochastic) p.train.start_order = StartOrder::shuffled;
  };
  a.make = make_learner<QLearningAgent>;
  a.updates_visited_rows_only = true;
  v.push_back(a);

  a = {};
  a.name = "double-q";
  a.reaches = "Taxi-v3: 30/30 seeds exactly optimal within its 10000 episodes (median 848)";
  a.description = "Double Q-learning: two tables, each bootstraps from the other (S&B 6.7)";
  a.params = td_param_list();
  a.tune = [](Preset& p, bool stochastic) {
    // Deterministic table: α 0.7, ε 0.7 (constant), Q0 = 20, γ 0.99. The double estimator
    // Q_other(s', argmax Q_own(s')) stays below max Q(s') until both tables agree on every action
    // of s', and each real step updates only one of them: with ε 0.1 the non-greedy actions are
    // tried too rarely for that, and an optimal action left underestimated is never chosen
    // greedily (the former α 0.5, ε 0.1, Q0 0 ended at a median 7.8967, 1/30 seeds optimal).
    // Off-policy, so heavy exploration costs nothing in the greedy policy (docs/agents.md).
    AgentConfig& ag = p.agent;
    ag.alpha = Schedule::constant(stochastic ? 0.1 : 0.7);
    if (!stochastic) {
      ag.epsilon = Schedule::constant(0.7);
      ag.initial_q = 20.0;
    }
    p.train.episodes = stochastic ? 20000 : 10000;
  };
  a.make = make_learner<DoubleQAgent>;
  a.updates_visited_rows_only = true;
  v.push_back(a);

  a = {};
  a.name = "dyna-q";
  a.reaches = "Taxi-v3: 30/30 seeds exactly optimal within its 500 episodes (median 52); rainy: >= 99% of the optimum on 30/30 (v3), 27/30 (v4)";
  a.description = "Dyna-Q / Dyna-Q+: Q-learning plus planning updates from a learnt model (S&B 8.2-8.3)";
  a.params = params_with(model_param_list(), {ParamInfo::field("kappa", "Dyna-Q+ exploration bonus kappa*sqrt(tau) in planning; 0 = Dyna-Q", "0",
                                    "[0, 10^6]")});
  a.tune = [](Preset& p, bool stochastic) {
    // Optimistic Q0 = 20 plus 50 planning updates per step spread the optimism through the
    // model; α = 1 on the deterministic table; counts model with expected updates when noisy.
    // Noisy tables: Q0 = 0 (optimism left on rarely tried pairs misleads the greedy policy) and
    // ε 0.5 for 5000 episodes: the greedy policy is the optimum of the *empirical* model, so its
    // loss comes from pairs with few samples; ε 0.1 left ~2.5% of the optimum on the table, ε 0.5
    // samples the pairs off the greedy path often enough for >= 99% (docs/agents.md).
    AgentConfig& ag = p.agent;
    ag.alpha = Schedule::constant(1.0);
    ag.initial_q = stochastic ? 0.0 : 20.0;
    ag.planning_steps = 50;
    ag.model = stochastic ? ModelKind::counts : ModelKind::deterministic;
    if (stochastic) ag.epsilon = Schedule::constant(0.5);
    p.train.episodes = stochastic ? 5000 : 500;
  };
  a.make = make_learner<DynaQAgent>;
  v.push_back(a);

  a = {};
  a.name = "prioritized-sweeping";
  a.reaches = "Taxi-v3: 30/30 seeds exactly optimal within its 500 episodes (median 31); rainy: 95.1% (v3) and 93.8% (v4) of the optimum";
  a.description = "prioritized sweeping: planning updates ordered by priority (S&B 8.4)";
  a.params = params_with(model_param_list(),
                  {ParamInfo::field("priority_threshold", "minimum priority for a pair to enter the queue", "1e-9", "[0, 10^6]")});
  a.tune = [](Preset& p, bool stochastic) {
    AgentConfig& ag = p.agent;
    ag.alpha = Schedule::constant(1.0);
    ag.initial_q = stochastic ? 0.0 : 20.0;
    ag.planning_steps = 50;
    ag.model = stochastic ? ModelKind::counts : ModelKind::deterministic;
    p.train.episodes = stochastic ? 2000 : 500;
  };
  a.make = make_learner<PrioritizedSweepingAgent>;
  v.push_back(a);

  v.push_back(factored_rmax_algorithm());  // agents/factored_rmax.cpp

  a = {};
  a.name = "random";
  a.reaches = "never optimal (a baseline)";
  a.description = "uniform over the explore mask, never learns (a baseline)";
  a.params = {ParamInfo::field("explore", "actions drawn", "all", "all, gym, study")};
  a.tune = [](Preset& p, bool) {
    p.agent.gamma = 0.99;
    p.agent.explore = MaskKind::all;
    p.agent.exploit = MaskKind::all;
    p.train.episodes = 1000;
  };
  a.make = make_learner<RandomAgent>;
  a.updates_visited_rows_only = true;
  v.push_back(a);

  a = {};
  a.name = "shortest-path";
  a.description = "BFS on the Taxi map: to the passenger, then to the destination (non-RL baseline)";
  a.kind = AlgoKind::heuristic;
  a.taxi_only = true;
  a.tune = tune_solver_preset;
  a.solve = [](const SolveArgs& s) {
    if (!s.taxi) throw Error("shortest-path works only on the taxi env");
    PlanningResult r;
    r.policy = shortest_path_policy(*s.taxi);
    return r;
  };
  v.push_back(a);

  a = {};
  a.name = "value-iteration";
  a.description = "value iteration on the known table (S&B 4.4)";
  a.kind = AlgoKind::planner;
  a.params = planner_param_list();
  a.tune = tune_solver_preset;
  a.solve = [](const SolveArgs& s) {
    ValueIterationOptions vo;
    vo.gamma = s.config.gamma;
    vo.tolerance = s.config.tolerance;
    return value_iteration(s.mdp, vo);
  };
  v.push_back(a);

  a = {};
  a.name = "policy-iteration";
  a.description = "policy iteration on the known table (S&B 4.3)";
  a.kind = AlgoKind::planner;
  a.params = planner_param_list();
  a.tune = tune_solver_preset;
  a.solve = [](const SolveArgs& s) {
    PolicyIterationOptions po;
    po.gamma = s.config.gamma;
    po.tolerance = s.config.tolerance;
    return policy_iteration(s.mdp, po);
  };
  v.push_back(a);
  return v;
}

// Built-ins first; a deque, so the references handed out stay valid when a program registers more.
std::deque<AlgorithmInfo>& registry_table() {
  static std::deque<AlgorithmInfo> t = builtin_algorithms();
  return t;
}

// Algorithms registered on first use (register_algorithm_loader).
struct Loader {
  std::vector<AlgorithmStub> stubs;
  std::function<void()> load;
  enum class State : std::uint8_t { waiting, loaded, failed } state = State::waiting;
  std::string error;  // why it failed
};
std::vector<Loader>& loaders() {
  static std::vector<Loader> v;
  return v;
}

const AlgorithmInfo* registered_entry(std::string_view name) {
  for (const AlgorithmInfo& a : registry_table()) {
    if (a.name == name) return &a;
  }
  return nullptr;
}

// The registered entry, after running the loader that provides `name` if it has not run.
const AlgorithmInfo* find_entry(std::string_view name) {
  if (const AlgorithmInfo* a = registered_entry(name)) return a;
  for (Loader& l : loaders()) {
    if (std::none_of(l.stubs.begin(), l.stubs.end(), [&](const AlgorithmStub& st) { return st.name == name; })) continue;
    if (l.state == Loader::State::waiting) {
      l.state = Loader::State::failed;  // until load returns: a loader that looks itself up fails
      l.error = fmt::format("loading '{}' looked it up again before it was registered", name);
      try {
        l.load();
        l.state = Loader::State::loaded;
      } catch (const Error& e) {
        l.error = e.what();
      }
    }
    if (l.state == Loader::State::failed) throw Error(l.error);
    if (const AlgorithmInfo* a = registered_entry(name)) return a;
    throw Error(fmt::format("the loader of '{}' did not register it", name));
  }
  return nullptr;
}

// The stubs of loaders that have not registered their algorithms yet.
std::vector<const AlgorithmStub*> pending_stubs() {
  std::vector<const AlgorithmStub*> v;
  for (const Loader& l : loaders()) {
    if (l.state == Loader::State::loaded) continue;
    for (const AlgorithmStub& st : l.stubs) v.push_back(&st);
  }
  return v;
}

template <class Keep>
std::string joined_names(Keep keep) {
  std::string s;
  const auto add = [&s](const std::string& name) {
    if (!s.empty()) s += ", ";
    s += name;
  };
  for (const AlgorithmInfo& a : registry_table()) {
    if (keep(a.kind)) add(a.name);
  }
  for (const AlgorithmStub* st : pending_stubs()) {
    if (keep(st->kind)) add(st->name);
  }
  return s;
}

}  // namespace

const char* algo_kind_name(AlgoKind k) {
  switch (k) {
    case AlgoKind::learning: return "learning agent";
    case AlgoKind::planner: return "planner";
    case AlgoKind::heuristic: return "heuristic";
  }
  return "?";
}

void register_algorithm(AlgorithmInfo info) {
  if (info.name.empty()) throw Error("register_algorithm: the algorithm needs a name");
  if (registered_entry(info.name)) throw Error(fmt::format("register_algorithm: '{}' is already registered", info.name));
  if (info.kind == AlgoKind::learning && !info.make) {
    throw Error(fmt::format("register_algorithm: learning agent '{}' needs a factory (make)", info.name));
  }
  if (info.kind != AlgoKind::learning && !info.solve) {
    throw Error(fmt::format("register_algorithm: {} '{}' needs a solve function", algo_kind_name(info.kind), info.name));
  }
  registry_table().push_back(std::move(info));
}

const AlgorithmInfo& find_algorithm(std::string_view name) {
  if (const AlgorithmInfo* a = find_entry(name)) return *a;
  throw Error(fmt::format("unknown algorithm '{}': expected one of {}", name, algorithm_names()));
}

bool is_registered_algorithm(std::string_view name) { return find_entry(name) != nullptr; }

#ifndef SMARTTAXI_BUILD_ABI
#error "SMARTTAXI_BUILD_ABI must name the build (CMakeLists.txt)"
#endif

std::string registry_abi() {
  return fmt::format("{}, AlgorithmInfo {} B, LearnerArgs {} B, AgentConfig {} B", SMARTTAXI_BUILD_ABI, sizeof(AlgorithmInfo),
                     sizeof(LearnerArgs), sizeof(AgentConfig));
}

void register_algorithm_loader(std::vector<AlgorithmStub> stubs, std::function<void()> load) {
  if (!load) throw Error("register_algorithm_loader: it needs a load function");
  for (const AlgorithmStub& st : stubs) {
    bool taken = registered_entry(st.name) != nullptr;
    for (const AlgorithmStub* other : pending_stubs()) taken = taken || other->name == st.name;
    if (st.name.empty() || taken) {
      throw Error(fmt::format("register_algorithm_loader: '{}' is empty or already registered", st.name));
    }
  }
  Loader l;
  l.stubs = std::move(stubs);
  l.load = std::move(load);
  loaders().push_back(std::move(l));
}

std::vector<const AlgorithmInfo*> algorithms() {
  std::vector<const AlgorithmInfo*> v;
  for (const AlgorithmInfo& a : registry_table()) v.push_back(&a);
  return v;
}

std::string algorithm_names() {
  return joined_names([](AlgoKind) { return true; });
}

std::string algorithm_names(AlgoKind kind) {
  return joined_names([kind](AlgoKind k) { return k == kind; });
}

std::string algorithm_help(AlgoKind kind) {
  const std::vector<const AlgorithmStub*> pending = pending_stubs();
  std::size_t w = 0;
  for (const AlgorithmInfo& a : registry_table()) {
    w = std::max(w, a.name.size());  // one column for every kind, so lists of several kinds align
  }
  for (const AlgorithmStub* st : pending) w = std::max(w, st->name.size());
  std::string s;
  for (const AlgorithmInfo& a : registry_table()) {
    if (a.kind != kind) continue;
    s += fmt::format("  {:<{}}  {}\n", a.name, w, a.description);
    if (!a.reaches.empty()) s += fmt::format("  {:<{}}  tuned: {}\n", "", w, a.reaches);
  }
  for (const AlgorithmStub* st : pending) {
    if (st->kind == kind) s += fmt::format("  {:<{}}  {}\n", st->name, w, st->description);
  }
  return s;
}

bool is_learning_algo(std::string_view name) { return find_algorithm(name).kind == AlgoKind::learning; }

double own_param(const AgentConfig& config, std::string_view param) {
  const ParamInfo* p = find_algorithm(config.algo).find_own(param);
  if (p == nullptr) throw Error(fmt::format("{} has no parameter '{}'", config.algo, param));
  const auto it = config.params.find(param);
  return it != config.params.end() ? it->second : p->default_value;
}

}  // namespace smarttaxi
