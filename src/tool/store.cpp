#include "smarttaxi/store.hpp"

#include <sqlite3.h>

#include <fcntl.h>
#include <sys/file.h>
#include <unistd.h>

#include <cmath>
#include <cstring>
#include <ctime>
#include <memory>
#include <type_traits>

#include <fmt/format.h>

#include "smarttaxi/atomic_file.hpp"
#include "smarttaxi/crc32.hpp"
#include "smarttaxi/error.hpp"
#include "smarttaxi/format.hpp"

namespace smarttaxi {

namespace {

// Version 1 kept one SQLite row per episode and per trip (tables episodes and trips); version
// 2 keeps them in chunks. A version-1 store is upgraded on opening (its old rows stay readable
// until `vacuum` moves them).
constexpr int kSchemaVersion = 2;

constexpr const char* kSchema = R"sql(
CREATE TABLE IF NOT EXISTS runs (
  id INTEGER PRIMARY KEY,
  name TEXT NOT NULL UNIQUE,
  kind TEXT NOT NULL,
  group_name TEXT NOT NULL DEFAULT '',
  label TEXT NOT NULL DEFAULT '',
  algo TEXT NOT NULL,
  seed TEXT NOT NULL,
  config_toml TEXT NOT NULL,
  command_line TEXT NOT NULL,
  tool_version TEXT NOT NULL,
  status TEXT NOT NULL,
  started_at TEXT NOT NULL,
  finished_at TEXT NOT NULL DEFAULT '',
  wall_seconds REAL NOT NULL DEFAULT 0,
  summary_json TEXT NOT NULL DEFAULT '',
  folder TEXT NOT NULL DEFAULT ''
);
CREATE INDEX IF NOT EXISTS runs_group ON runs(group_name);
CREATE INDEX IF NOT EXISTS runs_kind ON runs(kind);
CREATE INDEX IF NOT EXISTS runs_status ON runs(status);
CREATE TABLE IF NOT EXISTS episode_chunks (
  run_id INTEGER NOT NULL REFERENCES runs(id) ON DELETE CASCADE,
  chunk INTEGER NOT NULL,
  rows INTEGER NOT NULL,
  data BLOB NOT NULL,
  PRIMARY KEY (run_id, chunk)
) WITHOUT ROWID;
CREATE TABLE IF NOT EXISTS trip_chunks (
  run_id INTEGER NOT NULL REFERENCES runs(id) ON DELETE CASCADE,
  chunk INTEGER NOT NULL,
  rows INTEGER NOT NULL,
  data BLOB NOT NULL,
  PRIMARY KEY (run_id, chunk)
) WITHOUT ROWID;
)sql";

// ---- the compact rows: a chunk is "STR1", u32 rows, u32 CRC-32 of the rest, then the rows.

// One row, made in a buffer on the stack and appended to its chunk at once (a call and a
// capacity check per value showed in profiles of the 800-run sweep).
class RowWriter {
 public:
  explicit RowWriter(std::string& out) : out_(out) {}
  RowWriter(const RowWriter&) = delete;
  RowWriter& operator=(const RowWriter&) = delete;
  // Seven bits a byte, low first, the high bit set on all but the last.
  void varint(std::uint64_t v) {
    room(10);
    while (v >= 0x80) {
      *p_++ = static_cast<char>((v & 0x7f) | 0x80);
      v >>= 7;
    }
    *p_++ = static_cast<char>(v);
  }
  void integer(std::int64_t v) {
    varint((static_cast<std::uint64_t>(v) << 1) ^ static_cast<std::uint64_t>(v >> 63));  // zigzag
  }
  void byte(std::uint8_t b) {
    room(1);
    *p_++ = static_cast<char>(b);
  }
  void text(const std::string& s) {
    varint(s.size());
    if (s.size() <= static_cast<std::size_t>(std::end(buf_) - p_)) {
      std::memcpy(p_, s.data(), s.size());
      p_ += s.size();
    } else {
      flush();
      out_ += s;
    }
  }
  // A number: tag 0 and an integer if it is one, tag 1 and cents if it is a dollar amount, else
  // tag 2 and its 8 bytes (little-endian).
  void num(double x) {
    constexpr double kBig = 9007199254740992.0;  // 2^53
    if (std::fabs(x) <= kBig && !(x == 0 && std::signbit(x))) {  // not NaN, not -0
      // Whole: its truncation, exact for |x| <= 2^53 (std::trunc is a libm call without SSE4.1).
      const auto whole = static_cast<std::int64_t>(x);
      if (static_cast<double>(whole) == x) {
        byte(0);
        integer(whole);
        return;
      }
      const double c = round_half_away(x * 100);
      if (std::fabs(c) <= kBig && c / 100.0 == x) {
        byte(1);
        integer(static_cast<std::int64_t>(c));
        return;
      }
    }
    std::uint64_t bits = 0;
    std::memcpy(&bits, &x, sizeof x);
    room(9);
    *p_++ = 2;
    for (int i = 0; i < 8; ++i) *p_++ = static_cast<char>((bits >> (8 * i)) & 0xff);
  }
  /// Appends what is made (also done at the end).
  void flush() {
    out_.append(buf_, static_cast<std::size_t>(p_ - buf_));
    p_ = buf_;
  }
  ~RowWriter() { flush(); }

