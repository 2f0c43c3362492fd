#include "smarttaxi/progress.hpp"

#include <unistd.h>

#include <cmath>

#include <fmt/format.h>

namespace smarttaxi {

std::string format_duration(double seconds) {
  if (!std::isfinite(seconds) || seconds < 0) return "?";
  const auto s = static_cast<long long>(seconds + 0.5);
  if (s >= 3600) return fmt::format("{}:{:02d}:{:02d}", s / 3600, (s / 60) % 60, s % 60);
  return fmt::format("{}:{:02d}", s / 60, s % 60);
}

namespace {

std::string human_rate(double r) {
  if (r >= 1e6) return fmt::format("{:.1f}M", r / 1e6);
  if (r >= 1e3) return fmt::format("{:.1f}k", r / 1e3);
  return fmt::format("{:.0f}", r);
}

}  // namespace

Progress::Progress(std::int64_t total, std::string label, std::string unit, bool enabled, std::FILE* out)
    : total_(total < 1 ? 1 : total),
      label_(std::move(label)),
      unit_(std::move(unit)),
      enabled_(enabled),
      tty_(isatty(fileno(out)) != 0),
      out_(out),
      start_(std::chrono::steady_clock::now()),
      last_draw_(start_) {}

Progress::~Progress() { finish(); }

void Progress::add(std::int64_t n) {
  done_.fetch_add(n, std::memory_order_relaxed);
  if (!enabled_) return;
  const auto now = std::chrono::steady_clock::now();
  const auto gap = tty_ ? std::chrono::milliseconds(100) : std::chrono::milliseconds(2000);
  if (now - last_draw_ < gap) return;
  std::unique_lock lock(mu_, std::try_to_lock);
  if (!lock.owns_lock() || finished_ || now - last_draw_ < gap) return;
  last_draw_ = now;
  draw(false);
}

void Progress::finish() {
  std::lock_guard lock(mu_);
  if (finished_) return;
  finished_ = true;
  if (enabled_) draw(true);
}

void Progress::draw(bool final) {
  const std::int64_t done = std::min(done_.load(), total_);
  const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
  const double rate = secs > 0 ? static_cast<double>(done) / secs : 0;
  const double frac = static_cast<double>(done) / static_cast<double>(total_);
  const double eta = rate > 0 ? static_cast<double>(total_ - done) / rate : NAN;
  const std::string tail = final ? fmt::format("in {}", format_duration(secs)) : fmt::format("ETA {}", format_duration(eta));
  if (tty_) {
    constexpr int kWidth = 30;
    const int filled = static_cast<int>(frac * kWidth);
    fmt::print(out_, "\r{} [{}{}] {:3.0f}% {}/{} {}  {}/s  {}\x1b[K", label_, std::string(static_cast<std::size_t>(filled), '#'),
               std::string(static_cast<std::size_t>(kWidth - filled), '.'), frac * 100, done, total_, unit_,
               human_rate(rate), tail);
    if (final) fmt::print(out_, "\n");
  } else {
    fmt::print(out_, "{}: {}/{} {} ({:.0f}%), {}/s, {}\n", label_, done, total_, unit_, frac * 100, human_rate(rate), tail);
  }
  std::fflush(out_);
}

}  // namespace smarttaxi
