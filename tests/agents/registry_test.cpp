// The algorithm registry: a toy algorithm defined in this one file and added with one registry
// entry trains through the path `smart-taxi train` uses (a TrainingSession from a RunConfig that
// names it, with checkpoint and resume), and an unknown name is one clear error.
// docs/adding-an-algorithm.md walks through this file.
#include "smarttaxi/agents/registry.hpp"

#include <gtest/gtest.h>

#include <cstdlib>
#include <filesystem>
#include <string>
#include <vector>

#include <unistd.h>

#include "smarttaxi/agents/presets.hpp"
#include "smarttaxi/error.hpp"
#include "smarttaxi/run_config.hpp"
#include "smarttaxi/run_config_read.hpp"
#include "smarttaxi/session.hpp"
#include "support/cli.hpp"

namespace smarttaxi {
namespace {

// The toy: always takes the same action (its one parameter, "action"), and counts in its table
// how often it took each action in each state. A LearningAgent as runner.hpp's `train` drives it,
// plus q(), greedy() and save_state() / load_state() for the session.
class AlwaysActionAgent {
 public:
  AlwaysActionAgent(std::uint32_t num_states, std::uint32_t num_actions, const AgentConfig& config,
                    const ActionMasks& /*explore*/, const ActionMasks& /*exploit*/, std::uint64_t /*seed*/)
      : action_(static_cast<std::uint32_t>(own_param(config, "action"))), counts_(num_states, num_actions, 0.0) {}

  void seed(std::uint64_t) {}
  void begin_episode(std::int64_t) {}
  std::uint32_t begin(std::uint32_t s) { return take(s); }
  // After the episode's last step the returned action is never taken: not counted.
  std::uint32_t step(std::uint32_t, std::uint32_t, double, std::uint32_t next, bool terminated, bool truncated) {
    return terminated || truncated ? action_ : take(next);
  }
  void end_episode() {}
  double epsilon() const { return 0.0; }
  double alpha() const { return 0.0; }

  const QTable& q() const { return counts_; }
  Policy greedy() const { return Policy(counts_.num_states(), action_); }
  void save_state(ByteWriter& w) const { w.put_vector(counts_.values()); }
  void load_state(ByteReader& r) { counts_.values() = r.get_finite_doubles(counts_.values().size()); }

