/// @file store_merge.hpp
/// Folding shard stores into a main store. Each shard of a sweep (a Slurm array task) writes its
/// own store file, so no two processes ever write one SQLite file (whose locking is unreliable on
/// the network filesystems of clusters); one process then merges the files into the main store.
/// The merge is idempotent: a run already in the main store with the same config is skipped, one
/// with another config is an error (before anything is written). Only the public Store API is used.
#pragma once

#include <cstddef>
#include <filesystem>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "smarttaxi/store.hpp"

namespace smarttaxi {

/// What a merge did.
struct MergeCounts {
  std::size_t merged = 0;      ///< finished runs copied into the main store
  std::size_t skipped = 0;     ///< finished runs the main store (or an earlier shard) had with the same config
  std::size_t unfinished = 0;  ///< runs of the shards that did not finish (running, interrupted, failed): not copied
};

/// Merges the finished runs of the stores `shards` (each a Smart Taxi store file; they are only
/// read) into `main`, with their episodes and trips. Runs are copied in plan order (round-robin
/// over the shards in the order given, each shard's runs in the order it started them). A run
/// of `main` of the same name that did not finish is replaced. Throws smarttaxi::Error (one line
/// naming the run and the files) if a shard store is missing or damaged, or a run is finished with
/// another config in `main` or in another shard; nothing is written then. `on_run` (optional) is
/// called after each run copied or skipped.
MergeCounts merge_stores(const std::vector<std::filesystem::path>& shards, Store& main,
                         const std::function<void()>& on_run = {});

/// True if two stored configs (TOML texts of RunConfig) are the same config (read back and
/// written again by this smart-taxi, so keys with defaults compare equal; texts that do not read
/// compare as text).
bool same_stored_config(const std::string& a, const std::string& b);
/// A stored config's text with its seeds set aside (toml_without_seeds), "" if it cannot be
/// read: what a group's runs of one label share (merge and compare/sweep check it).
std::string stored_toml_without_seeds(const std::string& stored_toml);

/// The shard store of shard `index` of `count` of a sweep whose folder is `sweep_dir`:
/// `sweep_dir/shards/shard-<index>-of-<count>.db`.
std::filesystem::path shard_store_path(const std::filesystem::path& sweep_dir, int index, int count);

/// A shard store's file name read back: {index, count} of "shard-<index>-of-<count>.db", or
/// nullopt if the name is not one.
std::optional<std::pair<int, int>> parse_shard_store_name(const std::string& file_name);

}  // namespace smarttaxi
