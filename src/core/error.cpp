#include "smarttaxi/error.hpp"

#include <fmt/format.h>

namespace smarttaxi {

namespace {

// The message with control characters escaped, so that it stays one line.
std::string one_line(const std::string& what) {
  std::string out;
  out.reserve(what.size());
  for (const char ch : what) {
    const auto u = static_cast<unsigned char>(ch);
    if (ch == '\n') {
      out += "\\n";
    } else if (ch == '\r') {
      out += "\\r";
    } else if (ch == '\t') {
      out += "\\t";
    } else if (u < 0x20 || u == 0x7f) {
      out += fmt::format("\\x{:02x}", u);
    } else {
      out += ch;
    }
  }
  return out;
}

}  // namespace

Error::Error(const std::string& what) : std::runtime_error(one_line(what)) {}

void fail_check(const char* cond, const char* file, int line) {
  throw InternalError(fmt::format("internal check failed: {} ({}:{})", cond, file, line));
}

}  // namespace smarttaxi
