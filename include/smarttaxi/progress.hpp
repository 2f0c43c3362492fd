/// @file progress.hpp
/// A progress display for long work: on a terminal a bar redrawn in place with the rate and the
/// time left; elsewhere (a pipe, a CI log) a plain line now and then. Thread-safe: workers call
/// `add` concurrently.
#pragma once

#include <atomic>
#include <chrono>
#include <cstdint>
#include <cstdio>
#include <mutex>
#include <string>

namespace smarttaxi {

/// Progress of `total` units of work, drawn on `out` (stderr by default).
class Progress {
 public:
  /// `unit` names what is counted ("episodes", "runs"). With `enabled` false nothing is drawn.
  Progress(std::int64_t total, std::string label, std::string unit, bool enabled = true, std::FILE* out = stderr);
  ~Progress();
  Progress(const Progress&) = delete;
  Progress& operator=(const Progress&) = delete;

  /// Records `n` more units done; redraws at most 10 times a second (plain lines: every 2 s).
  void add(std::int64_t n = 1);
  /// Draws the final state and ends the line (called by the destructor if not before).
  void finish();
  std::int64_t done() const { return done_.load(); }

 private:
  void draw(bool final);
  std::int64_t total_;
  std::string label_;
  std::string unit_;
  bool enabled_;
  bool tty_;
  std::FILE* out_;
  std::atomic<std::int64_t> done_{0};
  std::chrono::steady_clock::time_point start_;
  std::chrono::steady_clock::time_point last_draw_;
  std::mutex mu_;
  bool finished_ = false;
};

/// "1:05" or "1:02:03".
std::string format_duration(double seconds);

}  // namespace smarttaxi
