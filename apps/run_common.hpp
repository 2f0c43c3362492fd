// Pieces shared by the commands that train and report (train, eval, compare, sweep, report).
#pragma once

#include <cstdio>
#include <filesystem>
#include <optional>
#include <string>

#include "smarttaxi/run_folder.hpp"
#include "smarttaxi/store.hpp"

namespace smarttaxi::cli {

/// Where the store is: --db, else runs/smart-taxi.db.
inline constexpr const char* kDefaultDb = "runs/smart-taxi.db";

/// Finds a run folder from what the user typed: a folder path, or a run name under runs/.
/// Throws smarttaxi::Error if there is no such run folder.
std::filesystem::path find_run_folder(const std::string& run);

/// A new, unused folder name under `parent` from `base` (base, base-2, base-3, ...).
std::filesystem::path fresh_folder(const std::filesystem::path& parent, const std::string& base);

/// Prints the summary table of a run (what `train` and `eval` end with).
void print_summary(std::FILE* out, const RunConfig& config, const RunSummary& s);

/// "12.3 ms", "4.56 s".
std::string format_seconds(double s);

}  // namespace smarttaxi::cli
