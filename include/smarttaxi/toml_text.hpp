/// @file toml_text.hpp
/// A guard in front of the TOML parser (tomlplusplus 3.3): its whitespace test reaches
/// `__builtin_unreachable()` (undefined behaviour) on many non-ASCII characters (U+00A1..U+0499,
/// U+2C5E..U+3057 but U+3000, U+FB26..U+FEFE) wherever it looks for a token's end, in bad values
/// too (found by fuzz/run_config_fuzz.cpp, three times). The parser is therefore handed ASCII
/// only: non-ASCII bytes in comments are blanked (comments are ignored anyway), and anywhere else
/// they are refused with a clear line. Smart Taxi's configs have ASCII keys and values only
/// (names and numbers), so no valid config is refused.
#pragma once

#include <string>
#include <string_view>

namespace smarttaxi {

/// The text to hand to toml::parse (ASCII). Throws smarttaxi::Error "SOURCE: line N: ..." for a
/// non-ASCII character outside a comment.
std::string guard_toml_text(std::string_view text, std::string_view source);

}  // namespace smarttaxi
