// q_table.csv and policy.csv of a run folder, read as a user reads them: for every preset (paper
// and tuned, of every learning algorithm, on Taxi-v3; the stochastic tuned presets on rainy
// Taxi-v4; the weather envs and the study's exploit mask), the plain lowest-index argmax of each
// row of q_table.csv over all six columns is a policy whose exact evaluation is the one
// `smart-taxi eval` reports, and policy.csv holds it row for row.
#include <gtest/gtest.h>

#include <bit>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <limits>
#include <ostream>
#include <string>
#include <vector>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "smarttaxi/agents/masks.hpp"
#include "smarttaxi/assess.hpp"
#include "smarttaxi/run_config_read.hpp"
#include "smarttaxi/run_folder.hpp"
#include "smarttaxi/session.hpp"
#include "support/cli.hpp"
#include "support/csv.hpp"
#include "support/scratch.hpp"

namespace smarttaxi::test {
namespace {

namespace fs = std::filesystem;

CliResult run_cli(const std::string& args, const fs::path& scratch) {
  return run_cli_redirected(args, "/dev/null", (scratch / "stdout").string(), (scratch / "stderr").string());
}

std::string quoted(const fs::path& p) { return "'" + p.string() + "'"; }

const std::vector<std::string> kQHeader = {"s", "q0", "q1", "q2", "q3", "q4", "q5"};

/// q_table.csv as text: every value, and the plain lowest-index argmax of each row over all six
/// columns (np.argmax(q[s])).
struct CsvQ {
  std::vector<std::vector<double>> rows;
  Policy argmax;
};
CsvQ read_q_csv(const fs::path& path) {
  const CsvFile f(path.string(), kQHeader);
  CsvQ q;
  for (const CsvRow& r : f) {
    EXPECT_EQ(r.integer(0), static_cast<long long>(q.rows.size())) << r.line;
    std::vector<double> row;
    for (std::size_t a = 1; a <= 6; ++a) row.push_back(r.number(a));  // from_chars reads "-inf"
    std::uint32_t best = 0;
    for (std::uint32_t a = 1; a < 6; ++a) {
      if (row[a] > row[best]) best = a;
    }
    q.rows.push_back(std::move(row));
    q.argmax.push_back(best);
  }
  return q;
}

Policy read_policy_csv(const fs::path& path) {
  const CsvFile f(path.string(), {"s", "action"});
  Policy pi;
  for (const CsvRow& r : f) {
    EXPECT_EQ(r.integer(0), static_cast<long long>(pi.size())) << r.line;
    pi.push_back(static_cast<std::uint32_t>(r.integer(1)));
  }
  return pi;
}

RunConfig run_config(const fs::path& dir) {
  RunConfig c;
  load_complete_toml(c, (dir / "config.toml").string());
  return c;
}

/// summary.json's exact_evaluation without the sampled estimate (eval samples on its own).
nlohmann::json exact_without_sampled(nlohmann::json ex) {
  for (const char* k : {"sampled_mean_return", "sampled_ci95_half_width", "sampled_episodes"}) ex.erase(k);
  return ex;
}

struct PresetCase {
  std::string name;
  std::string args;  ///< train flags beyond the common ones
};

// gtest prints the case by its name, not its bytes.
void PrintTo(const PresetCase& c, std::ostream* os) { *os << c.name; }

std::vector<PresetCase> preset_cases() {
  std::vector<PresetCase> out;
  for (const char* algo : {"sarsa", "expected-sarsa", "q-learning", "double-q", "dyna-q", "prioritized-sweeping", "random"}) {
    out.push_back({std::string("paper_") + algo, std::string("--algo ") + algo + " --preset paper"});
    out.push_back({std::string("tuned_") + algo, std::string("--algo ") + algo + " --preset tuned"});
    // The stochastic tuned presets (counts models, other ε and Q0), briefly.
    out.push_back({std::string("tuned_rainy_") + algo,
                   std::string("--algo ") + algo + " --preset tuned --version v4 --rainy --episodes 300"});
  }
  // The weather env's 1,500 observations (the mask repeated per weather), the weather-blind
  // env, and the study's exploit mask (rows with one allowed action).
  out.push_back({"tuned_weather_q-learning", "--algo q-learning --weather --episodes 300"});
  out.push_back({"tuned_weather_blind_dyna-q", "--algo dyna-q --weather-blind --episodes 100"});
  out.push_back({"paper_sarsa_exploit_study", "--algo sarsa --preset paper --exploit study"});
  return out;
}

class PresetQTableFiles : public ::testing::TestWithParam<PresetCase> {};

TEST_P(PresetQTableFiles, PlainArgmaxOfQTableCsvIsEvalsPolicyAndPolicyCsv) {
  const ScratchDir scratch("smarttaxi-qtable-files");
  const fs::path dir = scratch.path() / "run";
  // No checkpoints: the budget of the tuned q-learning preset is 10,000 episodes.
  const CliResult r = run_cli("train " + GetParam().args + " --seed 3 --no-db --no-plots -q --checkpoint-every 0 --out " +
                                  quoted(dir),
                              scratch.path());
  ASSERT_EQ(r.status, 0) << r.err;
  const RunConfig c = run_config(dir);
  const TrainingSession fresh(c);  // the env's table and the run's exploit masks
  const std::uint32_t S = fresh.num_states();

  const CsvQ q = read_q_csv(dir / "q_table.csv");
  ASSERT_EQ(q.rows.size(), S);
  // -inf exactly outside the exploit mask, finite inside it.
  const ActionMasks exploit = resolve_masks(fresh.exploit_masks(), S, 6);  // empty = all actions
  int masked = 0;
  for (std::uint32_t s = 0; s < S; ++s) {
    for (std::uint32_t a = 0; a < 6; ++a) {
      const double x = q.rows[s][a];
      if (((exploit[s] >> a) & 1U) != 0) {
        ASSERT_TRUE(std::isfinite(x)) << "state " << s << " action " << a;
      } else {
        ASSERT_EQ(x, -std::numeric_limits<double>::infinity()) << "state " << s << " action " << a;
        ++masked;
      }
    }
  }
  if (c.agent.exploit != MaskKind::all) {
    EXPECT_GT(masked, 0);
  }

  // The plain argmax, evaluated exactly by the library, is what eval reports.
  const Assessment mine = assess_policy(c, fresh.mdp(), q.argmax, 0);
  const CliResult e = run_cli("eval " + quoted(dir) + " --json --episodes 1", scratch.path());
  ASSERT_EQ(e.status, 0) << e.err;
  const nlohmann::json eval_exact = nlohmann::json::parse(e.out).at("exact_evaluation");
  EXPECT_EQ(nlohmann::json::parse(exact_evaluation_json(mine)), eval_exact) << eval_exact.dump();
  const nlohmann::json summary = nlohmann::json::parse(read_file_bytes((dir / "summary.json").string()));
  EXPECT_EQ(exact_without_sampled(summary.at("exact_evaluation")), eval_exact);

  // policy.csv is that policy, row for row.
  EXPECT_EQ(read_policy_csv(dir / "policy.csv"), q.argmax);

  // q_table.npy is the same table bit for bit, as NumPy's format 1.0 (python/tests checks that
  // np.load reads it): magic, version 1.0, a header padded to 64 bytes naming '<f8', C order
  // and the shape, then the S × 6 doubles.
  const std::string npy = read_file_bytes((dir / "q_table.npy").string());
  ASSERT_GT(npy.size(), 10U);
  EXPECT_EQ(npy.substr(0, 8), std::string("\x93NUMPY\x01\x00", 8));
  const std::size_t header = static_cast<unsigned char>(npy[8]) | (static_cast<std::size_t>(static_cast<unsigned char>(npy[9])) << 8);
  EXPECT_EQ((10 + header) % 64, 0U);
  const std::string dict = npy.substr(10, header);
  EXPECT_EQ(dict.rfind(fmt::format("{{'descr': '<f8', 'fortran_order': False, 'shape': ({}, 6), }}", S), 0), 0U) << dict;
  EXPECT_EQ(dict.back(), '\n');
  ASSERT_EQ(npy.size(), 10 + header + static_cast<std::size_t>(S) * 6 * sizeof(double));
  for (std::uint32_t s = 0; s < S; ++s) {
    for (std::uint32_t a = 0; a < 6; ++a) {
      double x = 0;
      std::memcpy(&x, npy.data() + 10 + header + (static_cast<std::size_t>(s) * 6 + a) * sizeof(double), sizeof x);
      ASSERT_EQ(std::bit_cast<std::uint64_t>(x), std::bit_cast<std::uint64_t>(q.rows[s][a])) << "state " << s << " action " << a;
    }
  }
}

INSTANTIATE_TEST_SUITE_P(EveryPreset, PresetQTableFiles, ::testing::ValuesIn(preset_cases()),
                         [](const ::testing::TestParamInfo<PresetCase>& i) {
                           std::string n = i.param.name;
                           for (char& ch : n) ch = ch == '-' ? '_' : ch;
                           return n;
                         });

TEST(QTableFiles, PlainArgmaxOfTheDynaQExampleIsExactlyOptimal) {
  // The example of issue 13: a gym exploit mask left Q0 = 20 on the masked actions of
  // q_table.csv, and their np.argmax drove a policy of mean return -488 from the 300 starts while
  // the run's greedy policy was exactly optimal (7.93).
  const ScratchDir scratch("smarttaxi-qtable-files");
  const fs::path dir = scratch.path() / "run";
  const CliResult r = run_cli("train --algo dyna-q --planning-steps 50 --episodes 1000 --seed 7 --no-db --no-plots -q "
                              "--checkpoint-every 0 --out " + quoted(dir),
                              scratch.path());
  ASSERT_EQ(r.status, 0) << r.err;
  const RunConfig c = run_config(dir);
  const TrainingSession fresh(c);
  const Assessment a = assess_policy(c, fresh.mdp(), read_q_csv(dir / "q_table.csv").argmax, 0);
  EXPECT_TRUE(a.optimal()) << "mean return " << a.exact_return;
  EXPECT_EQ(a.num_optimal, 300U);
  EXPECT_EQ(a.exact_return, a.optimum);
}

TEST(QTableFiles, SolvesQStarCsvHasThePolicyFilesArgmax) {
  // On the weather env two optimal actions of some rows differ by a rounding error: the written
  // Q* ties them, so its plain argmax is the --out policy (the lowest-index optimal action).
  const ScratchDir scratch("smarttaxi-qtable-files");
  const CliResult r = run_cli("solve --weather --out " + quoted(scratch.path() / "policy.csv") + " --q-out " +
                                  quoted(scratch.path() / "q.csv"),
                              scratch.path());
  ASSERT_EQ(r.status, 0) << r.err;
  const CsvQ q = read_q_csv(scratch.path() / "q.csv");
  const CsvFile pol((scratch.path() / "policy.csv").string(),
                    {"s", "action", "v", "row", "col", "passenger", "destination", "weather"});
  ASSERT_EQ(pol.size(), q.argmax.size());
  for (std::size_t s = 0; s < pol.size(); ++s) {
    EXPECT_EQ(pol[s].integer(1), static_cast<long long>(q.argmax[s])) << "state " << s;
  }
}

}  // namespace
}  // namespace smarttaxi::test
