#include "run_common.hpp"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdio>
#include <ctime>
#include <sstream>
#include <string>
#include <vector>

#include <fmt/format.h>

#include "smarttaxi/agents/presets.hpp"
#include "smarttaxi/atomic_file.hpp"
#include "smarttaxi/binfile.hpp"
#include "smarttaxi/error.hpp"
#include "smarttaxi/format.hpp"
#include "smarttaxi/run_lock.hpp"
#include "smarttaxi/weather_masks.hpp"

namespace smarttaxi::cli {

namespace {

// Set by SIGINT/SIGTERM, read by the training loops (of any thread): a lock-free atomic is safe
// in a signal handler and between threads.
std::atomic<bool> g_stop{false};
std::atomic<std::int64_t> g_first_signal_ns{0};
static_assert(std::atomic<bool>::is_always_lock_free && std::atomic<std::int64_t>::is_always_lock_free);

// The first SIGINT/SIGTERM asks the loops to stop (the run is closed and marked interrupted). A
// second one a second or more later is the user insisting: the default action, at once. A second
// one within the second is the first's echo (GNU timeout and a terminal's Ctrl-C signal the
// process and also its process group) and is ignored; with SA_RESETHAND it killed the process
// before its clean stop (exit 143, the run left 'stale'). clock_gettime, signal and raise are
// async-signal-safe.
extern "C" void on_stop_signal(int sig) {
  timespec t{};
  clock_gettime(CLOCK_MONOTONIC, &t);
  const std::int64_t now = static_cast<std::int64_t>(t.tv_sec) * 1'000'000'000 + t.tv_nsec;
  if (!g_stop.exchange(true, std::memory_order_relaxed)) {
    g_first_signal_ns.store(now, std::memory_order_relaxed);
    return;
  }
  if (now - g_first_signal_ns.load(std::memory_order_relaxed) < 1'000'000'000) return;
  signal(sig, SIG_DFL);
  raise(sig);
}

}  // namespace

CLI::Validator group_name_check() {
  return CLI::Validator(
      [](std::string& name) -> std::string {
        const bool control = std::any_of(name.begin(), name.end(), [](char ch) {
          return static_cast<unsigned char>(ch) < 0x20 || ch == 0x7f;
        });
        if (name.empty() || name == "." || name == ".." || name.find('/') != std::string::npos || control) {
          // (A line break in a name split the rows of results.csv and of the runs table.)
          return fmt::format("{:?} is not a name: no '/' and no control characters such as a line break (it names "
                             "the folder runs/<name>)",
                             name);  // {:?}: quoted and escaped, so the message stays one line
        }
        return "";
      },
      "NAME");
}

StopSignals::StopSignals() {
  g_stop.store(false);
  g_first_signal_ns.store(0);
  struct sigaction sa {};
  sa.sa_handler = on_stop_signal;
  sigemptyset(&sa.sa_mask);
  sa.sa_flags = 0;
  sigaction(SIGINT, &sa, &old_int_);
  sigaction(SIGTERM, &sa, &old_term_);
}

StopSignals::~StopSignals() {
  sigaction(SIGINT, &old_int_, nullptr);
  sigaction(SIGTERM, &old_term_, nullptr);
}

bool StopSignals::requested() { return g_stop.load(std::memory_order_relaxed); }

int report_interrupted(std::size_t finished, std::size_t total, bool stored) {
  std::fflush(stdout);
  fmt::print(stderr, "smart-taxi: interrupted: {} of {} runs finished; {}\n", finished, total,
             stored ? "run the same command again to continue" : "nothing is kept with --no-db");
  return kInterruptedStatus;
}

std::filesystem::path find_run_folder(const std::string& run) {
  namespace fs = std::filesystem;
  for (const fs::path& p : {fs::path(run), fs::path("runs") / run}) {
    std::error_code ec;
    if (fs::is_directory(p, ec) && fs::exists(p / "config.toml", ec)) return p;
  }
  // A name `runs` lists as GROUP/NAME is a compare or sweep run: those keep their results in the
  // store, not in a folder of their own.
  throw Error(fmt::format("no run '{}': expected a run folder (with config.toml), as a path or a name under runs/{}",
                          run,
                          run.find('/') != std::string::npos && !fs::exists(fs::path(run).parent_path())
                              ? " (a compare or sweep run is in the store only: 'smart-taxi report --group GROUP')"
                              : ""));
}

bool file_starts_with(const std::filesystem::path& path, std::string_view start) {
  std::string head(start.size(), '\0');
  std::FILE* in = std::fopen(path.c_str(), "rb");
  const std::size_t got = in != nullptr ? std::fread(head.data(), 1, head.size(), in) : 0;
  if (in != nullptr) std::fclose(in);
  return got == head.size() && head == start;
}

bool is_run_folder(const std::filesystem::path& folder) {
  std::error_code ec;
  const std::filesystem::path dir = folder.empty() ? std::filesystem::path(".") : folder;
  if (!std::filesystem::exists(dir / "config.toml", ec)) return false;
  // A config.toml alone may be the user's own (a --config file): a run has one of these too.
  for (const char* f : {"summary.json", "metrics.csv", "metrics.csv.part", "checkpoint.bin", ".store"}) {
    if (std::filesystem::exists(dir / f, ec)) return true;
  }
  return false;
}

void refuse_output_in_run_folder(std::string_view flag, const std::string& value, const std::filesystem::path& folder) {
  if (is_run_folder(folder)) {
    const std::filesystem::path dir = folder.empty() ? std::filesystem::path(".") : folder;
    throw Error(fmt::format("{} {}: {} holds a run, whose files this would replace or mix with: write it to another "
                            "folder",
                            flag, value, dir.lexically_normal().string()));
  }
}

std::filesystem::path fresh_folder(const std::filesystem::path& parent, const std::string& base, bool claim,
                                   const std::function<bool(const std::filesystem::path&)>& taken) {
  namespace fs = std::filesystem;
  if (claim) ensure_writable_dir(parent);
  for (int i = 1;; ++i) {
    const fs::path p = parent / (i == 1 ? base : fmt::format("{}-{}", base, i));
    std::error_code ec;
    if (fs::exists(p, ec) || (taken && taken(p))) continue;
    if (!claim) return p;
    if (fs::create_directory(p, ec)) return p;
    if (ec) throw Error(fmt::format("cannot create folder '{}': {}", p.string(), ec.message()));
  }
}

std::string format_seconds(double s) {
  if (s < 1e-3) return fmt::format("{:.0f} us", s * 1e6);
  if (s < 1) return fmt::format("{:.1f} ms", s * 1e3);
  return fmt::format("{:.2f} s", s);
}

std::string format_rate(double r) {
  if (r >= 1e6) return fmt::format("{:.1f}M", r / 1e6);
  if (r >= 1e3) return fmt::format("{:.1f}k", r / 1e3);
  return fmt::format("{:.0f}", r);
}

Cents rounded_div(Cents a, std::int64_t b) {
  // To the nearest cent, halves away from zero (integer division would cut $7.196 to $7.19).
  const Cents half = b / 2;
  return a >= 0 ? (a + half) / b : -((-a + half) / b);
}

void print_summary(std::FILE* out, const RunConfig& c, const RunSummary& s, std::string_view heading) {
  auto row = [&](std::string_view k, const std::string& v) { fmt::print(out, "  {:<28} {}\n", k, v); };
  if (heading.empty()) {
    fmt::print(out, "\n{} ({} preset) on {}, {} episodes\n", c.agent.algo, c.preset, c.env_id(), s.episodes);
  } else {
    fmt::print(out, "\n{}\n", heading);
  }
  if (s.episodes > 0) {
    row("mean return", fmt::format("{:.3f}", s.mean_return));
    row("last-100 mean return", fmt::format("{:.3f}", s.last100_mean_return));
    row("steps", fmt::format("{} ({:.1f} per episode)", s.total_steps, s.mean_steps));
    row("penalties (-10 rewards)", fmt::format("{}", s.penalties));
    row("success rate", fmt::format("{:.1f}%", 100 * s.success_rate));
    if (s.train_seconds > 0) {
      row("training time", fmt::format("{} ({} steps/s)", format_seconds(s.train_seconds),
                                       format_rate(static_cast<double>(s.total_steps) / s.train_seconds)));
    }
  }
  const Assessment& e = s.exact;
  if (e.deterministic) {
    row("greedy policy, exact", fmt::format("{:.4f} mean return over {} starts", e.exact_return, e.num_starts));
    row("optimum (value iteration)",
        e.within_limit > 0 ? fmt::format("{:.4f} within the {}-step limit (some optimal tours are longer)", e.optimum, e.within_limit)
                           : fmt::format("{:.4f}", e.optimum));
    row("gap to the optimum", fmt::format("{:.4f} ({} of {} starts optimal{})", e.gap, e.num_optimal, e.num_starts,
                                          e.optimal() ? ": exactly optimal" : ""));
  } else {
    row("greedy policy, exact", fmt::format("{:.4f} expected return (policy evaluation)", e.exact_return));
    row("optimum (value iteration)", fmt::format("{:.4f}", e.optimum));
    // "x% of the optimum" means something only for a return and an optimum above 0.
    row("gap to the optimum", e.optimum > 0 && e.exact_return >= 0 ? fmt::format("{:.4f} (the policy gets {:.2f}% of the optimum)", e.gap,
                                                          100 * (1 - e.gap / e.optimum))
                                            : fmt::format("{:.4f}", e.gap));
    if (e.sampled.episodes > 0) {
      row("greedy policy, sampled", fmt::format("{:.3f} +/- {:.3f} (95% CI, {} episodes)", e.sampled.mean,
                                                e.sampled.half_width, e.sampled.episodes));
    }
  }
  if (s.first_optimal_episode >= 0) {
    row("first exactly optimal", fmt::format("after {} episodes (episode {} in metrics.csv)", s.first_optimal_episode + 1,
                                             s.first_optimal_episode));
  }
  const IncomeTotals& t = s.income;
  row("income: fares", fmt::format("{} from {} ({} unpaid)", format_money(t.fare), count_of(t.trips, "trip"), t.unpaid_trips));
  row("income: operating cost", format_money(t.cost));
  row("income: net", fmt::format("{} ({} per trip, {} per 100 steps)", format_money(t.net()),
                                 t.trips > 0 ? format_money(rounded_div(t.net(), t.trips)) : "-",
                                 format_money(static_cast<Cents>(std::llround(t.net_per_100_steps())))));
  if (c.env_kind != EnvKind::taxi) {
    for (int w = 0; w < kNumWeathers; ++w) {
      const IncomeTotals& x = s.income_by_weather[static_cast<std::size_t>(w)];
      row(fmt::format("income in {} weather", weather_name(weather_from_index(w))),
          fmt::format("{} net, {}, {} steps", format_money(x.net()), count_of(x.trips, "trip"), x.steps));
    }
  }
}

RunEnv make_run_env(const RunConfig& c) {
  switch (c.env_kind) {
    case EnvKind::taxi:
      if (c.reward != RewardMode::gym) throw Error("--reward income is available on the weather env only for now");
      return RunEnv(std::in_place_type<TaxiEnv>, make_run_taxi_model(c));
    case EnvKind::weather: return RunEnv(std::in_place_type<WeatherEnv>, c.weather_env_config());
    case EnvKind::weather_blind: return RunEnv(std::in_place_type<WeatherBlindEnv>, c.weather_env_config());
  }
  throw InternalError("unknown env kind");
}

const TaxiModel& run_geometry(const RunEnv& env) {
  if (const auto* t = std::get_if<TaxiEnv>(&env)) return t->model();
  if (const auto* w = std::get_if<WeatherEnv>(&env)) return w->model().geometry();
  return std::get<WeatherBlindEnv>(env).inner().model().geometry();
}

LoadedRun load_run(const std::string& run) {
  namespace fs = std::filesystem;
  LoadedRun r;
  r.dir = find_run_folder(run);
  load_complete_toml(r.config, (r.dir / "config.toml").string());
  const fs::path qpath = r.dir / "q_table.bin";
  std::error_code ec;
  if (!fs::exists(qpath, ec)) {
    // Still training: --resume would be refused (the folder is in use), so it is not advised.
    if (FolderLock::held(r.dir)) {
      throw Error(fmt::format("run '{}' is still training (its folder {} is in use): its q_table.bin is written when it "
                              "ends",
                              run, r.dir.string()));
    }
    throw Error(fmt::format("run '{}' has no q_table.bin (not finished yet? continue it with 'smart-taxi train --resume {}')",
                            run, r.dir.string()));
  }
  const RunEnv env = make_run_env(r.config);
  const std::uint32_t S = std::visit([](const auto& e) { return e.num_states(); }, env);
  r.q = QTable(S, kNumActions);
  r.q.values() = decode_qtable_binary(read_file(qpath), qpath.string(), r.config.env_id(), S, kNumActions);
  // The exploit mask of the run, as the session builds it.
  const ActionMasks exploit = std::visit([&](const auto& e) { return env_masks(e, r.config.agent.exploit); }, env);
  r.policy = greedy_policy(r.q, exploit);
  return r;
}

std::function<void(int, std::uint64_t, double)> settle_bar(Progress& bar, std::uint32_t states) {
  return [&bar, states, shown = std::int64_t{0}](int, std::uint64_t changed, double) mutable {
    const std::int64_t settled = static_cast<std::int64_t>(states - changed);
    if (settled > shown) {
      bar.add(settled - shown);
      shown = settled;
    }
  };
}

GroupLock::GroupLock(const std::filesystem::path& db, const std::string& group, const std::string& command_line,
                     const char* advice) {
  const std::filesystem::path dir = db.string() + ".groups";
  ensure_writable_dir(dir);
  try {
    lock_ = std::make_unique<FolderLock>(dir, command_line, percent_encoded(group, "-._") + ".lock");
  } catch (const FolderInUse& e) {
    throw Error(fmt::format("the group '{}' of the store {} is being written by another smart-taxi: {}; {}", group,
                            db.string(), e.holder(), advice));
  }
}

std::unique_ptr<Store> open_store_to_read(const std::filesystem::path& db) {
  auto store = std::make_unique<Store>(db, Store::Access::read);
  if (store->unlocked()) {
    fmt::print(stderr, "note: this user may not write the store '{}': it is read without locks, so a run being written "
                       "now may be missing\n",
               db.string());
  }
  return store;
}

}  // namespace smarttaxi::cli
