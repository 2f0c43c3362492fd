#include "smarttaxi/agents/schedule.hpp"

#include <algorithm>
#include <cmath>

#include <fmt/format.h>

#include "smarttaxi/error.hpp"

namespace smarttaxi {

double Schedule::varying_at(std::int64_t episode) const {
  switch (kind) {
    case Kind::constant: return start;
    case Kind::exponential: return std::max(floor, start * std::pow(decay, static_cast<double>(episode)));
    case Kind::linear: {
      if (episode >= episodes) return floor;
      const double f = static_cast<double>(episode) / static_cast<double>(episodes);
      return start + (floor - start) * f;
    }
  }
  return start;
}

void Schedule::validate(std::string_view name, double lo, double hi, bool open_lo) const {
  auto in_range = [&](double x) { return (open_lo ? x > lo : x >= lo) && x <= hi; };
  const char* lb = open_lo ? "(" : "[";
  if (!in_range(start)) throw Error(fmt::format("{} must be in {}{}, {}], got {}", name, lb, lo, hi, start));
  // A constant schedule ignores its floor, but a floor out of range is still a mistake to report
  // (e.g. --epsilon-min 2 with a constant epsilon).
  if (!in_range(floor) && !(kind != Kind::linear && floor == 0.0)) {
    throw Error(fmt::format("{} floor must be in {}{}, {}], got {}", name, lb, lo, hi, floor));
  }
  if (kind == Kind::exponential && floor > start) {
    throw Error(fmt::format("{} floor ({}) is above its start ({}): the decay would never be used", name, floor, start));
  }
  if (kind == Kind::exponential && !(decay > 0.0 && decay <= 1.0)) {
    throw Error(fmt::format("{} decay must be in (0, 1], got {}", name, decay));
  }
  if (kind == Kind::linear && episodes < 1) {
    throw Error(fmt::format("{} linear schedule needs episodes >= 1, got {}", name, episodes));
  }
}

Schedule::Kind parse_schedule_kind(std::string_view text) {
  if (text == "constant") return Schedule::Kind::constant;
  if (text == "exponential") return Schedule::Kind::exponential;
  if (text == "linear") return Schedule::Kind::linear;
  throw Error(fmt::format("unknown schedule '{}': expected constant, exponential or linear", text));
}

const char* schedule_kind_name(Schedule::Kind k) {
  switch (k) {
    case Schedule::Kind::constant: return "constant";
    case Schedule::Kind::exponential: return "exponential";
    case Schedule::Kind::linear: return "linear";
  }
  return "constant";
}

}  // namespace smarttaxi
