// The fare and weather commands as a user runs them: a missing --config file, and the JSON lines
// of `bench weather` (tiny budget: the figures are not checked here, only their shape and the
// identities that hold for any budget).
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

namespace smarttaxi {
namespace {

struct CliRun {
  int status = -1;
  std::string out, err;
};

std::string slurp(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::ostringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

CliRun run_cli(const std::string& args) {
  std::string dir = (std::filesystem::temp_directory_path() / "smarttaxi-fare-cli-XXXXXX").string();
  if (mkdtemp(dir.data()) == nullptr) throw std::runtime_error("mkdtemp failed");
  const std::string cmd = "'" + std::string(SMARTTAXI_CLI) + "' " + args + " < /dev/null > '" + dir + "/out' 2> '" +
                          dir + "/err'";
  const int raw = std::system(cmd.c_str());
  CliRun r;
  r.status = WIFEXITED(raw) ? WEXITSTATUS(raw) : -1;
  r.out = slurp(dir + "/out");
  r.err = slurp(dir + "/err");
  std::filesystem::remove_all(dir);
  return r;
}

std::vector<std::string> lines(const std::string& text) {
  std::vector<std::string> out;
  std::istringstream in(text);
  for (std::string l; std::getline(in, l);) out.push_back(l);
  return out;
}

TEST(FareCli, MissingConfigFileIsOneLineAndExitStatus1) {
  for (const char* cmd : {"table --weather", "rollout --weather", "fare --cells 3 --steps 4", "bench weather"}) {
    const CliRun r = run_cli(std::string(cmd) + " --config /nonexistent/smart-taxi.toml");
    EXPECT_EQ(r.status, 1) << cmd;
    EXPECT_EQ(r.err, "smart-taxi: error: config file '/nonexistent/smart-taxi.toml' does not exist\n") << cmd;
    EXPECT_TRUE(r.out.empty()) << cmd;
  }
}

TEST(FareCli, BenchWeatherJsonIsOneObjectPerLine) {
  const CliRun r = run_cli("bench weather --seeds 2 --episodes 200 --sample-episodes 100 --threads 2 --json");
  ASSERT_EQ(r.status, 0) << r.err;
  std::map<std::string, std::vector<nlohmann::json>> rows;
  for (const std::string& l : lines(r.out)) {
    const nlohmann::json j = nlohmann::json::parse(l);  // throws (and fails) on a non-JSON line
    rows[j.at("row").get<std::string>()].push_back(j);
  }
  ASSERT_EQ(rows["env"].size(), 1U);
  EXPECT_EQ(rows["env"][0]["states"], 1500);
  EXPECT_EQ(rows["env"][0]["closed"]["snowy"], "2,1");
  EXPECT_EQ(rows["env"][0]["episodes"], 200);
  ASSERT_EQ(rows["policy"].size(), 2U);  // the optimum and the blind policy search
  EXPECT_EQ(rows["policy"][0]["policy"], "optimal");
  EXPECT_EQ(rows["policy"][0]["fraction_of_optimum"], 1.0);
  const double opt = rows["policy"][0]["return"].get<double>();
  // No blind policy beats the optimum of the full MDP.
  EXPECT_LE(rows["policy"][1]["return"].get<double>(), opt + 1e-9);
  ASSERT_EQ(rows["seed"].size(), 4U);  // 2 seeds x (aware, blind)
  for (const nlohmann::json& j : rows["seed"]) {
    EXPECT_LE(j["return"].get<double>(), opt + 1e-9);
    EXPECT_NEAR(j["fraction_of_optimum"].get<double>(), j["return"].get<double>() / opt, 1e-12);
    for (const char* w : {"sunny", "rainy", "snowy"}) EXPECT_TRUE(j["return_by_weather"].contains(w));
  }
  ASSERT_EQ(rows["median"].size(), 2U);
  EXPECT_EQ(rows["median"][0]["per_seed_return"].size(), 2U);
  ASSERT_EQ(rows["value_of_weather"].size(), 1U);
  const double learnt = rows["median"][0]["return_median"].get<double>() - rows["median"][1]["return_median"].get<double>();
  EXPECT_NEAR(rows["value_of_weather"][0]["learnt_return"].get<double>(), learnt, 1e-12);
  EXPECT_EQ(rows["sampled"].size(), 3U);
}

TEST(FareCli, BenchWeatherDoesNotDependOnThreads) {
  const std::string args = "bench weather --seeds 2 --episodes 100 --sample-episodes 0 --json --threads ";
  const CliRun one = run_cli(args + "1");
  const CliRun two = run_cli(args + "2");
  ASSERT_EQ(one.status, 0) << one.err;
  ASSERT_EQ(two.status, 0) << two.err;
  auto strip = [](const std::string& text) {  // drop the timing fields
    std::string out;
    for (const std::string& l : lines(text)) {
      nlohmann::json j = nlohmann::json::parse(l);
      for (const char* k : {"train_seconds", "train_seconds_aware", "train_seconds_blind", "wall_seconds"}) j.erase(k);
      out += j.dump() + "\n";
    }
    return out;
  };
  EXPECT_EQ(strip(one.out), strip(two.out));
}

}  // namespace
}  // namespace smarttaxi
