#include "smarttaxi/store.hpp"

#include <sqlite3.h>

#include <ctime>

#include <fmt/format.h>

#include "smarttaxi/error.hpp"

namespace smarttaxi {

namespace {

constexpr int kSchemaVersion = 1;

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
CREATE TABLE IF NOT EXISTS episodes (
  run_id INTEGER NOT NULL REFERENCES runs(id) ON DELETE CASCADE,
  episode INTEGER NOT NULL,
  return REAL NOT NULL,
  steps INTEGER NOT NULL,
  penalties INTEGER NOT NULL,
  success INTEGER NOT NULL,
  truncated INTEGER NOT NULL,
  epsilon REAL NOT NULL,
  fare REAL NOT NULL,
  income REAL NOT NULL,
  weather TEXT NOT NULL,
  PRIMARY KEY (run_id, episode)
) WITHOUT ROWID;
CREATE TABLE IF NOT EXISTS trips (
  run_id INTEGER NOT NULL REFERENCES runs(id) ON DELETE CASCADE,
  trip INTEGER NOT NULL,
  episode INTEGER NOT NULL,
  pickup_step INTEGER NOT NULL,
  dropoff_step INTEGER NOT NULL,
  origin TEXT NOT NULL,
  destination TEXT NOT NULL,
  original_destination TEXT NOT NULL,
  cells INTEGER NOT NULL,
  steps_on_board INTEGER NOT NULL,
  fare REAL NOT NULL,
  weather TEXT NOT NULL,
  PRIMARY KEY (run_id, trip)
) WITHOUT ROWID;
)sql";

// "store 'FILE': WHAT", WHAT being SQLite's message (e.g. "database or disk is full"). The Store
// constructor turns it into "cannot use the store ...". (No errno is added: SQLite keeps none for
// a full disk, and sqlite3_system_errno() can be stale.)
std::string store_error(sqlite3* db, const std::string& what) {
  const char* file = sqlite3_db_filename(db, "main");
  return fmt::format("store '{}': {}", file != nullptr && *file != '\0' ? file : "?", what);
}

class Stmt {
 public:
  Stmt(sqlite3* db, const char* sql) : db_(db) {
    if (sqlite3_prepare_v2(db, sql, -1, &st_, nullptr) != SQLITE_OK) {
      throw Error(store_error(db, sqlite3_errmsg(db)));
    }
  }
  ~Stmt() { sqlite3_finalize(st_); }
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

