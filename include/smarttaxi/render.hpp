/// @file render.hpp
/// Gymnasium's `render()` in "ansi" mode, byte for byte (toy_text/taxi.py `_render_text` and
/// utils/colorize.py), with an option to leave out the colour codes.
#pragma once

#include <cstdint>
#include <string>

#include "smarttaxi/taxi.hpp"

namespace smarttaxi {

/// Render text of `state` after `last_action` (-1 = none, as after reset). With `color` false
/// the same text without escape codes (the taxi cell shows '_' when blank and the passenger is
/// aboard, as in colour mode). Throws smarttaxi::Error for a bad state or action.
std::string render_ansi(const TaxiModel& model, std::uint32_t state, int last_action, bool color = true);

}  // namespace smarttaxi
