// The value lists of `smart-taxi sweep` ("--alpha 0.1,0.5"), also the fuzz target value_list's
// entry point.
#pragma once

#include <string>
#include <vector>

namespace smarttaxi::cli {

/// The comma-separated finite numbers of `text` for the flag --`flag`, each once: an empty list
/// or item, a non-number, a non-finite number or a value listed twice is one clear Error.
std::vector<double> parse_value_list(const std::string& flag, const std::string& text);

}  // namespace smarttaxi::cli
