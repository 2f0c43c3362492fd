// Shared pieces of the fuzz targets: every target feeds bytes to one parser or loader and
// accepts exactly two outcomes, success or a one-line smarttaxi::Error. Anything else (another
// exception, a crash, a leak, a sanitizer report, a message of several lines) is a finding.
#pragma once

#include <zlib.h>

#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <string>
#include <string_view>

#include <unistd.h>

#include "smarttaxi/error.hpp"

namespace smarttaxi::fuzz {

/// Aborts (a libFuzzer finding) unless the message of a refused input is one non-empty line.
inline void check_message(const Error& e) {
  const std::string_view msg = e.what();
  if (msg.empty() || msg.find('\n') != std::string_view::npos) {
    std::fprintf(stderr, "error message is not one line: [%s]\n", e.what());
    std::abort();
  }
}

/// Aborts with `what` if `cond` is false (a property of the parser that must hold).
inline void require(bool cond, const char* what) {
  if (!cond) {
    std::fprintf(stderr, "property violated: %s\n", what);
    std::abort();
  }
}

/// The bytes with their last four replaced by the CRC-32 of the rest, as a Smart Taxi binary
/// file ends: lets the fuzzer reach the payload decoders behind the checksum.
inline std::string reseal(std::string_view bytes) {
  std::string out(bytes);
  if (out.size() < 4) return out;
  const auto c = static_cast<std::uint32_t>(
      crc32(0L, reinterpret_cast<const Bytef*>(out.data()), static_cast<uInt>(out.size() - 4)));
  std::memcpy(out.data() + out.size() - 4, &c, 4);
  return out;
}

inline std::string_view as_text(const std::uint8_t* data, std::size_t size) {
  return {reinterpret_cast<const char*>(data), size};
}

/// The folder a target writes its files in: the one SMARTTAXI_FUZZ_WORK names (fuzz/run.sh ci
/// gives one fixed absolute folder, so the same input makes the same string comparisons on every
/// machine: SQLite makes a relative path absolute), else a folder of this process's own under the
/// temp directory, `smarttaxi-<target>-<pid>`.
inline std::filesystem::path work_dir(const char* target) {
  if (const char* work = std::getenv("SMARTTAXI_FUZZ_WORK")) {
    std::filesystem::create_directories(work);
    return work;
  }
  const auto dir = std::filesystem::temp_directory_path() / (std::string("smarttaxi-") + target + "-" + std::to_string(getpid()));
  std::filesystem::create_directories(dir);
  return dir;
}

/// The database file of a store target, in its work_dir.
inline std::filesystem::path store_db_path(const char* target) { return work_dir(target) / "fuzz.db"; }

/// Removes a database file and SQLite's companions of it.
inline void remove_db(const std::filesystem::path& p) {
  std::error_code ec;
  for (const char* suffix : {"", "-wal", "-shm", "-journal"}) std::filesystem::remove(p.string() + suffix, ec);
}

}  // namespace smarttaxi::fuzz
