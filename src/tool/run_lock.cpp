#include "smarttaxi/run_lock.hpp"

#include <fcntl.h>
#include <sys/file.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <thread>
#include <cstring>
#include <string>

#include <fmt/format.h>

#include "smarttaxi/error.hpp"
#include "smarttaxi/store.hpp"

namespace smarttaxi {

namespace {

// What the holder wrote into the lock file (one line), or "" if it cannot be read.
std::string holder_of(int fd) {
  std::string text(4096, '\0');
  const ssize_t n = ::pread(fd, text.data(), text.size(), 0);
  if (n <= 0) return {};
  text.resize(static_cast<std::size_t>(n));
  if (const auto nl = text.find('\n'); nl != std::string::npos) text.resize(nl);
  return text;
}

}  // namespace

FolderLock::FolderLock(const std::filesystem::path& dir, const std::string& command_line, const std::string& file) {
  const std::filesystem::path path = dir / file;
  fd_ = ::open(path.c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0644);
  if (fd_ < 0) throw Error(fmt::format("cannot make the lock file '{}': {}", path.string(), std::strerror(errno)));
  // A reader asking whether the folder is in use (held) holds a shared lock for a moment: a
  // few retries keep it from refusing a writer.
  int rc = -1;
  int err = 0;
  for (int attempt = 0; attempt < 20; ++attempt) {
    rc = ::flock(fd_, LOCK_EX | LOCK_NB);
    err = errno;
    if (rc == 0 || err != EWOULDBLOCK) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  if (rc != 0) {
    const std::string who = holder_of(fd_);
    ::close(fd_);
    fd_ = -1;
    if (err == EWOULDBLOCK) {
      const std::string holder = who.empty() ? std::string("a process that has just started") : who;
      throw FolderInUse(fmt::format("'{}' is in use by another smart-taxi: {}", dir.string(), holder), holder);
    }
    throw Error(fmt::format("cannot lock '{}': {}", path.string(), std::strerror(err)));
  }
  // Who holds it, for the one line of a second writer. A failure here does not matter.
  std::string cmd = command_line;
  for (char& c : cmd) {
    if (c == '\n' || c == '\r') c = ' ';
  }
  const std::string text = fmt::format("pid {} ({}), since {}\n", ::getpid(), cmd, utc_now());
  if (::ftruncate(fd_, 0) == 0) {
    [[maybe_unused]] const ssize_t n = ::pwrite(fd_, text.data(), text.size(), 0);
  }
}

FolderLock::~FolderLock() {
  if (fd_ < 0) return;
  // Emptied while still held, so a look at the file after the command ended does not read a
  // holder long gone (a killed one's line stays: nothing runs to empty it).
  [[maybe_unused]] const int rc = ::ftruncate(fd_, 0);
  ::close(fd_);  // releases the lock
}

bool FolderLock::held(const std::filesystem::path& dir) {
  const std::filesystem::path path = dir / kFileName;
  const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) return false;
  const bool busy = ::flock(fd, LOCK_SH | LOCK_NB) != 0 && errno == EWOULDBLOCK;
  ::close(fd);
  return busy;
}

}  // namespace smarttaxi
