#include "smarttaxi/atomic_file.hpp"

#include <fcntl.h>
#include <stdio.h>  // renameat2, RENAME_NOREPLACE (glibc 2.28+)
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <fstream>
#include <random>
#include <sstream>

#include <fmt/format.h>

#include "smarttaxi/error.hpp"

namespace smarttaxi {

namespace {

[[noreturn]] void fail(const std::filesystem::path& path, const char* what, int err) {
  throw Error(fmt::format("cannot {} '{}': {}", what, path.string(), std::strerror(err)));
}

}  // namespace

std::string atomic_temp_target(std::string_view f) {
  // The name write_file_atomic makes below: "." + NAME + ".tmp-" + decimal pid + "-" + 8 hex digits.
  const std::size_t tag = f.rfind(".tmp-");
  if (f.size() < 2 || f[0] != '.' || tag == std::string_view::npos || tag < 2) return {};
  const std::string_view rest = f.substr(tag + 5);
  const std::size_t dash = rest.find('-');
  if (dash == std::string_view::npos || dash == 0 || rest.size() != dash + 9 ||
      rest.substr(0, dash).find_first_not_of("0123456789") != std::string_view::npos ||
      rest.substr(dash + 1).find_first_not_of("0123456789abcdef") != std::string_view::npos) {
    return {};
  }
  return std::string(f.substr(1, tag - 1));
}

void write_file_atomic(const std::filesystem::path& path, std::string_view content) {
  write_file_atomic_with(path, [&](const std::filesystem::path& tmp) {
    const int fd = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, 0644);
    if (fd < 0) fail(path, "write", errno);
    const char* p = content.data();
    std::size_t left = content.size();
    while (left > 0) {
      const ssize_t n = ::write(fd, p, left);
      if (n < 0) {
        if (errno == EINTR) continue;
        const int err = errno;
        ::close(fd);
        fail(path, "write", err);  // (the temporary file is removed by write_file_atomic_with)
      }
      p += n;
      left -= static_cast<std::size_t>(n);
    }
    if (::close(fd) != 0) fail(path, "write", errno);
  });
}

void write_file_atomic_with(const std::filesystem::path& path,
                            const std::function<void(const std::filesystem::path& tmp)>& write, bool replace) {
  const std::filesystem::path dir = path.has_parent_path() ? path.parent_path() : std::filesystem::path(".");
  std::random_device rd;
  const std::filesystem::path tmp =
      dir / fmt::format(".{}.tmp-{}-{:08x}", path.filename().string(), getpid(), rd());
  // Said in the target's terms, before the writer meets it under the temporary name.
  if (::access(dir.c_str(), W_OK) != 0) fail(path, "write", errno);
  try {
    write(tmp);
  } catch (...) {
    ::unlink(tmp.c_str());
    throw;
  }
  const int fd = ::open(tmp.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0 || ::fsync(fd) != 0 || ::close(fd) != 0) {
    const int err = errno;
    ::unlink(tmp.c_str());
    fail(path, "write", err);
  }
  const int renamed = replace ? ::rename(tmp.c_str(), path.c_str())
                              : ::renameat2(AT_FDCWD, tmp.c_str(), AT_FDCWD, path.c_str(), RENAME_NOREPLACE);
  if (renamed != 0) {
    const int err = errno;
    ::unlink(tmp.c_str());
    fail(path, "write", err);
  }
  const int dfd = ::open(dir.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
  if (dfd >= 0) {
    ::fsync(dfd);
    ::close(dfd);
  }
}

std::string read_file(const std::filesystem::path& path) {
  // A folder opens as a stream that reads nothing: it was "truncated (0 bytes)" to the reader.
  std::error_code ec;
  if (std::filesystem::is_directory(path, ec)) fail(path, "read", EISDIR);
  std::ifstream in(path, std::ios::binary);
  if (!in) fail(path, "open", errno ? errno : ENOENT);
  std::ostringstream ss;
  ss << in.rdbuf();
  if (in.bad()) fail(path, "read", errno);
  return std::move(ss).str();
}

void ensure_writable_dir(const std::filesystem::path& dir) {
  std::error_code ec;
  std::filesystem::create_directories(dir, ec);
  if (ec) throw Error(fmt::format("cannot create folder '{}': {}", dir.string(), ec.message()));
  if (!std::filesystem::is_directory(dir)) throw Error(fmt::format("'{}' is not a folder", dir.string()));
  if (::access(dir.c_str(), W_OK) != 0) fail(dir, "write to folder", errno);
}

}  // namespace smarttaxi
