#include "smarttaxi/run_folder.hpp"

#include <fcntl.h>
#include <sys/mman.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <atomic>
#include <bit>
#include <cerrno>
#include <charconv>
#include <cmath>
#include <limits>
#include <cstring>
#include <fstream>

#include <nlohmann/json.hpp>

#include <fmt/format.h>

#include "smarttaxi/atomic_file.hpp"
#include "smarttaxi/binfile.hpp"
#include "smarttaxi/crc32.hpp"
#include "smarttaxi/error.hpp"
#include "smarttaxi/format.hpp"
#include "smarttaxi/plot.hpp"

namespace smarttaxi {

std::string tool_version() { return "smart-taxi 0.1.0"; }

namespace {

double dollars(Cents c) { return static_cast<double>(c) / 100.0; }

nlohmann::json totals_json(const IncomeTotals& t) {
  return {{"steps", t.steps},
          {"trips", t.trips},
          {"unpaid_trips", t.unpaid_trips},
          {"fare", dollars(t.fare)},
          {"cost", dollars(t.cost)},
          {"net", dollars(t.net())},
          // null without trips: there is no net income per trip to speak of (0 would read as break-even)
          {"net_per_trip", t.trips > 0 ? nlohmann::json(dollars(t.net()) / static_cast<double>(t.trips)) : nlohmann::json()},
          {"net_per_100_steps", t.net_per_100_steps() / 100.0}};
}

nlohmann::json exact_object(const Assessment& a) {
  nlohmann::json ex;
  ex["deterministic_env"] = a.deterministic;
  ex["optimal_mean_return"] = a.optimum;
  ex["greedy_mean_return"] = a.exact_return;
  ex["gap"] = a.gap;
  ex["starts"] = a.num_starts;
  if (a.deterministic) ex["optimal_starts"] = a.num_optimal;
  ex["optimal"] = a.optimal();
  return ex;
}

nlohmann::json income_object(const RunConfig& c, const RunSummary& s) {
  nlohmann::json inc = totals_json(s.income);
  if (c.env_kind != EnvKind::taxi) {
    for (int w = 0; w < kNumWeathers; ++w) {
      inc["by_weather"][weather_name(weather_from_index(w))] = totals_json(s.income_by_weather[static_cast<std::size_t>(w)]);
    }
  }
  return inc;
}

}  // namespace

std::string exact_evaluation_json(const Assessment& a) { return exact_object(a).dump(); }

std::string income_json(const RunConfig& config, const RunSummary& s) { return income_object(config, s).dump(); }

RunSummary summarize(const TrainingSession& session) {
  RunSummary s;
  const EpisodeStats& st = session.stats();
  s.episodes = st.episodes();
  s.total_steps = st.steps();
  s.penalties = st.penalties();
  if (s.episodes > 0) {
    // The sums as a loop over the records makes them: steps and successes are exact in a double.
    const auto n = static_cast<double>(s.episodes);
    s.mean_return = st.return_sum() / n;
    s.mean_steps = static_cast<double>(st.steps()) / n;
    s.success_rate = static_cast<double>(st.successes()) / n;
    s.last100_mean_return = st.tail_sum() / static_cast<double>(st.tail_size());
  }
  s.exact = assess_policy(session.config(), session.mdp(), session.greedy());
  s.income = session.meter().cumulative();
  s.income_by_weather = session.meter().by_weather();
  s.train_seconds = session.train_seconds();
  s.first_optimal_episode = session.first_optimal_episode();
  s.steps_to_optimal = session.steps_to_optimal();
  return s;
}

std::string summary_json(const RunConfig& c, const RunMeta& meta, const RunSummary& s) {
  nlohmann::json j;
  j["name"] = meta.name;
  j["tool_version"] = tool_version();
  j["command_line"] = meta.command_line;
  j["started_at"] = meta.started_at;
  j["finished_at"] = meta.finished_at;
  j["algo"] = c.agent.algo;
  j["preset"] = c.preset;
  j["env"] = c.env_id();
  j["map"] = map_label(c.map);
  j["passengers"] = c.passengers;
  j["env_seed"] = c.train.env_seed;
  j["start_order"] = start_order_name(c.train.start_order);
  j["agent_seed"] = c.train.agent_seed;
  j["episodes"] = s.episodes;
  j["total_steps"] = s.total_steps;
  j["mean_return"] = s.mean_return;
  j["last100_mean_return"] = s.last100_mean_return;
  j["mean_steps"] = s.mean_steps;
  j["penalties"] = s.penalties;
  j["success_rate"] = s.success_rate;
  j["train_seconds"] = s.train_seconds;
  j["steps_per_second"] = s.train_seconds > 0 ? static_cast<double>(s.total_steps) / s.train_seconds : 0.0;
  j["first_optimal_episode"] = s.first_optimal_episode;
  j["episodes_to_optimal"] = s.first_optimal_episode < 0 ? -1 : s.first_optimal_episode + 1;
  j["steps_to_optimal"] = s.steps_to_optimal;
  nlohmann::json ex = exact_object(s.exact);
  if (s.exact.sampled.episodes > 0) {
    ex["sampled_mean_return"] = s.exact.sampled.mean;
    ex["sampled_ci95_half_width"] = s.exact.sampled.half_width;
    ex["sampled_episodes"] = s.exact.sampled.episodes;
  }
  j["exact_evaluation"] = ex;
  j["income"] = income_object(c, s);
  return j.dump(2) + "\n";
}

std::string_view metrics_csv_header() {
  return "episode,return,steps,penalties,success,truncated,epsilon,alpha,fare,income,weather,start,greedy_exact\n";
}

void MetricsRowWriter::Field::set(std::string_view t) {
  SMARTTAXI_CHECK(t.size() < text.size());  // python_float_repr: at most 24 characters
  std::memcpy(text.data(), t.data(), t.size());
  text[t.size()] = ',';
  size = static_cast<std::uint8_t>(t.size() + 1);
}

const MetricsRowWriter::Field& MetricsRowWriter::FloatField::of(double v) {
  if (std::bit_cast<std::uint64_t>(v) != std::bit_cast<std::uint64_t>(value)) [[unlikely]] {
    value = v;
    field.set(python_float_repr(v));
  }
  return field;
}

void MetricsRowWriter::append(std::string& out, const EpisodeMetrics& m) {
  char buf[kRowRoom];
  out.append(buf, write(buf, m));
}

// Flattened as write_ledger_csv_row: write_int and write_dollars inline (perf showed write_uint
// and write_dollars as calls of their own beside it).
[[gnu::flatten]] char* MetricsRowWriter::write(char* p, const EpisodeMetrics& m) {
  // The row "{},{},{},{},{:d},{:d},{},{},{},{},{},{},{}" of the episode, number_repr(return),
  // steps, penalties, success, truncated, python_float_repr(ε), python_float_repr(α), the fare
  // and the income in dollars, the weather's name (empty without weather) and the start,
  // and the greedy policy's exact mean return (empty if not computed); each field is at most
  // 32 characters.
  const EpisodeRecord& r = m.rec;
  auto num = [&](long long v) {
    p = write_int(p, v);
    *p++ = ',';
  };
  auto text = [&](std::string_view t) {
    p = std::copy(t.begin(), t.end(), p);
    *p++ = ',';
  };
  p = episode_.write(p, r.episode);
  *p++ = ',';
  if (std::isfinite(r.ret) && r.ret == std::floor(r.ret) && std::fabs(r.ret) < 1e15) {
    num(static_cast<long long>(r.ret));
  } else {
    text(number_repr(r.ret));
  }
  num(r.steps);
  num(r.penalties);
  num(r.success ? 1 : 0);
  num(r.truncated ? 1 : 0);
  auto put_field = [&](const Field& f) {
    std::memcpy(p, f.text.data(), f.text.size());
    p += f.size;
  };
  put_field(epsilon_.of(r.epsilon));
  put_field(alpha_.of(r.alpha));
  p = write_dollars(p, m.fare);
  *p++ = ',';
  p = write_dollars(p, m.fare - m.cost);
  *p++ = ',';
  static const std::array<Field, 4> kWeathers = {make_field(""), make_field(weather_name(Weather::sunny)),
                                                 make_field(weather_name(Weather::rainy)),
                                                 make_field(weather_name(Weather::snowy))};
  SMARTTAXI_CHECK(m.weather >= -1 && m.weather <= 2);
  put_field(kWeathers[static_cast<std::size_t>(m.weather + 1)]);
  p = write_uint(p, r.start);
  *p++ = ',';
  // The exact learning curve: empty where the session did not compute it.
  if (!std::isnan(m.greedy_exact)) [[unlikely]] {
    const std::string g = number_repr(m.greedy_exact);
    p = std::copy(g.begin(), g.end(), p);
  }
  *p++ = '\n';
  return p;
}

std::string metrics_csv(const std::vector<EpisodeMetrics>& episodes) {
  std::string out(metrics_csv_header());
  MetricsRowWriter w;
  for (const EpisodeMetrics& m : episodes) w.append(out, m);
  return out;
}

namespace {

// Reads a CSV file line by line, fields split at commas, and names the file and line in errors.
class CsvReader {
 public:
  CsvReader(const std::filesystem::path& path, std::string_view header) : path_(path), in_(path, std::ios::binary) {
    if (!in_) throw Error(fmt::format("cannot open '{}': {}", path.string(), std::strerror(errno ? errno : ENOENT)));
    std::string line;
    if (!std::getline(in_, line) || line + "\n" != header) bad("header");
  }
  // The next row's fields (false at the end).
  bool next(std::size_t expected_fields) {
    if (!std::getline(in_, line_)) {
      if (in_.bad()) throw Error(fmt::format("cannot read '{}'", path_.string()));
      return false;
    }
    ++line_no_;
    fields_.clear();
    std::size_t b = 0;
    for (;;) {
      const std::size_t e = line_.find(',', b);
      fields_.emplace_back(line_.data() + b, (e == std::string::npos ? line_.size() : e) - b);
      if (e == std::string::npos) break;
      b = e + 1;
    }
    if (fields_.size() != expected_fields) bad("row");
    return true;
  }
  std::string_view field(std::size_t i) const { return fields_[i]; }
  std::int64_t integer(std::size_t i) {
    std::int64_t v = 0;
    const std::string_view f = fields_[i];
    const auto res = std::from_chars(f.data(), f.data() + f.size(), v);
    if (res.ec != std::errc() || res.ptr != f.data() + f.size()) bad("number");
    return v;
  }
  double real(std::size_t i) {
    double v = 0;
    const std::string_view f = fields_[i];
    const auto res = std::from_chars(f.data(), f.data() + f.size(), v);
    if (res.ec != std::errc() || res.ptr != f.data() + f.size()) bad("number");
    return v;
  }
  bool flag(std::size_t i) {
    if (fields_[i] != "0" && fields_[i] != "1") bad("flag");
    return fields_[i] == "1";
  }
  // Dollars with two decimals, as format_dollars writes them, in cents.
  Cents cents(std::size_t i) {
    std::string_view f = fields_[i];
    const bool neg = !f.empty() && f[0] == '-';
    if (neg) f.remove_prefix(1);
    const std::size_t dot = f.find('.');
    if (dot == std::string_view::npos || f.size() != dot + 3) bad("amount");
    Cents whole = 0;
    const auto res = std::from_chars(f.data(), f.data() + dot, whole);
    if (res.ec != std::errc() || res.ptr != f.data() + dot || whole < 0) bad("amount");
    const char c1 = f[dot + 1], c2 = f[dot + 2];
    if (c1 < '0' || c1 > '9' || c2 < '0' || c2 > '9') bad("amount");
    const Cents c = whole * 100 + (c1 - '0') * 10 + (c2 - '0');
    return neg ? -c : c;
  }
  [[noreturn]] void bad(const char* what) const {
    throw Error(fmt::format("{} line {}: not a {} this tool writes", path_.string(), line_no_ + 1, what));
  }

