// smart-taxi: reinforcement learning on Gymnasium's Taxi, exact and fast.
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <exception>
#include <iostream>
#include <string>
#include <system_error>

#include <fmt/format.h>

#include "cli.hpp"
#include "run_common.hpp"
#include "run_flags.hpp"
#include "smarttaxi/error.hpp"

namespace {

// Flushes standard output. If any write to it failed (a full disk behind `> FILE`, /dev/full),
// returns the line to print, else an empty string: output the user redirected to a file and did
// not get whole must not end with status 0.
std::string stdout_failure() {
  std::cout.flush();
  errno = 0;
  const bool flush_failed = std::fflush(stdout) != 0;
  const int err = errno;
  if (!flush_failed && !std::ferror(stdout) && !std::cout.fail()) return {};
  return flush_failed && err != 0 ? fmt::format("cannot write to standard output: {}", std::strerror(err))
                                  : std::string("cannot write to standard output");
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{
      "smart-taxi: reinforcement learning on Gymnasium's Taxi (v3 of Gymnasium 1.2.3, v4 of 1.3+),\n"
      "step for step and seed for seed, in C++.\n\n"
      "Example:\n"
      "  printf 'reset 42\\n1\\n4\\n' | smart-taxi rollout\n"
      "  smart-taxi render --state 328 --last-action 1",
      "smart-taxi"};
  app.require_subcommand(1);
  // The hint names the help of the (sub)command that was being parsed: "smart-taxi train --help"
  // for a bad flag of train, "smart-taxi bench weather --help" for one of bench weather.
  app.failure_message([](const CLI::App* a, const CLI::Error& e) {
    std::string cmd = "smart-taxi";
    for (auto subs = a->get_subcommands(); !subs.empty(); subs = subs.front()->get_subcommands()) {
      cmd += " " + subs.front()->get_name();
    }
    return fmt::format("smart-taxi: error: {} (see '{} --help')\n", e.what(), cmd);
  });
  smarttaxi::cli::add_rollout(app);
  smarttaxi::cli::add_render(app);
  smarttaxi::cli::add_table(app);
  smarttaxi::cli::add_bench_weather(*smarttaxi::cli::add_bench(app));
  smarttaxi::cli::add_fare(app);
  smarttaxi::cli::add_train(app);
  smarttaxi::cli::add_compare(app);
  smarttaxi::cli::add_sweep(app);
  smarttaxi::cli::add_report(app);
  smarttaxi::cli::add_eval(app);
  smarttaxi::cli::add_solve(app);
  smarttaxi::cli::add_play(app);
  smarttaxi::cli::add_runs(app);
  smarttaxi::cli::add_merge(app);
  smarttaxi::cli::g_command_line = smarttaxi::cli::command_line_string(argc, argv);
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    // --help prints and exits 0; every usage error (an unknown flag, a value out of its bounds)
    // exits 1, as every other refused input does (README).
    return app.exit(e) == 0 ? 0 : 1;
  } catch (const smarttaxi::cli::ExitStatus& e) {
    if (const std::string out = stdout_failure(); !out.empty()) fmt::print(stderr, "smart-taxi: error: {}\n", out);
    return e.status;
  } catch (const smarttaxi::Error& e) {
    const std::string out = stdout_failure();
    fmt::print(stderr, "smart-taxi: error: {}\n", out.empty() ? e.what() : out);
    return 1;
  } catch (const std::system_error& e) {
    // fmt::print throws this when a write to stdout fails.
    const std::string out = stdout_failure();
    fmt::print(stderr, "smart-taxi: {}: {}\n", out.empty() ? "internal error" : "error", out.empty() ? e.what() : out);
    return out.empty() ? 3 : 1;
  } catch (const std::exception& e) {
    std::fflush(stdout);
    fmt::print(stderr, "smart-taxi: internal error: {}\n", e.what());
    return 3;
  }
  if (const std::string out = stdout_failure(); !out.empty()) {
    fmt::print(stderr, "smart-taxi: error: {}\n", out);
    return 1;
  }
  return 0;
}
