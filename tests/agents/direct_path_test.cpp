// The runner's direct path (greedy_table.hpp, runner.hpp): the greedy bytes stay the fresh
// argmax after updates, training on the direct path equals the general path on the same seeds
// (agents, masks, ties, schedules, caps, start orders, v4, fickle, the fare meter), and
// train_interleaved equals training the learners one by one.
#include "smarttaxi/agents/greedy_table.hpp"

#include <gtest/gtest.h>

#include <utility>
#include <vector>

#include "smarttaxi/agents.hpp"
#include "smarttaxi/metered.hpp"
#include "test_mdps.hpp"

namespace smarttaxi {
namespace {

/// An env stepped through `step_unchecked` only: not a DirectEnv, so `train` takes the general
/// path on it.
template <class Env>
class GeneralOnly {
 public:
  explicit GeneralOnly(Env& env) : env_(env) {}
  ResetResult reset(const Seed& s) { return env_.reset(s); }
  ResetResult reset() { return env_.reset(); }
  ResetResult set_start(std::uint32_t s) { return env_.set_start(s); }
  StepResult step_unchecked(std::uint32_t a) { return env_.step_unchecked(a); }
  std::uint32_t num_states() const { return env_.num_states(); }
  std::uint32_t num_actions() const { return env_.num_actions(); }
  const TabularMdp& mdp() const { return env_.mdp(); }

