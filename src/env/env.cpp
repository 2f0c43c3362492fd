#include "smarttaxi/env.hpp"

#include <fmt/format.h>

#include "smarttaxi/error.hpp"

namespace smarttaxi {

TaxiEnv::TaxiEnv(const TaxiConfig& config) : TaxiEnv(make_taxi_model(config)) {}

TaxiEnv::TaxiEnv(TaxiModelPtr model) : model_(std::move(model)) {
  if (model_ == nullptr) throw Error("TaxiEnv needs a model (make_taxi_model), not a null pointer");
  sim_.mdp = &model_->mdp();
  const TaxiConfig& c = model_->config();
  sim_.max_steps = c.max_episode_steps;
  fickle_ = c.fickle_passenger;
  fickle_threshold_ = c.fickle_threshold();
}

ResetResult TaxiEnv::reset(const Seed& seed) {
  rng_ = Pcg64(seed);
  has_rng_ = true;
  return start_episode();
}

void TaxiEnv::seed_from_entropy() {
  // Gymnasium seeds from OS entropy when reset() or np_random comes first without a seed.
  rng_ = Pcg64(Seed::from_entropy());
  has_rng_ = true;
}

std::uint32_t TaxiEnv::apply_fickle(std::uint32_t before, std::uint32_t next) {
  // Gymnasium 1.2+: on the first step that moves the taxi with the passenger aboard (judged on
  // the previous state), the destination is redrawn among the other letters.
  if (!model_->on_board(before) || model_->cell(before) == model_->cell(next)) return next;
  fickle_step_ = false;
  const int who = model_->carried(before);  // the one passenger in the taxi (0 with one passenger)
  const int old = model_->dest_of(before, who);
  const auto L = static_cast<std::uint32_t>(model_->map().num_locs());
  int pick = static_cast<int>(rng_.integers_u32(L - 1));
  if (pick >= old) ++pick;  // candidates are the other destinations in increasing order
  return model_->with_dest_of(next, who, pick);
}

ResetResult TaxiEnv::set_start(std::uint32_t s) {
  if (!has_reset_) throw Error("set_start() called before reset(): reset the environment first");
  model_->check_state(s);
  sim_.state = s;
  return {s, 1.0, model_->action_mask(s)};
}

TaxiEnv::Snapshot TaxiEnv::snapshot() const {
  return {rng_.get_state(), sim_.state, last_action_, sim_.elapsed, fickle_step_, has_reset_, has_rng_};
}

void TaxiEnv::restore(const Snapshot& s) {
  model_->check_state(s.state);
  rng_.set_state(s.rng);
  sim_.state = s.state;
  last_action_ = s.last_action;
  sim_.elapsed = s.elapsed;
  fickle_step_ = s.fickle_step;
  has_reset_ = s.has_reset;
  has_rng_ = s.has_rng;
}

void TaxiEnv::save_state(ByteWriter& w) const {
  save_pcg64(w, rng_.get_state());
  w.put(sim_.state);
  w.put(static_cast<std::int32_t>(last_action_));
  w.put(static_cast<std::int32_t>(sim_.elapsed));
  w.put(static_cast<std::uint8_t>(fickle_step_));
  w.put(static_cast<std::uint8_t>(has_reset_));
  w.put(static_cast<std::uint8_t>(has_rng_));
}

void TaxiEnv::load_state(ByteReader& r) {
  Snapshot s;
  s.rng = load_pcg64(r);
  s.state = r.get<std::uint32_t>();
  s.last_action = r.get<std::int32_t>();
  s.elapsed = r.get<std::int32_t>();
  s.fickle_step = r.get<std::uint8_t>() != 0;
  s.has_reset = r.get<std::uint8_t>() != 0;
  s.has_rng = r.get<std::uint8_t>() != 0;
  if (s.last_action < -1 || s.last_action >= static_cast<int>(kNumActions) || s.elapsed < 0) {
    throw Error("checkpoint holds an invalid env state");
  }
  restore(s);
}

void TaxiEnv::throw_bad_action(int action) {
  throw Error(fmt::format("invalid action {}: actions are 0..5 (South, North, East, West, Pickup, Dropoff)", action));
}

void TaxiEnv::throw_reset_needed() { throw Error("step() called before reset(): reset the environment first"); }

}  // namespace smarttaxi
