/// @file toml_text.hpp
/// A guard in front of the TOML parser (tomlplusplus 3.3): its whitespace test reaches
/// `__builtin_unreachable()` (undefined behaviour) on many non-ASCII characters between tokens,
/// e.g. a stray 'é' (found by fuzz/run_config_fuzz.cpp). TOML 1.0 allows non-ASCII text only in
/// strings and comments, so anything else is refused here with a clear line, and non-ASCII
/// bytes in comments are blanked (comments are ignored anyway).
#pragma once

#include <string>
#include <string_view>

namespace smarttaxi {

/// The text to hand to toml::parse. Throws smarttaxi::Error "SOURCE: line N: ..." for a
/// non-ASCII character outside strings and comments.
std::string guard_toml_text(std::string_view text, std::string_view source);

}  // namespace smarttaxi
