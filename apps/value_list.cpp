// The value lists of `smart-taxi sweep` (value_list.hpp).
#include "value_list.hpp"

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <sstream>

#include <fmt/format.h>

#include "smarttaxi/error.hpp"
#include "smarttaxi/format.hpp"

namespace smarttaxi::cli {

std::vector<double> parse_value_list(const std::string& flag, const std::string& text) {
  std::vector<double> out;
  std::stringstream ss(text);
  std::string item;
  while (std::getline(ss, item, ',')) {
    char* end = nullptr;
    const double v = std::strtod(item.c_str(), &end);
    if (item.empty() || end != item.c_str() + item.size() || !std::isfinite(v)) {
      throw Error(fmt::format("--{}: '{}' is not a number (expected a comma-separated list like 0.1,0.5)", flag, item));
    }
    // The same value twice would be one point trained twice under two names, its seeds pooled.
    if (std::find(out.begin(), out.end(), v) != out.end()) throw Error(fmt::format("--{} lists {} twice", flag, number_repr(v)));
    out.push_back(v);
  }
  if (out.empty()) throw Error(fmt::format("--{} is empty", flag));
  return out;
}

}  // namespace smarttaxi::cli