  /// std::round (halves away from zero), without its libm call: exact, as y - trunc(y) is.
  static double round_half_away(double y) {
    constexpr double k52 = 4503599627370496.0;  // 2^52: from here on every double is whole
    if (!(std::fabs(y) < k52)) return y;
    const auto t = static_cast<double>(static_cast<std::int64_t>(y));
    const double f = y - t;
    if (f >= 0.5) return t + 1;
    if (f <= -0.5) return t - 1;
    return t;
  }

 private:
  void room(std::size_t n) {
    if (static_cast<std::size_t>(std::end(buf_) - p_) < n) flush();
  }
  std::string& out_;
  char buf_[128];
  char* p_ = buf_;
};

class RowReader {
 public:
  RowReader(std::string_view data, const std::string& what) : p_(data), what_(what) {}
  [[noreturn]] void bad() const { throw Error(fmt::format("{} is damaged", what_)); }
  std::uint64_t varint() {
    std::uint64_t v = 0;
    for (int shift = 0; shift < 64; shift += 7) {
      if (p_.empty()) bad();
      const auto b = static_cast<unsigned char>(p_.front());
      p_.remove_prefix(1);
      v |= static_cast<std::uint64_t>(b & 0x7f) << shift;
      if ((b & 0x80) == 0) return v;
    }
    bad();
  }
  std::int64_t integer() {
    const std::uint64_t z = varint();
    return static_cast<std::int64_t>((z >> 1) ^ (~(z & 1) + 1));
  }
  std::string text() {
    const std::uint64_t n = varint();
    if (n > p_.size()) bad();
    std::string s(p_.substr(0, n));
    p_.remove_prefix(n);
    return s;
  }
  std::uint8_t byte() {
    if (p_.empty()) bad();
    const auto b = static_cast<std::uint8_t>(p_.front());
    p_.remove_prefix(1);
    return b;
  }
  double num() {
    switch (byte()) {
      case 0: return static_cast<double>(integer());
      case 1: return static_cast<double>(integer()) / 100.0;
      case 2: {
        if (p_.size() < 8) bad();
        std::uint64_t bits = 0;
        for (int i = 0; i < 8; ++i) bits |= static_cast<std::uint64_t>(static_cast<unsigned char>(p_[i])) << (8 * i);
        p_.remove_prefix(8);
        double x = 0;
        std::memcpy(&x, &bits, sizeof x);
        return x;
      }
      default: bad();
    }
  }
  bool done() const { return p_.empty(); }

 private:
  std::string_view p_;
  const std::string& what_;
};

constexpr std::string_view kChunkMagic = "STR1";

// Episode numbers are coded as the difference to the previous row's (wrapping, so any int64 works).
std::int64_t delta(std::int64_t x, std::int64_t prev) {
  return static_cast<std::int64_t>(static_cast<std::uint64_t>(x) - static_cast<std::uint64_t>(prev));
}
std::int64_t undelta(std::int64_t prev, std::int64_t d) {
  return static_cast<std::int64_t>(static_cast<std::uint64_t>(prev) + static_cast<std::uint64_t>(d));
}

void put_u32(std::string& out, std::uint32_t v) {
  for (int i = 0; i < 4; ++i) out.push_back(static_cast<char>((v >> (8 * i)) & 0xff));
}
std::uint32_t get_u32(std::string_view p) {
  std::uint32_t v = 0;
  for (int i = 0; i < 4; ++i) v |= static_cast<std::uint32_t>(static_cast<unsigned char>(p[static_cast<std::size_t>(i)])) << (8 * i);
  return v;
}

// The rows of a chunk blob after its header is checked; the row count in `rows`.
std::string_view chunk_body(std::string_view blob, const std::string& what, std::uint32_t& rows) {
  if (blob.size() < 12 || blob.substr(0, 4) != kChunkMagic) throw Error(fmt::format("{} is damaged", what));
  rows = get_u32(blob.substr(4));
  const std::string_view body = blob.substr(12);
  if (crc32(body) != get_u32(blob.substr(8))) throw Error(fmt::format("{} is damaged (CRC mismatch)", what));
  return body;
}

// "store 'FILE': WHAT", WHAT being SQLite's message (e.g. "database or disk is full"). The Store
// constructor turns it into "cannot use the store ...". (No errno is added: SQLite keeps none for
// a full disk, and sqlite3_system_errno() can be stale.)
std::string store_error(sqlite3* db, const std::string& what) {
  const char* file = sqlite3_db_filename(db, "main");
  return fmt::format("store '{}': {}", file != nullptr && *file != '\0' ? file : "?", what);
}

}  // namespace

// The prepared statements of a Store, kept for its life and keyed by their SQL text: the 800-run
// sweep spent 4% of its time preparing the same few statements for every run. A statement is
// lent to one Stmt at a time (a second user of the same text meanwhile prepares its own) and
// comes back reset, its bindings cleared, whether its step succeeded or threw.
class StmtCache {
 public:
  explicit StmtCache(sqlite3* db) : db_(db) {}
  ~StmtCache() {
    for (const auto& e : entries_) sqlite3_finalize(e->st);
  }
  StmtCache(const StmtCache&) = delete;
  StmtCache& operator=(const StmtCache&) = delete;
  struct Entry {
    std::string sql;
    sqlite3_stmt* st = nullptr;
    bool lent = false;
  };
  /// The statement of `sql`, prepared on its first use; nullptr if it is lent already.
  Entry* lend(const char* sql) {
    for (const auto& e : entries_) {
      if (e->sql == sql) {
        if (e->lent) return nullptr;
        e->lent = true;
        return e.get();
      }
    }
    auto e = std::make_unique<Entry>();
    e->sql = sql;
    if (sqlite3_prepare_v2(db_, sql, -1, &e->st, nullptr) != SQLITE_OK) {
      sqlite3_finalize(e->st);
      throw Error(store_error(db_, sqlite3_errmsg(db_)));
    }
    e->lent = true;
    entries_.push_back(std::move(e));
    return entries_.back().get();
  }

