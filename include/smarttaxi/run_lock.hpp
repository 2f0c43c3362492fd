/// @file run_lock.hpp
/// One writer per run folder (and per batch folder): an advisory lock (flock) on the file
/// `.lock` in the folder, taken before anything else is written there. The operating system
/// releases it when the process ends in any way (a SIGKILL included), so a killed run never
/// blocks its resume. The file holds who took it (pid, since, command line), for the one line a
/// second writer gets; the file itself stays (removing it would let two writers lock two files).
#pragma once

#include <filesystem>
#include <string>
#include <utility>

#include "smarttaxi/error.hpp"

namespace smarttaxi {

/// FolderLock's error where another process holds the lock: `holder()` is who (pid, command,
/// since), for a caller that names what the lock stands for in its own words.
class FolderInUse : public Error {
 public:
  FolderInUse(const std::string& what, std::string holder) : Error(what), holder_(std::move(holder)) {}
  const std::string& holder() const { return holder_; }

 private:
  std::string holder_;
};

/// The lock of a folder, held while the object lives.
class FolderLock {
 public:
  /// The name of the lock file in a folder.
  static constexpr const char* kFileName = ".lock";

  /// Takes the lock of `dir` (which must exist) for `command_line`. Throws FolderInUse
  /// ("'DIR' is in use by another smart-taxi: pid P (COMMAND), since T") if another process
  /// holds it, smarttaxi::Error if the lock file cannot be made.
  /// `file` names another lock file in `dir` (a shard of a sweep locks its own).
  FolderLock(const std::filesystem::path& dir, const std::string& command_line, const std::string& file = kFileName);
  ~FolderLock();
  FolderLock(const FolderLock&) = delete;
  FolderLock& operator=(const FolderLock&) = delete;

  /// True if a process holds the lock of `dir` now (false if there is no lock file, or if its
  /// holder died: the state a run left running in the store by a kill is then "stale").
  static bool held(const std::filesystem::path& dir);

 private:
  int fd_ = -1;
};

}  // namespace smarttaxi