 private:
  std::uint32_t take(std::uint32_t s) {
    counts_(s, action_) += 1.0;
    return action_;
  }
  std::uint32_t action_;
  QTable counts_;
};

// The one registry entry.
void register_toy() {
  static const bool once = [] {
    AlgorithmInfo a;
    a.name = "always-action";
    a.description = "a toy: always the same action (the registry test's example)";
    a.kind = AlgoKind::learning;
    a.params = {ParamInfo::own_whole("action", "the action taken in every state (0 = South)", 0, 0, 5)};
    a.tune = [](Preset& p, bool) {
      p.agent.explore = MaskKind::all;
      p.agent.exploit = MaskKind::all;
      p.train.episodes = 5;
    };
    a.make = make_learner<AlwaysActionAgent>;
    register_algorithm(a);
    return true;
  }();
  (void)once;
}

// A run of the toy as `smart-taxi train --algo always-action` resolves it: the tuned preset, then
// the values given.
RunConfig toy_run(double action) {
  register_toy();
  const Preset p = tuned_preset("always-action");
  RunConfig c;
  c.agent = p.agent;
  c.train = p.train;
  c.agent.params["action"] = action;
  c.train.env_seed = 3;
  return c;
}

TEST(Registry, AToyAlgorithmTrainsThroughTheSession) {
  const RunConfig c = toy_run(1);  // always North: -1 a step, never delivers
  EXPECT_EQ(find_algorithm("always-action").kind, AlgoKind::learning);
  EXPECT_NE(algorithm_help(AlgoKind::learning).find("a toy: always the same action"), std::string::npos);
  TrainingSession s(c);
  std::vector<EpisodeMetrics> records;  // as train's run loop sees them
  EXPECT_EQ(s.run(100, [&](const EpisodeMetrics& m) { records.push_back(m); }), 5);
  ASSERT_EQ(records.size(), 5U);
  for (const EpisodeMetrics& m : records) {
    EXPECT_EQ(m.rec.steps, 200);  // the env's TimeLimit
    EXPECT_DOUBLE_EQ(m.rec.ret, -200.0);
    EXPECT_TRUE(m.rec.truncated);
    EXPECT_FALSE(m.rec.success);
    EXPECT_EQ(m.rec.penalties, 0);
  }
  double north = 0, other = 0;
  for (std::uint32_t st = 0; st < s.q().num_states(); ++st) {
    for (std::uint32_t a = 0; a < s.q().num_actions(); ++a) (a == 1 ? north : other) += s.q()(st, a);
  }
  EXPECT_DOUBLE_EQ(north, 1000.0);  // one count per step: 5 episodes x 200
  EXPECT_DOUBLE_EQ(other, 0.0);
  EXPECT_EQ(s.greedy(), Policy(500, 1));
}

// The toy keeps no exploit masks (docs/adding-an-algorithm.md's interface has none): the session's
// first-optimal tracking, on by default in `train` and `compare`, takes its empty masks as every
// action; it failed an internal check (exit 3) on the default Taxi-v3.
TEST(Registry, AToyWithoutMasksIsTrackedForTheFirstOptimum) {
  TrainingSession s(toy_run(1));
  s.track_first_optimal(1);
  s.track_exact_curve();
  EXPECT_EQ(s.run(100), 5);
  EXPECT_EQ(s.first_optimal_episode(), -1);  // always North: never optimal
}

TEST(Registry, AToyRunResumesFromItsCheckpointBitIdentically) {
  const RunConfig c = toy_run(0);
  std::vector<EpisodeMetrics> all, pieces;
  auto keep = [](std::vector<EpisodeMetrics>& v) { return [&v](const EpisodeMetrics& m) { v.push_back(m); }; };
  TrainingSession whole(c);
  whole.run(5, keep(all));

  TrainingSession first(c);
  first.run(2, keep(pieces));
  const std::string bytes = first.checkpoint();
  TrainingSession rest = TrainingSession::resume(c, bytes, "checkpoint.bin");
  EXPECT_EQ(rest.episodes_done(), 2);
  rest.run(5, keep(pieces));
  EXPECT_EQ(rest.q(), whole.q());
  ASSERT_EQ(pieces.size(), all.size());
  for (std::size_t i = 0; i < all.size(); ++i) {
    EXPECT_EQ(pieces[i].rec.episode, all[i].rec.episode) << i;
    EXPECT_EQ(pieces[i].rec.start, all[i].rec.start) << i;
    EXPECT_EQ(pieces[i].rec.ret, all[i].rec.ret) << i;
    EXPECT_EQ(pieces[i].rec.steps, all[i].rec.steps) << i;
  }
  // Another value of its parameter is another run: the checkpoint does not fit it.
  EXPECT_THROW(TrainingSession::resume(toy_run(1), bytes, "checkpoint.bin"), Error);
}

TEST(Registry, AToyParameterRoundTripsThroughTomlAndIsValidated) {
  const RunConfig c = toy_run(2);
  const std::string text = to_toml(c);
  EXPECT_NE(text.find("algo = \"always-action\""), std::string::npos);
  EXPECT_NE(text.find("action = 2.0"), std::string::npos);
  RunConfig back;
  apply_toml(back, text, "config.toml");
  EXPECT_EQ(back.agent.algo, "always-action");
  EXPECT_DOUBLE_EQ(own_param(back.agent, "action"), 2.0);
  EXPECT_EQ(to_toml(back), text);

  RunConfig bad = c;
  bad.agent.params["action"] = 9;
  EXPECT_THROW(bad.validate(), Error);
  bad.agent.params["action"] = 2.5;  // a whole number (own_whole)
  EXPECT_THROW(bad.validate(), Error);
  RunConfig other = c;
  other.agent.algo = "q-learning";  // q-learning has no parameter 'action'
  try {
    other.validate();
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("q-learning has no parameter 'action'"), std::string::npos) << e.what();
  }
  // A config without the toy's parameters writes exactly what it wrote before the registry.
  EXPECT_EQ(to_toml(RunConfig{}).find("action ="), std::string::npos);
}

TEST(Registry, AnUnknownNameIsOneClearErrorListingTheRegisteredNames) {
  register_toy();
  RunConfig c;
  c.agent.algo = "monte-carlo";
  try {
    TrainingSession s(c);
    FAIL();
  } catch (const Error& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("unknown algorithm 'monte-carlo'"), std::string::npos) << m;
    for (const AlgorithmInfo* a : algorithms()) EXPECT_NE(m.find(a->name), std::string::npos) << m;
  }
  EXPECT_THROW(find_algorithm(""), Error);
  EXPECT_FALSE(is_registered_algorithm("monte-carlo"));
  RunConfig from_file;
  try {
    apply_toml(from_file, "[agent]\nalgo = \"monte-carlo\"\n", "run.toml");
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("run.toml: agent.algo unknown algorithm 'monte-carlo'"), std::string::npos)
        << e.what();
  }
}

