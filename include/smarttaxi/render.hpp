/// @file render.hpp
/// Gymnasium's `render()` in "ansi" mode, byte for byte (toy_text/taxi.py `_render_text` and
/// utils/colorize.py), with an option to leave out the colour codes.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "smarttaxi/taxi.hpp"

namespace smarttaxi {

/// Render text of `state` after `last_action` (-1 = none, as after reset). With `color` false
/// the same text without escape codes (the taxi cell shows '_' when blank and the passenger is
/// aboard, as in colour mode). Throws smarttaxi::Error for a bad state or action.
std::string render_ansi(const TaxiModel& model, std::uint32_t state, int last_action, bool color = true);

}  // namespace smarttaxi

namespace smarttaxi {

/// An RGB picture, row-major, 3 bytes a pixel (NumPy's H x W x 3 uint8 layout).
struct RgbImage {
  int height = 0;
  int width = 0;
  std::vector<std::uint8_t> pixels;  ///< height * width * 3 bytes
};

/// Pixels of one map character in `render_rgb` (Gymnasium's window is 550 x 350 for its
/// 11 x 7 character map: 50 x 50 per character).
inline constexpr int kRgbCellPixels = 50;

/// The `"rgb_array"` picture of `state` (Gymnasium's shape: 50 pixels per map character, so
/// 350 x 550 for its map; drawn without pygame, so not its sprites): grey road, dark walls, the
/// stands in Gymnasium's colours (R red, G green, Y yellow, B blue, other letters grey), the
/// destination framed in magenta, the waiting passenger as a blue square on its stand, the taxi
/// as a yellow box (green with the passenger aboard). Throws smarttaxi::Error for a bad state.
RgbImage render_rgb(const TaxiModel& model, std::uint32_t state);

}  // namespace smarttaxi