 private:
  sqlite3* db_;
  std::vector<std::unique_ptr<Entry>> entries_;
};

namespace {

class Stmt {
 public:
  /// A statement of its own, finalized at the end.
  Stmt(sqlite3* db, const char* sql) : db_(db) { prepare(sql); }
  /// The cache's statement of `sql` (one of its own if that is in use), given back at the end.
  Stmt(StmtCache& cache, sqlite3* db, const char* sql) : db_(db), lent_(cache.lend(sql)) {
    if (lent_ != nullptr) st_ = lent_->st;
    else prepare(sql);
  }
  ~Stmt() {
    if (lent_ == nullptr) {
      sqlite3_finalize(st_);
      return;
    }
    sqlite3_reset(st_);
    sqlite3_clear_bindings(st_);
    lent_->lent = false;
  }
  Stmt(const Stmt&) = delete;
  Stmt& operator=(const Stmt&) = delete;
  Stmt& bind(int i, const std::string& v) {
    sqlite3_bind_text(st_, i, v.c_str(), static_cast<int>(v.size()), SQLITE_TRANSIENT);
    return *this;
  }
  Stmt& bind(int i, std::int64_t v) {
    sqlite3_bind_int64(st_, i, v);
    return *this;
  }
  Stmt& bind(int i, double v) {
    sqlite3_bind_double(st_, i, v);
    return *this;
  }
  /// Steps once; true while a row is available.
  bool step() {
    const int rc = sqlite3_step(st_);
    if (rc == SQLITE_ROW) return true;
    if (rc == SQLITE_DONE) return false;
    throw Error(store_error(db_, sqlite3_errmsg(db_)));
  }
  void reset() {
    sqlite3_reset(st_);
    sqlite3_clear_bindings(st_);
  }
  std::string text(int i) const {
    const auto* p = sqlite3_column_text(st_, i);
    return p ? std::string(reinterpret_cast<const char*>(p), static_cast<std::size_t>(sqlite3_column_bytes(st_, i))) : "";
  }
  std::int64_t i64(int i) const { return sqlite3_column_int64(st_, i); }
  double f64(int i) const { return sqlite3_column_double(st_, i); }
  std::string_view blob(int i) const {
    const void* p = sqlite3_column_blob(st_, i);
    return p ? std::string_view(static_cast<const char*>(p), static_cast<std::size_t>(sqlite3_column_bytes(st_, i)))
             : std::string_view();
  }
  sqlite3_stmt* get() const { return st_; }

 private:
  void prepare(const char* sql) {
    if (sqlite3_prepare_v2(db_, sql, -1, &st_, nullptr) != SQLITE_OK) {
      throw Error(store_error(db_, sqlite3_errmsg(db_)));
    }
  }
  sqlite3* db_;
  StmtCache::Entry* lent_ = nullptr;
  sqlite3_stmt* st_ = nullptr;
};

constexpr const char* kRunColumns =
    "id, name, kind, group_name, algo, seed, config_toml, command_line, tool_version, status, started_at, "
    "finished_at, wall_seconds, summary_json, folder, label";

RunRecord read_run(const Stmt& st) {
  RunRecord r;
  r.id = st.i64(0);
  r.name = st.text(1);
  r.kind = st.text(2);
  r.group_name = st.text(3);
  r.algo = st.text(4);
  r.seed = st.text(5);
  r.config_toml = st.text(6);
  r.command_line = st.text(7);
  r.tool_version = st.text(8);
  r.status = st.text(9);
  r.started_at = st.text(10);
  r.finished_at = st.text(11);
  r.wall_seconds = st.f64(12);
  r.summary_json = st.text(13);
  r.folder = st.text(14);
  r.label = st.text(15);
  return r;
}

}  // namespace

std::string utc_now() {
  const std::time_t t = std::time(nullptr);
  std::tm tm{};
  gmtime_r(&t, &tm);
  char buf[32];
  std::strftime(buf, sizeof buf, "%Y-%m-%dT%H:%M:%SZ", &tm);
  return buf;
}

void StoreRows::Chunks::write_header(std::string& chunk, std::uint32_t rows) {
  std::string head(kChunkMagic);
  put_u32(head, rows);
  put_u32(head, crc32(std::string_view(chunk).substr(kHeader)));
  chunk.replace(0, kHeader, head);
}

void StoreRows::Chunks::seal() {
  if (open_rows == 0) return;
  // The header goes into the room kept for it: the chunk is not copied.
  write_header(open, open_rows);
  sealed.push_back(std::move(open));
  open.assign(kHeader, '\0');
  open_rows = 0;
  last_episode = -1;
}

void StoreRows::seal() {
  episodes_.seal();
  trips_.seal();
}

void StoreRows::add(const EpisodeRow& e) {
  Chunks& c = episodes_;
  {
    RowWriter w(c.open);
    w.integer(delta(e.episode, c.last_episode));
    w.num(e.ret);
    w.integer(e.steps);
    w.integer(e.penalties);
    w.byte(static_cast<std::uint8_t>((e.success ? 1 : 0) | (e.truncated ? 2 : 0)));
    w.num(e.epsilon);
    w.num(e.fare);
    w.num(e.income);
    w.text(e.weather);
  }
  c.last_episode = e.episode;
  ++c.rows;
  if (++c.open_rows == kChunk) c.seal();
}

