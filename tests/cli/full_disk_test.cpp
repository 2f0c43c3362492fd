// A full disk under `smart-taxi train` and `smart-taxi sweep`: a clear one-line error, a non-zero
// exit status, the earlier results (a finished run's folder, an earlier sweep's results, the
// store) unchanged and readable, no temporary file left behind, and once there is room again the
// same command (train --resume, the same sweep) ends with results identical to an uninterrupted
// run. Two ways to fill the disk: a small tmpfs mounted by the test (root only: skipped where
// mounting is refused), and a file-size limit (RLIMIT_FSIZE, so EFBIG "File too large") set in
// the child process, which works everywhere.
#include <sys/mount.h>
#include <unistd.h>

#include <filesystem>
#include <map>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include <fmt/format.h>

#include "smarttaxi/atomic_file.hpp"
#include "smarttaxi/store.hpp"
#include "support/cli.hpp"
#include "support/csv.hpp"
#include "support/process.hpp"

namespace smarttaxi::test {
namespace {

namespace fs = std::filesystem;

class TempDir {
 public:
  TempDir() {
    std::string templ = (fs::temp_directory_path() / "smarttaxi-disk-XXXXXX").string();
    if (mkdtemp(templ.data()) != nullptr) path_ = templ;
  }
  ~TempDir() {
    std::error_code ec;
    if (!path_.empty()) fs::remove_all(path_, ec);
  }
  TempDir(const TempDir&) = delete;
  TempDir& operator=(const TempDir&) = delete;
  const fs::path& path() const { return path_; }

 private:
  fs::path path_;
};

// Where the disk fills: a tmpfs of `size` mounted on `dir` (if the system lets the test mount
// one), or `dir` as it is with commands run under a file-size limit of `size` bytes.
class SmallDisk {
 public:
  enum class Kind { tmpfs, fsize };
  SmallDisk(Kind kind, const fs::path& dir, std::size_t size) : kind_(kind), dir_(dir), size_(size) {
    fs::create_directories(dir);
    if (kind == Kind::tmpfs) {
      mounted_ = ::mount("tmpfs", dir.c_str(), "tmpfs", 0, fmt::format("size={}", size).c_str()) == 0;
    }
  }
  ~SmallDisk() {
    if (mounted_) ::umount2(dir_.c_str(), MNT_DETACH);
  }
  SmallDisk(const SmallDisk&) = delete;
  SmallDisk& operator=(const SmallDisk&) = delete;
  bool usable() const { return kind_ == Kind::fsize || mounted_; }
  /// The limit for a command run on this disk while it is "full".
  rlim_t fsize_limit() const { return kind_ == Kind::fsize && !grown_ ? size_ : 0; }
  /// Makes room (a bigger tmpfs, or no file-size limit).
  bool grow() {
    grown_ = true;
    return !mounted_ || ::mount("tmpfs", dir_.c_str(), "tmpfs", MS_REMOUNT, "size=64m") == 0;
  }
  /// The words for a full disk (or a file too large): the system's for a file the tool writes,
  /// SQLite's for the store.
  std::vector<std::string> reasons() const {
    if (kind_ == Kind::tmpfs) return {"No space left on device", "database or disk is full"};
    return {"File too large", "disk I/O error"};
  }

