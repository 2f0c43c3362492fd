/// @file process.hpp
/// Test support for the fault tests: start the built CLI (SMARTTAXI_CLI) as a child process with
/// its output appended to a log, wait for it or SIGKILL it at a chosen moment, optionally with a
/// file-size limit (RLIMIT_FSIZE) that makes writes fail like a full disk. Header-only (see
/// csv.hpp).
#pragma once

#include <fcntl.h>
#include <signal.h>
#include <stdlib.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdint>
#include <cstdlib>
#include <filesystem>
#include <random>
#include <string>
#include <thread>
#include <vector>

namespace smarttaxi::test {

/// An integer from the environment, or `fallback` if unset or empty.
inline long env_long(const char* name, long fallback) {
  const char* v = std::getenv(name);
  return v != nullptr && *v != '\0' ? std::strtol(v, nullptr, 10) : fallback;
}

/// Starts `smart-taxi <args>` with stdin from /dev/null and stdout and stderr appended to `log`
/// (or to `err_log` for stderr if given). `fsize_limit` > 0 sets RLIMIT_FSIZE in the child (with
/// SIGXFSZ ignored, so a write past the limit fails with EFBIG instead of killing the process).
inline pid_t spawn_cli(const std::vector<std::string>& args, const std::filesystem::path& log,
                       const std::filesystem::path& err_log = {}, rlim_t fsize_limit = 0) {
  std::vector<std::string> copy;
  copy.emplace_back(SMARTTAXI_CLI);
  copy.insert(copy.end(), args.begin(), args.end());
  std::vector<char*> argv;
  for (std::string& a : copy) argv.push_back(a.data());
  argv.push_back(nullptr);
  const pid_t pid = fork();
  if (pid == 0) {
    const int in = ::open("/dev/null", O_RDONLY);
    if (in >= 0) dup2(in, STDIN_FILENO);
    const int fd = ::open(log.c_str(), O_WRONLY | O_CREAT | O_APPEND, 0644);
    if (fd >= 0) {
      dup2(fd, STDOUT_FILENO);
      dup2(fd, STDERR_FILENO);
    }
    if (!err_log.empty()) {
      const int efd = ::open(err_log.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
      if (efd >= 0) dup2(efd, STDERR_FILENO);
    }
    if (fsize_limit > 0) {
      signal(SIGXFSZ, SIG_IGN);
      const rlimit lim{fsize_limit, fsize_limit};
      setrlimit(RLIMIT_FSIZE, &lim);
    }
    execv(argv[0], argv.data());
    _exit(127);
  }
  return pid;
}

/// Waits for `pid`, killing it with SIGKILL after `kill_after` if it is still running.
/// Returns true if the SIGKILL ended it (false if it exited first), its wait status in `status`.
inline bool wait_or_kill(pid_t pid, std::chrono::microseconds kill_after, int& status) {
  const auto deadline = std::chrono::steady_clock::now() + kill_after;
  while (std::chrono::steady_clock::now() < deadline) {
    if (waitpid(pid, &status, WNOHANG) == pid) return false;
    std::this_thread::sleep_for(std::chrono::microseconds(500));
  }
  if (waitpid(pid, &status, WNOHANG) == pid) return false;
  kill(pid, SIGKILL);
  waitpid(pid, &status, 0);
  return WIFSIGNALED(status) && WTERMSIG(status) == SIGKILL;
}

/// Random kill moments (seeded) between 0 and 1.1x the duration of an uninterrupted run. A run
/// that ends before its moment shows the machine is faster than when the duration was measured
/// (the tests run in parallel with others): the window then shrinks to 1.1x that run's time, so
/// that kills keep landing inside runs on a loaded or an idle machine alike.
class KillMoments {
 public:
  KillMoments(std::uint64_t seed, std::chrono::microseconds full) : rng_(seed), window_(full.count() * 11 / 10) {}
  std::chrono::microseconds draw() {
    return std::chrono::microseconds(std::uniform_int_distribution<long long>(0, window_)(rng_));
  }
  /// A run that ended by itself after `elapsed`.
  void ended_after(std::chrono::microseconds elapsed) {
    window_ = std::max<long long>(1000, std::min<long long>(window_, elapsed.count() * 11 / 10));
  }
  bool coin() { return rng_() % 2 == 0; }
  double window_seconds() const { return static_cast<double>(window_) / 1e6; }

 private:
  std::mt19937_64 rng_;
  long long window_;
};

/// Starts `smart-taxi <args>` and waits for it, killing it at a moment drawn from `moments` if
/// `kill` (it is left to finish otherwise). Returns true if the SIGKILL ended it. `whole`: the
/// command does the whole work from the start (not a resume), so its time updates `moments`.
inline bool run_cli_maybe_killed(const std::vector<std::string>& args, const std::filesystem::path& log,
                                 KillMoments& moments, bool kill, bool whole, int& status) {
  const auto t0 = std::chrono::steady_clock::now();
  const auto delay = kill ? moments.draw() : std::chrono::microseconds(std::chrono::hours(1));
  const bool killed = wait_or_kill(spawn_cli(args, log), delay, status);
  if (!killed && kill && whole) {
    moments.ended_after(std::chrono::duration_cast<std::chrono::microseconds>(std::chrono::steady_clock::now() - t0));
  }
  return killed;
}

/// Runs `smart-taxi <args>` to its end; its exit status (128 if it did not exit normally).
inline int run_cli_to_end(const std::vector<std::string>& args, const std::filesystem::path& log,
                          const std::filesystem::path& err_log = {}, rlim_t fsize_limit = 0) {
  int status = 0;
  waitpid(spawn_cli(args, log, err_log, fsize_limit), &status, 0);
  return WIFEXITED(status) ? WEXITSTATUS(status) : 128;
}

}  // namespace smarttaxi::test
