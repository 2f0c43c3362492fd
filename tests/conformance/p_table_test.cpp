// The transition tables of the library equal Gymnasium's P, entry for entry and in list order:
// P_default and P_rainy of Taxi-v3 (Gymnasium 1.2.3) and Taxi-v4 (Gymnasium main).
#include <gtest/gtest.h>

#include <cmath>
#include <map>
#include <ostream>
#include <string>
#include <vector>

#include "smarttaxi/format.hpp"
#include "smarttaxi/taxi.hpp"
#include "support/csv.hpp"

namespace smarttaxi::test {
namespace {

struct TableCase {
  const char* name;
  const char* file;
  TaxiVersion version;
  bool rainy;
};

void PrintTo(const TableCase& c, std::ostream* os) { *os << c.name; }

class PTableTest : public ::testing::TestWithParam<TableCase> {};

TEST_P(PTableTest, EveryEntryInOrder) {
  const TableCase& c = GetParam();
  TaxiConfig config;
  config.version = c.version;
  config.is_rainy = c.rainy;
  const TaxiModel model(config);
  const TabularMdp& m = model.mdp();
  const CsvFile file(gymnasium_data(c.file), kPTableHeader);

  ASSERT_EQ(m.num_states, 500U);
  ASSERT_EQ(m.num_actions, 6U);
  ASSERT_EQ(m.outcomes.size(), file.size()) << "entry count";
  std::size_t row = 0;
  int failures = 0;
  for (std::uint32_t s = 0; s < 500; ++s) {
    for (std::uint32_t a = 0; a < 6; ++a) {
      const auto outs = m.at(s, a);
      double running = 0;
      for (std::size_t k = 0; k < outs.size(); ++k, ++row) {
        ASSERT_LT(row, file.size());
        const CsvRow& r = file[row];
        const Outcome& o = outs[k];
        running += o.prob;
        const bool ok = r.integer(0) == s && r.integer(1) == a && r.number(2) == o.prob &&
                        r[2] == python_float_repr(o.prob) && r.integer(3) == o.next &&
                        static_cast<double>(r.integer(4)) == o.reward && r[4] == number_repr(o.reward) &&
                        r.flag(5) == o.terminated && o.cum == running;
        if (!ok) {
          ADD_FAILURE() << c.file << ":" << r.line_no << ": expected '" << r.line << "', library has s=" << s
                        << " a=" << a << " entry " << k << ": " << python_float_repr(o.prob) << "," << o.next
                        << "," << o.reward << "," << o.terminated << " (cum " << o.cum << ")";
          if (++failures >= 10) return;
        }
      }
      // The next file row (if any) must start a later pair: the pair has no further entries.
      if (row < file.size()) {
        ASSERT_NE(std::make_pair(file[row].integer(0), file[row].integer(1)),
                  std::make_pair(static_cast<long long>(s), static_cast<long long>(a)))
            << c.file << ":" << file[row].line_no << ": Gymnasium has more entries for this pair";
      }
    }
  }
  EXPECT_EQ(row, file.size());
}

INSTANTIATE_TEST_SUITE_P(Gymnasium, PTableTest,
                         ::testing::Values(TableCase{"v3_default", "P_default.csv", TaxiVersion::v3, false},
                                           TableCase{"v3_rainy", "P_rainy.csv", TaxiVersion::v3, true},
                                           TableCase{"v4_default", "taxi_v4/P_default.csv", TaxiVersion::v4, false},
                                           TableCase{"v4_rainy", "taxi_v4/P_rainy.csv", TaxiVersion::v4, true}),
                         [](const auto& p) { return std::string(p.param.name); });

// Outcome distribution of a pair: total probability per (next, reward, terminated).
std::map<std::tuple<std::uint32_t, double, bool>, double> distribution(std::span<const Outcome> outs) {
  std::map<std::tuple<std::uint32_t, double, bool>, double> d;
  for (const Outcome& o : outs) d[{o.next, o.reward, o.terminated}] += o.prob;
  return d;
}

bool same_distribution(std::span<const Outcome> x, std::span<const Outcome> y) {
  const auto dx = distribution(x), dy = distribution(y);
  if (dx.size() != dy.size()) return false;
  for (auto ix = dx.begin(), iy = dy.begin(); ix != dx.end(); ++ix, ++iy) {
    if (ix->first != iy->first || std::fabs(ix->second - iy->second) > 1e-12) return false;
  }
  return true;
}

// TAXI_SEMANTICS.md: "440 of the 3000 (s,a) pairs have a different outcome distribution than v3".
TEST(PTable, RainyV3AndV4DifferIn440Pairs) {
  TaxiConfig c3;
  c3.is_rainy = true;
  TaxiConfig c4 = c3;
  c4.version = TaxiVersion::v4;
  const TaxiModel v3(c3), v4(c4);
  int differing = 0;
  for (std::uint32_t s = 0; s < 500; ++s) {
    for (std::uint32_t a = 0; a < 6; ++a) {
      if (!same_distribution(v3.mdp().at(s, a), v4.mdp().at(s, a))) {
        ++differing;
        EXPECT_LT(a, 4U) << "only moves differ (s=" << s << ")";
      }
    }
  }
  EXPECT_EQ(differing, 440);
}

TEST(PTable, DefaultTablesOfV3AndV4AreIdentical) {
  TaxiConfig c4;
  c4.version = TaxiVersion::v4;
  const TaxiModel v3(TaxiConfig{}), v4(c4);
  ASSERT_EQ(v3.mdp().outcomes.size(), v4.mdp().outcomes.size());
  for (std::size_t i = 0; i < v3.mdp().outcomes.size(); ++i) {
    const Outcome &x = v3.mdp().outcomes[i], &y = v4.mdp().outcomes[i];
    EXPECT_TRUE(x.prob == y.prob && x.next == y.next && x.reward == y.reward && x.terminated == y.terminated) << i;
  }
  EXPECT_EQ(read_file_bytes(gymnasium_data("P_default.csv")), read_file_bytes(gymnasium_data("taxi_v4/P_default.csv")));
}

// optimal_default.csv (exact undiscounted value iteration on P_default) is consistent with the
// library's default table: Bellman optimality, the optimal action set, the lowest-index greedy
// action and the episode length under it.
TEST(PTable, OptimalDefaultValuesSatisfyBellmanOnTheLibraryTable) {
  const TaxiModel model(TaxiConfig{});
  const TabularMdp& m = model.mdp();
  const CsvFile file(gymnasium_data("optimal_default.csv"), {"s", "v_star", "steps", "greedy_action", "optimal_actions"});
  ASSERT_EQ(file.size(), 500U);
  std::vector<double> v(500);
  std::vector<std::uint32_t> greedy(500);
  for (std::size_t i = 0; i < 500; ++i) {
    ASSERT_EQ(file[i].integer(0), static_cast<long long>(i));
    v[i] = file[i].number(1);
    greedy[i] = static_cast<std::uint32_t>(file[i].integer(3));
  }
  for (std::uint32_t s = 0; s < 500; ++s) {
    double best = -1e300;
    std::vector<double> q(6);
    for (std::uint32_t a = 0; a < 6; ++a) {
      ASSERT_EQ(m.at(s, a).size(), 1U);
      const Outcome& o = m.at(s, a)[0];
      q[a] = o.reward + (o.terminated ? 0.0 : v[o.next]);
      best = std::max(best, q[a]);
    }
    EXPECT_EQ(best, v[s]) << "s=" << s;
    std::string mask(6, '0');
    for (std::uint32_t a = 0; a < 6; ++a) mask[a] = q[a] == best ? '1' : '0';
    EXPECT_EQ(mask, file[s][4]) << "s=" << s;
    EXPECT_EQ(static_cast<std::size_t>(greedy[s]), mask.find('1')) << "s=" << s;
    // Episode length following greedy_action.
    std::uint32_t x = s;
    long long steps = 0;
    while (steps < 1000) {
      const Outcome& o = m.at(x, greedy[x])[0];
      ++steps;
      x = o.next;
      if (o.terminated) break;
    }
    EXPECT_EQ(steps, file[s].integer(2)) << "s=" << s;
  }
}

}  // namespace
}  // namespace smarttaxi::test