 private:
  Kind kind_;
  fs::path dir_;
  std::size_t size_;
  bool mounted_ = false;
  bool grown_ = false;
};

// Every file under `dir` with its bytes.
std::map<std::string, std::string> snapshot(const fs::path& dir) {
  std::map<std::string, std::string> out;
  for (const auto& e : fs::recursive_directory_iterator(dir)) {
    if (e.is_regular_file()) out[fs::relative(e.path(), dir).string()] = read_file(e.path());
  }
  return out;
}

// Temporary files of write_file_atomic (".NAME.tmp-PID-XXXX") left under `dir`.
std::vector<std::string> temp_files(const fs::path& dir) {
  std::vector<std::string> out;
  for (const auto& e : fs::recursive_directory_iterator(dir)) {
    if (e.path().filename().string().find(".tmp-") != std::string::npos) out.push_back(e.path().string());
  }
  return out;
}

// The failed command's stderr: one line, "smart-taxi: error: ...", with the system's reason.
void expect_full_disk_error(int status, const fs::path& err, const SmallDisk& disk) {
  const std::string msg = read_file(err);
  EXPECT_EQ(status, 1) << msg;
  EXPECT_EQ(count_lines(msg), 1U) << msg;
  EXPECT_EQ(msg.rfind("smart-taxi: error: ", 0), 0U) << msg;
  bool reason = false;
  for (const std::string& r : disk.reasons()) reason = reason || msg.find(r) != std::string::npos;
  EXPECT_TRUE(reason) << "the message gives no reason: " << msg;
  EXPECT_NE(msg.find('\''), std::string::npos) << "the message names no file: " << msg;
}

// The runs of a store, name -> status and episode count.
std::map<std::string, std::string> store_runs(const fs::path& db) {
  Store store(db);
  std::map<std::string, std::string> out;
  for (const RunRecord& r : store.list_runs()) {
    out[r.name] = fmt::format("{} {} {}", r.status, store.episodes(r.id).size(), r.summary_json);
  }
  return out;
}

std::vector<std::string> train_args(const fs::path& out, const fs::path& db, int episodes, int seed) {
  return {"train", "--algo", "q-learning", "--episodes", std::to_string(episodes), "--seed", std::to_string(seed),
          "--checkpoint-every", "500", "--no-plots", "-q", "--out", out.string(), "--db", db.string()};
}

void train_on_a_full_disk(SmallDisk::Kind kind) {
  const TempDir tmp;
  ASSERT_FALSE(tmp.path().empty());
  const fs::path log = tmp.path() / "log.txt";
  const fs::path err = tmp.path() / "err.txt";
  // The reference: the second run, uninterrupted, on a normal disk. Its metrics.csv (about 70
  // bytes an episode) is larger than the small disk.
  ASSERT_EQ(run_cli_to_end(train_args(tmp.path() / "ref", tmp.path() / "ref.db", 10000, 2), log), 0) << read_file(log);

  SmallDisk disk(kind, tmp.path() / "small", 512 * 1024);
  if (!disk.usable()) GTEST_SKIP() << "cannot mount a 512 KiB tmpfs here (needs root / CAP_SYS_ADMIN)";
  const fs::path d = tmp.path() / "small";
  // Earlier results: a finished run and the store.
  ASSERT_EQ(run_cli_to_end(train_args(d / "a", d / "s.db", 300, 1), log), 0) << read_file(log);
  const auto before = snapshot(d / "a");
  const auto runs_before = store_runs(d / "s.db");

  // A longer run fills the disk.
  const int status = run_cli_to_end(train_args(d / "b", d / "s.db", 10000, 2), log, err, disk.fsize_limit());
  expect_full_disk_error(status, err, disk);
  EXPECT_EQ(snapshot(d / "a"), before) << "the earlier run folder changed";
  EXPECT_TRUE(temp_files(d).empty()) << temp_files(d).front();
  EXPECT_FALSE(fs::exists(d / "b" / "summary.json"));
  // The store: the earlier run as it was; the failed one marked failed.
  auto runs_after = store_runs(d / "s.db");
  for (const auto& [name, what] : runs_before) EXPECT_EQ(runs_after[name], what) << name;
  EXPECT_EQ(runs_after[fs::absolute(d / "b").string()], "failed 0 ");

  // With room again, --resume finishes the run, identical to the uninterrupted one.
  ASSERT_TRUE(disk.grow());
  ASSERT_EQ(run_cli_to_end({"train", "--resume", (d / "b").string(), "--db", (d / "s.db").string(), "--no-plots", "-q"},
                           log, err, disk.fsize_limit()),
            0)
      << read_file(err);
  EXPECT_EQ(read_file(d / "b" / "q_table.bin"), read_file(tmp.path() / "ref" / "q_table.bin"));
  EXPECT_EQ(read_file(d / "b" / "metrics.csv"), read_file(tmp.path() / "ref" / "metrics.csv"));
  EXPECT_EQ(snapshot(d / "a"), before);
  runs_after = store_runs(d / "s.db");
  EXPECT_EQ(runs_after.size(), 2U);
  EXPECT_EQ(runs_after[fs::absolute(d / "b").string()].rfind("finished 10000 ", 0), 0U);
}

std::vector<std::string> sweep_args(const fs::path& out, const fs::path& db, const std::string& name, int episodes) {
  return {"sweep", "--algo", "q-learning", "--alpha", "0.5,0.9", "--seeds", "2", "--episodes", std::to_string(episodes),
          "--jobs", "2", "--name", name, "--out", out.string(), "--db", db.string(), "--no-plots", "-q"};
}

void sweep_on_a_full_disk(SmallDisk::Kind kind) {
  // Enough episodes that the big sweep's runs fill the disk in the store's compact form (about
  // 20 bytes an episode and a trip).
  constexpr int kBigEpisodes = 20000;
  const TempDir tmp;
  ASSERT_FALSE(tmp.path().empty());
  const fs::path log = tmp.path() / "log.txt";
  const fs::path err = tmp.path() / "err.txt";
  ASSERT_EQ(run_cli_to_end(sweep_args(tmp.path() / "ref", tmp.path() / "ref.db", "big", kBigEpisodes), log), 0)
      << read_file(log);

  SmallDisk disk(kind, tmp.path() / "small", 512 * 1024);
  if (!disk.usable()) GTEST_SKIP() << "cannot mount a 512 KiB tmpfs here (needs root / CAP_SYS_ADMIN)";
  const fs::path d = tmp.path() / "small";
  // Earlier results: a small sweep, finished.
  ASSERT_EQ(run_cli_to_end(sweep_args(d / "first", d / "s.db", "first", 100), log), 0) << read_file(log);
  const auto before = snapshot(d / "first");
  const auto runs_before = store_runs(d / "s.db");
  ASSERT_EQ(runs_before.size(), 4U);

  // A bigger sweep fills the disk (its runs go to the store).
  const int status = run_cli_to_end(sweep_args(d / "big", d / "s.db", "big", kBigEpisodes), log, err, disk.fsize_limit());
  expect_full_disk_error(status, err, disk);
  EXPECT_EQ(snapshot(d / "first"), before) << "the earlier sweep's results changed";
  EXPECT_TRUE(temp_files(d).empty()) << temp_files(d).front();
  auto runs_after = store_runs(d / "s.db");
  for (const auto& [name, what] : runs_before) EXPECT_EQ(runs_after[name], what) << name;
  // The runs of the big sweep: finished whole before the disk filled, or not finished: marked
  // failed, or still "running" where the full store could not take even that mark.
  std::size_t finished = 0, unfinished = 0;
  for (const auto& [name, what] : runs_after) {
    if (runs_before.count(name)) continue;
    finished += what.rfind(fmt::format("finished {} ", kBigEpisodes), 0) == 0;
    unfinished += what == "failed 0 " || what == "running 0 ";
  }
  EXPECT_GE(unfinished, 1U);
  EXPECT_EQ(finished + unfinished, runs_after.size() - runs_before.size());

  // With room again, the same sweep ends as an uninterrupted one.
  ASSERT_TRUE(disk.grow());
  const fs::path out = tmp.path() / "out.txt";
  ASSERT_EQ(run_cli_to_end(sweep_args(d / "big", d / "s.db", "big", kBigEpisodes), out, err, disk.fsize_limit()), 0)
      << read_file(err);
  // The runs finished before the disk filled are taken from the store, not run again.
  EXPECT_NE(read_file(out).find(fmt::format("(4 done in all, {} taken from the store)", finished)), std::string::npos)
      << read_file(out);
  EXPECT_EQ(without_last_column(read_file(d / "big" / "results.csv")),
            without_last_column(read_file(tmp.path() / "ref" / "results.csv")));
  EXPECT_EQ(snapshot(d / "first"), before);
  runs_after = store_runs(d / "s.db");
  EXPECT_EQ(runs_after.size(), 8U);
  for (const auto& [name, what] : runs_after) EXPECT_EQ(what.rfind("finished", 0), 0U) << name << ": " << what;
}

TEST(FullDisk, TrainOnAFullTmpfs) { train_on_a_full_disk(SmallDisk::Kind::tmpfs); }
TEST(FullDisk, TrainPastAFileSizeLimit) { train_on_a_full_disk(SmallDisk::Kind::fsize); }
TEST(FullDisk, SweepOnAFullTmpfs) { sweep_on_a_full_disk(SmallDisk::Kind::tmpfs); }
TEST(FullDisk, SweepPastAFileSizeLimit) { sweep_on_a_full_disk(SmallDisk::Kind::fsize); }

}  // namespace
}  // namespace smarttaxi::test
