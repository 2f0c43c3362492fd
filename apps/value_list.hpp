// The value lists of `smart-taxi sweep` ("--alpha 0.1,0.5"), also the fuzz target value_list's
// entry point.
#pragma once

#include <string>
#include <vector>

#include "smarttaxi/config_fields.hpp"

namespace smarttaxi::cli {

/// The items of the comma-separated list `text` of flag `flag` ("--algos"), each with the
/// spaces around it trimmed: an empty list or an empty item ("a,,b", "a,") is one clear Error
/// (naming the flag, unless it is "": a CLI11 validator's message, which CLI11 prefixes with it).
std::vector<std::string> split_list(const std::string& text, const std::string& flag);

/// A value of sweep axis `field` as a number (integers exactly: the bounds keep them below 2^53).
double axis_value(const ConfigField& field, const std::string& item);

/// The comma-separated values of `text` for the flag --`flag` of axis `field`, each once: an
/// empty list or item, a value the field refuses, or a value listed twice is one clear Error.
std::vector<double> parse_value_list(const ConfigField& field, const std::string& flag, const std::string& text);

}  // namespace smarttaxi::cli