void StoreRows::add(const TripRow& t) {
  Chunks& c = trips_;
  {
    RowWriter w(c.open);
    w.integer(delta(t.episode, c.last_episode));
    w.integer(t.pickup_step);
    w.integer(t.dropoff_step);
    w.text(t.origin);
    w.text(t.destination);
    w.text(t.original_destination);
    w.integer(t.cells);
    w.integer(t.steps_on_board);
    w.num(t.fare);
    w.text(t.weather);
  }
  c.last_episode = t.episode;
  ++c.rows;
  if (++c.open_rows == kChunk) c.seal();
}

std::vector<EpisodeRow> StoreRows::decode_episodes(std::string_view blob, const std::string& what) {
  std::uint32_t n = 0;
  RowReader r(chunk_body(blob, what, n), what);
  std::vector<EpisodeRow> out;
  out.reserve(std::min<std::uint32_t>(n, kChunk));
  std::int64_t last = -1;
  for (std::uint32_t i = 0; i < n; ++i) {
    EpisodeRow e;
    e.episode = undelta(last, r.integer());
    last = e.episode;
    e.ret = r.num();
    e.steps = r.integer();
    e.penalties = r.integer();
    const std::uint8_t flags = r.byte();
    if (flags > 3) r.bad();
    e.success = (flags & 1) != 0;
    e.truncated = (flags & 2) != 0;
    e.epsilon = r.num();
    e.fare = r.num();
    e.income = r.num();
    e.weather = r.text();
    out.push_back(std::move(e));
  }
  if (!r.done()) r.bad();
  return out;
}

std::vector<TripRow> StoreRows::decode_trips(std::string_view blob, const std::string& what) {
  std::uint32_t n = 0;
  RowReader r(chunk_body(blob, what, n), what);
  std::vector<TripRow> out;
  out.reserve(std::min<std::uint32_t>(n, kChunk));
  std::int64_t last = -1;
  for (std::uint32_t i = 0; i < n; ++i) {
    TripRow t;
    t.episode = undelta(last, r.integer());
    last = t.episode;
    t.pickup_step = r.integer();
    t.dropoff_step = r.integer();
    t.origin = r.text();
    t.destination = r.text();
    t.original_destination = r.text();
    t.cells = r.integer();
    t.steps_on_board = r.integer();
    t.fare = r.num();
    t.weather = r.text();
    out.push_back(std::move(t));
  }
  if (!r.done()) r.bad();
  return out;
}

namespace {

// `path` as a file: URI (RFC 3986: every byte but the unreserved ones and '/' percent-encoded).
std::string file_uri(const std::filesystem::path& path) {
  std::error_code ec;
  std::filesystem::path abs = std::filesystem::absolute(path, ec);
  if (ec) abs = path;
  return "file:" + percent_encoded(abs.string(), "/-._~");
}

}  // namespace

void Store::open_to_read() {
  int version = 0;
  std::int64_t tables = 0;
  const auto read_one = [&](const char* sql, auto& out) {
    sqlite3_stmt* st = nullptr;
    int rc = sqlite3_prepare_v2(db_, sql, -1, &st, nullptr);
    if (rc == SQLITE_OK) {
      rc = sqlite3_step(st);
      if (rc == SQLITE_ROW) {
        out = static_cast<std::remove_reference_t<decltype(out)>>(sqlite3_column_int64(st, 0));
        rc = SQLITE_OK;
      }
    }
    sqlite3_finalize(st);
    return rc;
  };
  // Opens `name` read-only and reads the schema version and the number of tables, in one read
  // transaction (a store being created commits its tables and version together). False, with
  // the connection closed, where SQLite refuses to read the store read-only (a WAL store without
  // a writable -shm file: SQLITE_READONLY or SQLITE_CANTOPEN).
  const auto open = [&](const std::string& name, int flags) {
    int rc = sqlite3_open_v2(name.c_str(), &db_, flags | SQLITE_OPEN_READONLY | SQLITE_OPEN_FULLMUTEX, nullptr);
    if (rc == SQLITE_OK) {
      sqlite3_busy_timeout(db_, 30000);
      rc = sqlite3_exec(db_, "BEGIN", nullptr, nullptr, nullptr);
    }
    if (rc == SQLITE_OK) rc = read_one("PRAGMA user_version", version);
    if (rc == SQLITE_OK) rc = read_one("SELECT count(*) FROM sqlite_master WHERE type='table'", tables);
    if (rc == SQLITE_OK) rc = sqlite3_exec(db_, "COMMIT", nullptr, nullptr, nullptr);
    if (rc == SQLITE_OK) return true;
    const std::string msg = db_ != nullptr ? sqlite3_errmsg(db_) : "out of memory";
    sqlite3_close(db_);
    db_ = nullptr;
    if ((rc & 0xff) == SQLITE_READONLY || (rc & 0xff) == SQLITE_CANTOPEN) return false;
    throw Error(fmt::format("cannot use the store '{}': {}", path_.string(), msg));
  };
  if (!open(path_.string(), 0)) {
    if (!open(file_uri(path_) + "?immutable=1", SQLITE_OPEN_URI)) {
      throw Error(fmt::format("cannot read the store '{}': this user may not read it", path_.string()));
    }
    unlocked_ = true;
  }
  const auto fail = [&](const std::string& why) {
    sqlite3_close(db_);
    db_ = nullptr;
    throw Error(fmt::format("cannot use the store '{}': {}", path_.string(), why));
  };
  if (tables == 0) fail("it has no tables (not a Smart Taxi store, or an empty file)");
  if (version == 1) fail("it was written by an older smart-taxi, and this user may not write it to bring it up to date");
  if (version != kSchemaVersion) {
    fail(fmt::format("it is not a Smart Taxi store (schema version {}, expected {})", version, kSchemaVersion));
  }
  stmts_ = std::make_unique<StmtCache>(db_);
}

