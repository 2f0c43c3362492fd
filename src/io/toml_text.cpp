#include "smarttaxi/toml_text.hpp"

#include <fmt/format.h>

#include "smarttaxi/error.hpp"

namespace smarttaxi {

std::string guard_toml_text(std::string_view text, std::string_view source) {
  enum class In { code, comment, basic, literal, ml_basic, ml_literal };
  std::string out(text);
  In in = In::code;
  long line = 1;
  // A quote opens a string only where the parser starts one: first on a line, or after '=', '[',
  // ',', '{', or after '.' in a key (a."b"). Elsewhere (0."""é) the parser reads the quote as part
  // of a bad value and scans on through the bytes after it, so they stay code here.
  char prev = '\n';    // the last code character other than a space or tab
  bool value = false;  // after '=' on this line, or inside the brackets a value opened
  int depth = 0;       // brackets and braces open in a value
  auto starts = [&](std::size_t i, std::string_view s) { return out.compare(i, s.size(), s) == 0; };
  auto string_may_start = [&] {
    return prev == '\n' || prev == '=' || prev == '[' || prev == ',' || prev == '{' || (prev == '.' && !value);
  };
  auto end_of_line = [&] {
    prev = '\n';
    if (depth == 0) value = false;
  };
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
        } else if ((ch == '"' || ch == '\'') && string_may_start()) {
          if (starts(i, "\"\"\"")) {
            in = In::ml_basic;
            i += 2;
          } else if (starts(i, "'''")) {
            in = In::ml_literal;
            i += 2;
          } else {
            in = ch == '"' ? In::basic : In::literal;
          }
          prev = ch;  // a string ends with its quote
        } else if (ch == '\n') {
          end_of_line();
        } else if (ch != ' ' && ch != '\t' && ch != '\r') {
          if (ch == '=') value = true;
          if (value && (ch == '[' || ch == '{')) ++depth;
          if (value && (ch == ']' || ch == '}') && depth > 0) --depth;
          prev = ch;
        }
        break;
      case In::comment:
        if (ch == '\n') {
          in = In::code;
          end_of_line();
        }
        if (non_ascii) out[i] = ' ';
        break;
      case In::basic:
      case In::ml_basic:
        if (ch == '\\' && i + 1 < out.size()) {
          if (out[i + 1] == '\n') ++line;
          ++i;
        } else if (in == In::basic && ch == '"') {
          in = In::code;
        } else if (in == In::basic && ch == '\n') {
          in = In::code;
          end_of_line();
        } else if (in == In::ml_basic && starts(i, "\"\"\"")) {
          i += 2;
          while (i + 1 < out.size() && out[i + 1] == '"') ++i;  // up to two quotes may end the string
          in = In::code;
        }
        break;
      case In::literal:
        if (ch == '\'') {
          in = In::code;
        } else if (ch == '\n') {
          in = In::code;
          end_of_line();
        }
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
