// `smart-taxi train --algo dqn` through the CLI: the run folder gets network.pt, `eval` reads the
// run, and a refused encoding is one clear line.
#include <filesystem>
#include <string>

#include <gtest/gtest.h>

#include "support/cli.hpp"
#include "support/scratch.hpp"

namespace smarttaxi {
namespace {

test::CliResult cli(const test::ScratchDir& d, const std::string& args) {
  const std::string p = d.path().string();
  return test::run_cli_redirected(args, "/dev/null", p + "/out.txt", p + "/err.txt");
}

TEST(DqnCli, TrainWritesTheNetworkAndEvalReadsTheRun) {
  test::ScratchDir d("smarttaxi-dqn-cli");
  const std::string run = (d.path() / "run").string();
  const std::string common = " --db '" + (d.path() / "runs.db").string() + "' --no-plots --seed 2 --param learning_starts=100 ";
  test::CliResult r = cli(d, "train --algo double-dqn --episodes 12 --checkpoint-every 5 --out '" + run + "'" + common);
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_NE(r.out.find("network.pt"), std::string::npos) << r.out;
  EXPECT_TRUE(std::filesystem::exists(d.path() / "run" / "network.pt"));
  EXPECT_TRUE(std::filesystem::exists(d.path() / "run" / "config.toml"));
  EXPECT_GT(std::filesystem::file_size(d.path() / "run" / "network.pt"), 1000u);
  r = cli(d, "eval '" + run + "'");
  EXPECT_EQ(r.status, 0) << r.err;
  EXPECT_NE(r.out.find("300"), std::string::npos) << r.out;  // the exact evaluation over the starts
}

TEST(DqnCli, IndexEncodingIsOneClearLine) {
  test::ScratchDir d("smarttaxi-dqn-cli");
  const test::CliResult r = cli(d, "train --algo dqn --episodes 2 --no-plots --param encoding=0 --out '" +
                                       (d.path() / "run").string() + "' --db '" + (d.path() / "runs.db").string() + "'");
  test::expect_one_line_error(r, "one scalar");
}

}  // namespace
}  // namespace smarttaxi