Store::Store(const std::filesystem::path& path, Access access) : path_(path) {
  if (access == Access::read) {
    std::error_code ec;
    if (!std::filesystem::is_regular_file(path, ec)) throw Error(fmt::format("no store at '{}'", path.string()));
    // A store this user may write is opened as a writer opens it (so that its close tidies the
    // write-ahead log away, and a store of schema 1 is brought up to date, as before); only
    // one it may not write is opened read-only.
    const std::filesystem::path dir = path.has_parent_path() ? path.parent_path() : std::filesystem::path(".");
    if (::access(path.c_str(), W_OK) != 0 || ::access(dir.c_str(), W_OK) != 0) {
      open_to_read();
      return;
    }
  }
  if (path.has_parent_path()) {
    std::error_code ec;
    std::filesystem::create_directories(path.parent_path(), ec);
    if (ec) throw Error(fmt::format("cannot create folder '{}' for the store: {}", path.parent_path().string(), ec.message()));
  }
  if (sqlite3_open_v2(path.c_str(), &db_, SQLITE_OPEN_READWRITE | SQLITE_OPEN_CREATE | SQLITE_OPEN_FULLMUTEX, nullptr) !=
      SQLITE_OK) {
    const std::string msg = db_ ? sqlite3_errmsg(db_) : "out of memory";
    sqlite3_close(db_);
    db_ = nullptr;
    throw Error(fmt::format("cannot open the store '{}': {}", path.string(), msg));
  }
  sqlite3_busy_timeout(db_, 30000);
  stmts_ = std::make_unique<StmtCache>(db_);
  // Alone with the store (no other process holds its lock file) and its write-ahead log is
  // there: the last process that had it open did not close it (a crash), so it is checked below.
  // Otherwise no check: a clean close removes the log. A store whose folder takes no lock
  // file (read-only) is used without the check.
  bool crashed = false;
  {
    const std::string lock_path = path.string() + ".lock";
    lock_fd_ = ::open(lock_path.c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0644);
    if (lock_fd_ >= 0) {
      if (::flock(lock_fd_, LOCK_EX | LOCK_NB) == 0) {
        std::error_code ec;
        const std::filesystem::path wal = path.string() + "-wal";
        crashed = std::filesystem::exists(wal, ec) && std::filesystem::file_size(wal, ec) > 0 && !ec;
      }
    }
  }
  try {
    // A file that is not a database fails here ("file is not a database").
    int user_version = 0;
    // One read transaction for both reads: another process creating the store at the same moment
    // commits its tables and their version together, so both are seen or neither.
    exec("BEGIN");
    {
      Stmt st(db_, "PRAGMA user_version");
      if (st.step()) user_version = static_cast<int>(st.i64(0));
    }
    {
      Stmt st(db_, "SELECT count(*) FROM sqlite_master WHERE type='table'");
      st.step();
      const std::int64_t tables = st.i64(0);
      // Version 1 (per-episode rows) is upgraded below: its tables stay, the chunk tables are added.
      if (tables > 0 && user_version != kSchemaVersion && user_version != 1) {
        throw Error(fmt::format("'{}' is not a Smart Taxi store (schema version {}, expected {})", path.string(),
                                user_version, kSchemaVersion));
      }
    }
    exec("COMMIT");
    exec("PRAGMA journal_mode=WAL");
    exec("PRAGMA synchronous=NORMAL");
    exec("PRAGMA foreign_keys=ON");
    exec("BEGIN IMMEDIATE");
    exec(kSchema);
    exec(fmt::format("PRAGMA user_version={}", kSchemaVersion).c_str());
    exec("COMMIT");
    if (crashed) {
      checked_on_open_ = true;
      Stmt check(db_, "PRAGMA quick_check");
      if (check.step() && check.text(0) != "ok") {
        throw Error(fmt::format("the store '{}' is corrupt: {}", path.string(), check.text(0)));
      }
    }
    // Others may open it now (they wait for this while it checks).
    if (lock_fd_ >= 0) ::flock(lock_fd_, LOCK_SH);
  } catch (const Error& e) {
    stmts_.reset();
    sqlite3_close(db_);
    db_ = nullptr;
    if (lock_fd_ >= 0) ::close(lock_fd_);
    lock_fd_ = -1;
    std::string msg = e.what();
    const std::string prefix = "store '";
    if (const auto end = msg.find("': "); msg.rfind(prefix, 0) == 0 && end != std::string::npos) {
      msg = fmt::format("cannot use the store '{}': {}", path.string(), msg.substr(end + 3));
    }
    throw Error(msg);
  }
}

Store::~Store() {
  stmts_.reset();  // every statement finalized, or the close would fail
  sqlite3_close(db_);
  if (lock_fd_ >= 0) ::close(lock_fd_);
}

