// bench worlds: for each world (map and passengers), its states, value iteration in place with the
// transitions on the fly (time, sweeps, memory, the optimum) and env steps per second.
#include <sys/resource.h>

#include <chrono>
#include <cstdint>
#include <memory>
#include <sstream>
#include <string>
#include <vector>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "cli.hpp"
#include "run_common.hpp"
#include "value_list.hpp"
#include "smarttaxi/progress.hpp"
#include "smarttaxi/env.hpp"
#include "smarttaxi/error.hpp"
#include "smarttaxi/rng.hpp"
#include "smarttaxi/taxi.hpp"
#include "smarttaxi/world_vi.hpp"

namespace smarttaxi::cli {

std::vector<WorldSpec> parse_world_list(const std::string& text) {
  std::vector<WorldSpec> out;
  for (const std::string& item : split_list(text, "--worlds")) {
    const auto slash = item.rfind('/');
    if (slash == std::string::npos || slash + 2 != item.size() || item[slash + 1] < '1' || item[slash + 1] > '4') {
      throw Error(fmt::format("--worlds entry '{}': expected MAP/K with K 1..4 (e.g. taxi10x10/2)", item));
    }
    out.push_back({item.substr(0, slash), item[slash + 1] - '0'});
    (void)load_map(out.back().map);  // a bad map is one line before anything is printed
  }
  return out;
}

namespace {

struct WorldsFlags {
  std::string worlds = "taxi5x5/1,taxi10x10/1,taxi10x10/2,taxi10x10/3,city:32x32:8:1/2";
  int threads = 2;
  std::int64_t steps = 5'000'000;
  bool json = false;
};

// Peak resident memory of this process so far (ru_maxrss, kB on Linux), in MB.
double peak_rss_mb() {
  rusage u{};
  getrusage(RUSAGE_SELF, &u);
  return static_cast<double>(u.ru_maxrss) / 1024.0;
}

// Random actions on the on-the-fly simulator; reset on termination or truncation.
double world_steps_per_second(const TaxiModel& model, std::int64_t steps) {
  WorldSim sim;
  sim.model = &model;
  Pcg64 rng{Seed(0)};
  FastRng actions(123);
  sim.reset(rng);
  std::uint64_t sum = 0;
  const auto t0 = std::chrono::steady_clock::now();
  for (std::int64_t i = 0; i < steps; ++i) {
    const Outcome o = sim.step(actions.below(6), rng);
    sum += o.next;
    if (o.terminated || sim.truncated()) sim.reset(rng);
  }
  const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  if (sum == 1) fmt::print(" ");  // keep the loop
  return static_cast<double>(steps) / s;
}

// The table env (TaxiEnv, Gymnasium's stepping) where the world has a table.
double table_steps_per_second(const TaxiModelPtr& model, std::int64_t steps) {
  TaxiEnv env(model);
  FastRng actions(123);
  env.reset(Seed(0));
  std::uint64_t sum = 0;
  const auto t0 = std::chrono::steady_clock::now();
  for (std::int64_t i = 0; i < steps; ++i) {
    const auto r = env.step_unchecked(actions.below(6));
    sum += r.obs;
    if (r.terminated || r.truncated) env.reset();
  }
  const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  if (sum == 1) fmt::print(" ");
  return static_cast<double>(steps) / s;
}

void run_worlds(const WorldsFlags& f) {
  const std::vector<WorldSpec> worlds = parse_world_list(f.worlds);
  if (!f.json) {
    fmt::print("bench worlds: value iteration in place (red-black Gauss-Seidel, {}, transitions on the fly)\n",
               f.threads == 1 ? std::string("1 thread") : fmt::format("{} threads", f.threads));
    fmt::print("{:<22} {:>3} {:>11} {:>7} {:>7} {:>9} {:>9} {:>10} {:>12} {:>12}\n", "map", "K", "states", "sweeps",
               "VI s", "values MB", "peak MB", "optimum", "fly steps/s", "table st/s");
  }
  for (const WorldSpec& w : worlds) {
    const TaxiMap map = load_map(w.map);
    const TaxiModel model(TaxiConfig{}, map, w.passengers, /*with_table=*/false);
    WorldSolveOptions o;
    o.threads = f.threads;
    // solve's bar (stderr; not under --json): a big world's value iteration takes a while.
    std::fflush(stdout);
    Progress bar(model.num_states(), fmt::format("value iteration of {}/{}", w.map, w.passengers), "states settled", !f.json);
    o.on_sweep = settle_bar(bar, model.num_states());
    const auto t0 = std::chrono::steady_clock::now();
    const WorldSolveResult r = solve_world(model, o);
    bar.finish();
    const double vi_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    const double peak = peak_rss_mb();
    const double fly = world_steps_per_second(model, f.steps);
    double table = 0;
    if (model.num_states() <= kMaxTableStates) {
      table = table_steps_per_second(std::make_shared<const TaxiModel>(TaxiConfig{}, map, w.passengers), f.steps);
    }
    if (f.json) {
      nlohmann::json j;
      j["map"] = w.map;
      j["rows"] = map.rows();
      j["cols"] = map.cols();
      j["stands"] = map.num_locs();
      j["passengers"] = w.passengers;
      j["states"] = model.num_states();
      j["start_states"] = r.start_states;
      j["sweeps"] = r.sweeps;
      j["converged"] = r.converged;
      j["vi_seconds"] = vi_seconds;
      j["value_bytes"] = r.value_bytes();
      j["peak_rss_mb_so_far"] = peak;
      j["mean"] = r.mean;
      j["min"] = r.min;
      j["max"] = r.max;
      j["on_the_fly_steps_per_second"] = fly;
      if (table > 0) j["table_env_steps_per_second"] = table;
      fmt::print("{}\n", j.dump());
    } else {
      fmt::print("{:<22} {:>3} {:>11} {:>7} {:>7.2f} {:>9.1f} {:>9.0f} {:>10.4f} {:>12.3g} {:>12}\n", w.map, w.passengers,
                 model.num_states(), r.sweeps, vi_seconds, static_cast<double>(r.value_bytes()) / 1e6, peak, r.mean,
                 fly, table > 0 ? fmt::format("{:.3g}", table) : std::string("-"));
    }
    std::fflush(stdout);
  }
  if (!f.json) {
    fmt::print("optimum: mean V* over the start states (undiscounted); peak MB: the process's peak resident memory so far\n"
               "(it includes the earlier worlds); fly: the on-the-fly simulator, table: TaxiEnv on the table (where it fits)\n");
  }
}

}  // namespace

void add_bench_worlds(CLI::App& bench) {
  auto f = std::make_shared<WorldsFlags>();
  CLI::App* cmd = bench.add_subcommand(
      "worlds",
      "Bigger worlds (docs/worlds.md): for each MAP/K (a map and K passengers) the states, exact value iteration in\n"
      "place with the transitions on the fly (sweeps, time, value memory, the process's peak memory), the optimum\n"
      "(mean V* over the start states) and env steps per second with random actions.\n\n"
      "Example:\n  smart-taxi bench worlds --worlds taxi10x10/1,taxi10x10/2 --threads 2");
  cmd->add_option("--worlds", f->worlds, "Comma-separated MAP/K entries (MAP as solve --map)")->capture_default_str();
  cmd->add_option("--threads", f->threads, "Value iteration threads")->capture_default_str()->check(CLI::Range(1, 64));
  cmd->add_option("--steps", f->steps, "Env steps timed per world")->capture_default_str()->check(CLI::Range(1, 1000000000));
  cmd->add_flag("--json", f->json, "One JSON object per world per line");
  cmd->callback([f] { run_worlds(*f); });
}

}  // namespace smarttaxi::cli
