// WorldEnv: a Taxi world on the fly, with Gymnasium's reset stream generalised (world_env.hpp).
#include "smarttaxi/world_env.hpp"

#include <algorithm>

#include <fmt/format.h>

#include "smarttaxi/error.hpp"

namespace smarttaxi {

WorldEnv::WorldEnv(TaxiModelPtr model) : model_(std::move(model)) {
  if (!model_) throw Error("WorldEnv needs a model");
  if (model_->config().fickle_passenger) throw Error("the on-the-fly world env does not simulate a fickle passenger");
  if (model_->config().max_episode_steps < 0) {
    throw Error(fmt::format("max_episode_steps = {}: must be >= 0", model_->config().max_episode_steps));
  }
  sim_.model = model_.get();
  sim_.max_steps = model_->config().max_episode_steps;
  starts_ = model_->num_start_states();
  // Gymnasium: weight 1 per start, divided by their sum (the count, exact in a double).
  weight_ = 1.0 / static_cast<double>(starts_);
  // The running sums of Gymnasium's cumsum, every kChunk starts (zero weights add nothing).
  sum_at_.reserve(static_cast<std::size_t>(starts_ / kChunk + 1));
  double run = 0;
  for (std::uint64_t k = 0; k < starts_; ++k) {
    if (k % kChunk == 0) sum_at_.push_back(run);
    run += weight_;
  }
}

std::uint32_t WorldEnv::start_for(double u) const {
  // The last chunk whose opening sum is <= u; then Gymnasium's additions from there.
  const auto it = std::upper_bound(sum_at_.begin(), sum_at_.end(), u);
  if (it == sum_at_.begin()) return world_start_state(*model_, 0);  // u < 0 never happens
  const auto j = static_cast<std::uint64_t>(it - sum_at_.begin() - 1);
  double run = sum_at_[static_cast<std::size_t>(j)];
  for (std::uint64_t k = j * kChunk; k < starts_; ++k) {
    run += weight_;
    if (run > u) return world_start_state(*model_, k);
  }
  return 0;  // Gymnasium's fallback: no running sum above u (the sums end just below 1)
}

StepResult WorldEnv::step(int action) {
  if (action < 0 || action >= static_cast<int>(kNumActions)) [[unlikely]] {
    throw Error(fmt::format("invalid action {}: actions are 0..5 (South, North, East, West, Pickup, Dropoff)", action));
  }
  if (!has_reset_) [[unlikely]] throw Error("step() called before reset(): reset the environment first");
  return step_unchecked(static_cast<std::uint32_t>(action));
}

void WorldEnv::throw_unseeded() {
  throw Error("reset() without a seed before any seeded reset: the world env has no hidden seed; reset(seed) first");
}

}  // namespace smarttaxi