void Store::exec(const char* sql) {
  char* err = nullptr;
  if (sqlite3_exec(db_, sql, nullptr, nullptr, &err) != SQLITE_OK) {
    std::string msg = err ? err : "unknown error";
    sqlite3_free(err);
    throw Error(store_error(db_, msg));
  }
}

std::int64_t Store::begin_run(const RunRecord& run) {
  std::lock_guard lock(mu_);
  // One transaction: two processes beginning the same name at once do not both delete and insert.
  begin_write();
  try {
    const std::int64_t id = insert_run(run, "running", "", 0, "");
    commit_write();
    return id;
  } catch (...) {
    rollback_write();
    throw;
  }
}

std::int64_t Store::add_run(const RunRecord& run, const std::string& status, double wall_seconds,
                            const std::string& summary_json, const StoreRows& rows) {
  std::lock_guard lock(mu_);
  begin_write();
  try {
    const std::int64_t id = insert_run(run, status, utc_now(), wall_seconds, summary_json);
    insert_rows(id, rows);
    commit_write();
    return id;
  } catch (...) {
    rollback_write();
    throw;
  }
}

std::int64_t Store::insert_run(const RunRecord& run, const std::string& status, const std::string& finished_at,
                               double wall_seconds, const std::string& summary_json) {
  {
    Stmt there(*stmts_, db_, "SELECT status FROM runs WHERE name=?");
    there.bind(1, run.name);
    if (there.step() && there.text(0) == "finished") {
      throw Error(fmt::format("store '{}': run '{}' has already finished", path_.string(), run.name));
    }
  }
  // A run of that name that never finished (killed) is started again from scratch.
  {
    Stmt del(*stmts_, db_, "DELETE FROM runs WHERE name=? AND status!='finished'");
    del.bind(1, run.name).step();
  }
  Stmt st(*stmts_, db_,
          "INSERT INTO runs (name, kind, group_name, algo, seed, config_toml, command_line, tool_version, status, "
          "started_at, folder, label, finished_at, wall_seconds, summary_json) VALUES (?,?,?,?,?,?,?,?,?,?,?,?,?,?,?)");
  st.bind(1, run.name).bind(2, run.kind).bind(3, run.group_name).bind(4, run.algo).bind(5, run.seed);
  st.bind(6, run.config_toml).bind(7, run.command_line).bind(8, run.tool_version).bind(9, status);
  st.bind(10, run.started_at.empty() ? utc_now() : run.started_at).bind(11, run.folder).bind(12, run.label);
  st.bind(13, finished_at).bind(14, wall_seconds).bind(15, summary_json);
  st.step();
  return sqlite3_last_insert_rowid(db_);
}

void Store::insert_rows(std::int64_t id, const StoreRows& rows) {
  for (const char* table : {"episode_chunks", "trip_chunks"}) {
    Stmt del(*stmts_, db_, fmt::format("DELETE FROM {} WHERE run_id=?", table).c_str());
    del.bind(1, id).step();
  }
  auto insert = [&](const char* table, const StoreRows::Chunks& c) {
    Stmt ins(*stmts_, db_, fmt::format("INSERT INTO {} (run_id, chunk, rows, data) VALUES (?,?,?,?)", table).c_str());
    std::int64_t k = 0;
    auto one = [&](const std::string& blob, std::int64_t n) {
      ins.bind(1, id).bind(2, k++).bind(3, n);
      sqlite3_bind_blob(ins.get(), 4, blob.data(), static_cast<int>(blob.size()), SQLITE_STATIC);
      ins.step();
      ins.reset();
    };
    for (const std::string& blob : c.sealed) one(blob, get_u32(std::string_view(blob).substr(4)));
    if (c.open_rows > 0) {
      std::string last = c.open;  // the open chunk, sealed (a copy of one chunk at most)
      StoreRows::Chunks::write_header(last, c.open_rows);
      one(last, c.open_rows);
    }
  };
  insert("episode_chunks", rows.episodes_);
  insert("trip_chunks", rows.trips_);
}

void Store::finish_run(std::int64_t id, const std::string& status, double wall_seconds, const std::string& summary_json,
                       const std::vector<EpisodeRow>& episodes, const std::vector<TripRow>& trips) {
  StoreRows rows;
  for (const EpisodeRow& e : episodes) rows.add(e);
  for (const TripRow& t : trips) rows.add(t);
  rows.seal();
  finish_run(id, status, wall_seconds, summary_json, rows);
}

void Store::finish_run(std::int64_t id, const std::string& status, double wall_seconds, const std::string& summary_json,
                       const StoreRows& rows) {
  std::lock_guard lock(mu_);
  begin_write();
  try {
    {
      // Another process may have replaced the run (same name) since it began: its rows are not ours.
      Stmt there(*stmts_, db_, "SELECT name FROM runs WHERE id=?");
      there.bind(1, id);
      if (!there.step()) {
        throw Error(fmt::format("store '{}': the run being finished was removed or replaced by another process",
                                path_.string()));
      }
    }
    insert_rows(id, rows);
    Stmt up(*stmts_, db_, "UPDATE runs SET status=?, finished_at=?, wall_seconds=?, summary_json=? WHERE id=?");
    up.bind(1, status).bind(2, utc_now()).bind(3, wall_seconds).bind(4, summary_json).bind(5, id);
    up.step();
    commit_write();
  } catch (...) {
    rollback_write();
    throw;
  }
}

