// Fuzz target: the store reader. The input is written as a database file, opened through Store
// (as `smart-taxi runs` / `report` and train's --db do) and every run, episode and trip listed.
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>

#include "fuzz_common.hpp"
#include "smarttaxi/store.hpp"

namespace {

// The database file: in the folder SMARTTAXI_FUZZ_WORK names (fuzz/run.sh ci gives one fixed
// absolute folder, so the same input makes the same string comparisons on every machine: SQLite
// makes a relative path absolute), else in a folder of this process's own under the temp directory.
std::filesystem::path db_path() {
  static const std::filesystem::path p = [] {
    if (const char* work = std::getenv("SMARTTAXI_FUZZ_WORK")) {
      std::filesystem::create_directories(work);
      return std::filesystem::path(work) / "fuzz.db";
    }
    const auto dir = std::filesystem::temp_directory_path() / ("smarttaxi-store-fuzz-" + std::to_string(getpid()));
    std::filesystem::create_directories(dir);
    return dir / "fuzz.db";
  }();
  return p;
}

void remove_db(const std::filesystem::path& p) {
  std::error_code ec;
  for (const char* suffix : {"", "-wal", "-shm", "-journal"}) std::filesystem::remove(p.string() + suffix, ec);
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace smarttaxi;
  const std::filesystem::path p = db_path();
  remove_db(p);
  {
    std::ofstream f(p, std::ios::binary);
    f.write(reinterpret_cast<const char*>(data), static_cast<std::streamsize>(size));
  }
  try {
    Store store(p);
    for (const RunRecord& r : store.list_runs()) {
      (void)store.episodes(r.id);
      (void)store.trips(r.id);
      (void)store.find_run(r.name);
    }
    (void)store.list_runs("sweep");
  } catch (const Error& e) {
    fuzz::check_message(e);
  }
  remove_db(p);
  return 0;
}
