/// @file atomic_file.hpp
/// Files written whole or not at all: the content goes to a temporary name in the same folder,
/// is flushed to disk (fsync), then renamed over the target, and the folder is synced. A crash,
/// a full disk or a kill at any moment leaves either the old file or the new one, never a part.
#pragma once

#include <filesystem>
#include <functional>
#include <string>
#include <string_view>

namespace smarttaxi {

/// Writes `content` to `path` atomically. Throws smarttaxi::Error with the path and the system's
/// reason (e.g. "No space left on device", "Permission denied") if anything fails; the temporary
/// file is removed and an existing file at `path` is left unchanged.
void write_file_atomic(const std::filesystem::path& path, std::string_view content);

/// The same for a file another writer makes (e.g. SQLite's VACUUM INTO): `write(tmp)` creates
/// and fills the file `tmp` (a temporary name in `path`'s folder, which does not exist yet), which
/// is then flushed, renamed over `path` and the folder synced. If `write` or any step throws, the
/// temporary file is removed and `path` is unchanged (the exception propagates). `replace`
/// false: an existing `path` is never replaced, even one made while `write` ran (the rename is
/// refused with EEXIST: "cannot write 'PATH': File exists").
void write_file_atomic_with(const std::filesystem::path& path,
                            const std::function<void(const std::filesystem::path& tmp)>& write, bool replace = true);
/// The file a temporary name of write_file_atomic's stands for (".NAME.tmp-PID-XXXXXXXX" gives
/// "NAME"), or "" if `filename` is not one: what a write killed before its rename leaves.
std::string atomic_temp_target(std::string_view filename);

/// Reads a whole file. Throws smarttaxi::Error if it cannot be opened or read.
std::string read_file(const std::filesystem::path& path);

/// Creates `dir` (and parents) if missing and checks that it is a writable folder.
/// Throws smarttaxi::Error otherwise.
void ensure_writable_dir(const std::filesystem::path& dir);

}  // namespace smarttaxi
