// The value lists of `smart-taxi sweep` (value_list.hpp).
#include "value_list.hpp"

#include <algorithm>
#include <sstream>
#include <variant>

#include <fmt/format.h>

#include "smarttaxi/error.hpp"
#include "smarttaxi/format.hpp"

namespace smarttaxi::cli {

std::vector<std::string> split_list(const std::string& text, const std::string& flag) {
  std::vector<std::string> out;
  std::size_t at = 0;
  while (true) {
    const std::size_t comma = text.find(',', at);
    const std::string raw = text.substr(at, comma == std::string::npos ? std::string::npos : comma - at);
    const std::size_t b = raw.find_first_not_of(" \t");
    const std::string item = b == std::string::npos ? std::string() : raw.substr(b, raw.find_last_not_of(" \t") - b + 1);
    if (item.empty()) {
      if (comma == std::string::npos && out.empty()) throw Error(flag.empty() ? "the list is empty" : flag + " is empty");
      throw Error(fmt::format("{}an empty item in {:?} (a comma-separated list, e.g. a,b)", flag.empty() ? "" : flag + ": ", text));
    }
    out.push_back(item);
    if (comma == std::string::npos) return out;
    at = comma + 1;
  }
}

double axis_value(const ConfigField& field, const std::string& item) {
  const FieldValue v = parse_field_text(field, field.flag_type(), item);
  return field.flag_type() == FieldType::integer ? static_cast<double>(std::get<std::int64_t>(v)) : std::get<double>(v);
}

std::vector<double> parse_value_list(const ConfigField& field, const std::string& flag, const std::string& text) {
  std::vector<double> out;
  for (const std::string& item : split_list(text, "--" + flag)) {
    double v = 0;
    try {
      v = axis_value(field, item);
    } catch (const Error& e) {
      throw Error(fmt::format("--{}: {} (a comma-separated list like 0.1,0.5)", flag, e.what()));
    }
    // The same value twice would be one point trained twice under two names, its seeds pooled.
    if (std::find(out.begin(), out.end(), v) != out.end()) throw Error(fmt::format("--{} lists {} twice", flag, number_repr(v)));
    out.push_back(v);
  }
  return out;
}

}  // namespace smarttaxi::cli
