/// @file schedule.hpp
/// Per-episode schedules for the exploration rate ε and the step size α: constant, exponential
/// decay (the study's ε ← ε·decay after each episode) and linear, each with a floor.
#pragma once

#include <cstdint>
#include <string_view>

namespace smarttaxi {

/// A value that depends only on the episode index (so a resumed run sees the same values).
struct Schedule {
  /// How the value changes from episode to episode.
  enum class Kind : std::uint8_t { constant, exponential, linear };

  Kind kind = Kind::constant;
  double start = 0.1;   ///< value in episode 0
  double floor = 0.0;   ///< lower bound (exponential) / final value (linear)
  double decay = 1.0;   ///< exponential: factor per episode, in (0, 1]
  std::int64_t episodes = 1;  ///< linear: episodes to go from `start` to `floor`

  /// A constant value.
  static Schedule constant(double v) { return {Kind::constant, v, v, 1.0, 1}; }

  /// After a config table (or Python dict) over a preset's schedule gave `kind` another value
  /// than the preset's (`before`): the floor the table did not give is the new kind's default (0;
  /// a constant preset's floor is its value), and the key the new kind needs that the table did
  /// not give ("decay" for exponential, "episodes" for linear: the preset's decay 1 never decayed)
  /// is returned for the caller's error, else nullptr.
  const char* missing_after_kind_change(Kind before, bool has_floor, bool has_decay, bool has_episodes) {
    if (kind == before) return nullptr;
    if (!has_floor && kind != Kind::constant) floor = 0.0;
    if (kind == Kind::exponential && !has_decay) return "decay";
    if (kind == Kind::linear && !has_episodes) return "episodes";
    return nullptr;
  }
  /// start · decay^episode, never below `floor` (the study: start 0.1, decay 0.99, floor 0).
  static Schedule exponential(double start, double decay, double floor = 0.0) {
    return {Kind::exponential, start, floor, decay, 1};
  }
  /// From `start` in episode 0 to `end` in episode `episodes`, then `end`.
  static Schedule linear(double start, double end, std::int64_t episodes) {
    return {Kind::linear, start, end, 1.0, episodes};
  }

  /// The value in episode `episode` (0-based). Inline for a constant (the training loop asks
  /// every episode).
  double at(std::int64_t episode) const { return kind == Kind::constant ? start : varying_at(episode); }

  /// Throws smarttaxi::Error unless start and floor lie in [lo, hi] (lo itself excluded if
  /// `open_lo`), decay is in (0, 1] and a linear schedule has episodes >= 1. `name` is used in
  /// the message ("alpha", "epsilon").
  void validate(std::string_view name, double lo, double hi, bool open_lo) const;

 private:
  double varying_at(std::int64_t episode) const;
};

/// "constant", "exponential", "linear". Throws smarttaxi::Error on anything else.
Schedule::Kind parse_schedule_kind(std::string_view text);
/// The name `parse_schedule_kind` accepts.
const char* schedule_kind_name(Schedule::Kind k);

}  // namespace smarttaxi
