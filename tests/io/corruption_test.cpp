// Damaged files are refused with one line that says which problem, and never change what is on
// disk: every bit position of a Q-table, a dense sample of a checkpoint, every truncation and
// appended garbage, NaN/inf values, a corrupt or foreign store, a full disk, a read-only folder.
#include <sqlite3.h>
#include <stdlib.h>
#include <sys/mount.h>
#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <limits>
#include <string>

#include <gtest/gtest.h>

#include "smarttaxi/agents/presets.hpp"
#include "smarttaxi/atomic_file.hpp"
#include "smarttaxi/binfile.hpp"
#include "smarttaxi/error.hpp"
#include "smarttaxi/run_config_read.hpp"
#include "smarttaxi/session.hpp"
#include "smarttaxi/store.hpp"
#include "support/error_of.hpp"

namespace smarttaxi {
namespace {

namespace fs = std::filesystem;

class TempDir {
 public:
  TempDir() {
    std::string templ = (fs::temp_directory_path() / "smarttaxi-corrupt-XXXXXX").string();
    if (mkdtemp(templ.data()) == nullptr) throw std::runtime_error("mkdtemp failed");
    path_ = templ;
  }
  ~TempDir() {
    std::error_code ec;
    fs::remove_all(path_, ec);
  }
  TempDir(const TempDir&) = delete;
  TempDir& operator=(const TempDir&) = delete;
  const fs::path& path() const { return path_; }