void Store::begin_write() {
  if (!together_) Stmt(*stmts_, db_, "BEGIN IMMEDIATE").step();
}

void Store::commit_write() {
  if (!together_) Stmt(*stmts_, db_, "COMMIT").step();
}

void Store::rollback_write() {
  // Inside write_together the whole transaction goes: none of its writes is kept.
  sqlite3_exec(db_, "ROLLBACK", nullptr, nullptr, nullptr);
}

void Store::write_together(const std::function<void()>& writes) { in_one_transaction(true, writes); }

void Store::read_together(const std::function<void()>& reads) { in_one_transaction(false, reads); }

void Store::in_one_transaction(bool writes, const std::function<void()>& calls) {
  std::lock_guard lock(mu_);
  SMARTTAXI_CHECK(!together_);
  Stmt(*stmts_, db_, writes ? "BEGIN IMMEDIATE" : "BEGIN").step();
  together_ = writes;
  try {
    calls();
    together_ = false;
    Stmt(*stmts_, db_, "COMMIT").step();
  } catch (...) {
    together_ = false;
    sqlite3_exec(db_, "ROLLBACK", nullptr, nullptr, nullptr);  // a no-op if a write rolled it back
    throw;
  }
}

void Store::set_status(std::int64_t id, const std::string& status) {
  std::lock_guard lock(mu_);
  Stmt st(*stmts_, db_, "UPDATE runs SET status=? WHERE id=?");
  st.bind(1, status).bind(2, id).step();
}

std::optional<RunRecord> Store::find_run(const std::string& name) {
  std::lock_guard lock(mu_);
  Stmt st(*stmts_, db_, fmt::format("SELECT {} FROM runs WHERE name=?", kRunColumns).c_str());
  st.bind(1, name);
  if (st.step()) return read_run(st);
  return std::nullopt;
}

std::vector<RunRecord> Store::list_runs(const std::string& group_name) {
  RunFilter f;
  f.group_name = group_name;
  return list_runs(f);
}

std::vector<RunRecord> Store::list_runs(const RunFilter& f) {
  std::lock_guard lock(mu_);
  std::vector<RunRecord> out;
  std::string where;
  std::vector<std::string> args;
  auto cond = [&](const char* column, const std::string& value) {
    if (value.empty()) return;
    where += where.empty() ? " WHERE " : " AND ";
    where += fmt::format("{}=?", column);
    args.push_back(value);
  };
  cond("group_name", f.group_name);
  cond("kind", f.kind);
  cond("status", f.status);
  std::string sql = fmt::format("SELECT {} FROM runs{} ORDER BY id DESC", kRunColumns, where);
  if (f.limit > 0) sql += fmt::format(" LIMIT {}", f.limit);
  Stmt st(db_, sql.c_str());
  for (std::size_t i = 0; i < args.size(); ++i) st.bind(static_cast<int>(i + 1), args[i]);
  while (st.step()) out.push_back(read_run(st));
  return out;
}


namespace {

bool table_exists(sqlite3* db, const char* table) {
  Stmt st(db, "SELECT count(*) FROM sqlite_master WHERE type='table' AND name=?");
  st.bind(1, std::string(table)).step();
  return st.i64(0) > 0;
}

// A run's rows: its compact chunks in order (`decode` checks each: damage is one error naming
// the chunk), or, for a run stored before the chunks (schema version 1), the rows of
// `legacy_sql` read by `read_legacy` when the store still has that table.
template <class Row, class Decode, class ReadLegacy>
std::vector<Row> read_rows(sqlite3* db, std::int64_t run_id, const char* chunk_sql, const char* what, Decode decode,
                           bool (*has_legacy)(sqlite3*), const char* legacy_sql, ReadLegacy read_legacy) {
  std::vector<Row> out;
  {
    Stmt st(db, chunk_sql);
    st.bind(1, run_id);
    while (st.step()) {
      const std::vector<Row> rows = decode(st.blob(1), store_error(db, fmt::format("{} chunk {} of run {}", what, st.i64(0), run_id)));
      out.insert(out.end(), rows.begin(), rows.end());
    }
  }
  if (!out.empty() || !has_legacy(db)) return out;
  Stmt st(db, legacy_sql);
  st.bind(1, run_id);
  while (st.step()) out.push_back(read_legacy(st));
  return out;
}

}  // namespace

bool Store::has_legacy_rows_table(const char* table) { return table_exists(db_, table); }

std::vector<EpisodeRow> Store::episodes(std::int64_t run_id) {
  std::lock_guard lock(mu_);
  return read_rows<EpisodeRow>(
      db_, run_id, "SELECT chunk, data FROM episode_chunks WHERE run_id=? ORDER BY chunk", "episode",
      StoreRows::decode_episodes, [](sqlite3* db) { return table_exists(db, "episodes"); },
      "SELECT episode, return, steps, penalties, success, truncated, epsilon, fare, income, weather FROM episodes "
      "WHERE run_id=? ORDER BY episode",
      [](Stmt& st) {
        EpisodeRow e;
        e.episode = st.i64(0);
        e.ret = st.f64(1);
        e.steps = st.i64(2);
        e.penalties = st.i64(3);
        e.success = st.i64(4) != 0;
        e.truncated = st.i64(5) != 0;
        e.epsilon = st.f64(6);
        e.fare = st.f64(7);
        e.income = st.f64(8);
        e.weather = st.text(9);
        return e;
      });
}