 private:
  sqlite3* db_;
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

Store::Store(const std::filesystem::path& path) : path_(path) {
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
      if (tables > 0 && user_version != kSchemaVersion) {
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
    Stmt check(db_, "PRAGMA quick_check");
    if (check.step() && check.text(0) != "ok") {
      throw Error(fmt::format("the store '{}' is corrupt: {}", path.string(), check.text(0)));
    }
  } catch (const Error& e) {
    sqlite3_close(db_);
    db_ = nullptr;
    std::string msg = e.what();
    const std::string prefix = "store '";
    if (const auto end = msg.find("': "); msg.rfind(prefix, 0) == 0 && end != std::string::npos) {
      msg = fmt::format("cannot use the store '{}': {}", path.string(), msg.substr(end + 3));
    }
    throw Error(msg);
  }
}

Store::~Store() { sqlite3_close(db_); }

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
  // A run of that name that never finished (killed) is started again from scratch.
  {
    Stmt del(db_, "DELETE FROM runs WHERE name=? AND status!='finished'");
    del.bind(1, run.name).step();
  }
  Stmt st(db_,
          "INSERT INTO runs (name, kind, group_name, algo, seed, config_toml, command_line, tool_version, status, "
          "started_at, folder, label) VALUES (?,?,?,?,?,?,?,?,'running',?,?,?)");
  st.bind(1, run.name).bind(2, run.kind).bind(3, run.group_name).bind(4, run.algo).bind(5, run.seed);
  st.bind(6, run.config_toml).bind(7, run.command_line).bind(8, run.tool_version);
  st.bind(9, run.started_at.empty() ? utc_now() : run.started_at).bind(10, run.folder).bind(11, run.label);
  st.step();
  return sqlite3_last_insert_rowid(db_);
}

void Store::finish_run(std::int64_t id, const std::string& status, double wall_seconds, const std::string& summary_json,
                       const std::vector<EpisodeRow>& episodes, const std::vector<TripRow>& trips) {
  std::lock_guard lock(mu_);
  exec("BEGIN IMMEDIATE");
  try {
    Stmt del_e(db_, "DELETE FROM episodes WHERE run_id=?");
    del_e.bind(1, id).step();
    Stmt del_t(db_, "DELETE FROM trips WHERE run_id=?");
    del_t.bind(1, id).step();
    Stmt ep(db_, "INSERT INTO episodes VALUES (?,?,?,?,?,?,?,?,?,?,?)");
    for (const EpisodeRow& e : episodes) {
      ep.bind(1, id).bind(2, e.episode).bind(3, e.ret).bind(4, e.steps).bind(5, e.penalties);
      ep.bind(6, static_cast<std::int64_t>(e.success)).bind(7, static_cast<std::int64_t>(e.truncated));
      ep.bind(8, e.epsilon).bind(9, e.fare).bind(10, e.income).bind(11, e.weather);
      ep.step();
      ep.reset();
    }
    Stmt tr(db_, "INSERT INTO trips VALUES (?,?,?,?,?,?,?,?,?,?,?,?)");
    std::int64_t k = 0;
    for (const TripRow& t : trips) {
      tr.bind(1, id).bind(2, k++).bind(3, t.episode).bind(4, t.pickup_step).bind(5, t.dropoff_step);
      tr.bind(6, t.origin).bind(7, t.destination).bind(8, t.original_destination).bind(9, t.cells);
      tr.bind(10, t.steps_on_board).bind(11, t.fare).bind(12, t.weather);
      tr.step();
      tr.reset();
    }
    Stmt up(db_, "UPDATE runs SET status=?, finished_at=?, wall_seconds=?, summary_json=? WHERE id=?");
    up.bind(1, status).bind(2, utc_now()).bind(3, wall_seconds).bind(4, summary_json).bind(5, id);
    up.step();
    exec("COMMIT");
  } catch (...) {
    sqlite3_exec(db_, "ROLLBACK", nullptr, nullptr, nullptr);
    throw;
  }
}

void Store::set_status(std::int64_t id, const std::string& status) {
  std::lock_guard lock(mu_);
  Stmt st(db_, "UPDATE runs SET status=? WHERE id=?");
  st.bind(1, status).bind(2, id).step();
}

std::optional<RunRecord> Store::find_run(const std::string& name) {
  std::lock_guard lock(mu_);
  Stmt st(db_, fmt::format("SELECT {} FROM runs WHERE name=?", kRunColumns).c_str());
  st.bind(1, name);
  if (st.step()) return read_run(st);
  return std::nullopt;
}

std::vector<RunRecord> Store::list_runs(const std::string& group_name) {
  std::lock_guard lock(mu_);
  std::vector<RunRecord> out;
  const std::string sql = group_name.empty()
                              ? fmt::format("SELECT {} FROM runs ORDER BY id DESC", kRunColumns)
                              : fmt::format("SELECT {} FROM runs WHERE group_name=? ORDER BY id DESC", kRunColumns);
  Stmt st(db_, sql.c_str());
  if (!group_name.empty()) st.bind(1, group_name);
  while (st.step()) out.push_back(read_run(st));
  return out;
}

std::vector<EpisodeRow> Store::episodes(std::int64_t run_id) {
  std::lock_guard lock(mu_);
  std::vector<EpisodeRow> out;
  Stmt st(db_,
          "SELECT episode, return, steps, penalties, success, truncated, epsilon, fare, income, weather FROM episodes "
          "WHERE run_id=? ORDER BY episode");
  st.bind(1, run_id);
  while (st.step()) {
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
    out.push_back(std::move(e));
  }
  return out;
}

std::vector<TripRow> Store::trips(std::int64_t run_id) {
  std::lock_guard lock(mu_);
  std::vector<TripRow> out;
  Stmt st(db_,
          "SELECT episode, pickup_step, dropoff_step, origin, destination, original_destination, cells, "
          "steps_on_board, fare, weather FROM trips WHERE run_id=? ORDER BY trip");
  st.bind(1, run_id);
  while (st.step()) {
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
    out.push_back(std::move(t));
  }
  return out;
}

int Store::mark_interrupted(const std::string& group_name) {
  std::lock_guard lock(mu_);
  Stmt st(db_, "UPDATE runs SET status='interrupted' WHERE status='running' AND group_name=?");
  st.bind(1, group_name).step();
  return sqlite3_changes(db_);
}

}  // namespace smarttaxi
