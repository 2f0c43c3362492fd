// smart-taxi: reinforcement learning on Gymnasium's Taxi, exact and fast.
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <exception>
#include <iostream>
#include <new>
#include <string>
#include <system_error>
#include <algorithm>
#include <vector>

#include <fmt/format.h>

#include "cli.hpp"
#include "run_common.hpp"
#include "run_flags.hpp"
#include "smarttaxi/error.hpp"
#include "smarttaxi/run_folder.hpp"
#include "smarttaxi/deep_plugin.hpp"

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

// Levenshtein distance (for "did you mean").
std::size_t edit_distance(const std::string& a, const std::string& b) {
  std::vector<std::size_t> row(b.size() + 1);
  for (std::size_t j = 0; j <= b.size(); ++j) row[j] = j;
  for (std::size_t i = 1; i <= a.size(); ++i) {
    std::size_t diag = row[0];
    row[0] = i;
    for (std::size_t j = 1; j <= b.size(); ++j) {
      const std::size_t up = row[j];
      row[j] = std::min({row[j] + 1, row[j - 1] + 1, diag + (a[i - 1] == b[j - 1] ? 0 : 1)});
      diag = up;
    }
  }
  return row[b.size()];
}

// The line for a first word that is no command ("smart-taxi trian"), or "" if it is one (or a flag).
// The words that pick the command, checked before CLI11 parses: in a command that needs a
// subcommand (smart-taxi, smart-taxi store, ...), a word that is not one of them is named, with
// the nearest if it looks like a typo, or an option the command does not have ("--bogus" was
// "A subcommand is required", which named neither). Empty where CLI11's own message is right.
std::string unknown_command(const CLI::App& app, int argc, char** argv) {
  const CLI::App* cur = &app;
  std::string path = "smart-taxi";
  for (int i = 1; i < argc; ++i) {
    const std::string word = argv[i];
    if (cur->get_require_subcommand_min() == 0) return {};
    if (word == "--help" || word == "-h" || word == "--help-all" || word == "--version") return {};
    const CLI::App* next = nullptr;
    std::string best;
    std::size_t best_d = static_cast<std::size_t>(-1);
    for (const CLI::App* sub : cur->get_subcommands([](const CLI::App*) { return true; })) {
      if (sub->get_name() == word) next = sub;
      const std::size_t d = edit_distance(word, sub->get_name());
      if (d < best_d) {
        best_d = d;
        best = sub->get_name();
      }
    }
    if (next != nullptr) {
      cur = next;
      path += " " + word;
      continue;
    }
    if (!word.empty() && word[0] == '-') {
      if (cur->get_option_no_throw(word) != nullptr) return {};
      return fmt::format("unknown option '{}': '{}' takes a command first (see '{} --help')", word, path, path);
    }
    const std::string what =
        path == "smart-taxi" ? fmt::format("unknown command '{}'", word) : fmt::format("'{}' has no command '{}'", path, word);
    return best_d <= std::max<std::size_t>(2, word.size() / 3)
               ? fmt::format("{}: did you mean '{}'? (see '{} --help')", what, best, path)
               : fmt::format("{} (see '{} --help' for the commands)", what, path);
  }
  if (cur->get_require_subcommand_min() == 0 || cur == &app) return {};  // (bare smart-taxi: CLI11's line and the help hint)
  std::string names;
  for (const CLI::App* sub : cur->get_subcommands([](const CLI::App*) { return true; })) {
    names += (names.empty() ? "" : ", ") + sub->get_name();
  }
  return fmt::format("'{}' needs a command: {} (see '{} --help')", path, names, path);
}

// CLI11's wording of two usage errors, in the tool's: "--episodes: At Most 1 required but
// received 2" and "Could not convert: --flag-drop = abc".
std::string usage_message(std::string what) {
  const std::string at_most = ": At Most 1 required but received ";
  if (const std::size_t at = what.find(at_most); at != std::string::npos) {
    return fmt::format("{}: given {} times (once at most)", what.substr(0, at), what.substr(at + at_most.size()));
  }
  const std::string convert = "Could not convert: ";
  if (what.rfind(convert, 0) == 0) {
    const std::string rest = what.substr(convert.size());
    if (const std::size_t eq = rest.find(" = "); eq != std::string::npos) {
      return fmt::format("{}: cannot read '{}' as its value", rest.substr(0, eq), rest.substr(eq + 3));
    }
  }
  return what;
}

}  // namespace

int main(int argc, char** argv) {
  smarttaxi::register_deep_plugin();  // dqn, double-dqn, loaded on use: before the help texts list the algorithms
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
    return fmt::format("smart-taxi: error: {} (see '{} --help')\n", usage_message(e.what()), cmd);
  });
  smarttaxi::cli::add_rollout(app);
  smarttaxi::cli::add_render(app);
  smarttaxi::cli::add_table(app);
  {
    CLI::App* bench = smarttaxi::cli::add_bench(app);
    smarttaxi::cli::add_bench_weather(*bench);
    smarttaxi::cli::add_bench_worlds(*bench);
    smarttaxi::cli::add_bench_deep(*bench);
  }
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
  smarttaxi::cli::add_store(app);
  app.set_version_flag("--version", smarttaxi::tool_version(), "Print the version and exit");
  smarttaxi::cli::g_command_line = smarttaxi::cli::command_line_string(argc, argv);
  if (const std::string line = unknown_command(app, argc, argv); !line.empty()) {
    fmt::print(stderr, "smart-taxi: error: {}\n", line);
    return smarttaxi::cli::kUsageStatus;
  }
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    // --help and --version print and exit 0; every usage error (an unknown flag, a value out of
    // its bounds) exits with kUsageStatus (1), as every other refused input does (README).
    return app.exit(e) == 0 ? 0 : smarttaxi::cli::kUsageStatus;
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
  } catch (const std::bad_alloc&) {
    // Not a bug but a limit: the work asked for more memory than the machine (or ulimit -v) gives.
    std::fflush(stdout);
    fmt::print(stderr, "smart-taxi: error: out of memory: the work needs more than this process may have (a smaller "
                       "world or batch, or a higher 'ulimit -v')\n");
    return 1;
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
