// Fuzz target: a value list of `smart-taxi sweep` ("--alpha 0.1,0.5"; parse_value_list). The
// first byte's low bit picks the axis (--alpha, a number, or --planning-steps, a whole number),
// the rest is the list. An accepted list holds distinct finite numbers, and written back
// (number_repr, comma-separated) it parses to the same values.
#include <algorithm>
#include <cmath>

#include "fuzz_common.hpp"
#include "smarttaxi/format.hpp"
#include "value_list.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace smarttaxi;
  if (size == 0) return 0;
  const ConfigField& field = flag_field((data[0] & 1U) != 0 ? "--planning-steps" : "--alpha");
  std::vector<double> v;
  try {
    v = cli::parse_value_list(field, "axis", std::string(fuzz::as_text(data + 1, size - 1)));
  } catch (const Error& e) {
    fuzz::check_message(e);
    return 0;
  }
  fuzz::require(!v.empty(), "an accepted list is not empty");
  for (std::size_t i = 0; i < v.size(); ++i) {
    fuzz::require(std::isfinite(v[i]), "an accepted value is finite");
    fuzz::require(std::find(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(i), v[i]) == v.begin() + static_cast<std::ptrdiff_t>(i),
                  "an accepted list lists each value once");
  }
  std::string text;
  for (double x : v) text += (text.empty() ? "" : ",") + number_repr(x);
  const std::vector<double> again = cli::parse_value_list(field, "axis", text);
  fuzz::require(again == v, "the list written back with number_repr parses to the same values");
  return 0;
}
