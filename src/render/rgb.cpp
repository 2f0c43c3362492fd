// The "rgb_array" picture of a Taxi state, drawn into a byte array (render.hpp).
#include <algorithm>
#include <array>

#include "smarttaxi/error.hpp"
#include "smarttaxi/render.hpp"

namespace smarttaxi {

namespace {

using Rgb = std::array<std::uint8_t, 3>;

constexpr Rgb kRoad = {200, 200, 200};
constexpr Rgb kWall = {40, 40, 40};
constexpr Rgb kBorder = {90, 90, 90};
constexpr Rgb kTaxiEmpty = {250, 200, 0};
constexpr Rgb kTaxiFull = {40, 170, 60};
constexpr Rgb kPassenger = {30, 60, 200};
constexpr Rgb kDestination = {200, 0, 200};
constexpr Rgb kOtherStand = {150, 150, 150};

// Gymnasium's locs_colors for R, G, Y, B.
Rgb stand_colour(char letter) {
  switch (letter) {
    case 'R': return {255, 0, 0};
    case 'G': return {0, 255, 0};
    case 'Y': return {255, 255, 0};
    case 'B': return {0, 0, 255};
    default: return kOtherStand;
  }
}

class Canvas {
 public:
  Canvas(int h, int w) { img_ = {h, w, std::vector<std::uint8_t>(static_cast<std::size_t>(h) * w * 3, 0)}; }
  void rect(int y0, int x0, int h, int w, Rgb c) {
    for (int y = std::max(0, y0); y < std::min(img_.height, y0 + h); ++y) {
      for (int x = std::max(0, x0); x < std::min(img_.width, x0 + w); ++x) {
        std::uint8_t* p = &img_.pixels[(static_cast<std::size_t>(y) * img_.width + x) * 3];
        p[0] = c[0];
        p[1] = c[1];
        p[2] = c[2];
      }
    }
  }
  void frame(int y0, int x0, int h, int w, int t, Rgb c) {
    rect(y0, x0, t, w, c);
    rect(y0 + h - t, x0, t, w, c);
    rect(y0, x0, h, t, c);
    rect(y0, x0 + w - t, h, t, c);
  }
  RgbImage take() { return std::move(img_); }

 private:
  RgbImage img_;
};

}  // namespace

RgbImage render_rgb(const TaxiModel& model, std::uint32_t state) {
  model.check_state(state);
  const TaxiMap& map = model.map();
  const auto& lines = map.lines();
  const int cell = kRgbCellPixels;
  const int h = static_cast<int>(lines.size()) * cell;
  const int w = static_cast<int>(lines[0].size()) * cell;
  Canvas c(h, w);
  // The map, character by character: road, walls between cells, the frame.
  for (int y = 0; y < static_cast<int>(lines.size()); ++y) {
    for (int x = 0; x < static_cast<int>(lines[static_cast<std::size_t>(y)].size()); ++x) {
      const char ch = lines[static_cast<std::size_t>(y)][static_cast<std::size_t>(x)];
      Rgb col = kRoad;
      if (ch == '+' || ch == '-') col = kBorder;
      c.rect(y * cell, x * cell, cell, cell, col);
      if (ch == '|') c.rect(y * cell, x * cell + cell / 2 - 4, cell, 8, (x == 0 || x + 1 == static_cast<int>(lines[0].size())) ? kBorder : kWall);
    }
  }
  // A map cell (row, col) is drawn over characters (2col+1 .. 2col+1) of line row+1, as Gymnasium's get_surf_loc.
  auto cell_y = [&](int r) { return (r + 1) * cell; };
  auto cell_x = [&](int col) { return (2 * col + 1) * cell; };
  for (int i = 0; i < map.num_locs(); ++i) {
    const auto [r, col] = map.loc(i);
    c.rect(cell_y(r), cell_x(col), cell, cell, stand_colour(map.loc_letter(i)));
  }
  const TaxiState t = model.decode(state);
  const auto [dr, dc] = map.loc(t.dest);
  c.frame(cell_y(dr), cell_x(dc), cell, cell, 5, kDestination);
  const bool aboard = t.pass >= map.num_locs();
  c.rect(cell_y(t.row) + 10, cell_x(t.col) + 8, cell - 20, cell - 16, aboard ? kTaxiFull : kTaxiEmpty);
  if (!aboard) {
    const auto [pr, pc] = map.loc(t.pass);
    c.rect(cell_y(pr) + 17, cell_x(pc) + 17, cell - 34, cell - 34, kPassenger);
  }
  return c.take();
}

}  // namespace smarttaxi
