/// @file picture.hpp
/// Pictures of an episode on the Taxi grid (drawn by gnuplot): the map with its walls and
/// lettered stands, the taxi (yellow when empty, green with the passenger aboard), the waiting
/// passenger, the destination, the weather (tinted sky, its name, roads it closes), the episode,
/// the step, the last action and the return so far, with a legend.
#pragma once

#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include "smarttaxi/taxi.hpp"

namespace smarttaxi {

/// One picture: the taxi state after `step` steps.
struct EpisodeFrame {
  std::uint32_t taxi_state = 0;  ///< a state of the TaxiModel (weather envs: the taxi part)
  int step = 0;
  int last_action = -1;          ///< -1 after reset
  double reward = 0;             ///< reward of the last step
  double ret = 0;                ///< return so far
  std::string weather;           ///< "" when the env has no weather
  int episode = -1;              ///< episode number shown in the title (1-based); -1 = not shown
  /// The passenger has been delivered (the episode ended by a drop-off at the destination): it is
  /// drawn as delivered there, not as waiting (the state's passenger index is then the destination,
  /// as in Gymnasium).
  bool delivered = false;
  /// The road map of this frame when it differs from the drawing's model (a weather's closures,
  /// e.g. `WeatherModel::taxi(Weather::snowy)`); null = the drawing's model. Segments that are
  /// walls here but open on the drawing's map are drawn as closed roads. Must outlive the call.
  const TaxiModel* roads = nullptr;
};

/// Writes an animated GIF of the frames (`delay_ms` per frame) to `gif`, whole or not at all.
void draw_episode_gif(const TaxiModel& model, const std::vector<EpisodeFrame>& frames,
                      const std::filesystem::path& gif, int delay_ms = 500);
/// Writes one PNG per frame into `dir` (frame_000.png, ...), and removes the frame files an
/// earlier, longer episode left there past the last.
void draw_episode_pngs(const TaxiModel& model, const std::vector<EpisodeFrame>& frames,
                       const std::filesystem::path& dir);

}  // namespace smarttaxi
