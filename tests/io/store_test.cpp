// Store::write_together: the writes inside it are kept together (one commit) or not at all; the
// store's prepared statements kept across calls.
#include "smarttaxi/store.hpp"

#include <gtest/gtest.h>
#include <sqlite3.h>
#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <stdexcept>
#include <string>

#include <fmt/format.h>

#include "smarttaxi/crc32.hpp"
#include "smarttaxi/error.hpp"

namespace smarttaxi {
namespace {

namespace fs = std::filesystem;

RunRecord record(const std::string& name) {
  RunRecord r;
  r.name = name;
  r.kind = "sweep";
  r.group_name = "g";
  r.algo = "sarsa";
  r.seed = "0";
  r.config_toml = "x = 1\n";
  return r;
}

StoreRows one_episode(std::int64_t episode) {
  StoreRows rows;
  EpisodeRow e;
  e.episode = episode;
  e.ret = -3;
  e.steps = 4;
  rows.add(e);
  return rows;
}

TEST(StoreWriteTogether, KeepsEveryWriteOrNone) {
  const fs::path dir = fs::temp_directory_path() / fmt::format("st-store-together-{}", ::getpid());
  fs::remove_all(dir);
  fs::create_directories(dir);
  {
    Store store(dir / "s.db");
    // Two runs begun and one finished, in one commit: all there.
    store.write_together([&] {
      const std::int64_t a = store.begin_run(record("a"));
      (void)store.begin_run(record("b"));
      store.finish_run(a, "finished", 0.5, "{}", one_episode(7));
    });
    ASSERT_TRUE(store.find_run("a").has_value());
    ASSERT_TRUE(store.find_run("b").has_value());
    EXPECT_EQ(store.find_run("a")->status, "finished");
    EXPECT_EQ(store.find_run("b")->status, "running");
    ASSERT_EQ(store.episodes(store.find_run("a")->id).size(), 1U);
    EXPECT_EQ(store.episodes(store.find_run("a")->id)[0].episode, 7);
    // A write that throws (a run already finished) undoes the others of its group.
    EXPECT_THROW(store.write_together([&] {
      const std::int64_t c = store.begin_run(record("c"));
      store.set_status(store.find_run("b")->id, "failed");
      store.finish_run(c, "finished", 0.5, "{}", one_episode(1));
      (void)store.begin_run(record("a"));  // finished already: refused
    }),
                 Error);
    EXPECT_FALSE(store.find_run("c").has_value());
    EXPECT_EQ(store.find_run("b")->status, "running");
    // So does an exception of the caller's; and the store takes single writes after either.
    EXPECT_THROW(store.write_together([&] {
      (void)store.begin_run(record("d"));
      throw std::runtime_error("stop");
    }),
                 std::runtime_error);
    EXPECT_FALSE(store.find_run("d").has_value());
    const std::int64_t e = store.begin_run(record("e"));
    store.finish_run(e, "finished", 0.1, "{}", one_episode(2));
    EXPECT_EQ(store.find_run("e")->status, "finished");
    EXPECT_EQ(store.list_runs("g").size(), 3U);
  }
  fs::remove_all(dir);
}

// read_together: the lookups inside see the store as one snapshot and end their transaction, so
// another connection's write that commits afterwards is seen by the next read and this store's
// own writes go on; a read that throws ends it too.
TEST(StoreReadTogether, LooksUpInOneTransactionAndEndsIt) {
  const fs::path dir = fs::temp_directory_path() / fmt::format("st-store-read-{}", ::getpid());
  fs::remove_all(dir);
  fs::create_directories(dir);
  {
    Store store(dir / "s.db");
    (void)store.begin_run(record("a"));
    Store other(dir / "s.db");
    int found = 0;
    store.read_together([&] {
      found += store.find_run("a").has_value() ? 1 : 0;
      found += store.find_run("missing").has_value() ? 1 : 0;
    });
    EXPECT_EQ(found, 1);
    (void)other.begin_run(record("b"));  // not blocked: the read transaction has ended
    EXPECT_TRUE(store.find_run("b").has_value());
    EXPECT_THROW(store.read_together([&] { throw std::runtime_error("stop"); }), std::runtime_error);
    (void)store.begin_run(record("c"));
    EXPECT_TRUE(other.find_run("c").has_value());
  }
  fs::remove_all(dir);
}

// The store keeps its prepared statements across calls: one whose call threw comes back reset,
// so it holds no read transaction (which would hide what another process writes since, and
// refuse this one's next write) and serves the next call; a schema change made by another
// connection re-prepares them.
TEST(StoreStatements, AreReusedAfterAnErrorAndAfterAnotherConnectionChangesTheSchema) {
  const fs::path dir = fs::temp_directory_path() / fmt::format("st-store-stmts-{}", ::getpid());
  fs::remove_all(dir);
  fs::create_directories(dir);
  {
    Store one(dir / "s.db");
    Store other(dir / "s.db");
    const std::int64_t a = one.begin_run(record("a"));
    one.finish_run(a, "finished", 0.5, "{}", one_episode(3));
    // Refused after its query found the finished row (the statement was left on that row).
    EXPECT_THROW((void)one.begin_run(record("a")), Error);
    // Refused after its query found no row: the run was removed by the other connection.
    const std::int64_t b = one.begin_run(record("b"));
    ASSERT_TRUE(other.remove_run("b"));
    EXPECT_THROW(one.finish_run(b, "finished", 0.5, "{}", one_episode(1)), Error);
    // What the other connection writes now is seen here, and this one still writes.
    const std::int64_t z = other.begin_run(record("z"));
    other.finish_run(z, "finished", 0.25, "{\"z\": 1}", one_episode(9));
    ASSERT_TRUE(one.find_run("z").has_value());
    EXPECT_EQ(one.find_run("z")->summary_json, "{\"z\": 1}");
    const std::int64_t c = one.begin_run(record("c"));
    one.finish_run(c, "finished", 0.5, "{}", one_episode(4));
    ASSERT_TRUE(other.find_run("c").has_value());
    EXPECT_EQ(other.find_run("c")->status, "finished");
    ASSERT_EQ(other.episodes(c).size(), 1U);
    EXPECT_EQ(other.episodes(c)[0].episode, 4);
    // Another connection changes the schema (a table added): the kept statements still work.
    other.vacuum();
    {
      sqlite3* db = nullptr;
      ASSERT_EQ(sqlite3_open((dir / "s.db").c_str(), &db), SQLITE_OK);
      ASSERT_EQ(sqlite3_exec(db, "CREATE TABLE extra (x INTEGER)", nullptr, nullptr, nullptr), SQLITE_OK);
      sqlite3_close(db);
    }
    const std::int64_t d = one.begin_run(record("d"));
    one.set_status(d, "failed");
    EXPECT_EQ(one.find_run("d")->status, "failed");
    EXPECT_EQ(one.list_runs("g").size(), 4U);  // a, z, c, d
  }
  fs::remove_all(dir);
}

// add_run stores what begin_run and finish_run store, in one insert, and refuses and replaces
// as begin_run does.
TEST(StoreAddRun, StoresWhatABeginAndAFinishStore) {
  const fs::path dir = fs::temp_directory_path() / fmt::format("st-store-add-{}", ::getpid());
  fs::remove_all(dir);
  fs::create_directories(dir);
  {
    Store store(dir / "s.db");
    RunRecord rec = record("two-steps");
    rec.command_line = "smart-taxi sweep";
    rec.tool_version = "v";
    rec.folder = "f";
    rec.label = "alpha=0.5";
    rec.started_at = "2026-12-24T00:00:00Z";
    StoreRows rows = one_episode(5);
    TripRow t;
    t.episode = 5;
    t.origin = "R";
    t.fare = 7.25;
    rows.add(t);
    const std::int64_t a = store.begin_run(rec);
    store.finish_run(a, "finished", 0.75, "{\"x\": 1}", rows);
    rec.name = "one-insert";
    // A run of that name left running (killed) is replaced.
    (void)store.begin_run(rec);
    const std::int64_t b = store.add_run(rec, "finished", 0.75, "{\"x\": 1}", rows);
    const RunRecord x = *store.find_run("two-steps");
    const RunRecord y = *store.find_run("one-insert");
    EXPECT_EQ(y.id, b);
    for (auto [u, v] : {std::pair{x.kind, y.kind}, {x.group_name, y.group_name}, {x.label, y.label}, {x.algo, y.algo},
                        {x.seed, y.seed}, {x.config_toml, y.config_toml}, {x.command_line, y.command_line},
                        {x.tool_version, y.tool_version}, {x.status, y.status}, {x.started_at, y.started_at},
                        {x.summary_json, y.summary_json}, {x.folder, y.folder}}) {
      EXPECT_EQ(u, v);
    }
    EXPECT_EQ(y.status, "finished");
    EXPECT_EQ(y.wall_seconds, 0.75);
    EXPECT_EQ(y.finished_at.size(), std::string("2026-12-24T00:00:00Z").size());
    ASSERT_EQ(store.episodes(b).size(), 1U);
    EXPECT_EQ(store.episodes(b)[0].episode, 5);
    ASSERT_EQ(store.trips(b).size(), 1U);
    EXPECT_EQ(store.trips(b)[0].fare, 7.25);
    EXPECT_EQ(store.list_runs("g").size(), 2U);  // the running one replaced
    // A finished run of that name is refused, and nothing of the refused one is kept.
    EXPECT_THROW((void)store.add_run(rec, "finished", 1, "{}", one_episode(9)), Error);
    EXPECT_EQ(store.find_run("one-insert")->id, b);
    ASSERT_EQ(store.episodes(b).size(), 1U);
    EXPECT_EQ(store.episodes(b)[0].episode, 5);
  }
  fs::remove_all(dir);
}

// The chunk blob of one run's episodes as stored, read with SQLite itself.
std::string stored_chunk(const fs::path& db_path, std::int64_t run_id) {
  sqlite3* db = nullptr;
  EXPECT_EQ(sqlite3_open(db_path.c_str(), &db), SQLITE_OK);
  sqlite3_stmt* st = nullptr;
  EXPECT_EQ(sqlite3_prepare_v2(db, "SELECT data FROM episode_chunks WHERE run_id=? AND chunk=0", -1, &st, nullptr),
            SQLITE_OK);
  sqlite3_bind_int64(st, 1, run_id);
  std::string blob;
  if (sqlite3_step(st) == SQLITE_ROW) {
    blob.assign(static_cast<const char*>(sqlite3_column_blob(st, 0)), static_cast<std::size_t>(sqlite3_column_bytes(st, 0)));
  }
  sqlite3_finalize(st);
  sqlite3_close(db);
  return blob;
}

// The rows' bytes as the chunk format says (store.hpp, store.cpp): "STR1", the row count and the
// CRC-32 of the rows (little-endian u32s), then per episode the zigzag varints of the episode's
// difference to the previous one (from -1), the return as a number, steps, penalties, a flags
// byte, epsilon, fare and income as numbers, the weather's length and bytes; a number is tag 0
// and a zigzag varint if whole, tag 1 and its cents if a dollar amount, else tag 2 and its 8
// bytes. Written through a chunk sealed before the finish (StoreRows::seal) and through the
// open one alike; older stores hold these bytes, so they must not change.
TEST(StoreRowsFormat, AChunkHoldsTheBytesTheFormatDescribes) {
  const fs::path dir = fs::temp_directory_path() / fmt::format("st-store-format-{}", ::getpid());
  fs::remove_all(dir);
  fs::create_directories(dir);
  auto rows_of = [] {
    StoreRows rows;
    EpisodeRow e;
    e.episode = 0;
    e.ret = -3;
    e.steps = 4;
    e.penalties = 1;
    e.success = true;
    e.epsilon = 0.1;  // 10 cents for the format
    e.fare = 7.5;
    e.income = -2.38;
    e.weather = "rain";
    rows.add(e);
    EpisodeRow f;
    f.episode = 2;
    f.ret = -0.0;                     // not whole for the format: its bits keep the sign
    f.steps = -1;
    f.truncated = true;
    f.epsilon = 9007199254740992.0;   // 2^53: still whole
    f.fare = 0.125;                   // 12.5 cents: not a dollar amount
    f.income = 0.005;                 // half a cent, rounds to 1 cent: not one either
    rows.add(f);
    return rows;
  };
  const std::string body =
      std::string("\x02\x00\x05\x08\x02\x01", 6) + std::string("\x01\x14", 2) +
      std::string("\x01\xdc\x0b", 3) + std::string("\x01\xdb\x03", 3) + std::string("\x04rain", 5) +
      std::string("\x04\x02\x00\x00\x00\x00\x00\x00\x00\x80", 10) + std::string("\x01\x00\x02", 3) +
      std::string("\x00\x80\x80\x80\x80\x80\x80\x80\x20", 9) +
      std::string("\x02\x00\x00\x00\x00\x00\x00\xc0\x3f", 9) +
      std::string("\x02\x7b\x14\xae\x47\xe1\x7a\x74\x3f", 9) + std::string("\x00", 1);
  const std::uint32_t crc = crc32(body);
  std::string expected = "STR1";
  expected += std::string("\x02\x00\x00\x00", 4);
  for (int i = 0; i < 4; ++i) expected.push_back(static_cast<char>((crc >> (8 * i)) & 0xff));
  expected += body;
  {
    Store store(dir / "s.db");
    const std::int64_t open = store.begin_run(record("open"));
    store.finish_run(open, "finished", 0.5, "{}", rows_of());
    StoreRows sealed_rows = rows_of();
    sealed_rows.seal();
    const std::int64_t sealed = store.begin_run(record("sealed"));
    store.finish_run(sealed, "finished", 0.5, "{}", sealed_rows);
    EXPECT_EQ(stored_chunk(dir / "s.db", open), expected);
    EXPECT_EQ(stored_chunk(dir / "s.db", sealed), expected);
    // And they read back as written.
    const std::vector<EpisodeRow> back = store.episodes(sealed);
    ASSERT_EQ(back.size(), 2U);
    EXPECT_EQ(back[0].income, -2.38);
    EXPECT_TRUE(std::signbit(back[1].ret));
    EXPECT_EQ(back[1].fare, 0.125);
    EXPECT_EQ(back[1].income, 0.005);
    EXPECT_EQ(back[1].epsilon, 9007199254740992.0);
  }
  fs::remove_all(dir);
}

}  // namespace
}  // namespace smarttaxi