 private:
  Env& env_;
};
static_assert(!DirectEnv<GeneralOnly<TaxiEnv>>);
static_assert(DirectEnv<TaxiEnv> && DirectEnv<Metered<TaxiEnv>> && DirectEnv<TabularEnv>);
static_assert(!DirectEnv<Metered<WeatherEnv>>);
static_assert(DirectAgent<SarsaAgent> && DirectAgent<QLearningAgent> && DirectAgent<ExpectedSarsaAgent> &&
              DirectAgent<DoubleQAgent> && !DirectAgent<RandomAgent>);

void expect_same_records(const std::vector<EpisodeRecord>& a, const std::vector<EpisodeRecord>& b) {
  ASSERT_EQ(a.size(), b.size());
  for (std::size_t i = 0; i < a.size(); ++i) {
    SCOPED_TRACE(i);
    EXPECT_EQ(a[i].episode, b[i].episode);
    EXPECT_EQ(a[i].start, b[i].start);
    EXPECT_EQ(a[i].ret, b[i].ret);
    EXPECT_EQ(a[i].steps, b[i].steps);
    EXPECT_EQ(a[i].penalties, b[i].penalties);
    EXPECT_EQ(a[i].success, b[i].success);
    EXPECT_EQ(a[i].truncated, b[i].truncated);
    EXPECT_EQ(a[i].epsilon, b[i].epsilon);
    EXPECT_EQ(a[i].alpha, b[i].alpha);
    EXPECT_EQ(a[i].total_steps, b[i].total_steps);
  }
}

/// Every entry's greedy byte and every state's best are the lowest-index argmax of Q over the
/// exploit mask, computed afresh.
void expect_greedy_fresh(GreedyTable& t, const TabularMdp& m, const QTable& q, const ActionMasks& exploit) {
  ASSERT_TRUE(t.synced());
  for (std::uint32_t k = 0; k < m.num_states * m.num_actions; ++k) {
    const std::uint32_t next = m.outcomes[k].next;
    ASSERT_EQ(t.entries()[k].next, next);
    ASSERT_EQ(t.entries()[k].greedy(), q.argmax(next, exploit[next])) << "entry " << k;
    ASSERT_EQ(t.reward(t.entries()[k]), m.outcomes[k].reward);
    ASSERT_EQ(t.entries()[k].terminated(), m.outcomes[k].terminated);
    ASSERT_EQ(t.entries()[k].penalty(), m.outcomes[k].reward == -10.0 ? 1 : 0);
  }
  for (std::uint32_t s = 0; s < m.num_states; ++s) ASSERT_EQ(t.best(s), q.argmax(s, exploit[s]));
}

struct Case {
  TaxiConfig env;
  AgentConfig agent;
  bool masks = true;
  TrainOptions options;
};

Case base_case() {
  Case c;
  c.agent.alpha = Schedule::constant(0.1);
  c.agent.epsilon = Schedule::constant(0.1);
  c.agent.gamma = 0.99;
  c.options.episodes = 300;
  c.options.env_seed = Seed(7);
  c.options.agent_seed = 11;
  return c;
}

/// Trains the same agent twice from the same seeds, on the direct path (if it applies) and on
/// the general one, in two calls (the second continuing the first), and compares everything.
template <class Agent>
void expect_direct_equals_general(const Case& c, bool direct_applies) {
  TaxiEnv e1(c.env);
  TaxiEnv e2(c.env);
  const ActionMasks masks = c.masks ? gym_masks(e1.model()) : ActionMasks{};
  Agent a1(e1.num_states(), e1.num_actions(), c.agent, masks, masks, 3);
  Agent a2(e2.num_states(), e2.num_actions(), c.agent, masks, masks, 3);
  EXPECT_EQ(a1.greedy_table(e1.mdp()) != nullptr, direct_applies);
  std::vector<EpisodeRecord> r1;
  std::vector<EpisodeRecord> r2;
  GeneralOnly<TaxiEnv> g2(e2);
  TrainOptions o = c.options;
  for (int call = 0; call < 2; ++call) {
    const TrainSummary s1 = train(e1, a1, o, [&](const EpisodeRecord& r) { r1.push_back(r); });
    const TrainSummary s2 = train(g2, a2, o, [&](const EpisodeRecord& r) { r2.push_back(r); });
    EXPECT_EQ(s1.steps, s2.steps);
    EXPECT_EQ(s1.episodes, s2.episodes);
    o.env_seed.reset();
    o.agent_seed.reset();
    o.first_episode += o.episodes;
  }
  expect_same_records(r1, r2);
  EXPECT_TRUE(std::as_const(a1).q() == std::as_const(a2).q());
  EXPECT_EQ(e1.rng().get_state(), e2.rng().get_state());
  EXPECT_EQ(e1.state(), e2.state());
  EXPECT_EQ(e1.elapsed_steps(), e2.elapsed_steps());
  EXPECT_EQ(e1.last_action(), e2.last_action());
  EXPECT_EQ(e1.fickle_pending(), e2.fickle_pending());
  EXPECT_EQ(a1.rng().get_state(), a2.rng().get_state());
  if (direct_applies) {
    const ActionMasks exploit = resolve_masks(masks, e1.num_states(), e1.num_actions());
    // The const q(): the non-const one marks the table stale, and the order in which a call's
    // arguments are evaluated is unspecified (clang went left to right and saw it stale).
    GreedyTable* t = a1.greedy_table(e1.mdp());
    expect_greedy_fresh(*t, e1.mdp(), std::as_const(a1).q(), exploit);
  }
}

template <class Agent>
void expect_all_cases() {
  {
    SCOPED_TRACE("v3, gym masks");
    expect_direct_equals_general<Agent>(base_case(), true);
  }
  {
    SCOPED_TRACE("no masks, optimistic Q0, decaying schedules, cap 40");
    Case c = base_case();
    c.masks = false;
    c.agent.initial_q = 1.0;
    c.agent.alpha = Schedule::exponential(0.5, 0.99);
    c.agent.epsilon = Schedule::exponential(0.3, 0.98);
    c.options.max_steps = 40;
    expect_direct_equals_general<Agent>(c, true);
  }
  {
    SCOPED_TRACE("cap 1: every episode's first step is truncated");
    Case c = base_case();
    c.options.max_steps = 1;
    expect_direct_equals_general<Agent>(c, true);
  }
  {
    SCOPED_TRACE("greedy (epsilon 0), shuffled starts, Taxi-v4");
    Case c = base_case();
    c.env.version = TaxiVersion::v4;
    c.agent.epsilon = Schedule::constant(0.0);
    c.agent.initial_q = 20;
    c.options.start_order = StartOrder::shuffled;
    c.options.start_seed = 5;
    expect_direct_equals_general<Agent>(c, true);
  }
  {
    SCOPED_TRACE("v4 fickle passenger: direct on episodes without a pending change");
    Case c = base_case();
    c.env.version = TaxiVersion::v4;
    c.env.fickle_passenger = true;
    expect_direct_equals_general<Agent>(c, true);
  }
  {
    SCOPED_TRACE("v4 rainy: not a deterministic table");
    Case c = base_case();
    c.env.version = TaxiVersion::v4;
    c.env.is_rainy = true;
    c.options.episodes = 60;
    expect_direct_equals_general<Agent>(c, false);
  }
  {
    SCOPED_TRACE("random ties: the general path");
    Case c = base_case();
    c.agent.random_ties = true;
    expect_direct_equals_general<Agent>(c, false);
  }
}

TEST(DirectPath, SarsaEqualsGeneralPath) { expect_all_cases<SarsaAgent>(); }
TEST(DirectPath, QLearningEqualsGeneralPath) { expect_all_cases<QLearningAgent>(); }
TEST(DirectPath, ExpectedSarsaEqualsGeneralPath) { expect_all_cases<ExpectedSarsaAgent>(); }
TEST(DirectPath, DoubleQEqualsGeneralPath) { expect_all_cases<DoubleQAgent>(); }

TEST(DirectPath, SarsaLambdaTakesTheGeneralPath) {
  Case c = base_case();
  c.agent.lambda = 0.8;
  c.options.episodes = 50;
  expect_direct_equals_general<SarsaAgent>(c, false);
}

TEST(DirectPath, ChangedQIsResyncedBeforeTheNextDirectEpisode) {
  // q() handed out for writing and a checkpoint load both make the bytes stale; the next
  // direct episode recomputes them, so the results stay those of the general path.
  Case c = base_case();
  TaxiEnv e1;
  TaxiEnv e2;
  const ActionMasks masks = gym_masks(e1.model());
  QLearningAgent a1(e1.num_states(), e1.num_actions(), c.agent, masks, masks, 3);
  QLearningAgent a2(e2.num_states(), e2.num_actions(), c.agent, masks, masks, 3);
  GeneralOnly<TaxiEnv> g2(e2);
  TrainOptions o = c.options;
  o.episodes = 50;
  train(e1, a1, o);
  train(g2, a2, o);
  for (std::uint32_t s = 0; s < 500; s += 7) {
    a1.q()(s, s % 6) += 3.0;
    a2.q()(s, s % 6) += 3.0;
  }
  o.env_seed.reset();
  o.agent_seed.reset();
  train(e1, a1, o);
  train(g2, a2, o);
  EXPECT_TRUE(std::as_const(a1).q() == std::as_const(a2).q());
  ByteWriter w;
  a2.save_state(w);
  ByteReader r(w.bytes(), "test");
  a1.load_state(r);
  train(e1, a1, o);
  train(g2, a2, o);
  EXPECT_TRUE(std::as_const(a1).q() == std::as_const(a2).q());
  GreedyTable* t1 = a1.greedy_table(e1.mdp());  // then the const q(), which keeps it in step
  expect_greedy_fresh(*t1, e1.mdp(), std::as_const(a1).q(), a1.policy().exploit);
}

TEST(DirectPath, UpdatePairKeepsTheFreshArgmaxUnderTiesAndSignedZeros) {
  // Random single-entry changes from a few values with many ties (and -0 == 0), under random
  // exploit masks: after each, every greedy byte is the fresh lowest-index argmax (the best that
  // fell hands over to its runner-up, which must then be the row's argmax).
  const TabularMdp m = [] {
    MdpBuilder b(20, 6);
    FastRng rng(4);
    for (std::uint32_t k = 0; k < 120; ++k) {
      b.next_pair();
      b.add(1.0, rng.below(20), -1.0 * rng.below(3), rng.below(10) == 0);
    }
    return b.finish(std::vector<double>(20, 0.05));
  }();
  FastRng rng(9);
  ActionMasks exploit(20);
  for (auto& x : exploit) x = static_cast<std::uint8_t>(1U + rng.below(63));
  QTable q(20, 6, 0.0);
  GreedyTable t;
  ASSERT_NE(t.ready(m, exploit, q), nullptr);
  const double values[] = {-1.0, 0.0, -0.0, 1.0, 0.5};
  for (int i = 0; i < 5000; ++i) {
    const std::uint32_t s = rng.below(20);
    const std::uint32_t a = rng.below(6);
    const double old = q(s, a);
    q(s, a) = values[rng.below(5)];
    t.update_pair(s, a, old, q);
    expect_greedy_fresh(t, m, q, exploit);  // after every change: a wrong runner-up shows at once
  }
}

// The built table is kept as a template for the next table of the same MDP and masks (the runs
// of a batch): a table of the same MDP under other masks is built for those, and each keeps its
// greedy bytes fresh through updates.
TEST(DirectPath, TablesOfOneMdpUnderOtherMasksAreTheirOwn) {
  const TaxiEnv env;
  const TabularMdp& m = env.mdp();
  FastRng rng(12);
  ActionMasks all(m.num_states, 0x3F);
  ActionMasks some(m.num_states);
  for (auto& x : some) x = static_cast<std::uint8_t>(1U + rng.below(63));
  for (const ActionMasks* masks : {&all, &some, &all, &some}) {
    QTable q(m.num_states, m.num_actions, 0.0);
    for (double& v : q.values()) v = -static_cast<double>(rng.below(4));
    GreedyTable t;
    ASSERT_NE(t.ready(m, *masks, q), nullptr);
    expect_greedy_fresh(t, m, q, *masks);
    for (int i = 0; i < 300; ++i) {
      const std::uint32_t s = rng.below(m.num_states);
      const std::uint32_t a = rng.below(6);
      const double old = q(s, a);
      q(s, a) = -static_cast<double>(rng.below(4));
      t.update_pair(s, a, old, q);
    }
    expect_greedy_fresh(t, m, q, *masks);
  }
}

TEST(DirectPath, TableFitsOnlyDeterministicSmallTables) {
  EXPECT_TRUE(GreedyTable::fits(TaxiEnv().mdp()));
  TaxiConfig rainy;
  rainy.version = TaxiVersion::v4;
  rainy.is_rainy = true;
  EXPECT_FALSE(GreedyTable::fits(TaxiEnv(rainy).mdp()));
  EXPECT_FALSE(GreedyTable::fits(testing::gamble_mdp()));
  EXPECT_TRUE(GreedyTable::fits(testing::chain_mdp(5)));
  // 65 distinct rewards do not fit the 6-bit reward index; 64 do.
  for (std::uint32_t n : {64U, 65U}) {
    MdpBuilder b(n, 1);
    for (std::uint32_t s = 0; s < n; ++s) {
      b.next_pair();
      b.add(1.0, s, static_cast<double>(s), false);
    }
    EXPECT_EQ(GreedyTable::fits(b.finish(std::vector<double>(n, 1.0 / n))), n == 64);
  }
}

TEST(DirectPath, ACopiedTableIsAnotherTable) {
  // An agent trained on one table and then on an edited copy rebuilds its entries.
  TabularMdp m = testing::chain_mdp(4);
  TabularMdp edited = m;
  EXPECT_NE(edited.id.value(), m.id.value());
  edited.outcomes[0].reward = 5.0;
  AgentConfig c;
  c.epsilon = Schedule::constant(0.0);
  QLearningAgent a(m.num_states, m.num_actions, c, {}, {}, 1);
  QLearningAgent b(m.num_states, m.num_actions, c, {}, {}, 1);
  TabularEnv ea(m);
  TabularEnv eb(edited);
  TrainOptions o;
  o.episodes = 3;
  train(ea, a, o);
  train(eb, a, o);
  GeneralOnly<TabularEnv> ga(ea);
  GeneralOnly<TabularEnv> gb(eb);
  train(ga, b, o);
  train(gb, b, o);
  EXPECT_TRUE(a.q() == b.q());
  EXPECT_GT(a.q()(0, 0), 0.0);
}

TEST(DirectPath, MeteredTrainingGivesTheMetersOfTheGeneralPath) {
  // The session's loop: Metered<TaxiEnv> with Touching, the fare meter seeing every direct step.
  TaxiConfig cfg;
  TaxiEnv e1(cfg);
  TaxiEnv e2(cfg);
  const Tariff tariff;
  FareMeter m1(e1.model(), tariff);
  FareMeter m2(e2.model(), tariff);
  Metered<TaxiEnv> me1(e1, m1);
  Metered<TaxiEnv> me2(e2, m2);
  GeneralOnly<Metered<TaxiEnv>> g2(me2);
  Case c = base_case();
  const ActionMasks masks = gym_masks(e1.model());
  SarsaAgent a1(500, 6, c.agent, masks, masks, 1);
  SarsaAgent a2(500, 6, c.agent, masks, masks, 1);
  GreedyOptimalityTracker t1(e1.mdp(), std::vector<double>(500, 0.0), e1.mdp().start_states(), 200);
  GreedyOptimalityTracker t2(e2.mdp(), std::vector<double>(500, 0.0), e2.mdp().start_states(), 200);
  Touching<SarsaAgent> ta1(a1, t1);
  Touching<SarsaAgent> ta2(a2, t2);
  train(me1, ta1, c.options, [&](const EpisodeRecord&) { m1.end_episode(); });
  train(g2, ta2, c.options, [&](const EpisodeRecord&) { m2.end_episode(); });
  EXPECT_TRUE(std::as_const(a1).q() == std::as_const(a2).q());
  EXPECT_EQ(m1.cumulative().steps, m2.cumulative().steps);
  EXPECT_EQ(m1.cumulative().trips, m2.cumulative().trips);
  EXPECT_EQ(m1.cumulative().fare, m2.cumulative().fare);
  EXPECT_EQ(m1.cumulative().cost, m2.cumulative().cost);
  EXPECT_EQ(m1.cumulative().unpaid_trips, m2.cumulative().unpaid_trips);
  EXPECT_GT(m1.cumulative().trips, 0);
  EXPECT_GT(m1.cumulative().unpaid_trips, 0);  // some episodes ended with the passenger aboard
  ASSERT_EQ(m1.episodes().size(), m2.episodes().size());
  for (std::size_t i = 0; i < m1.episodes().size(); ++i) EXPECT_EQ(m1.episodes()[i].totals, m2.episodes()[i].totals);
  ASSERT_EQ(m1.ledger().size(), m2.ledger().size());
  for (std::size_t i = 0; i < m1.ledger().size(); ++i) {
    // The whole row (the direct path counts the trip's steps on its own).
    std::string r1, r2;
    append_ledger_csv_row(r1, m1.ledger()[i]);
    append_ledger_csv_row(r2, m2.ledger()[i]);
    EXPECT_EQ(r1, r2);
  }
}

class TrainInterleaved : public ::testing::TestWithParam<std::size_t> {};

TEST_P(TrainInterleaved, EqualsTrainingOneByOne) {
  // Five learners with their own seeds, settings and callbacks (one stops early), trained
  // interleaved (GetParam() lanes: 1 = one after another, 2 = lanes taken over by the next
  // job, 5 = all at once) and one by one.
  constexpr int kJobs = 5;
  std::vector<TaxiEnv> envs(kJobs);
  std::vector<TaxiEnv> alone_envs(kJobs);
  const ActionMasks masks = gym_masks(envs[0].model());
  std::vector<SarsaAgent> agents;
  std::vector<SarsaAgent> alone;
  std::vector<TrainJob<TaxiEnv, SarsaAgent>> jobs(kJobs);
  std::vector<std::vector<EpisodeRecord>> recs(kJobs);
  std::vector<std::vector<EpisodeRecord>> alone_recs(kJobs);
  agents.reserve(kJobs);
  alone.reserve(kJobs);
  for (int i = 0; i < kJobs; ++i) {
    AgentConfig c = base_case().agent;
    c.epsilon = Schedule::exponential(0.2 + 0.1 * i, 0.99);
    c.lambda = i == 3 ? 0.5 : 0.0;  // one on the general path
    agents.emplace_back(500, 6, c, masks, masks, 0);
    alone.emplace_back(500, 6, c, masks, masks, 0);
    jobs[i].env = &envs[i];
    jobs[i].agent = &agents[i];
    jobs[i].options.episodes = 100 + 40 * i;
    jobs[i].options.env_seed = Seed(static_cast<std::uint64_t>(i));
    jobs[i].options.agent_seed = 100 + i;
    jobs[i].options.max_steps = i == 2 ? 25 : 0;
    jobs[i].callback = [&recs, i](const EpisodeRecord& r) {
      recs[i].push_back(r);
      return i != 1 || r.episode < 30;
    };
  }
  train_interleaved(std::span(jobs), GetParam());
  for (int i = 0; i < kJobs; ++i) {
    SCOPED_TRACE(i);
    const TrainSummary s = train(alone_envs[i], alone[i], jobs[i].options, [&](const EpisodeRecord& r) {
      alone_recs[i].push_back(r);
      return i != 1 || r.episode < 30;
    });
    EXPECT_EQ(jobs[i].summary.steps, s.steps);
    EXPECT_EQ(jobs[i].summary.episodes, s.episodes);
    EXPECT_EQ(jobs[i].summary.stopped, s.stopped);
    expect_same_records(recs[i], alone_recs[i]);
    EXPECT_TRUE(agents[i].q() == alone[i].q());
    EXPECT_EQ(envs[i].rng().get_state(), alone_envs[i].rng().get_state());
    EXPECT_EQ(agents[i].rng().get_state(), alone[i].rng().get_state());
    EXPECT_EQ(envs[i].state(), alone_envs[i].state());
  }
  EXPECT_EQ(recs[1].size(), 31U);
  EXPECT_FALSE(agents[0].q() == agents[4].q());
}

INSTANTIATE_TEST_SUITE_P(Lanes, TrainInterleaved, ::testing::Values(std::size_t{1}, std::size_t{2}, std::size_t{5}));

}  // namespace
}  // namespace smarttaxi
