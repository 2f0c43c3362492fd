// Fuzz target: the store reader. The input is written as a database file, opened through Store
// (as `smart-taxi runs` / `report` and train's --db do) and every run, episode and trip listed.
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>

#include "fuzz_common.hpp"
#include "smarttaxi/store.hpp"

namespace {

std::filesystem::path db_path() {
  static const std::filesystem::path p = smarttaxi::fuzz::store_db_path("store-fuzz");
  return p;
}

using smarttaxi::fuzz::remove_db;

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
