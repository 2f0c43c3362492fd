// Sweeps past one machine, without a cluster: shard stores and their merge (equal run for run to
// one process, idempotent, conflicts refused), the Slurm array checks, and --submit slurm's job
// scripts (run here by hand as Slurm would) and its sbatch calls (a stand-in sbatch on PATH).
// make test-cluster runs the same on a real single-node Slurm.
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include <fmt/format.h>

#include "smarttaxi/store.hpp"
#include "support/cli.hpp"
#include "support/scratch.hpp"

namespace smarttaxi::test {
namespace {

namespace fs = std::filesystem;

/// An environment variable set (or unset) for one scope, restored after.
class ScopedEnv {
 public:
  ScopedEnv(const char* name, const char* value) : name_(name) {
    if (const char* old = std::getenv(name)) old_ = old;
    if (value) setenv(name, value, 1);
    else unsetenv(name);
  }
  ~ScopedEnv() {
    if (old_) setenv(name_, old_->c_str(), 1);
    else unsetenv(name_);
  }
  ScopedEnv(const ScopedEnv&) = delete;
  ScopedEnv& operator=(const ScopedEnv&) = delete;

 private:
  const char* name_;
  std::optional<std::string> old_;
};

/// No Slurm array variables of the machine running the tests leak into these.
struct NoSlurmArray {
  ScopedEnv id{"SLURM_ARRAY_TASK_ID", nullptr};
  ScopedEnv count{"SLURM_ARRAY_TASK_COUNT", nullptr};
  ScopedEnv min{"SLURM_ARRAY_TASK_MIN", nullptr};
  ScopedEnv max{"SLURM_ARRAY_TASK_MAX", nullptr};
  ScopedEnv step{"SLURM_ARRAY_TASK_STEP", nullptr};
};

const std::string kSweep = "sweep --algo sarsa --alpha 0.5,0.9 --gamma 0.9,0.99 --seeds 3 --episodes 60 --no-plots -q -j 2";
constexpr std::size_t kRuns = 12;

class ClusterCliTest : public ::testing::Test {
 protected:
  CliResult run(const std::string& args) const {
    return run_cli_redirected(args, "/dev/null", (dir_ / "stdout").string(), (dir_ / "stderr").string());
  }
  std::string q(const fs::path& p) const { return "'" + p.string() + "'"; }
  fs::path at(const std::string& name) const { return dir_ / name; }
  NoSlurmArray no_slurm_;
  ScratchDir scratch_{"smarttaxi-cluster-cli"};
  const fs::path& dir_ = scratch_.path();
};

/// What must be equal between two stores' copies of a run: config, summary (without timings,
/// timestamps and the command line), every episode and trip.
std::string run_content(Store& s, const RunRecord& r) {
  nlohmann::json j = nlohmann::json::parse(r.summary_json);
  for (const char* k : {"command_line", "started_at", "finished_at", "train_seconds", "steps_per_second"}) j.erase(k);
  std::string out = r.config_toml + "\n" + r.label + "\n" + r.group_name + "\n" + r.kind + "\n" + j.dump() + "\n";
  for (const EpisodeRow& e : s.episodes(r.id)) {
    out += fmt::format("{} {:a} {} {} {} {} {:a} {:a} {:a} {}\n", e.episode, e.ret, e.steps, e.penalties, e.success,
                       e.truncated, e.epsilon, e.fare, e.income, e.weather);
  }
  for (const TripRow& t : s.trips(r.id)) {
    out += fmt::format("{} {} {} {} {} {} {:a}\n", t.episode, t.pickup_step, t.dropoff_step, t.origin, t.destination,
                       t.steps_on_board, t.fare);
  }
  return out;
}

/// Finished runs of `group` in the store at `path`, by name, with their content.
std::map<std::string, std::string> finished_runs(const fs::path& path, const std::string& group) {
  Store s(path);
  std::map<std::string, std::string> out;
  for (const RunRecord& r : s.list_runs(group)) {
    if (r.status == "finished") out[r.name] = run_content(s, r);
  }
  return out;
}

std::string read_text(const fs::path& p) { return read_file_bytes(p.string()); }

TEST_F(ClusterCliTest, ShardStoresMergeIntoTheOneProcessSweepRunForRun) {
  const CliResult ref = run(kSweep + " --name g --db " + q(at("ref.db")) + " --out " + q(at("ref")));
  ASSERT_EQ(ref.status, 0) << ref.err;
  for (int i = 0; i < 3; ++i) {
    const CliResult r = run(kSweep + " --name g --db " + q(at("main.db")) + " --out " + q(at("g")) + " --shard " +
                            std::to_string(i) + "/3");
    ASSERT_EQ(r.status, 0) << r.err;
    EXPECT_NE(r.out.find("shard " + std::to_string(i) + " of 3: 4 of its 4 runs finished"), std::string::npos) << r.out;
    EXPECT_TRUE(fs::exists(at("g") / "shards" / ("shard-" + std::to_string(i) + "-of-3.db")));
  }
  EXPECT_FALSE(fs::exists(at("main.db"))) << "a shard writes only its own store";
  EXPECT_FALSE(fs::exists(at("g") / "results.csv")) << "the sweep's files come from the merged store";

  const CliResult m = run("merge --name g --out " + q(at("g")) + " --db " + q(at("main.db")) + " --expect-runs 12");
  ASSERT_EQ(m.status, 0) << m.err;
  EXPECT_NE(m.out.find("merged 3 shard stores"), std::string::npos) << m.out;
  EXPECT_NE(m.out.find("12 runs new, 0 already there"), std::string::npos) << m.out;
  const auto want = finished_runs(at("ref.db"), "g");
  ASSERT_EQ(want.size(), kRuns);
  EXPECT_EQ(finished_runs(at("main.db"), "g"), want) << "bit-identical, run for run";

  // Again: nothing new, nothing changed.
  const CliResult again = run("merge --name g --out " + q(at("g")) + " --db " + q(at("main.db")));
  ASSERT_EQ(again.status, 0) << again.err;
  EXPECT_NE(again.out.find("0 runs new, 12 already there (skipped)"), std::string::npos) << again.out;
  EXPECT_EQ(finished_runs(at("main.db"), "g"), want);

  // report --group reads the merged store; the same sweep on it takes every run from there.
  const CliResult rep = run("report --group g --no-plots --db " + q(at("main.db")) + " --out " + q(at("rep")));
  ASSERT_EQ(rep.status, 0) << rep.err;
  EXPECT_NE(rep.out.find("12 finished runs"), std::string::npos) << rep.out;
  const CliResult whole = run(kSweep + " --name g --db " + q(at("main.db")) + " --out " + q(at("g")));
  ASSERT_EQ(whole.status, 0) << whole.err;
  EXPECT_NE(whole.out.find("12 taken from the store"), std::string::npos) << whole.out;
}

TEST_F(ClusterCliTest, MergeCountsWhatIsMissingAndRefusesAConflictWritingNothing) {
  ASSERT_EQ(run(kSweep + " --name g --db " + q(at("main.db")) + " --out " + q(at("g")) + " --shard 0/2").status, 0);
  const CliResult part = run("merge --name g --out " + q(at("g")) + " --db " + q(at("main.db")));
  ASSERT_EQ(part.status, 0) << part.err;
  EXPECT_NE(part.out.find("note: 1 of the 2 shards have no store yet (not started): 1"), std::string::npos) << part.out;
  expect_one_line_error(run("merge --name g --out " + q(at("g")) + " --db " + q(at("main.db")) + " --expect-runs 12"),
                        "group 'g' has 6 finished runs");

  // The same names with other settings (more episodes): refused, the store unchanged.
  const std::string other = "sweep --algo sarsa --alpha 0.5,0.9 --gamma 0.9,0.99 --seeds 3 --episodes 61 --no-plots -q -j 2";
  ASSERT_EQ(run(other + " --name g --db " + q(at("x.db")) + " --out " + q(at("h")) + " --shard 0/2").status, 0);
  const auto before = finished_runs(at("main.db"), "g");
  expect_one_line_error(run("merge --name g --out " + q(at("h")) + " --db " + q(at("main.db"))), "with another config");
  EXPECT_EQ(finished_runs(at("main.db"), "g"), before);
  // Two shard stores that disagree with each other: also refused.
  expect_one_line_error(run("merge " + q(at("g") / "shards" / "shard-0-of-2.db") + " " + q(at("h") / "shards" / "shard-0-of-2.db") +
                            " --db " + q(at("y.db"))),
                        "two different configs");

  // Shards of two sweeps of one name (another episodes budget) under other run names: one label's
  // runs would differ in more than their seeds, and were pooled as one point. Refused, nothing written.
  ASSERT_EQ(run(other + " --name k --db " + q(at("x.db")) + " --out " + q(at("k")) + " --shard 0/2").status, 0);
  ASSERT_EQ(run("sweep --algo sarsa --alpha 0.5,0.9 --gamma 0.9,0.99 --seeds 3 --episodes 62 --no-plots -q -j 2 --name k --db " +
                q(at("x.db")) + " --out " + q(at("k")) + " --shard 1/2").status,
            0);
  expect_one_line_error(run("merge --name k --out " + q(at("k")) + " --db " + q(at("z.db"))), "with different settings, more than their seeds");
  EXPECT_TRUE(finished_runs(at("z.db"), "k").empty());

  expect_one_line_error(run("merge --name nothing --db " + q(at("main.db"))), "no shard stores");
  expect_one_line_error(run("merge " + q(at("absent.db")) + " --db " + q(at("main.db"))), "no shard store");
  expect_one_line_error(run("merge --db " + q(at("main.db"))), "nothing to merge");
  expect_one_line_error(run("merge " + q(at("main.db")) + " --db " + q(at("main.db"))), "the main store itself");
}

TEST_F(ClusterCliTest, SlurmArrayTaskIdIsTheShardAndSparseOrOffsetArraysAreRefused) {
  const std::string flags = kSweep + " --name g --db " + q(at("main.db")) + " --out " + q(at("g"));
  {
    // --array=1,3,5,7: Slurm sets COUNT=4 MIN=1 MAX=7 (and STEP=1).
    ScopedEnv id("SLURM_ARRAY_TASK_ID", "3"), count("SLURM_ARRAY_TASK_COUNT", "4"), min("SLURM_ARRAY_TASK_MIN", "1"),
        max("SLURM_ARRAY_TASK_MAX", "7"), step("SLURM_ARRAY_TASK_STEP", "1");
    expect_one_line_error(run(flags), "the Slurm array is not the tasks 0..3");
    expect_one_line_error(run(flags + " --shards 4"), "does not fit --shards 4");
    // As a part of 0..7 with --shards 8, task 3 is shard 3 of 8.
    const CliResult r = run(flags + " --shards 8");
    ASSERT_EQ(r.status, 0) << r.err;
    EXPECT_TRUE(fs::exists(at("g") / "shards" / "shard-3-of-8.db"));
  }
  {
    // --array=1-4: dense, but from 1.
    ScopedEnv id("SLURM_ARRAY_TASK_ID", "1"), count("SLURM_ARRAY_TASK_COUNT", "4"), min("SLURM_ARRAY_TASK_MIN", "1"),
        max("SLURM_ARRAY_TASK_MAX", "4");
    expect_one_line_error(run(flags), "submit --array=0-3");
  }
  {
    ScopedEnv id("SLURM_ARRAY_TASK_ID", "1"), count("SLURM_ARRAY_TASK_COUNT", "2"), min("SLURM_ARRAY_TASK_MIN", "0"),
        max("SLURM_ARRAY_TASK_MAX", "1"), step("SLURM_ARRAY_TASK_STEP", "one");
    expect_one_line_error(run(flags), "SLURM_ARRAY_TASK_STEP='one'");
  }
  {
    ScopedEnv id("SLURM_ARRAY_TASK_ID", "1"), count("SLURM_ARRAY_TASK_COUNT", "2"), min("SLURM_ARRAY_TASK_MIN", "0"),
        max("SLURM_ARRAY_TASK_MAX", "1");
    const CliResult r = run(flags);
    ASSERT_EQ(r.status, 0) << r.err;
    EXPECT_NE(r.out.find("shard 1 of 2: 6 of its 6 runs finished"), std::string::npos) << r.out;
    EXPECT_TRUE(fs::exists(at("g") / "shards" / "shard-1-of-2.db"));
  }
  {
    ScopedEnv id("SLURM_ARRAY_TASK_ID", "2");
    expect_one_line_error(run(flags), "without SLURM_ARRAY_TASK_COUNT: give --shards N");
  }
  expect_one_line_error(run(flags + " --shards 2"), "SLURM_ARRAY_TASK_ID is not set");
  expect_one_line_error(run(flags + " --shard 1/2 --shards 3"), "disagree");
  // (--no-db without --db: the two together are refused by the flags themselves.)
  expect_one_line_error(run(kSweep + " --name g --out " + q(at("g")) + " --shard 1/2 --no-db"), "drop --no-db");
  expect_one_line_error(run(flags + " --shard 1/2 --no-db"), "--db excludes --no-db");
  EXPECT_FALSE(fs::exists(at("main.db")));
}

TEST_F(ClusterCliTest, SubmitFlagsAreCheckedBeforeAnything) {
  const std::string flags = kSweep + " --name g --db " + q(at("main.db")) + " --out " + q(at("g"));
  expect_one_line_error(run(flags + " --partition p"), "--partition goes with --submit slurm");
  expect_one_line_error(run(flags + " --dry-run"), "--dry-run goes with --submit slurm");
  expect_one_line_error(run(flags + " --submit slurm"), "needs --shards N");
  expect_one_line_error(run(flags + " --submit pbs --shards 2"), "--submit");
  expect_one_line_error(run(flags + " --submit slurm --shards 2 --shard 0/2"), "drop --shard");
  expect_one_line_error(run(kSweep + " --name g --out " + q(at("g")) + " --submit slurm --shards 2 --no-db"),
                        "drop --no-db");
  expect_one_line_error(run(flags + " --submit slurm --shards 2 --time 'one hour'"), "not a Slurm time");
  expect_one_line_error(run(flags + " --submit slurm --shards 2 --partition 'a b'"), "not a partition name");
  EXPECT_FALSE(fs::exists(at("main.db")));
  EXPECT_FALSE(fs::exists(at("g")));
}

/// Runs a job script as Slurm would (bash, the array variables set): returns its exit status.
int run_script(const fs::path& script, const fs::path& log, const std::string& env = "") {
  const std::string cmd = env + " bash '" + script.string() + "' > '" + log.string() + "' 2>&1";
  const int raw = std::system(cmd.c_str());
  return raw != -1 && WIFEXITED(raw) ? WEXITSTATUS(raw) : -1;
}

TEST_F(ClusterCliTest, DryRunWritesJobScriptsThatRunTheSweepAndMergeIt) {
  ASSERT_EQ(run(kSweep + " --name g --db " + q(at("ref.db")) + " --out " + q(at("ref"))).status, 0);
  const CliResult r = run(kSweep + " --name g --db " + q(at("main.db")) + " --out " + q(at("g")) +
                          " --submit slurm --shards 3 --max-concurrent 2 --partition short --time 0:30:00 --dry-run");
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_NE(r.out.find("--dry-run: nothing submitted"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("sbatch --kill-on-invalid-dep=yes --dependency=afterok:$jid"), std::string::npos) << r.out;
  const fs::path sweep = at("g") / "slurm" / "sweep.sbatch";
  const fs::path merge = at("g") / "slurm" / "merge.sbatch";
  const std::string s = read_text(sweep);
  const std::string m = read_text(merge);
  for (const char* line : {"#SBATCH --array=0-2%2\n", "#SBATCH --partition=short\n", "#SBATCH --time=0:30:00\n",
                           "#SBATCH --cpus-per-task=2\n", "shard-%a-job%A.log\n"}) {
    EXPECT_NE(s.find(line), std::string::npos) << line << " in\n" << s;
  }
  EXPECT_NE(s.find(" --name g --out "), std::string::npos) << s;
  EXPECT_NE(s.find(" --shards 3 --jobs 2 --quiet"), std::string::npos) << s;  // -j 2: two CPUs per task
  for (const char* gone : {"--submit", "--dry-run", "--max-concurrent", "--partition short", "-j 2"}) {
    EXPECT_EQ(s.substr(s.find("exec ")).find(gone), std::string::npos) << gone << " in the task's command:\n" << s;
  }
  EXPECT_NE(m.find("merge --name g --out "), std::string::npos) << m;
  EXPECT_NE(m.find("--expect-runs 12"), std::string::npos) << m;
  EXPECT_NE(m.find("report --group g"), std::string::npos) << m;
  EXPECT_FALSE(fs::exists(at("main.db"))) << "a dry run submits and merges nothing";

  // The scripts as Slurm runs them: the three tasks, then the merge; equal to one process.
  for (int i = 0; i < 3; ++i) {
    const std::string env = "SLURM_ARRAY_TASK_ID=" + std::to_string(i) +
                            " SLURM_ARRAY_TASK_COUNT=3 SLURM_ARRAY_TASK_MIN=0 SLURM_ARRAY_TASK_MAX=2 SLURM_ARRAY_TASK_STEP=1";
    ASSERT_EQ(run_script(sweep, at("task.log"), env), 0) << read_text(at("task.log"));
  }
  ASSERT_EQ(run_script(merge, at("merge.log")), 0) << read_text(at("merge.log"));
  EXPECT_NE(read_text(at("merge.log")).find("12 runs new"), std::string::npos) << read_text(at("merge.log"));
  EXPECT_TRUE(fs::exists(at("g") / "report" / "summary.csv"));
  EXPECT_EQ(finished_runs(at("main.db"), "g"), finished_runs(at("ref.db"), "g"));
}

/// A stand-in for Slurm's commands: sbatch logs its arguments and prints the next job id,
/// squeue prints the file `queue`, scancel logs its arguments.
void write_fake_slurm(const fs::path& bin) {
  fs::create_directories(bin);
  auto script = [&](const char* name, const std::string& body) {
    std::ofstream(bin / name) << "#!/bin/sh\n" << body;
    fs::permissions(bin / name, fs::perms::owner_all);
  };
  const std::string d = bin.string();
  script("sbatch", "n=$(cat '" + d + "/next' 2>/dev/null || echo 100)\necho \"$@\" >> '" + d +
                       "/sbatch.log'\necho $((n + 1)) > '" + d + "/next'\necho \"$n;cluster\"\n");
  script("squeue", "cat '" + d + "/queue' 2>/dev/null; exit 0\n");
  script("scancel", "echo \"$@\" >> '" + d + "/scancel.log'\n");
}

TEST_F(ClusterCliTest, SubmitCallsSbatchTwiceAndRefusesWhileTheEarlierArrayIsQueued) {
  const fs::path bin = at("bin");
  write_fake_slurm(bin);
  const std::string path = bin.string() + ":" + std::getenv("PATH");
  ScopedEnv p("PATH", path.c_str());
  const std::string cmd = kSweep + " --name g --db " + q(at("main.db")) + " --out " + q(at("g")) + " --submit slurm --shards 4";
  const CliResult r = run(cmd);
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_NE(r.out.find("array job 100: tasks 0-3"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("merge job 101:"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("squeue -j 100,101"), std::string::npos) << r.out;
  const std::string log = read_text(bin / "sbatch.log");
  EXPECT_NE(log.find("--parsable " + (at("g") / "slurm" / "sweep.sbatch").string() + "\n"), std::string::npos) << log;
  EXPECT_NE(log.find("--kill-on-invalid-dep=yes --dependency=afterok:100 " + (at("g") / "slurm" / "merge.sbatch").string()),
            std::string::npos)
      << log;
  EXPECT_NE(read_text(at("g") / "slurm" / "jobs.tsv").find("\t100\t101\n"), std::string::npos);

  // Tasks of that array still queued: a second submission would run two writers of one shard.
  std::ofstream(bin / "queue") << "100|100_2|RUNNING\n100|100_3|PENDING\n101|101|PENDING\n";
  expect_one_line_error(run(cmd), "array job 100 of this sweep's earlier submission still has 2 tasks in the queue");
  // Only its merge job left (waiting for an array that failed): cancelled, and submitted anew.
  std::ofstream(bin / "queue") << "101|101|PENDING\n";
  const CliResult again = run(cmd);
  ASSERT_EQ(again.status, 0) << again.err;
  EXPECT_NE(again.out.find("cancelled merge job 101"), std::string::npos) << again.out;
  EXPECT_NE(again.out.find("array job 102"), std::string::npos) << again.out;
  EXPECT_EQ(read_text(bin / "scancel.log"), "101\n");

  // sbatch failing: its message in one line.
  std::ofstream(bin / "sbatch") << "#!/bin/sh\necho 'sbatch: error: invalid partition specified: nope' >&2\nexit 1\n";
  fs::remove(bin / "queue");
  fs::remove(at("g") / "slurm" / "jobs.tsv");
  expect_one_line_error(run(cmd), "invalid partition specified");
}

}  // namespace
}  // namespace smarttaxi::test