TEST(Registry, RegistrationRefusesDuplicatesAndIncompleteEntries) {
  register_toy();
  AlgorithmInfo dup = find_algorithm("always-action");
  EXPECT_THROW(register_algorithm(dup), Error);
  AlgorithmInfo no_factory;
  no_factory.name = "no-factory";
  EXPECT_THROW(register_algorithm(no_factory), Error);
  AlgorithmInfo no_solve;
  no_solve.name = "no-solve";
  no_solve.kind = AlgoKind::planner;
  EXPECT_THROW(register_algorithm(no_solve), Error);
  EXPECT_FALSE(is_registered_algorithm("no-factory"));
}

TEST(Registry, PlannersAndHeuristicsSolveAndAreNotSessions) {
  for (const char* name : {"value-iteration", "policy-iteration", "shortest-path"}) {
    EXPECT_NE(find_algorithm(name).kind, AlgoKind::learning) << name;
    RunConfig c;
    c.agent = tuned_preset(name).agent;
    EXPECT_THROW(TrainingSession s(c), Error) << name;
  }
  EXPECT_EQ(algorithm_names(AlgoKind::planner), "value-iteration, policy-iteration");
  EXPECT_EQ(algorithm_names(AlgoKind::heuristic), "shortest-path");
}

// `smart-taxi <args>` with its output in temporary files.
test::CliResult cli(const std::string& args) {
  const std::filesystem::path tmp = std::filesystem::temp_directory_path();
  const std::string tag = "smarttaxi-registry-test-" + std::to_string(::getpid());
  test::CliResult r = test::run_cli_redirected(args, "/dev/null", (tmp / (tag + ".out")).string(),
                                               (tmp / (tag + ".err")).string());
  std::filesystem::remove(tmp / (tag + ".out"));
  std::filesystem::remove(tmp / (tag + ".err"));
  return r;
}

TEST(Registry, HelpTextsListTheRegisteredAlgorithms) {
  // train, compare and sweep list the learning agents with their descriptions, solve the
  // planners, bench learning all of them: from the registry, not from a list of their own.
  for (const char* cmd : {"train --help", "compare --help", "sweep --help", "solve --help", "bench learning --help"}) {
    const test::CliResult r = cli(cmd);
    ASSERT_EQ(r.status, 0) << cmd << r.err;
    const std::string text = r.out;
    for (const AlgorithmInfo* a : algorithms()) {
      if (a->name == "always-action" || a->name == "lazy-toy") continue;  // this binary's own, not the CLI's
      const bool listed = std::string(cmd).rfind("bench", 0) == 0 ||
                          (std::string(cmd).rfind("solve", 0) == 0 ? a->kind == AlgoKind::planner
                                                                    : a->kind == AlgoKind::learning);
      if (listed) {
        EXPECT_NE(text.find(a->description), std::string::npos) << cmd << ": " << a->name << "\n" << text;
      }
    }
  }
}

TEST(Registry, AnUnknownAlgoOnTheCommandLineIsOneLine) {
  for (const char* cmd : {"train --algo monte-carlo --no-db -q", "compare --algos sarsa,monte-carlo --no-db -q",
                          "bench learning --algos monte-carlo --no-rainy"}) {
    const test::CliResult r = cli(cmd);
    test::expect_one_line_error(r, "unknown algorithm 'monte-carlo': expected one of sarsa, expected-sarsa");
  }
  // A planner is not a session; a learner is not a planner.
  test::expect_one_line_error(cli("train --algo value-iteration --no-db -q"), "does not learn from episodes");
  test::expect_one_line_error(cli("sweep --algo sarsa --planning-steps 5,10 --no-db -q"),
                              "sarsa does not read planning_steps");
  // --param sets an algorithm's own parameter: none of the built-ins declares one.
  test::expect_one_line_error(cli("train --algo sarsa --param action=1 --no-db -q"), "sarsa has no parameter 'action'");
  test::expect_one_line_error(cli("train --param action --no-db -q"), "--param takes NAME=VALUE");
}