std::vector<TripRow> Store::trips(std::int64_t run_id) {
  std::lock_guard lock(mu_);
  return read_rows<TripRow>(
      db_, run_id, "SELECT chunk, data FROM trip_chunks WHERE run_id=? ORDER BY chunk", "trip", StoreRows::decode_trips,
      [](sqlite3* db) { return table_exists(db, "trips"); },
      "SELECT episode, pickup_step, dropoff_step, origin, destination, original_destination, cells, "
      "steps_on_board, fare, weather FROM trips WHERE run_id=? ORDER BY trip",
      [](Stmt& st) {
        TripRow t;
        t.episode = st.i64(0);
        t.pickup_step = st.i64(1);
        t.dropoff_step = st.i64(2);
        t.origin = st.text(3);
        t.destination = st.text(4);
        t.original_destination = st.text(5);
        t.cells = st.i64(6);
        t.steps_on_board = st.i64(7);
        t.fare = st.f64(8);
        t.weather = st.text(9);
        return t;
      });
}

bool Store::remove_run(const std::string& name) {
  std::lock_guard lock(mu_);
  Stmt st(db_, "DELETE FROM runs WHERE name=?");
  st.bind(1, name).step();
  return sqlite3_changes(db_) > 0;
}

void Store::vacuum() {
  // Rows of a version-1 store move into chunks first, run by run.
  if (has_legacy_rows_table("episodes") || has_legacy_rows_table("trips")) {
    std::vector<std::int64_t> ids;
    {
      std::lock_guard lock(mu_);
      Stmt st(db_, "SELECT id FROM runs ORDER BY id");
      while (st.step()) ids.push_back(st.i64(0));
    }
    for (const std::int64_t id : ids) {
      std::optional<RunRecord> rec;
      {
        std::lock_guard lock(mu_);
        Stmt n(db_, "SELECT count(*) FROM episode_chunks WHERE run_id=?");
        n.bind(1, id).step();
        if (n.i64(0) > 0) continue;
        Stmt st(db_, fmt::format("SELECT {} FROM runs WHERE id=?", kRunColumns).c_str());
        st.bind(1, id);
        if (st.step()) rec = read_run(st);
      }
      if (!rec) continue;
      const std::vector<EpisodeRow> eps = episodes(id);
      const std::vector<TripRow> trs = trips(id);
      if (eps.empty() && trs.empty()) continue;
      StoreRows rows;
      for (const EpisodeRow& e : eps) rows.add(e);
      for (const TripRow& t : trs) rows.add(t);
      rows.seal();
      finish_run(id, rec->status, rec->wall_seconds, rec->summary_json, rows);
      std::lock_guard lock(mu_);
      Stmt keep(db_, "UPDATE runs SET finished_at=? WHERE id=?");  // the run's own, not now
      keep.bind(1, rec->finished_at).bind(2, id).step();
    }
    std::lock_guard lock(mu_);
    exec("BEGIN IMMEDIATE");
    exec("DROP TABLE IF EXISTS episodes; DROP TABLE IF EXISTS trips;");
    exec("COMMIT");
  }
  std::lock_guard lock(mu_);
  exec("VACUUM");
}

void Store::backup(const std::filesystem::path& to) {
  // Opened without locks (immutable: this user cannot write its folder), SQLite reads the main
  // file only, not the commits still in its write-ahead log: the copy would miss them.
  if (unlocked_) {
    throw Error(fmt::format("the store '{}' is open without locks (its folder is not writable here), which reads "
                            "past the commits in its write-ahead log: back it up as a user who can write there",
                            path_.string()));
  }
  std::error_code ec;
  if (std::filesystem::exists(to, ec) || std::filesystem::is_symlink(to, ec)) {
    throw Error(fmt::format("'{}' already exists: a backup goes to a new file (nothing is overwritten)", to.string()));
  }
  write_file_atomic_with(
      to,
      [&](const std::filesystem::path& tmp) {
        std::lock_guard lock(mu_);
        try {
          Stmt st(db_, "VACUUM INTO ?");
          st.bind(1, tmp.string());
          st.step();
        } catch (const Error& e) {
          // Said of the backup (the store's own message names the temporary file), and the
          // journal SQLite keeps beside the new file removed with it.
          std::filesystem::remove(tmp.string() + "-journal", ec);
          throw Error(fmt::format("cannot write the backup '{}': {}", to.string(), e.what()));
        }
      },
      /*replace=*/false);  // one made meanwhile (a second backup to the same file) is not replaced either
}

std::vector<std::string> Store::check() {
  std::vector<std::string> problems;
  {
    std::lock_guard lock(mu_);
    Stmt st(db_, "PRAGMA integrity_check");
    while (st.step()) {
      if (st.text(0) != "ok") problems.push_back(st.text(0));
    }
  }
  std::vector<std::int64_t> ids;
  {
    std::lock_guard lock(mu_);
    Stmt st(db_, "SELECT id FROM runs ORDER BY id");
    while (st.step()) ids.push_back(st.i64(0));
  }
  for (const std::int64_t id : ids) {
    try {
      (void)episodes(id);
      (void)trips(id);
    } catch (const Error& e) {
      problems.emplace_back(e.what());
    }
  }
  return problems;
}

int Store::mark_interrupted(const std::string& group_name) {
  std::lock_guard lock(mu_);
  Stmt st(db_, "UPDATE runs SET status='interrupted' WHERE status='running' AND group_name=?");
  st.bind(1, group_name).step();
  return sqlite3_changes(db_);
}

}  // namespace smarttaxi