 private:
  fs::path path_;
};

RunConfig small_config() {
  RunConfig c;
  const Preset p = tuned_preset("q-learning", false);
  c.agent = p.agent;
  c.train = p.train;
  c.train.episodes = 5;
  c.train.env_seed = 3;
  return c;
}

using test::error_of;

bool one_line(const std::string& msg) { return !msg.empty() && msg.find('\n') == std::string::npos; }

// One real run's files, written to disk as the tool writes them.
struct RealFiles {
  TempDir dir;
  RunConfig config = small_config();
  std::string qbin, checkpoint, toml;
  RealFiles() {
    TrainingSession s(config);
    s.run(config.train.episodes);
    qbin = encode_qtable_binary(config.env_id(), 500, 6, s.q().values());
    checkpoint = s.checkpoint();
    toml = to_toml(config);
    write_file_atomic(dir.path() / "q_table.bin", qbin);
    write_file_atomic(dir.path() / "checkpoint.bin", checkpoint);
    write_file_atomic(dir.path() / "config.toml", toml);
  }
  // The files on disk are still the ones written.
  void expect_unchanged() const {
    EXPECT_EQ(read_file(dir.path() / "q_table.bin"), qbin);
    EXPECT_EQ(read_file(dir.path() / "checkpoint.bin"), checkpoint);
    EXPECT_EQ(read_file(dir.path() / "config.toml"), toml);
  }
};

constexpr std::size_t kMagicLen = 8;
constexpr std::size_t kHeaderLen = 8 + 4 + 4 + 8 + 7 /* "taxi-v3" */ + 4 + 4 + 8;

// The problem a flipped bit at `pos` of a binary file must be reported as.
// What a file with bit (pos % 8) of byte pos flipped is refused for. A Q-table's version flipped
// to an older one that is still read (1 .. current) is caught by the checksum instead.
std::string expected_problem(std::size_t pos, bool qtable = false) {
  if (pos < kMagicLen) return "not a Smart Taxi";
  if (pos == kMagicLen && qtable) {
    const unsigned flipped = kBinFormatVersion ^ (1U << (pos % 8));
    return flipped >= 1 && flipped <= kBinFormatVersion ? "checksum mismatch" : "format version";
  }
  if (pos < kMagicLen + 4) return "format version";
  if (pos >= kHeaderLen) return "checksum mismatch";
  return "";  // kind, id length, id, sizes: checksum, truncated or a bad header, all fine
}

TEST(Corruption, EveryFlippedBitOfAQTableIsRefusedSayingWhich) {
  const RealFiles f;
  ASSERT_GT(f.qbin.size(), 24000U);
  const std::string env = f.config.env_id();
  for (std::size_t pos = 0; pos < f.qbin.size(); ++pos) {
    std::string bad = f.qbin;
    bad[pos] = static_cast<char>(bad[pos] ^ (1 << (pos % 8)));
    const std::string msg = error_of([&] { (void)decode_qtable_binary(bad, "q_table.bin", env, 500, 6); });
    ASSERT_TRUE(one_line(msg)) << "byte " << pos << ": '" << msg << "'";
    const std::string want = expected_problem(pos, /*qtable=*/true);
    if (!want.empty()) {
      ASSERT_NE(msg.find(want), std::string::npos) << "byte " << pos << ": " << msg;
    }
  }
  f.expect_unchanged();
}

TEST(Corruption, EveryTruncationAndAppendedGarbageIsRefused) {
  const RealFiles f;
  const std::string env = f.config.env_id();
  for (std::size_t len = 0; len < f.qbin.size(); ++len) {
    const std::string msg =
        error_of([&] { (void)decode_qtable_binary(f.qbin.substr(0, len), "q_table.bin", env, 500, 6); });
    ASSERT_TRUE(one_line(msg)) << "length " << len;
    ASSERT_NE(msg.find("truncated"), std::string::npos) << "length " << len << ": " << msg;
  }
  for (std::size_t extra = 1; extra <= 64; ++extra) {
    const std::string msg = error_of(
        [&] { (void)decode_qtable_binary(f.qbin + std::string(extra, 'x'), "q_table.bin", env, 500, 6); });
    ASSERT_NE(msg.find("unexpected bytes at the end"), std::string::npos) << extra << ": " << msg;
  }
  f.expect_unchanged();
}

TEST(Corruption, CheckpointFlipsTruncationsAndGarbageAreRefused) {
  const RealFiles f;
  const std::size_t n = f.checkpoint.size();
  // Every byte of the header and the first 2 KiB of payload, then every 97th byte, and the CRC.
  for (std::size_t pos = 0; pos < n; pos += (pos < 2048 || pos + 8 > n) ? 1 : 97) {
    std::string bad = f.checkpoint;
    bad[pos] = static_cast<char>(bad[pos] ^ (1 << (pos % 8)));
    const std::string msg = error_of([&] { (void)TrainingSession::resume(f.config, bad, "checkpoint.bin"); });
    ASSERT_TRUE(one_line(msg)) << "byte " << pos;
    const std::string want = expected_problem(pos);
    if (!want.empty()) {
      ASSERT_NE(msg.find(want), std::string::npos) << "byte " << pos << ": " << msg;
    }
  }
  for (std::size_t len = 0; len < n; len += len < 64 ? 1 : 61) {
    const std::string msg =
        error_of([&] { (void)TrainingSession::resume(f.config, f.checkpoint.substr(0, len), "checkpoint.bin"); });
    ASSERT_NE(msg.find("truncated"), std::string::npos) << "length " << len << ": " << msg;
  }
  const std::string msg =
      error_of([&] { (void)TrainingSession::resume(f.config, f.checkpoint + "garbage", "checkpoint.bin"); });
  EXPECT_NE(msg.find("unexpected bytes at the end"), std::string::npos) << msg;
  f.expect_unchanged();
}

TEST(Corruption, FilesForAnotherEnvironmentOrRunAreRefusedSayingSo) {
  const RealFiles f;
  EXPECT_NE(error_of([&] { (void)decode_qtable_binary(f.qbin, "q_table.bin", "taxi-v4-rainy", 500, 6); })
                .find("for environment 'taxi-v3', not 'taxi-v4-rainy'"),
            std::string::npos);
  EXPECT_NE(error_of([&] { (void)decode_qtable_binary(f.checkpoint, "q_table.bin", "taxi-v3", 500, 6); })
                .find("not a Q-table"),
            std::string::npos);
  RunConfig rainy = f.config;
  rainy.taxi.is_rainy = true;
  EXPECT_NE(error_of([&] { (void)TrainingSession::resume(rainy, f.checkpoint, "checkpoint.bin"); })
                .find("for environment 'taxi-v3'"),
            std::string::npos);
  RunConfig other = f.config;
  other.train.env_seed = 4;
  EXPECT_NE(error_of([&] { (void)TrainingSession::resume(other, f.checkpoint, "checkpoint.bin"); })
                .find("another config"),
            std::string::npos);
  EXPECT_NE(error_of([&] { (void)TrainingSession::resume(f.config, f.qbin, "checkpoint.bin"); }).find("not a checkpoint"),
            std::string::npos);
}

// A config has no checksum: a damaged one is either refused with one line, or reads as a valid
// config; and the checkpoint then resumes only if that config is exactly the run's.
TEST(Corruption, ADamagedConfigNeverResumesAnotherRunSilently) {
  const RealFiles f;
  int refused = 0, accepted = 0;
  auto check = [&](const std::string& text, const std::string& what) {
    RunConfig c;
    const std::string msg = error_of([&] { apply_toml(c, text, "config.toml"); });
    if (!msg.empty()) {
      ASSERT_TRUE(one_line(msg)) << what;
      ++refused;
      return;
    }
    ++accepted;
    c.validate();
    const std::string resumed = error_of([&] { (void)TrainingSession::resume(c, f.checkpoint, "checkpoint.bin"); });
    if (to_toml(c) == f.toml) {
      EXPECT_EQ(resumed, "") << what;
    } else {
      EXPECT_FALSE(resumed.empty()) << what << " resumed a run with another config";
    }
  };
  for (std::size_t pos = 0; pos < f.toml.size(); ++pos) {
    std::string bad = f.toml;
    bad[pos] = static_cast<char>(bad[pos] ^ (1 << (pos % 8)));
    check(bad, "flip at " + std::to_string(pos));
  }
  for (std::size_t len = 0; len < f.toml.size(); len += 7) check(f.toml.substr(0, len), "cut at " + std::to_string(len));
  check(f.toml + "\ngarbage = 1\n", "appended key");
  check(f.toml + "\x01\xff", "appended bytes");
  EXPECT_GT(refused, 100);
  EXPECT_GT(accepted, 0);
  f.expect_unchanged();
}

TEST(Corruption, NonFiniteQValuesAreRefusedInCsvAndBinary) {
  const std::string header = "s,q0,q1,q2,q3,q4,q5\n";
  for (const char* v : {"nan", "NaN", "inf", "-inf", "infinity", "1e999"}) {
    const std::string csv = header + "0,0,0," + v + ",0,0,0\n";
    const std::string msg = error_of([&] { (void)decode_qtable_csv(csv, "q_table.csv", 1, 6); });
    EXPECT_NE(msg.find("line 2"), std::string::npos) << v << ": " << msg;
    EXPECT_TRUE(one_line(msg));
  }
  for (double x : {std::numeric_limits<double>::quiet_NaN(), std::numeric_limits<double>::infinity(),
                   -std::numeric_limits<double>::infinity()}) {
    std::vector<double> q(6, 0.0);
    q[4] = x;
    const std::string payload(reinterpret_cast<const char*>(q.data()), q.size() * sizeof(double));
    const std::string bytes = encode_binfile({BinKind::qtable, "taxi-v3", 1, 6}, payload);
    const std::string msg = error_of([&] { (void)decode_qtable_binary(bytes, "q_table.bin", "taxi-v3", 1, 6); });
    EXPECT_NE(msg.find("non-finite value at state 0, action 4"), std::string::npos) << msg;
  }
}

// A store with one finished run, as `smart-taxi train` leaves it.
std::string real_store(const fs::path& path) {
  {
    Store s(path);
    RunRecord r;
    r.name = "run-1";
    r.kind = "train";
    r.algo = "q-learning";
    r.seed = "0";
    r.config_toml = to_toml(small_config());
    const std::int64_t id = s.begin_run(r);
    std::vector<EpisodeRow> eps(5);
    for (int i = 0; i < 5; ++i) eps[static_cast<std::size_t>(i)].episode = i;
    s.finish_run(id, "finished", 0.5, "{}", eps, {});
  }
  return read_file(path);
}

TEST(Corruption, DamagedStoresAreRefusedWithOneLineOrStillRead) {
  const TempDir dir;
  const std::string good = real_store(dir.path() / "good.db");
  ASSERT_FALSE(good.empty());
  int refused = 0;
  auto open_copy = [&](const std::string& bytes, const std::string& what) {
    const fs::path p = dir.path() / "copy.db";
    for (const char* s : {"", "-wal", "-shm"}) fs::remove(p.string() + s);
    write_file_atomic(p, bytes);
    const std::string msg = error_of([&] {
      Store s(p);
      for (const RunRecord& r : s.list_runs()) (void)s.episodes(r.id);
    });
    if (!msg.empty()) {
      ++refused;
      ASSERT_TRUE(one_line(msg)) << what << ": " << msg;
      // Refused on opening or on reading, the message naming the file either way.
      ASSERT_NE(msg.find("copy.db"), std::string::npos) << what << ": " << msg;
    }
  };
  for (std::size_t pos = 0; pos < good.size(); pos += pos < 100 ? 1 : 401) {
    std::string bad = good;
    bad[pos] = static_cast<char>(bad[pos] ^ 0x5a);
    open_copy(bad, "flip at " + std::to_string(pos));
  }
  for (std::size_t len = 1; len < good.size(); len += len < 100 ? 3 : 1021) open_copy(good.substr(0, len), "cut");
  EXPECT_GT(refused, 50);
  EXPECT_EQ(read_file(dir.path() / "good.db"), good);
}

TEST(Corruption, AForeignFileOrDatabaseIsNotTakenForAStoreAndIsLeftAlone) {
  const TempDir dir;
  const fs::path text = dir.path() / "notes.db";
  write_file_atomic(text, std::string(5000, 'n'));
  EXPECT_NE(error_of([&] { Store s(text); }).find("not a database"), std::string::npos);
  EXPECT_EQ(read_file(text), std::string(5000, 'n'));

  const fs::path other = dir.path() / "other.db";
  sqlite3* db = nullptr;
  ASSERT_EQ(sqlite3_open(other.c_str(), &db), SQLITE_OK);
  ASSERT_EQ(sqlite3_exec(db, "CREATE TABLE photos (id INTEGER); INSERT INTO photos VALUES (1);", nullptr, nullptr, nullptr),
            SQLITE_OK);
  sqlite3_close(db);
  const std::string before = read_file(other);
  EXPECT_NE(error_of([&] { Store s(other); }).find("is not a Smart Taxi store"), std::string::npos);
  EXPECT_EQ(read_file(other), before);
}

// A small tmpfs mounted on a folder of the test (root only; skipped where mounting is refused).
class Mount {
 public:
  Mount(const fs::path& dir, const char* options, unsigned long flags) : dir_(dir) {
    ok_ = ::mount("tmpfs", dir.c_str(), "tmpfs", flags, options) == 0;
  }
  ~Mount() {
    if (ok_) ::umount2(dir_.c_str(), MNT_DETACH);
  }
  Mount(const Mount&) = delete;
  Mount& operator=(const Mount&) = delete;
  bool ok() const { return ok_; }

