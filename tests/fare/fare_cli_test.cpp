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

// The lines "  label   value   detail" of `smart-taxi fare` by label: value and the detail.
std::map<std::string, std::pair<std::string, std::string>> fare_lines(const std::string& out) {
  std::map<std::string, std::pair<std::string, std::string>> m;
  for (const std::string& l : lines(out)) {
    if (l.rfind("  ", 0) != 0) continue;
    const std::size_t end = l.find("  ", 2);
    if (end == std::string::npos) continue;
    const std::string label = l.substr(2, end - 2);
    std::istringstream rest(l.substr(end));
    std::string value;
    rest >> value;
    std::string detail;
    std::getline(rest, detail);
    const std::size_t b = detail.find_first_not_of(' ');
    m[label] = {value, b == std::string::npos ? "" : detail.substr(b)};
  }
  return m;
}

TEST(FareCli, DocExampleMatchesTheTariffTable) {
  // docs/fares-and-weather.md: 8 cells, 10 steps on board (1 idle minute), rainy:
  // 3.00 + 8·0.70 + 1·0.70 + 1.00 = 10.30; 9 moves at 0.05 = 0.45; net 9.85.
  const CliRun r = run_cli("fare --cells 8 --steps 10 --weather rainy");
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_EQ(lines(r.out).at(0), "trip: 8 cells (1.6 miles), 10 steps on board (1 idle minutes), weather rainy");
  const auto f = fare_lines(r.out);
  EXPECT_EQ(f.at("flag drop").first, "3.00");
  EXPECT_EQ(f.at("distance").first, "5.60");
  EXPECT_EQ(f.at("distance").second, "8 cells x 0.70");
  EXPECT_EQ(f.at("time").first, "0.70");
  EXPECT_EQ(f.at("surcharge").first, "1.00");
  EXPECT_EQ(f.at("tip").first, "0.00");
  EXPECT_EQ(f.at("fare").first, "10.30");
  EXPECT_EQ(f.at("cost").first, "-0.45");
  EXPECT_EQ(f.at("cost").second, "9 moves aboard x 0.05");
  EXPECT_EQ(f.at("net").first, "9.85");
}

TEST(FareCli, TariffFlagsPriceTheTripByHand) {
  // Every tariff flag set: 5 cells, 9 steps on board → 9 − 5 − 1 = 3 idle minutes, snow.
  // flag 2.52 + distance 5·0.40 = 2.00 + time 3·0.30 = 0.90 → metered 5.42; tip 25% of 5.42 =
  // 135.5 cents → 1.36 (halves up); surcharge 1.75 (snowy); fare 5.42 + 1.75 + 1.36 = 8.53;
  // cost 8 moves · 0.10 = 0.80; net 7.73.
  const CliRun r = run_cli(
      "fare --cells 5 --steps 9 --weather snowy --flag-drop 2.52 --per-cell 0.40 --per-idle-step 0.30 "
      "--surcharge-rainy 0.60 --surcharge-snowy 1.75 --tip-share 0.25 --cost-per-move 0.10");
  ASSERT_EQ(r.status, 0) << r.err;
  const auto f = fare_lines(r.out);
  EXPECT_EQ(f.at("flag drop").first, "2.52");
  EXPECT_EQ(f.at("distance").first, "2.00");
  EXPECT_EQ(f.at("distance").second, "5 cells x 0.40");
  EXPECT_EQ(f.at("time").first, "0.90");
  EXPECT_EQ(f.at("time").second, "3 min x 0.30");
  EXPECT_EQ(f.at("surcharge").first, "1.75");
  EXPECT_EQ(f.at("tip").first, "1.36");
  EXPECT_EQ(f.at("tip").second, "25% of 5.42");
  EXPECT_EQ(f.at("fare").first, "8.53");
  EXPECT_EQ(f.at("cost").first, "-0.80");
  EXPECT_EQ(f.at("cost").second, "8 moves aboard x 0.10");
  EXPECT_EQ(f.at("net").first, "7.73");
}

TEST(FareCli, SurchargeFlagsApplyOnlyInTheirWeather) {
  // 2 cells, default steps (3: no idle minute): metered 3.00 + 1.40 = 4.40; cost 2·0.05.
  const std::string base = "fare --cells 2 --surcharge-rainy 0.60 --surcharge-snowy 3.10 --weather ";
  const struct {
    const char* weather;
    const char* surcharge;
    const char* fare;
    const char* net;
  } cases[] = {{"sunny", "0.00", "4.40", "4.30"}, {"rainy", "0.60", "5.00", "4.90"}, {"snowy", "3.10", "7.50", "7.40"}};
  for (const auto& c : cases) {
    const CliRun r = run_cli(base + c.weather);
    ASSERT_EQ(r.status, 0) << r.err;
    const auto f = fare_lines(r.out);
    EXPECT_EQ(f.at("time").first, "0.00") << c.weather;
    EXPECT_EQ(f.at("surcharge").first, c.surcharge) << c.weather;
    EXPECT_EQ(f.at("surcharge").second, c.weather);
    EXPECT_EQ(f.at("fare").first, c.fare) << c.weather;
    EXPECT_EQ(f.at("net").first, c.net) << c.weather;
  }
  // The tariff table's defaults: rainy 1.00, snowy 2.50.
  EXPECT_EQ(fare_lines(run_cli("fare --cells 2 --weather snowy").out).at("surcharge").first, "2.50");
  EXPECT_EQ(fare_lines(run_cli("fare --cells 2 --weather rainy").out).at("fare").first, "5.40");
}

TEST(FareCli, BadTariffFlagIsRefused) {
  const CliRun r = run_cli("fare --cells 2 --tip-share 1.5");
  EXPECT_EQ(r.status, 1);
  EXPECT_NE(r.err.find("--tip-share"), std::string::npos) << r.err;
  EXPECT_TRUE(r.out.empty());
}

// A rate times 10^6 cells overflowed the cents' 64 bits: `fare` printed negative fares, exit 0.
// Every tariff entry is at most $10,000 (kMaxTariffCents), so the largest trip stays exact.
TEST(FareCli, TariffAmountsAreBoundedSoNoFareOverflows) {
  for (const char* flags : {"--per-cell 99999999999.99", "--per-idle-step 90000000000", "--flag-drop 10000.01",
                            "--surcharge-snowy 20000", "--cost-per-move -0.05"}) {
    const CliRun r = run_cli(std::string("fare --cells 1000000 --steps 10000000 --weather snowy ") + flags);
    EXPECT_EQ(r.status, 1) << flags;
    EXPECT_NE(r.err.find("must be in [0, 10000.00] dollars"), std::string::npos) << flags << ": " << r.err;
    EXPECT_TRUE(r.out.empty()) << flags;
  }
  // '' was the default, 0x10 was 16 dollars: a tariff value is a decimal number as typed.
  for (const char* v : {"''", "0x10", "abc", "inf"}) {
    const CliRun bad = run_cli(std::string("fare --cells 3 --flag-drop ") + v);
    EXPECT_EQ(bad.status, 1) << v;
    EXPECT_NE(bad.err.find("--flag-drop: must be a decimal number"), std::string::npos) << v << ": " << bad.err;
  }
  // The largest trip at the largest rates: (10^6 + 9·10^6) · $10,000 metered, doubled by the tip.
  const CliRun r = run_cli("fare --cells 1000000 --steps 10000000 --per-cell 10000 --per-idle-step 10000 "
                           "--flag-drop 10000 --tip-share 1");
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_NE(r.out.find("  fare        200000000000.00\n"), std::string::npos) << r.out;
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
