// Fuzz target: the store's round trip. A run, its episodes and its trips made from the input's
// bytes (any text, any integer, any finite double) are written to a fresh store and must read
// back equal to what was written, field by field: a swapped or truncated column is a finding.
// (A store on disk per input: fewer inputs per second than the reader target, store_fuzz.cpp.)
#include <unistd.h>

#include <cmath>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "fuzz_common.hpp"
#include "smarttaxi/store.hpp"

namespace {

std::filesystem::path db_path() {
  static const std::filesystem::path p = smarttaxi::fuzz::store_db_path("store-roundtrip-fuzz");
  return p;
}

using smarttaxi::fuzz::remove_db;

// Values drawn from the input, byte by byte (zeros once it is used up).
struct Draw {
  const std::uint8_t* p;
  std::size_t n;
  std::uint8_t byte() {
    if (n == 0) return 0;
    --n;
    return *p++;
  }
  std::int64_t i64() {
    std::uint64_t v = 0;
    for (int k = 0; k < 8; ++k) v = (v << 8) | byte();
    return static_cast<std::int64_t>(v);
  }
  double real() {
    const std::uint64_t bits = static_cast<std::uint64_t>(i64());
    double d = 0;
    std::memcpy(&d, &bits, sizeof d);
    return std::isfinite(d) ? d : 0.0;  // SQLite keeps no NaN; the store never writes one
  }
  std::string text() {
    std::string s(byte() % 24, '\0');
    for (char& c : s) c = static_cast<char>(byte());
    return s;
  }
};

void round_trip(const std::uint8_t* data, std::size_t size) {
  using namespace smarttaxi;
  Draw d{data, size};
  const std::filesystem::path p = db_path();
  remove_db(p);
  RunRecord run;
  run.name = "run-" + d.text();
  run.kind = d.text();
  run.group_name = d.text();
  run.algo = d.text();
  run.seed = d.text();
  run.config_toml = d.text();
  run.command_line = d.text();
  run.tool_version = d.text();
  run.started_at = "2026-01-01T00:00:00Z";
  run.folder = d.text();
  run.label = d.text();
  std::vector<EpisodeRow> eps(d.byte() % 8);
  for (std::size_t i = 0; i < eps.size(); ++i) {
    EpisodeRow& e = eps[i];
    e.episode = static_cast<std::int64_t>(i);
    e.ret = d.real();
    e.steps = d.i64();
    e.penalties = d.i64();
    e.success = (d.byte() & 1) != 0;
    e.truncated = (d.byte() & 1) != 0;
    e.epsilon = d.real();
    e.fare = d.real();
    e.income = d.real();
    e.weather = d.text();
  }
  std::vector<TripRow> trips(d.byte() % 6);
  for (TripRow& t : trips) {
    t.episode = d.i64();
    t.pickup_step = d.i64();
    t.dropoff_step = d.i64();
    t.origin = d.text();
    t.destination = d.text();
    t.original_destination = d.text();
    t.cells = d.i64();
    t.steps_on_board = d.i64();
    t.fare = d.real();
    t.weather = d.text();
  }
  const double wall = d.real();
  const std::string summary = d.text();
  try {
    Store store(p);
    const std::int64_t id = store.begin_run(run);
    store.finish_run(id, "finished", wall, summary, eps, trips);
    const std::optional<RunRecord> back = store.find_run(run.name);
    fuzz::require(back.has_value(), "the run written is found by its name");
    fuzz::require(back->id == id && back->name == run.name && back->kind == run.kind &&
                      back->group_name == run.group_name && back->algo == run.algo && back->seed == run.seed &&
                      back->config_toml == run.config_toml && back->command_line == run.command_line &&
                      back->tool_version == run.tool_version && back->started_at == run.started_at &&
                      back->folder == run.folder && back->label == run.label,
                  "the run's fields read back as written");
    fuzz::require(back->status == "finished" && back->wall_seconds == wall && back->summary_json == summary,
                  "finish_run's fields read back as written");
    const std::vector<EpisodeRow> e2 = store.episodes(id);
    fuzz::require(e2.size() == eps.size(), "every episode row read back");
    for (std::size_t i = 0; i < eps.size(); ++i) {
      const EpisodeRow& a = eps[i];
      const EpisodeRow& b = e2[i];
      fuzz::require(a.episode == b.episode && a.ret == b.ret && a.steps == b.steps && a.penalties == b.penalties &&
                        a.success == b.success && a.truncated == b.truncated && a.epsilon == b.epsilon &&
                        a.fare == b.fare && a.income == b.income && a.weather == b.weather,
                    "an episode row reads back as written");
    }
    const std::vector<TripRow> t2 = store.trips(id);
    fuzz::require(t2.size() == trips.size(), "every trip read back");
    for (std::size_t i = 0; i < trips.size(); ++i) {
      const TripRow& a = trips[i];
      const TripRow& b = t2[i];
      fuzz::require(a.episode == b.episode && a.pickup_step == b.pickup_step && a.dropoff_step == b.dropoff_step &&
                        a.origin == b.origin && a.destination == b.destination &&
                        a.original_destination == b.original_destination && a.cells == b.cells &&
                        a.steps_on_board == b.steps_on_board && a.fare == b.fare && a.weather == b.weather,
                    "a trip reads back as written");
    }
  } catch (const Error& e) {
    fuzz::check_message(e);
  }
  remove_db(p);
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  round_trip(data, size);
  return 0;
}