 private:
  fs::path dir_;
  bool ok_ = false;
};

TEST(Corruption, AFullDiskGivesAClearErrorAndKeepsTheEarlierFile) {
  const TempDir dir;
  const fs::path small = dir.path() / "small";
  fs::create_directory(small);
  const Mount m(small, "size=64k", 0);
  if (!m.ok()) GTEST_SKIP() << "cannot mount a 64 KiB tmpfs here (needs root / CAP_SYS_ADMIN)";
  const fs::path file = small / "q_table.bin";
  write_file_atomic(file, "the earlier results");
  const std::string msg = error_of([&] { write_file_atomic(file, std::string(1 << 20, 'q')); });
  EXPECT_NE(msg.find("No space left on device"), std::string::npos) << msg;
  EXPECT_NE(msg.find("q_table.bin"), std::string::npos) << msg;
  EXPECT_TRUE(one_line(msg));
  EXPECT_EQ(read_file(file), "the earlier results");
  int entries = 0;
  for (const auto& e : fs::directory_iterator(small)) {
    (void)e;
    ++entries;
  }
  EXPECT_EQ(entries, 1) << "the temporary file was not removed";
}

TEST(Corruption, AReadOnlyFolderGivesAClearErrorAndKeepsTheEarlierFile) {
  const TempDir dir;
  const fs::path ro = dir.path() / "ro";
  fs::create_directory(ro);
  Mount rw(ro, "size=64k", 0);
  if (!rw.ok()) GTEST_SKIP() << "cannot mount a tmpfs here (needs root / CAP_SYS_ADMIN)";
  write_file_atomic(ro / "config.toml", "earlier");
  // Remount read-only (root ignores file permissions, so chmod would prove nothing).
  if (::mount("tmpfs", ro.c_str(), "tmpfs", MS_REMOUNT | MS_RDONLY, "size=64k") != 0) {
    GTEST_SKIP() << "cannot remount the tmpfs read-only here";
  }
  const std::string msg = error_of([&] { write_file_atomic(ro / "config.toml", "new"); });
  EXPECT_NE(msg.find("Read-only file system"), std::string::npos) << msg;
  EXPECT_NE(error_of([&] { ensure_writable_dir(ro); }).find("Read-only file system"), std::string::npos);
  EXPECT_EQ(read_file(ro / "config.toml"), "earlier");
}

}  // namespace
}  // namespace smarttaxi