// A loader (register_algorithm_loader, the deep agents' plugin seam): its algorithms are listed
// before they are loaded, the first lookup loads them once, and a loader that fails fails every
// lookup of its names with its own message.
TEST(Registry, ALoaderRegistersItsAlgorithmsOnFirstUseOnce) {
  int loads = 0;
  register_algorithm_loader({{"lazy-toy", "a toy registered on first use", AlgoKind::learning}}, [&loads] {
    ++loads;
    register_toy();
    AlgorithmInfo a = find_algorithm("always-action");
    a.name = "lazy-toy";
    register_algorithm(a);
  });
  EXPECT_EQ(loads, 0);
  EXPECT_NE(algorithm_names(AlgoKind::learning).find("lazy-toy"), std::string::npos);
  EXPECT_NE(algorithm_help(AlgoKind::learning).find("a toy registered on first use"), std::string::npos);
  EXPECT_EQ(algorithm_names(AlgoKind::planner).find("lazy-toy"), std::string::npos);
  EXPECT_EQ(loads, 0) << "listing must not load";
  EXPECT_EQ(find_algorithm("lazy-toy").name, "lazy-toy");
  EXPECT_TRUE(is_registered_algorithm("lazy-toy"));
  EXPECT_EQ(loads, 1);
  // Loaded: listed once, as the registered entry (its own description, not the stub's).
  const std::string names = algorithm_names();
  EXPECT_EQ(names.find("lazy-toy"), names.rfind("lazy-toy"));
  EXPECT_EQ(algorithm_help(AlgoKind::learning).find("a toy registered on first use"), std::string::npos);
  // A name taken, by a registered algorithm or by another loader's stub.
  EXPECT_THROW(register_algorithm_loader({{"sarsa", "", AlgoKind::learning}}, [] {}), Error);
  EXPECT_THROW(register_algorithm_loader({{"lazy-toy", "", AlgoKind::learning}}, [] {}), Error);

  int failed_loads = 0;
  register_algorithm_loader({{"broken-toy", "a loader that fails", AlgoKind::learning}}, [&failed_loads] {
    ++failed_loads;
    throw Error("the broken toy's plugin is missing");
  });
  for (int i = 0; i < 2; ++i) {
    try {
      (void)find_algorithm("broken-toy");
      ADD_FAILURE() << "a failed load must throw";
    } catch (const Error& e) {
      EXPECT_STREQ(e.what(), "the broken toy's plugin is missing");
    }
  }
  EXPECT_EQ(failed_loads, 1) << "a failed load is not retried";
  // A loader that does not register what it promised.
  register_algorithm_loader({{"empty-toy", "registers nothing", AlgoKind::learning}}, [] {});
  EXPECT_THROW((void)find_algorithm("empty-toy"), Error);
}

// The CLI without its deep agents' plugin (here: told to look where there is none): `--algo
// dqn` is one line that says what is missing and how to get it, and the help still lists it.
TEST(Registry, AMissingDeepPluginIsOneClearLine) {
  ASSERT_EQ(::setenv("SMARTTAXI_DEEP_PLUGIN", "/nonexistent/smarttaxi-deep.so", 1), 0);
  test::expect_one_line_error(cli("train --algo dqn --episodes 2 --no-db -q"),
                              "dqn, double-dqn need the deep agents plugin, which is not at /nonexistent/smarttaxi-deep.so");
  const test::CliResult help = cli("train --help");
  EXPECT_EQ(help.status, 0);
  EXPECT_NE(help.out.find("dqn"), std::string::npos) << help.out;
  EXPECT_NE(help.out.find("loaded on use"), std::string::npos) << help.out;
  ::unsetenv("SMARTTAXI_DEEP_PLUGIN");
}

}  // namespace
}  // namespace smarttaxi
