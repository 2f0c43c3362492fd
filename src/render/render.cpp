#include "smarttaxi/render.hpp"

#include <fmt/format.h>

#include "smarttaxi/error.hpp"

namespace smarttaxi {

namespace {

// utils/colorize.py with the colour codes Taxi uses.
std::string wrap(const std::string& text, const char* codes, bool color) {
  if (!color) return text;
  return fmt::format("\x1b[{}m{}\x1b[0m", codes, text);
}

}  // namespace

std::string render_ansi(const TaxiModel& model, std::uint32_t state, int last_action, bool color) {
  model.check_state(state);
  if (last_action < -1 || last_action >= static_cast<int>(kNumActions)) {
    throw Error(fmt::format("invalid last action {}: expected -1 (none) or 0..5", last_action));
  }
  const TaxiMap& map = model.map();
  const TaxiState t = model.decode(state);
  const int L = map.num_locs();
  // Each line as a list of cells (one string per character), so wrappers nest per cell.
  std::vector<std::vector<std::string>> out;
  for (const auto& line : map.lines()) {
    std::vector<std::string> row;
    for (char ch : line) row.emplace_back(1, ch);
    out.push_back(std::move(row));
  }
  auto cell = [&](int r, int c) -> std::string& {
    return out[static_cast<std::size_t>(1 + r)][static_cast<std::size_t>(2 * c + 1)];
  };
  if (t.pass < L) {
    std::string& taxi = cell(t.row, t.col);
    taxi = wrap(taxi, "43", color);
    auto [pr, pc] = map.loc(t.pass);
    std::string& p = cell(pr, pc);
    p = wrap(p, "34;1", color);
  } else {
    std::string& taxi = cell(t.row, t.col);
    taxi = wrap(taxi == " " ? "_" : taxi, "42", color);
  }
  auto [dr, dc] = map.loc(t.dest);
  std::string& d = cell(dr, dc);
  d = wrap(d, "35", color);

  std::string text;
  for (const auto& row : out) {
    for (const auto& c : row) text += c;
    text += '\n';
  }
  if (last_action >= 0) {
    text += fmt::format("  ({})\n", kActionNames[static_cast<std::size_t>(last_action)]);
  } else {
    text += '\n';
  }
  return text;
}

}  // namespace smarttaxi
