/// @file cli.hpp
/// Test support for the tests that run the built CLI (SMARTTAXI_CLI) through /bin/sh: its exit
/// status and output, and the check that a refused command says one line. Header-only (see
/// csv.hpp).
#pragma once

#include <sys/wait.h>

#include <cstddef>
#include <cstdlib>
#include <string>

#include <gtest/gtest.h>

#include "support/csv.hpp"

namespace smarttaxi::test {

/// What a run of the CLI left: its exit status and its standard output and error.
struct CliResult {
  int status = -1;  ///< exit status (-1 if the process did not exit normally)
  std::string out;
  std::string err;
};

/// Runs `smart-taxi <args>` (shell words, already quoted where needed) with standard input from
/// the file `in` and standard output and error written to the files `out` and `err`.
inline CliResult run_cli_redirected(const std::string& args, const std::string& in, const std::string& out,
                                    const std::string& err) {
  const std::string cmd = "'" + std::string(SMARTTAXI_CLI) + "' " + args + " < '" + in + "' > '" + out + "' 2> '" +
                          err + "'";
  const int raw = std::system(cmd.c_str());
  CliResult r;
  r.status = raw != -1 && WIFEXITED(raw) ? WEXITSTATUS(raw) : -1;
  r.out = read_file_bytes(out);
  r.err = read_file_bytes(err);
  return r;
}

/// The number of '\n' in `s`.
inline std::size_t count_lines(const std::string& s) {
  std::size_t n = 0;
  for (char c : s) n += c == '\n';
  return n;
}

/// An error run: a non-zero exit status (a CLI11 parse error may use another code than 1), not a
/// crash, and stderr is exactly one line starting with "smart-taxi: error: " (and containing
/// `must_contain` if given).
inline void expect_one_line_error(const CliResult& r, const std::string& must_contain = "") {
  EXPECT_NE(r.status, 0);
  EXPECT_NE(r.status, -1) << "the process must exit, not crash";
  EXPECT_EQ(count_lines(r.err), 1U) << "stderr: " << r.err;
  EXPECT_FALSE(r.err.empty() || r.err.back() != '\n') << r.err;
  EXPECT_EQ(r.err.rfind("smart-taxi: error: ", 0), 0U) << r.err;
  if (!must_contain.empty()) {
    EXPECT_NE(r.err.find(must_contain), std::string::npos) << r.err;
  }
}

}  // namespace smarttaxi::test
