#include "smarttaxi/toml_text.hpp"

#include <fmt/format.h>

#include "smarttaxi/error.hpp"

namespace smarttaxi {

std::string guard_toml_text(std::string_view text, std::string_view source) {
  // Only comments need finding: the text handed on is ASCII whatever this scan makes of the
  // rest, so a quote the parser reads otherwise (`0."""01` is one bad number to it) cannot let
  // a non-ASCII byte through.
  enum class In { code, comment, basic, literal, ml_basic, ml_literal };
  // A UTF-8 byte order mark that an editor put first (TOML allows none; it was refused as a
  // non-ASCII character) is dropped.
  if (text.starts_with("\xEF\xBB\xBF")) text.remove_prefix(3);
  std::string out(text);
  In in = In::code;
  long line = 1;
  auto starts = [&](std::size_t i, std::string_view s) { return out.compare(i, s.size(), s) == 0; };
  for (std::size_t i = 0; i < out.size(); ++i) {
    const char ch = out[i];
    if (static_cast<unsigned char>(ch) >= 0x80) {
      if (in != In::comment) {
        throw Error(fmt::format("{}: line {}: a non-ASCII character outside a comment (keys and values are ASCII)",
                                source, line));
      }
      out[i] = ' ';
      continue;
    }
    if (ch == '\n') ++line;
    switch (in) {
      case In::code:
        if (ch == '#') {
          in = In::comment;
        } else if (starts(i, "\"\"\"")) {
          in = In::ml_basic;
          i += 2;
        } else if (starts(i, "'''")) {
          in = In::ml_literal;
          i += 2;
        } else if (ch == '"') {
          in = In::basic;
        } else if (ch == '\'') {
          in = In::literal;
        }
        break;
      case In::comment:
        if (ch == '\n') in = In::code;
        break;
      case In::basic:
      case In::ml_basic:
        if (ch == '\\' && i + 1 < out.size()) {
          if (out[i + 1] == '\n') ++line;
          ++i;
        } else if (in == In::basic && (ch == '"' || ch == '\n')) {
          in = In::code;
        } else if (in == In::ml_basic && starts(i, "\"\"\"")) {
          i += 2;
          while (i + 1 < out.size() && out[i + 1] == '"') ++i;  // up to two quotes may end the string
          in = In::code;
        }
        break;
      case In::literal:
        if (ch == '\'' || ch == '\n') in = In::code;
        break;
      case In::ml_literal:
        if (starts(i, "'''")) {
          i += 2;
          while (i + 1 < out.size() && out[i + 1] == '\'') ++i;
          in = In::code;
        }
        break;
    }
  }
  return out;
}

}  // namespace smarttaxi
