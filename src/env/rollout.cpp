// The rollout command stream of `smart-taxi rollout`, as a library function so that it can be
// tested and fuzzed without a process.
#include "smarttaxi/rollout.hpp"

#include <istream>
#include <iterator>
#include <ostream>

#include <fmt/format.h>

#include "smarttaxi/error.hpp"
#include "smarttaxi/format.hpp"

namespace smarttaxi {

namespace {

std::string_view trim(std::string_view s) {
  while (!s.empty() && (s.front() == ' ' || s.front() == '\t' || s.front() == '\r')) s.remove_prefix(1);
  while (!s.empty() && (s.back() == ' ' || s.back() == '\t' || s.back() == '\r')) s.remove_suffix(1);
  return s;
}

}  // namespace

bool rollout_command(TaxiEnv& env, std::string_view line, std::string& out) {
  const std::string_view cmd = trim(line);
  if (cmd.empty()) return false;
  auto it = std::back_inserter(out);
  if (cmd == "reset" || cmd.starts_with("reset ") || cmd.starts_with("reset\t")) {
    const std::string_view arg = trim(cmd.substr(5));
    const ResetResult r = arg.empty() ? env.reset() : env.reset(Seed::parse(arg));
    fmt::format_to(it, "0,-1,{},0,0,0,{},{}\n", r.obs, python_float_repr(r.prob), mask_string(r.action_mask));
  } else {
    const int a = parse_action(cmd);
    const StepResult r = env.step(a);
    fmt::format_to(it, "{},{},{},{},{:d},{:d},{},{}\n", env.elapsed_steps(), a, r.obs, number_repr(r.reward),
                   r.terminated, r.truncated, python_float_repr(r.prob), mask_string(r.action_mask));
  }
  return true;
}

void run_rollout(TaxiEnv& env, std::istream& in, std::ostream& out) {
  std::string buf(kRolloutHeader);
  auto flush = [&] {
    out.write(buf.data(), static_cast<std::streamsize>(buf.size()));
    out.flush();
    buf.clear();
  };
  std::string line;
  long line_no = 0;
  try {
    while (std::getline(in, line)) {
      ++line_no;
      rollout_command(env, line, buf);
      // Each answer goes out once no further command is waiting in the input: a program that
      // writes one action and reads one line gets it at once; a file of commands is answered in
      // large writes.
      if (buf.size() > (1U << 16) || in.rdbuf()->in_avail() <= 0) flush();
    }
  } catch (const Error& e) {
    flush();
    throw Error(fmt::format("line {}: {}", line_no, e.what()));
  }
  flush();
}

}  // namespace smarttaxi
