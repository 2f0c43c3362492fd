// The value lists of `smart-taxi sweep` (value_list.hpp).
#include "value_list.hpp"

#include <algorithm>
#include <sstream>
#include <variant>

#include <fmt/format.h>

#include "smarttaxi/error.hpp"
#include "smarttaxi/format.hpp"

namespace smarttaxi::cli {

double axis_value(const ConfigField& field, const std::string& item) {
  const FieldValue v = parse_field_text(field, field.flag_type(), item);
  return field.flag_type() == FieldType::integer ? static_cast<double>(std::get<std::int64_t>(v)) : std::get<double>(v);
}

std::vector<double> parse_value_list(const ConfigField& field, const std::string& flag, const std::string& text) {
  std::vector<double> out;
  std::stringstream ss(text);
  std::string item;
  while (std::getline(ss, item, ',')) {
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
  if (out.empty()) throw Error(fmt::format("--{} is empty", flag));
  return out;
}

}  // namespace smarttaxi::cli