 private:
  std::filesystem::path path_;
  std::ifstream in_;
  std::string line_;
  std::vector<std::string_view> fields_;
  std::size_t line_no_ = 0;
};

}  // namespace

void for_each_metrics_row(const std::filesystem::path& path, const std::function<void(const MetricsRow&)>& f) {
  CsvReader in(path, metrics_csv_header());
  MetricsRow m;
  while (in.next(13)) {
    m.episode = in.integer(0);
    m.ret = in.real(1);
    m.steps = in.integer(2);
    m.penalties = in.integer(3);
    m.success = in.flag(4);
    m.truncated = in.flag(5);
    m.epsilon = in.real(6);
    m.alpha = in.real(7);
    m.fare = in.cents(8);
    m.income = in.cents(9);
    m.weather.assign(in.field(10));
    m.start = in.integer(11);
    m.greedy_exact = in.field(12).empty() ? std::numeric_limits<double>::quiet_NaN() : in.real(12);
    f(m);
  }
}

void for_each_trip_row(const std::filesystem::path& path, const std::function<void(const TripRow&)>& f) {
  CsvReader in(path, ledger_csv_header());
  TripRow t;
  while (in.next(19)) {
    t.episode = in.integer(0);
    t.pickup_step = in.integer(1);
    t.dropoff_step = in.integer(2);
    t.origin.assign(in.field(3));
    t.destination.assign(in.field(4));
    t.original_destination.assign(in.field(5));
    t.cells = in.integer(7);
    t.steps_on_board = in.integer(8);
    t.weather.assign(in.field(12));
    t.fare = dollars(in.cents(18));
    f(t);
  }
}

EpisodeRow episode_row(const EpisodeMetrics& m) {
  EpisodeRow e;
  e.episode = m.rec.episode;
  e.ret = m.rec.ret;
  e.steps = m.rec.steps;
  e.penalties = m.rec.penalties;
  e.success = m.rec.success;
  e.truncated = m.rec.truncated;
  e.epsilon = m.rec.epsilon;
  e.fare = dollars(m.fare);
  e.income = dollars(m.fare - m.cost);
  e.weather = m.weather < 0 ? "" : weather_name(weather_from_index(m.weather));
  return e;
}

TripRow trip_row(const TripRecord& t) {
  TripRow r;
  r.episode = t.episode;
  r.pickup_step = t.pickup_step;
  r.dropoff_step = t.dropoff_step;
  r.origin = std::string(1, t.origin);
  r.destination = std::string(1, t.destination);
  r.original_destination = std::string(1, t.original_destination);
  r.cells = t.cells_driven;
  r.steps_on_board = t.steps_on_board;
  r.fare = dollars(t.fare.total());
  r.weather = weather_name(t.dropoff_weather);
  return r;
}

RunRecord new_run_record(const RunConfig& config, const RunMeta& meta, const std::string& kind) {
  RunRecord rec;
  rec.name = meta.name;
  rec.kind = kind;
  rec.algo = config.agent.algo;
  rec.seed = std::to_string(config.train.env_seed);
  rec.config_toml = to_toml(config);
  rec.command_line = meta.command_line;
  rec.tool_version = tool_version();
  rec.started_at = meta.started_at;
  return rec;
}

namespace {
EpisodeRow store_row(const MetricsRow& m) {
  EpisodeRow e;
  e.episode = m.episode;
  e.ret = m.ret;
  e.steps = m.steps;
  e.penalties = m.penalties;
  e.success = m.success;
  e.truncated = m.truncated;
  e.epsilon = m.epsilon;
  e.fare = dollars(m.fare);
  e.income = dollars(m.income);
  e.weather = m.weather;
  return e;
}
}  // namespace

StoreRows store_rows(const std::filesystem::path& metrics, const std::filesystem::path& trips) {
  StoreRows rows;
  for_each_metrics_row(metrics, [&](const MetricsRow& m) { rows.add(store_row(m)); });
  for_each_trip_row(trips, [&](const TripRow& t) { rows.add(t); });
  return rows;
}

std::vector<EpisodeRow> episode_rows(const std::filesystem::path& metrics) {
  std::vector<EpisodeRow> rows;
  for_each_metrics_row(metrics, [&](const MetricsRow& m) { rows.push_back(store_row(m)); });
  return rows;
}

std::vector<TripRow> trip_rows(const std::filesystem::path& trips) {
  std::vector<TripRow> rows;
  for_each_trip_row(trips, [&](const TripRow& t) { rows.push_back(t); });
  return rows;
}

QTable argmax_safe_q(const TrainingSession& session) { return exploit_view(session.q(), session.exploit_masks()); }

std::string policy_csv(const Policy& policy) {
  fmt::memory_buffer out;
  fmt::format_to(std::back_inserter(out), "s,action\n");
  for (std::size_t s = 0; s < policy.size(); ++s) fmt::format_to(std::back_inserter(out), "{},{}\n", s, policy[s]);
  return fmt::to_string(out);
}

void write_run_plots(const std::filesystem::path& dir, const std::string& title, const std::filesystem::path& metrics,
                     double optimum, const std::string& command, bool income_returns) {
  // Two passes over the log, memory bounded: the count, then the points. A run of more than
  // kMaxPoints episodes is drawn at every k-th episode (the moving averages over all of them).
  constexpr std::size_t kMaxPoints = 20000;
  std::size_t n = 0;
  for_each_metrics_row(metrics, [&](const MetricsRow&) { ++n; });
  if (n == 0) return;
  const std::size_t window = std::max<std::size_t>(10, n / 50);
  const std::size_t every = (n + kMaxPoints - 1) / kMaxPoints;
  std::vector<double> x, ret, steps, cumulative, ma_ret, ma_steps, ma_income, exact_x, exact;
  struct Moving {  // moving_average, one value at a time (the same additions in the same order)
    std::vector<double> ring;
    double sum = 0;
    double add(std::size_t i, double y) {
      double& slot = ring[i % ring.size()];
      sum += y;
      if (i >= ring.size()) sum -= slot;
      slot = y;
      return sum / static_cast<double>(std::min(i + 1, ring.size()));
    }
  };
  Moving mr{std::vector<double>(window)}, ms{std::vector<double>(window)}, mi{std::vector<double>(window)};
  double cum = 0;
  std::size_t i = 0;
  std::size_t exact_at = 0;  // the episode after the last exact point kept (at most one in `every`)
  for_each_metrics_row(metrics, [&](const MetricsRow& m) {
    if (!std::isnan(m.greedy_exact) && (exact.empty() || i >= exact_at)) {
      exact_x.push_back(static_cast<double>(m.episode + 1));
      exact.push_back(m.greedy_exact);
      exact_at = i + every;
    }
    const double inc = dollars(m.income);
    cum += inc;
    const double a = mr.add(i, m.ret), b = ms.add(i, static_cast<double>(m.steps)), c = mi.add(i, inc);
    if (i % every == 0 || i + 1 == n) {
      x.push_back(static_cast<double>(m.episode + 1));
      ret.push_back(m.ret);
      steps.push_back(static_cast<double>(m.steps));
      cumulative.push_back(cum);
      ma_ret.push_back(a);
      ma_steps.push_back(b);
      ma_income.push_back(c);
    }
    ++i;
  });
  {
    LinePlot p;
    p.footnote = command;
    // The study's Figure 3 is this plot in Gymnasium's rewards; an income run's returns are dollars.
    p.title = title + (income_returns ? ": return per episode (metered income)" : ": return per episode (the study's Figure 3)");
    p.xlabel = "episode";
    p.ylabel = income_returns ? "return (US dollars: fares minus costs)" : "return (sum of rewards)";
    p.series.push_back({"return of each episode", x, ret, {}, {}, true});
    p.series.push_back({fmt::format("moving average ({} episodes)", window), x, ma_ret, {}, {}, false});
    if (!exact.empty()) {
      p.series.push_back({"greedy policy, exact (all starts)", exact_x, exact, {}, {}, false});
    }
    if (!std::isnan(optimum)) {
      p.series.push_back({fmt::format("optimum {:.4f} (value iteration)", optimum), {x.front(), x.back()},
                          {optimum, optimum}, {}, {}, false});
    }
    draw_line_plot(p, dir / "learning_curve.png");
  }
  {
    LinePlot p;
    p.footnote = command;
    p.title = title + ": steps per episode";
    p.xlabel = "episode";
    p.ylabel = "steps (env steps in the episode)";
    p.y_from_zero = true;
    p.series.push_back({"steps of each episode", x, steps, {}, {}, true});
    p.series.push_back({fmt::format("moving average ({} episodes)", window), x, ma_steps, {}, {}, false});
    draw_line_plot(p, dir / "steps.png");
  }
  {
    LinePlot p;
    p.footnote = command;
    p.title = title + ": income over training";
    p.xlabel = "episode";
    p.ylabel = "cumulative net income (US dollars)";
    p.y2label = "net income per episode (US dollars)";
    p.series.push_back({"cumulative net income (left axis)", x, cumulative, {}, {}, false});
    p.series.push_back({fmt::format("net income per episode, moving average of {} (right axis)", window), x,
                        ma_income, {}, {}, false, true});
    draw_line_plot(p, dir / "income.png");
  }
}

// ---- RunWriter

namespace {

[[noreturn]] void file_error(const std::filesystem::path& path, const char* what, int err) {
  throw Error(fmt::format("cannot {} '{}': {}", what, path.string(), std::strerror(err)));
}

void write_all(int fd, const std::filesystem::path& path, std::string_view data) {
  while (!data.empty()) {
    const ssize_t n = ::write(fd, data.data(), data.size());
    if (n < 0) {
      if (errno == EINTR) continue;
      file_error(path, "write", errno);
    }
    data.remove_prefix(static_cast<std::size_t>(n));
  }
}

// Rows kept in memory before they are written out between batches of episodes (small enough to
// be in the cache still when they are copied to the kernel: a 1 MB write costs about twice as
// much per byte as a 256 KB one on the 2-core VM), and the most kept while an episode ends.
constexpr std::size_t kFlushBytes = 256 << 10;
constexpr std::size_t kMaxBufferBytes = 4 << 20;
// Episodes trained between looks at the buffers when no checkpoint comes sooner.
constexpr std::int64_t kBatchEpisodes = 1000;

// checkpoint.bin.part: a header, each log's tail (its rows not yet written to the log, at most
// kTailBytes: more are written out at the checkpoint) and the checkpoint. Writing the rows of
// 100 episodes to the two logs at every checkpoint took two system calls, about 8 microseconds
// on the 2-core VM, half the checkpoint's cost; in the mapped file they are a copy in memory.
// A tail holds as much as a batch's buffer (kFlushBytes): the rows go to the log in writes of
// that size, not of 32 KB (a third of the kernel's cost per byte on the VM).
// The header, little-endian u64 unless said: the magic, then the checkpoint's offset and
// length, the metrics tail's offset in the file, its offset in the log and its length, the
// same three for the trips tail, then three u32: the CRC-32 of each tail and of the header's
// bytes before it.
constexpr char kSlotMagic[8] = {'S', 'T', 'X', 'S', 'L', 'O', 'T', '1'};
constexpr std::size_t kSlotHeaderFields = 8;
constexpr std::size_t kSlotHeaderBytes = sizeof kSlotMagic + kSlotHeaderFields * 8 + 3 * 4;
constexpr std::size_t kTailBytes = kFlushBytes;
constexpr std::size_t kSlotTailsAt = 128;  // the metrics tail's room, then the trips tail's
constexpr std::size_t kSlotCheckpointAt = kSlotTailsAt + 2 * kTailBytes;
static_assert(kSlotHeaderBytes <= kSlotTailsAt);

// A checkpoint.bin.part as read back: the checkpoint, and each log's tail (from: where in the
// log its bytes go; crc_ok: they are whole).
struct LogTail {
  std::uint64_t from = 0;
  std::string_view bytes;
  bool crc_ok = false;
};
struct Slot {
  std::string_view checkpoint;
  LogTail metrics, trips;
};

std::uint64_t get_u64(std::string_view b, std::size_t at) {
  std::uint64_t v = 0;
  std::memcpy(&v, b.data() + at, sizeof v);
  return v;
}
std::uint32_t get_u32(std::string_view b, std::size_t at) {
  std::uint32_t v = 0;
  std::memcpy(&v, b.data() + at, sizeof v);
  return v;
}

// Reads a checkpoint.bin.part; one without the slot header is the checkpoint alone (as earlier
// versions wrote it). Throws smarttaxi::Error if the header is damaged.
Slot read_slot(std::string_view bytes, const std::string& what) {
  Slot slot;
  if (bytes.size() < sizeof kSlotMagic || bytes.substr(0, sizeof kSlotMagic) != std::string_view(kSlotMagic, sizeof kSlotMagic)) {
    slot.checkpoint = bytes;
    return slot;
  }
  if (bytes.size() < kSlotHeaderBytes) throw Error(fmt::format("{} is truncated", what));
  const std::size_t crc_at = kSlotHeaderBytes - 4;
  if (crc32(bytes.substr(0, crc_at)) != get_u32(bytes, crc_at)) throw Error(fmt::format("{} is not whole", what));
  std::uint64_t f[kSlotHeaderFields];
  for (std::size_t i = 0; i < kSlotHeaderFields; ++i) f[i] = get_u64(bytes, sizeof kSlotMagic + 8 * i);
  auto inside = [&](std::uint64_t at, std::uint64_t n) { return at <= bytes.size() && n <= bytes.size() - at; };
  if (!inside(f[0], f[1]) || !inside(f[2], f[4]) || !inside(f[5], f[7])) throw Error(fmt::format("{} is corrupt (slot)", what));
  slot.checkpoint = bytes.substr(f[0], f[1]);
  const std::size_t crcs = sizeof kSlotMagic + kSlotHeaderFields * 8;
  slot.metrics = {f[3], bytes.substr(f[2], f[4]), false};
  slot.trips = {f[6], bytes.substr(f[5], f[7]), false};
  slot.metrics.crc_ok = crc32(slot.metrics.bytes) == get_u32(bytes, crcs);
  slot.trips.crc_ok = crc32(slot.trips.bytes) == get_u32(bytes, crcs + 4);
  return slot;
}

// The log at `part` holds what `mark` counts, or will once `tail` is appended at its place.
bool tail_restores(const std::filesystem::path& part, const LogMark& mark, const LogTail& tail) {
  std::error_code ec;
  const std::uint64_t size = std::filesystem::file_size(part, ec);
  if (ec) return true;  // no log (killed after it became the finished file, which is whole): resume checks
  if (size >= mark.bytes) return true;
  return tail.crc_ok && tail.from <= size && tail.from + tail.bytes.size() == mark.bytes;
}

// Appends `tail` to the log at `part` where it belongs, if the log is shorter than `mark`
// (tail_restores said it may).
void restore_tail(const std::filesystem::path& part, const LogMark& mark, const LogTail& tail) {
  std::error_code ec;
  const std::uint64_t size = std::filesystem::file_size(part, ec);
  if (ec || size >= mark.bytes) return;
  SMARTTAXI_CHECK(tail.from <= size && tail.from + tail.bytes.size() == mark.bytes);
  const int fd = ::open(part.c_str(), O_WRONLY | O_CLOEXEC);
  if (fd < 0) file_error(part, "open", errno);
  bool ok = ::ftruncate(fd, static_cast<off_t>(tail.from)) == 0 && ::lseek(fd, 0, SEEK_END) >= 0;
  const int err = errno;
  if (ok) {
    try {
      write_all(fd, part, tail.bytes);
    } catch (const Error&) {
      ::close(fd);
      throw;
    }
  }
  ::close(fd);
  if (!ok) file_error(part, "write", err);
}

}  // namespace

RunWriter::RunWriter(const std::filesystem::path& dir) : dir_(dir), last_durable_(std::chrono::steady_clock::now()) {
  metrics_.part = dir / "metrics.csv.part";
  metrics_.final = dir / "metrics.csv";
  trips_.part = dir / "trips.csv.part";
  trips_.final = dir / "trips.csv";
}

RunWriter::RunWriter(RunWriter&& o) noexcept
    : dir_(std::move(o.dir_)),
      metrics_(std::move(o.metrics_)),
      trips_(std::move(o.trips_)),
      rows_(std::move(o.rows_)),
      last_durable_(o.last_durable_),
      durable_once_(o.durable_once_),
      slot_fd_(o.slot_fd_),
      slot_size_(o.slot_size_),
      slot_map_(o.slot_map_),
      bytes_(std::move(o.bytes_)) {
  o.metrics_.fd = -1;
  o.trips_.fd = -1;
  o.slot_fd_ = -1;
  o.slot_map_ = nullptr;
}

RunWriter::~RunWriter() {
  unmap_slot();
  for (int fd : {metrics_.fd, trips_.fd, slot_fd_}) {
    if (fd >= 0) ::close(fd);
  }
}

void RunWriter::RowBuffer::grow(std::size_t need) {
  // Doubling, so the rows of a run are copied O(1) times each on average.
  const std::size_t cap = std::max({need, 2 * capacity_, std::size_t{4096}});
  auto bigger = std::make_unique_for_overwrite<char[]>(cap);
  if (size_ > 0) std::memcpy(bigger.get(), data_.get(), size_);
  data_ = std::move(bigger);
  capacity_ = cap;
}

void RunWriter::unmap_slot() {
  if (slot_map_ != nullptr) ::munmap(slot_map_, slot_size_);
  slot_map_ = nullptr;
}

RunWriter RunWriter::start(const std::filesystem::path& dir) {
  RunWriter w(dir);
  for (Log* log : {&w.metrics_, &w.trips_}) {
    log->fd = ::open(log->part.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
    if (log->fd < 0) file_error(log->part, "write", errno);
    log->buffer.clear();
    log->buffer.append(log == &w.metrics_ ? metrics_csv_header() : ledger_csv_header());
    log->mark = {log->buffer.size(), 0};
    log->checkpointed = 0;
  }
  return w;
}

RunWriter RunWriter::resume(const std::filesystem::path& dir, const LogPositions& at) {
  if (!at.kept) throw Error(fmt::format("{}/checkpoint.bin holds no log positions: it is not a run folder's", dir.string()));
  RunWriter w(dir);
  for (Log* log : {&w.metrics_, &w.trips_}) {
    const LogMark& mark = log == &w.metrics_ ? at.metrics : at.trips;
    const std::string_view header = log == &w.metrics_ ? metrics_csv_header() : ledger_csv_header();
    std::error_code ec;
    // Killed after the log became the finished file (and before summary.json): a log again.
    if (!std::filesystem::exists(log->part, ec) && std::filesystem::exists(log->final, ec)) {
      if (::rename(log->final.c_str(), log->part.c_str()) != 0) file_error(log->final, "rename", errno);
    }
    log->fd = ::open(log->part.c_str(), O_RDWR | O_CLOEXEC);
    if (log->fd < 0) file_error(log->part, "open", errno);
    // What the checkpoint counted is there: the header, then `rows` whole rows in `bytes` bytes.
    const std::string text = read_file(log->part);
    if (text.size() < mark.bytes) {
      throw Error(fmt::format("'{}' is shorter than the checkpoint says ({} bytes, {} expected): the run folder is "
                              "damaged",
                              log->part.string(), text.size(), mark.bytes));
    }
    const std::string_view kept(text.data(), mark.bytes);
    if (kept.substr(0, header.size()) != header || kept.back() != '\n' ||
        static_cast<std::uint64_t>(std::count(kept.begin(), kept.end(), '\n')) != mark.rows + 1) {
      throw Error(fmt::format("'{}' does not hold the {} rows the checkpoint counted: the run folder is damaged",
                              log->part.string(), mark.rows));
    }
    // A row changed since (a flipped byte, an edit) was carried into the finished run: the
    // checkpoint's CRC-32 of the rows it counts says whether they are the ones it wrote.
    const std::uint32_t crc = crc32(kept);
    if (mark.has_crc && crc != mark.crc) {
      throw Error(fmt::format("'{}' changed after the checkpoint (its {} rows do not have the checkpoint's CRC-32): the "
                              "run folder is damaged",
                              log->part.string(), mark.rows));
    }
    log->crc = crc;
    log->crc_in_buffer = 0;
    // Rows written after the checkpoint are cut off: the resumed run writes them again.
    if (::ftruncate(log->fd, static_cast<off_t>(mark.bytes)) != 0) file_error(log->part, "write", errno);
    if (::lseek(log->fd, 0, SEEK_END) < 0) file_error(log->part, "write", errno);
    log->mark = mark;
    log->checkpointed = mark.bytes;
  }
  return w;
}

void RunWriter::append(const EpisodeMetrics& m, std::span<const TripRecord> trips) {
  const std::size_t before = metrics_.buffer.size();
  metrics_.buffer.commit(rows_.write(metrics_.buffer.room(MetricsRowWriter::kRowRoom), m));
  metrics_.mark.bytes += metrics_.buffer.size() - before;
  ++metrics_.mark.rows;
  if (!trips.empty()) {
    const std::size_t tb = trips_.buffer.size();
    for (const TripRecord& t : trips) trips_.buffer.commit(trip_rows_.write(trips_.buffer.room(kLedgerCsvRowRoom), t));
    trips_.mark.bytes += trips_.buffer.size() - tb;
    trips_.mark.rows += trips.size();
  }
  // Written out between batches (train); here only if the rows of a batch outgrow memory.
  if (metrics_.buffer.size() >= kMaxBufferBytes) write_out(metrics_);
  if (trips_.buffer.size() >= kMaxBufferBytes) write_out(trips_);
}

void RunWriter::advance_crc(const Log& log) {
  log.crc = crc32(log.buffer.view().substr(log.crc_in_buffer), log.crc);
  log.crc_in_buffer = log.buffer.size();
}

void RunWriter::write_out(Log& log) {
  SMARTTAXI_CHECK(!log.finished);
  try {
    write_all(log.fd, log.part, log.buffer.view());
  } catch (const Error&) {
    cut_back();
    throw;
  }
  advance_crc(log);
  log.buffer.clear();
  log.crc_in_buffer = 0;
  log.in_slot = 0;
  log.slot_crc = 0;
}

void RunWriter::cut_back() {
  // A full disk: the logs are cut back to the last durable checkpoint (checkpoint.bin; a resume
  // writes the rows after it anew) and checkpoint.bin.part, which may count rows after that, is
  // emptied: that gives back the room they took.
  for (Log* l : {&metrics_, &trips_}) {
    if (l->fd >= 0 && !l->finished) (void)::ftruncate(l->fd, static_cast<off_t>(l->checkpointed));
    l->in_slot = 0;
    l->slot_crc = 0;
  }
  if (slot_fd_ >= 0) {
    unmap_slot();
    (void)::ftruncate(slot_fd_, 0);
    slot_size_ = 0;
  }
}

LogPositions RunWriter::positions() const {
  LogPositions p;
  p.kept = true;
  p.metrics = metrics_.mark;
  p.trips = trips_.mark;
  advance_crc(metrics_);
  advance_crc(trips_);
  p.metrics.crc = metrics_.crc;
  p.trips.crc = trips_.crc;
  p.metrics.has_crc = p.trips.has_crc = true;
  return p;
}

void RunWriter::flush() {
  write_out(metrics_);
  write_out(trips_);
}

void RunWriter::checkpoint(const TrainingSession& session, bool durable) {
  try {
    write_checkpoint(session, durable);
  } catch (const Error&) {
    cut_back();
    throw;
  }
}

void RunWriter::write_checkpoint(const TrainingSession& session, bool durable) {
  const auto now = std::chrono::steady_clock::now();
  durable = durable || !durable_once_ || now - last_durable_ >= kDurableEvery;
  if (durable) {
    // Every row written out and on disk before the checkpoint that counts them.
    flush();
    session.checkpoint_to(bytes_, positions());
    for (Log* log : {&metrics_, &trips_}) {
      if (::fdatasync(log->fd) != 0) file_error(log->part, "write", errno);
    }
    write_file_atomic(dir_ / "checkpoint.bin", bytes_);
    last_durable_ = now;
    durable_once_ = true;
    metrics_.checkpointed = metrics_.mark.bytes;
    trips_.checkpointed = trips_.mark.bytes;
    return;
  }
  // A log's rows beyond its tail's room are written out; the others go into the slot.
  for (Log* log : {&metrics_, &trips_}) {
    if (log->buffer.size() > kTailBytes) write_out(*log);
  }
  session.checkpoint_to(bytes_, positions());
  write_slot();
}

void RunWriter::write_slot() {
  // In place, through a shared mapping of the file (a copy in memory: no system call while the
  // size stays the same, and every checkpoint of a run has the same size). What is copied is in
  // the file for any process that reads it, and survives a kill of this one. The tails' new
  // rows first (after the rows already there, which stay as they were), then the checkpoint,
  // then the header: a kill in the middle leaves a header that does not check, or one that
  // describes the previous checkpoint, whole, and its tails, or a checkpoint whose marks the
  // header's tails do not reach; resume_run then takes checkpoint.bin.
  const std::filesystem::path slot = dir_ / "checkpoint.bin.part";
  const std::size_t size = kSlotCheckpointAt + bytes_.size();
  if (slot_fd_ < 0) {
    slot_fd_ = ::open(slot.c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0644);
    if (slot_fd_ < 0) file_error(slot, "write", errno);
    slot_size_ = 0;
    slot_map_ = nullptr;
  }
  char header[kSlotHeaderBytes];
  auto make_header = [&] {
    std::uint64_t f[kSlotHeaderFields] = {kSlotCheckpointAt, bytes_.size(),
                                          kSlotTailsAt, metrics_.mark.bytes - metrics_.buffer.size(), metrics_.in_slot,
                                          kSlotTailsAt + kTailBytes, trips_.mark.bytes - trips_.buffer.size(), trips_.in_slot};
    std::memcpy(header, kSlotMagic, sizeof kSlotMagic);
    std::memcpy(header + sizeof kSlotMagic, f, sizeof f);
    const std::size_t crcs = sizeof kSlotMagic + sizeof f;
    std::memcpy(header + crcs, &metrics_.slot_crc, 4);
    std::memcpy(header + crcs + 4, &trips_.slot_crc, 4);
    const std::uint32_t c = crc32(std::string_view(header, crcs + 8));
    std::memcpy(header + crcs + 8, &c, 4);
  };
  if (slot_map_ == nullptr || size != slot_size_) {
    unmap_slot();
    for (Log* log : {&metrics_, &trips_}) {
      log->in_slot = 0;
      log->slot_crc = 0;
    }
    // The room is taken now (a full disk is an error here, not a fault when the mapping is
    // written to).
    if (::ftruncate(slot_fd_, static_cast<off_t>(size)) != 0) file_error(slot, "write", errno);
    slot_size_ = size;
    const int err = ::posix_fallocate(slot_fd_, 0, static_cast<off_t>(size));
    if (err != 0 && err != EOPNOTSUPP && err != EINVAL) file_error(slot, "write", err);
    void* map = ::mmap(nullptr, size, PROT_READ | PROT_WRITE, MAP_SHARED, slot_fd_, 0);
    if (map == MAP_FAILED || err != 0) {
      // No mapping (or no way to take the room ahead): the rows are written out and the
      // checkpoint, then the header (empty tails), written with pwrite.
      if (map != MAP_FAILED) ::munmap(map, size);
      flush();
      make_header();
      auto put = [&](std::string_view left, off_t offset) {
        while (!left.empty()) {
          const ssize_t n = ::pwrite(slot_fd_, left.data(), left.size(), offset);
          if (n < 0) {
            if (errno == EINTR) continue;
            file_error(slot, "write", errno);
          }
          left.remove_prefix(static_cast<std::size_t>(n));
          offset += n;
        }
      };
      put(bytes_, static_cast<off_t>(kSlotCheckpointAt));
      put(std::string_view(header, sizeof header), 0);
      return;
    }
    slot_map_ = static_cast<char*>(map);
  }
  std::size_t at = kSlotTailsAt;
  for (Log* log : {&metrics_, &trips_}) {
    const std::string_view fresh = log->buffer.view().substr(log->in_slot);
    std::memcpy(slot_map_ + at + log->in_slot, fresh.data(), fresh.size());
    log->slot_crc = crc32(fresh, log->slot_crc);
    log->in_slot = log->buffer.size();
    at += kTailBytes;
  }
  std::atomic_signal_fence(std::memory_order_seq_cst);
  std::memcpy(slot_map_ + kSlotCheckpointAt, bytes_.data(), bytes_.size());
  std::atomic_signal_fence(std::memory_order_seq_cst);
  make_header();
  std::memcpy(slot_map_, header, sizeof header);
}

std::int64_t RunWriter::train(TrainingSession& session, std::int64_t max_episodes,
                              const std::function<bool(const EpisodeMetrics&)>& keep_going) {
  const std::int64_t every = session.config().checkpoint_every;
  bool go = true;
  const FareMeter& meter = session.meter();
  const std::function<bool(const EpisodeMetrics&)> each = [&](const EpisodeMetrics& m) {
    append(m, meter.episode_trips());
    go = !keep_going || keep_going(m);
    return go;
  };
  std::int64_t done = 0;
  while (go && done < max_episodes && !session.finished()) {
    const std::int64_t n = std::min<std::int64_t>(every > 0 ? every : kBatchEpisodes, max_episodes - done);
    done += session.run_while(n, each);
    if (every > 0) {
      checkpoint(session, false);
    } else {
      if (metrics_.buffer.size() >= kFlushBytes) write_out(metrics_);
      if (trips_.buffer.size() >= kFlushBytes) write_out(trips_);
    }
  }
  return done;
}

void RunWriter::finish() {
  for (Log* log : {&metrics_, &trips_}) {
    if (log->finished) continue;
    write_out(*log);
    if (::fsync(log->fd) != 0) file_error(log->part, "write", errno);
    if (::close(log->fd) != 0) file_error(log->part, "write", errno);
    log->fd = -1;
    if (::rename(log->part.c_str(), log->final.c_str()) != 0) file_error(log->final, "write", errno);
    log->finished = true;
  }
  if (slot_fd_ >= 0) {
    unmap_slot();
    ::close(slot_fd_);
    slot_fd_ = -1;
  }
  const std::filesystem::path slot = dir_ / "checkpoint.bin.part";
  if (::unlink(slot.c_str()) != 0 && errno != ENOENT) file_error(slot, "remove", errno);
  const int dfd = ::open(dir_.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
  if (dfd >= 0) {
    ::fsync(dfd);
    ::close(dfd);
  }
}

std::optional<ResumedRun> resume_run(const std::filesystem::path& dir, const RunConfig& config) {
  std::optional<TrainingSession> best;
  LogPositions best_logs;
  bool best_is_slot = false;
  std::array<std::string, 2> best_tails;  // the chosen checkpoint.bin.part's log tails (metrics, trips)
  std::array<std::uint64_t, 2> best_from{};
  std::string first_error, failed;  // failed: "NAME (why)" of a checkpoint that did not resume
  bool any = false;
  for (const char* name : {"checkpoint.bin", "checkpoint.bin.part"}) {
    const std::filesystem::path path = dir / name;
    std::error_code ec;
    if (!std::filesystem::exists(path, ec)) continue;
    any = true;
    try {
      LogPositions logs;
      const std::string bytes = read_file(path);
      const bool is_slot = std::string_view(name) == "checkpoint.bin.part";
      Slot slot = is_slot ? read_slot(bytes, path.string()) : Slot{bytes, {}, {}};
      TrainingSession s = TrainingSession::resume(config, slot.checkpoint, path.string(), &logs);
      // The rows it counts are in the logs, or in its tails.
      if (is_slot && logs.kept &&
          (!tail_restores(dir / "metrics.csv.part", logs.metrics, slot.metrics) ||
           !tail_restores(dir / "trips.csv.part", logs.trips, slot.trips))) {
        throw Error(fmt::format("{} counts rows that neither its logs nor it holds whole", path.string()));
      }
      if (!best || s.episodes_done() > best->episodes_done()) {
        best.emplace(std::move(s));
        best_logs = logs;
        best_is_slot = is_slot;
        best_tails = {std::string(slot.metrics.bytes), std::string(slot.trips.bytes)};
        best_from = {slot.metrics.from, slot.trips.from};
      }
    } catch (const Error& e) {
      if (first_error.empty()) first_error = e.what();
      failed = fmt::format("{} did not resume ({})", name, e.what());
    }
  }
  if (!any) return std::nullopt;
  if (!best) throw Error(first_error);
  std::string note;
  if (!failed.empty()) {
    note = fmt::format("{}: the run continues from {} at episode {}", failed,
                       best_is_slot ? "checkpoint.bin.part" : "checkpoint.bin", best->episodes_done());
  }
  if (best_is_slot && best_logs.kept) {
    restore_tail(dir / "metrics.csv.part", best_logs.metrics, {best_from[0], best_tails[0], true});
    restore_tail(dir / "trips.csv.part", best_logs.trips, {best_from[1], best_tails[1], true});
  }
  RunWriter w = RunWriter::resume(dir, best_logs);
  return ResumedRun{std::move(*best), std::move(w), std::move(note)};
}

std::filesystem::path RunWriter::metrics_path() const { return metrics_.finished ? metrics_.final : metrics_.part; }
std::filesystem::path RunWriter::trips_path() const { return trips_.finished ? trips_.final : trips_.part; }

void write_run_outputs(const std::filesystem::path& dir, const TrainingSession& session, RunWriter& writer,
                       const RunMeta& meta, const RunSummary& summary, bool plots) {
  const RunConfig& c = session.config();
  const QTable& q = session.q();
  write_file_atomic(dir / "config.toml", to_toml(c));
  writer.finish();  // metrics.csv and trips.csv
  // q_table.csv and q_table.npy are the argmax-safe view (what users read with np.argmax; the
  // .npy bit for bit, as np.load reads it); q_table.bin keeps the real values (eval and play
  // read it, with the run's exploit mask).
  const QTable view = argmax_safe_q(session);
  write_file_atomic(dir / "q_table.csv", encode_qtable_csv(view.num_states(), view.num_actions(), view.values()));
  write_file_atomic(dir / "q_table.npy", encode_npy_f64(view.num_states(), view.num_actions(), view.values()));
  write_file_atomic(dir / "q_table.bin", encode_qtable_binary(c.env_id(), q.num_states(), q.num_actions(), q.values()));
  write_file_atomic(dir / "policy.csv", policy_csv(session.greedy()));
  for (const auto& [name, bytes] : session.learner_files()) write_file_atomic(dir / name, bytes);
  if (plots) {
    write_run_plots(dir, fmt::format("{} on {}", c.agent.algo, c.env_id()), writer.metrics_path(), summary.exact.optimum,
                    meta.command_line, c.reward == RewardMode::income);
  }
  // Last: its presence marks a complete run folder.
  write_file_atomic(dir / "summary.json", summary_json(c, meta, summary));
}

}  // namespace smarttaxi
