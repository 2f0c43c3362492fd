// The argmax-safe views of a Q-table (what q_table.csv and solve --q-out hold): the plain
// lowest-index argmax over all actions of each row is the greedy policy under the exploit mask
// (exploit_view) or the planner's policy (planner_view), and the CSV reader accepts -inf exactly
// where the mask says.
#include <cmath>
#include <cstdint>
#include <limits>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "smarttaxi/agents/masks.hpp"
#include "smarttaxi/agents/planning.hpp"
#include "smarttaxi/agents/qtable.hpp"
#include "smarttaxi/binfile.hpp"
#include "smarttaxi/env.hpp"
#include "smarttaxi/error.hpp"
#include "smarttaxi/weather.hpp"
#include "support/error_of.hpp"

namespace smarttaxi {
namespace {

constexpr double kNegInf = -std::numeric_limits<double>::infinity();

/// The plain lowest-index argmax over all actions of each row (NumPy's np.argmax on the view).
Policy plain_argmax(const QTable& q) {
  Policy pi(q.num_states());
  for (std::uint32_t s = 0; s < q.num_states(); ++s) {
    std::uint32_t best = 0;
    for (std::uint32_t a = 1; a < q.num_actions(); ++a) {
      if (q(s, a) > q(s, best)) best = a;
    }
    pi[s] = best;
  }
  return pi;
}

TEST(ExploitView, MaskedActionsAreMinusInfinityAndTheRestIsUntouched) {
  QTable q(3, 6, 20.0);  // Q0 = 20 left on the actions the agent never updated
  q(0, 1) = 7.5;
  q(1, 0) = -3.0;
  q(1, 4) = -0.0;
  q(2, 0) = 3.0;
  const ActionMasks exploit = {0b000010, 0b010001, 0b111111};
  const QTable v = exploit_view(q, exploit);
  for (std::uint32_t s = 0; s < 3; ++s) {
    for (std::uint32_t a = 0; a < 6; ++a) {
      if (((exploit[s] >> a) & 1U) != 0) {
        EXPECT_EQ(std::signbit(v(s, a)), std::signbit(q(s, a)));
        EXPECT_EQ(v(s, a), q(s, a)) << s << "," << a;
      } else {
        EXPECT_EQ(v(s, a), kNegInf) << s << "," << a;
      }
    }
  }
  // The raw table's argmax picks an unmasked Q0; the view's is the greedy policy.
  EXPECT_EQ(plain_argmax(q), (Policy{0, 1, 1}));
  EXPECT_EQ(plain_argmax(v), (Policy{1, 4, 1}));
  EXPECT_EQ(plain_argmax(v), greedy_policy(q, exploit));
}

TEST(ExploitView, AllActionsOrNoMasksGiveTheTableItself) {
  QTable q(2, 6);
  q(1, 3) = -2.5;
  EXPECT_EQ(exploit_view(q, {}), q);
  EXPECT_EQ(exploit_view(q, {0x3F, 0x3F}), q);
}

TEST(ExploitView, PlainArgmaxIsTheGreedyPolicyForEveryMaskTiesAndSignedZeros) {
  FastRng rng(13);
  const double vals[] = {-1.0, 0.0, -0.0, 2.0, 2.0, 20.0, -10.0};
  QTable q(4000, 6);
  ActionMasks exploit(q.num_states());
  for (std::uint32_t s = 0; s < q.num_states(); ++s) {
    for (std::uint32_t a = 0; a < 6; ++a) q(s, a) = vals[rng.below(7)];
    exploit[s] = static_cast<std::uint8_t>(1 + rng.below(63));  // every non-empty mask
  }
  EXPECT_EQ(plain_argmax(exploit_view(q, exploit)), greedy_policy(q, exploit));
  // The library's own argmax over all actions agrees (the agents' tournament with -inf entries).
  EXPECT_EQ(greedy_policy(exploit_view(q, exploit)), greedy_policy(q, exploit));
}

TEST(ExploitView, GymAndStudyMasksOfTaxi) {
  const TaxiEnv env;
  QTable q(500, 6, 20.0);
  FastRng rng(5);
  for (double& x : q.values()) {
    if (rng.below(3) != 0) x = static_cast<double>(rng.below(40)) / 4.0 - 5.0;
  }
  for (const ActionMasks& m : {gym_masks(env.model()), study_allowed_masks(env.model())}) {
    const QTable v = exploit_view(q, m);
    EXPECT_EQ(plain_argmax(v), greedy_policy(q, m));
    for (std::uint32_t s = 0; s < 500; ++s) EXPECT_TRUE(std::isfinite(v.row(s)[v.argmax(s)]));
  }
}

TEST(ExploitView, BadMasksAreRefused) {
  const QTable q(2, 6);
  EXPECT_THROW((void)exploit_view(q, {0x3F}), Error);        // wrong size
  EXPECT_THROW((void)exploit_view(q, {0x3F, 0x00}), Error);  // an empty mask: no greedy action
  EXPECT_THROW((void)exploit_view(q, {0x3F, 0x40}), Error);  // an action that does not exist
}

TEST(PlannerView, PlainArgmaxIsThePlannersPolicyOnEveryEnv) {
  // The weather env has rows whose two optimal actions differ by a rounding error (1 ulp): the
  // planner's policy takes the lower one, the raw Q*'s argmax the larger one.
  const WeatherEnv weather;
  const TaxiEnv rainy(TaxiConfig{.version = TaxiVersion::v4, .is_rainy = true});
  const TaxiEnv v3;
  int rows_with_rounding_ties = 0;
  for (const TabularMdp* mdp : {&v3.mdp(), &rainy.mdp(), &weather.mdp()}) {
    const PlanningResult p = value_iteration(*mdp);
    const QTable v = planner_view(p.q, p.optimal_actions);
    EXPECT_EQ(plain_argmax(v), p.policy);
    for (std::uint32_t s = 0; s < p.q.num_states(); ++s) {
      for (std::uint32_t a = 0; a < 6; ++a) {
        if (((p.optimal_actions[s] >> a) & 1U) != 0) {
          EXPECT_EQ(v(s, a), p.q.max(s));
          EXPECT_LE(std::fabs(v(s, a) - p.q(s, a)), 1e-9);
        } else {
          EXPECT_EQ(v(s, a), p.q(s, a));
        }
      }
      rows_with_rounding_ties += plain_argmax(p.q)[s] != p.policy[s] ? 1 : 0;
    }
  }
  EXPECT_GT(rows_with_rounding_ties, 0) << "no row shows why the view is needed";
  EXPECT_THROW((void)planner_view(QTable(2, 6), {}), Error);
}

// ---- q_table.csv read back ------------------------------------------------------------------

TEST(QTableCsv, AViewRoundTripsWithMinusInfinityExactlyOutsideTheMask) {
  QTable q(3, 6, 20.0);
  q(0, 1) = 0.1;
  q(2, 5) = -0.0;
  const ActionMasks exploit = {0b000010, 0b110011, 0b100000};
  const QTable v = exploit_view(q, exploit);
  const std::string csv = encode_qtable_csv(3, 6, v.values());
  EXPECT_EQ(csv.substr(0, csv.find('\n', csv.find('\n') + 1) + 1), "s,q0,q1,q2,q3,q4,q5\n0,-inf,0.1,-inf,-inf,-inf,-inf\n");
  const std::vector<double> back = decode_qtable_csv(csv, "q_table.csv", 3, 6, exploit);
  ASSERT_EQ(back.size(), v.values().size());
  for (std::size_t i = 0; i < back.size(); ++i) {
    EXPECT_EQ(back[i], v.values()[i]) << i;
    EXPECT_EQ(std::signbit(back[i]), std::signbit(v.values()[i])) << i;
  }
  // A file written before the view (Q0 where the mask says -inf) is still read.
  EXPECT_EQ(decode_qtable_csv(encode_qtable_csv(3, 6, q.values()), "q_table.csv", 3, 6, exploit), q.values());
}

TEST(QTableCsv, MinusInfinityWhereTheMaskAllowsTheActionIsRefusedWithOneLine) {
  const std::string header = "s,q0,q1,q2,q3,q4,q5\n";
  const ActionMasks exploit = {0x3F, 0b000011};
  // State 1 allows actions 0 and 1: -inf in q1 is refused, naming the line, state and action.
  const std::string bad = header + "0,1,2,3,4,5,6\n1,0.5,-inf,-inf,-inf,-inf,-inf\n";
  const std::string msg = test::error_of([&] { (void)decode_qtable_csv(bad, "q_table.csv", 2, 6, exploit); });
  EXPECT_NE(msg.find("q_table.csv: line 3"), std::string::npos) << msg;
  EXPECT_NE(msg.find("action 1 of state 1"), std::string::npos) << msg;
  EXPECT_NE(msg.find("exploit mask allows"), std::string::npos) << msg;
  EXPECT_EQ(msg.find('\n'), std::string::npos) << msg;
  // State 0 allows everything.
  EXPECT_THROW((void)decode_qtable_csv(header + "0,-inf,2,3,4,5,6\n1,0,1,-inf,-inf,-inf,-inf\n", "q", 2, 6, exploit),
               Error);
  EXPECT_NO_THROW((void)decode_qtable_csv(header + "0,1,2,3,4,5,6\n1,0,1,-inf,-inf,-inf,-inf\n", "q", 2, 6, exploit));
  // Where the mask does exclude the action, NaN and +inf are still refused; without a mask, -inf too.
  for (const char* v : {"nan", "inf", "infinity"}) {
    const std::string csv = header + "0,1,2,3,4,5,6\n1,0,1," + v + ",-inf,-inf,-inf\n";
    const std::string m = test::error_of([&] { (void)decode_qtable_csv(csv, "q_table.csv", 2, 6, exploit); });
    EXPECT_NE(m.find("non-finite value"), std::string::npos) << v << ": " << m;
  }
  const std::string viewed = header + "0,1,2,3,4,5,6\n1,0,1,-inf,-inf,-inf,-inf\n";
  EXPECT_NE(test::error_of([&] { (void)decode_qtable_csv(viewed, "q_table.csv", 2, 6); }).find("non-finite value '-inf'"),
            std::string::npos);
  // A mask for another table size is a caller's error, said as one line.
  EXPECT_NE(test::error_of([&] { (void)decode_qtable_csv(viewed, "q_table.csv", 2, 6, {0x3F}); }).find("exploit mask"),
            std::string::npos);
}

}  // namespace
}  // namespace smarttaxi
