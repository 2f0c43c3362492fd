#include "smarttaxi/toml_text.hpp"

#include <fmt/format.h>

#include "smarttaxi/error.hpp"

namespace smarttaxi {

std::string guard_toml_text(std::string_view text, std::string_view source) {
  enum class In { code, comment, basic, literal, ml_basic, ml_literal };
  std::string out(text);
  In in = In::code;
  long line = 1;
  auto starts = [&](std::size_t i, std::string_view s) { return out.compare(i, s.size(), s) == 0; };
  for (std::size_t i = 0; i < out.size(); ++i) {
    const char ch = out[i];
    const bool non_ascii = static_cast<unsigned char>(ch) >= 0x80;
    if (ch == '\n') ++line;
    switch (in) {
      case In::code:
        if (non_ascii) {
          throw Error(fmt::format("{}: line {}: a non-ASCII character outside a string or comment", source, line));
        }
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
        if (non_ascii) out[i] = ' ';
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
