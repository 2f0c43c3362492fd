// Factored R-max: the learnt factored Taxi model and the agent that plans on it
// (agents/factored_rmax.hpp).
#include "smarttaxi/agents/factored_rmax.hpp"

#include <algorithm>
#include <cmath>

#include <fmt/format.h>

#include "smarttaxi/agents/presets.hpp"
#include "smarttaxi/agents/registry.hpp"
#include "smarttaxi/error.hpp"

namespace smarttaxi {

FactoredTaxiModel::FactoredTaxiModel(const TaxiModel& world, int known)
    : S_(world.num_states()),
      B_(world.block()),
      rows_(world.map().rows()),
      cols_(world.map().cols()),
      N_(world.map().num_locs()),
      K_(world.passengers()),
      L_(world.loc_values()) {
  if (known < 1) throw Error(fmt::format("factored-rmax: known = {}: must be >= 1", known));
  known_ = static_cast<std::uint32_t>(known);
  std::uint32_t w = 1;
  for (int i = K_ - 1; i >= 0; --i) {
    loc_weight_[static_cast<std::size_t>(i)] = w * static_cast<std::uint32_t>(N_);
    w *= static_cast<std::uint32_t>(L_ * N_);
  }
  const int cells = rows_ * cols_;
  stand_at_.resize(static_cast<std::size_t>(cells));
  for (int c = 0; c < cells; ++c) stand_at_[static_cast<std::size_t>(c)] = world.stand_at(c);
  counts_.assign(static_cast<std::size_t>(cells) * 4 * kSlots, 0);
  total_.assign(static_cast<std::size_t>(cells) * 4, 0);
  reward_sum_.assign(static_cast<std::size_t>(cells) * 4, 0.0);
}

void FactoredTaxiModel::digits(std::uint32_t s, int& cell, std::array<int, kMaxPassengers>& loc,
                               std::array<int, kMaxPassengers>& dst) const {
  cell = static_cast<int>(s / B_);
  std::uint32_t part = s % B_;
  for (int i = K_ - 1; i >= 0; --i) {
    const auto k = static_cast<std::size_t>(i);
    dst[k] = static_cast<int>(part % static_cast<std::uint32_t>(N_));
    part /= static_cast<std::uint32_t>(N_);
    loc[k] = static_cast<int>(part % static_cast<std::uint32_t>(L_));
    part /= static_cast<std::uint32_t>(L_);
  }
}

std::uint32_t FactoredTaxiModel::context(std::uint32_t a, int here, const std::array<int, kMaxPassengers>& loc,
                                         const std::array<int, kMaxPassengers>& dst, int i) const {
  const auto k = static_cast<std::size_t>(i);
  const int l = loc[k];
  const std::uint32_t place = l == N_ ? 2U : (l == N_ + 1 ? 3U : (l == here ? 0U : 1U));
  const std::uint32_t dest = here < 0 ? 2U : (dst[k] == here ? 0U : 1U);
  std::uint32_t other_aboard = 0;
  std::uint32_t rest_done = 1;
  for (int j = 0; j < K_; ++j) {
    if (j == i) continue;
    if (loc[static_cast<std::size_t>(j)] == N_) other_aboard = 1;
    if (loc[static_cast<std::size_t>(j)] != N_ + 1) rest_done = 0;
  }
  return (((((a - 4) * 4 + place) * 3 + dest) * 2 + other_aboard) * 2) + rest_done;
}

std::uint32_t FactoredTaxiModel::context_of(std::uint32_t s, std::uint32_t a, int i) const {
  int cell = 0;
  std::array<int, kMaxPassengers> loc{};
  std::array<int, kMaxPassengers> dst{};
  digits(s, cell, loc, dst);
  return context(a, stand_at_[static_cast<std::size_t>(cell)], loc, dst, i);
}

int FactoredTaxiModel::slot_cell(int cell, int slot) const {
  switch (slot) {
    case 1: return cell + cols_;
    case 2: return cell - cols_;
    case 3: return cell + 1;
    case 4: return cell - 1;
    default: return cell;
  }
}

FactoredTaxiModel::Change FactoredTaxiModel::observe(std::uint32_t s, std::uint32_t a, double reward,
                                                     std::uint32_t next, bool terminated) {
  if (s >= S_ || next >= S_ || a >= kNumActions) return {};
  const int cell = static_cast<int>(s / B_);
  const int cell2 = static_cast<int>(next / B_);
  if (a < 4) {
    // A move: the passengers' part stays; the next cell is the cell or a 4-neighbour.
    if (s % B_ != next % B_ || terminated) return {};
    int slot = -1;
    const int row = cell / cols_, col = cell % cols_;
    const std::array<bool, kSlots> exists = {true, row + 1 < rows_, row > 0, col + 1 < cols_, col > 0};
    for (int k = 0; k < kSlots; ++k) {
      if (exists[static_cast<std::size_t>(k)] && slot_cell(cell, k) == cell2) slot = k;
    }
    if (slot < 0) return {};
    const std::size_t m = move_index(cell, a);
    const bool was_known = total_[m] >= known_;
    ++counts_[m * kSlots + static_cast<std::size_t>(slot)];
    ++total_[m];
    reward_sum_[m] += reward;
    // A known deterministic factor that sees its one outcome again predicts the same: no change.
    if (was_known && counts_[m * kSlots + static_cast<std::size_t>(slot)] == total_[m] &&
        reward_sum_[m] == reward * static_cast<double>(total_[m])) {
      return {};
    }
    if (total_[m] < known_) return {};
    return {Change::move, static_cast<std::uint32_t>(m)};
  }
  // Pickup / Dropoff: the cell and the destinations stay; at most one passenger's place changes.
  if (cell != cell2) return {};
  int c0 = 0;
  std::array<int, kMaxPassengers> loc{}, dst{}, loc2{}, dst2{};
  digits(s, c0, loc, dst);
  digits(next, c0, loc2, dst2);
  const int here = stand_at_[static_cast<std::size_t>(cell)];
  int changed = -1;
  for (int i = 0; i < K_; ++i) {
    const auto k = static_cast<std::size_t>(i);
    if (dst[k] != dst2[k]) return {};
    if (loc[k] != loc2[k]) {
      if (changed >= 0) return {};
      changed = i;
    }
  }
  // Learns context i (deterministic: the first observation is the outcome).
  auto learn = [&](int i, std::uint8_t effect) -> Change {
    const std::uint32_t c = context(a, here, loc, dst, i);
    Context& x = ctx_[c];
    if (x.known != 0) return {};
    x = {1, effect, static_cast<std::uint8_t>(effect != 0 && terminated), effect != 0 ? reward : 0.0};
    return {Change::context, c};
  };
  Change out;
  if (changed < 0 && nothing_[a - 4].known == 0) {
    nothing_[a - 4] = {1, 0, static_cast<std::uint8_t>(terminated), reward};
    out = {Change::context, (a - 4) * 48};  // any context of the action: every pair of it is refreshed
  }
  const int last = changed < 0 ? K_ : changed;
  for (int i = 0; i < last; ++i) {
    const Change c = learn(i, 0);
    if (c.kind != Change::none) out = c;
  }
  if (changed < 0) return out;
  const int l2 = loc2[static_cast<std::size_t>(changed)];
  const std::uint8_t effect = l2 == N_ ? 1 : (l2 == here ? 2 : (l2 == N_ + 1 ? 3 : 0));
  if (effect == 0) return out;
  const Change c = learn(changed, effect);
  return c.kind != Change::none ? c : out;
}

std::uint32_t FactoredTaxiModel::predict(std::uint32_t s, std::uint32_t a, Outcome* out) const {
  const int cell = static_cast<int>(s / B_);
  if (a < 4) {
    const std::size_t m = move_index(cell, a);
    const std::uint32_t t = total_[m];
    if (t < known_) return 0;
    const double r = reward_sum_[m] / static_cast<double>(t);
    std::uint32_t n = 0;
    double cum = 0;
    for (int k = 0; k < kSlots; ++k) {
      const std::uint32_t c = counts_[m * kSlots + static_cast<std::size_t>(k)];
      if (c == 0) continue;
      const double p = static_cast<double>(c) / static_cast<double>(t);
      cum += p;
      out[n++] = Outcome{p, cum, r, static_cast<std::uint32_t>(slot_cell(cell, k)) * B_ + s % B_, false};
    }
    return n;
  }
  int c0 = 0;
  std::array<int, kMaxPassengers> loc{}, dst{};
  digits(s, c0, loc, dst);
  const int here = stand_at_[static_cast<std::size_t>(cell)];
  for (int i = 0; i < K_; ++i) {
    const Context& x = ctx_[context(a, here, loc, dst, i)];
    if (x.known == 0) return 0;
    if (x.effect == 0) continue;
    const auto k = static_cast<std::size_t>(i);
    const int l2 = x.effect == 1 ? N_ : (x.effect == 2 ? here : N_ + 1);
    if (l2 < 0 || (x.effect == 3 && K_ == 1)) return 0;  // no stand here / no "delivered" value: cannot apply
    const std::uint32_t next = s - static_cast<std::uint32_t>(loc[k]) * loc_weight_[k] +
                               static_cast<std::uint32_t>(l2) * loc_weight_[k];
    out[0] = Outcome{1.0, 1.0, x.reward, next, x.terminated != 0};
    return 1;
  }
  const Context& none = nothing_[a - 4];
  if (none.known == 0) return 0;
  out[0] = Outcome{1.0, 1.0, none.reward, s, none.terminated != 0};
  return 1;
}

int FactoredTaxiModel::move_next(int cell, std::uint32_t a) const {
  const std::size_t m = move_index(cell, a);
  int best = -1;
  std::uint32_t most = 0;
  for (int k = 0; k < kSlots; ++k) {
    const std::uint32_t c = counts_[m * kSlots + static_cast<std::size_t>(k)];
    if (c > most) {
      most = c;
      best = slot_cell(cell, k);
    }
  }
  return best;
}

std::uint32_t FactoredTaxiModel::known_moves() const {
  std::uint32_t n = 0;
  for (std::uint32_t t : total_) n += t >= known_ ? 1U : 0U;
  return n;
}

std::uint32_t FactoredTaxiModel::known_contexts() const {
  std::uint32_t n = 0;
  for (const Context& c : ctx_) n += c.known;
  return n;
}

bool FactoredTaxiModel::all_delivered(std::uint32_t s) const {
  if (K_ < 2) return false;
  int cell = 0;
  std::array<int, kMaxPassengers> loc{}, dst{};
  digits(s, cell, loc, dst);
  for (int i = 0; i < K_; ++i) {
    if (loc[static_cast<std::size_t>(i)] != N_ + 1) return false;
  }
  return true;
}

void FactoredTaxiModel::save_state(ByteWriter& w) const {
  w.put_vector(counts_);
  w.put_vector(total_);
  w.put_vector(reward_sum_);
  for (const auto* list : {&ctx_[0], &nothing_[0]}) {
    const std::size_t n = list == &ctx_[0] ? ctx_.size() : nothing_.size();
    for (std::size_t i = 0; i < n; ++i) {
      w.put(list[i].known);
      w.put(list[i].effect);
      w.put(list[i].terminated);
      w.put(list[i].reward);
    }
  }
}

void FactoredTaxiModel::load_state(ByteReader& r) {
  counts_ = r.get_vector<std::uint32_t>(counts_.size());
  total_ = r.get_vector<std::uint32_t>(total_.size());
  reward_sum_ = r.get_vector<double>(reward_sum_.size());
  for (std::size_t m = 0; m < total_.size(); ++m) {
    std::uint64_t sum = 0;
    for (std::size_t k = 0; k < kSlots; ++k) sum += counts_[m * kSlots + k];
    if (sum != total_[m] || !std::isfinite(reward_sum_[m])) throw Error("checkpoint holds a damaged factored model (moves)");
  }
  auto get = [&r](Context& c) {
    c.known = r.get<std::uint8_t>();
    c.effect = r.get<std::uint8_t>();
    c.terminated = r.get<std::uint8_t>();
    c.reward = r.get<double>();
    if (c.known > 1 || c.effect > 3 || c.terminated > 1 || !std::isfinite(c.reward)) {
      throw Error("checkpoint holds a damaged factored model (contexts)");
    }
  };
  for (Context& c : ctx_) get(c);
  for (Context& c : nothing_) get(c);
}

// ---------------------------------------------------------------------------------------------

namespace {
constexpr std::uint32_t kMaxAgentStates = 1U << 21;
}

FactoredRmaxAgent::FactoredRmaxAgent(const TaxiModel& world, const AgentConfig& config, std::uint64_t seed)
    : model_(world, static_cast<int>(own_param(config, "known"))), rng_(seed) {
  if (world.config().fickle_passenger) throw Error("factored-rmax does not model a fickle passenger");
  if (world.num_states() > kMaxAgentStates) {
    throw Error(fmt::format("factored-rmax plans on a table of {} states at most; this world has {}", kMaxAgentStates,
                            world.num_states()));
  }
  vmax_ = own_param(config, "optimism") * world.passengers();
  tolerance_ = config.tolerance > 0 ? config.tolerance : 1e-9;
  const std::uint32_t S = world.num_states();
  q_ = QTable(S, kNumActions, vmax_);
  v_.assign(S, vmax_);
  const std::size_t pairs = static_cast<std::size_t>(S) * kNumActions;
  n_.assign(pairs, 0);
  next_.assign(pairs * kOut, 0);
  prob_.assign(pairs * kOut, 0.0);
  reward_.assign(pairs * kOut, 0.0);
  term_.assign(pairs * kOut, 0);
  dead_.assign(S, 0);
  policy_.set_epsilon(0);
  policy_.explore = resolve_masks({}, S, kNumActions);
  policy_.exploit = policy_.explore;
  for (std::uint32_t s = 0; s < S; ++s) dead_[s] = model_.all_delivered(s) ? 1 : 0;
}

void FactoredRmaxAgent::refresh_pair(std::uint32_t s, std::uint32_t a) {
  Outcome o[FactoredTaxiModel::kMaxOutcomes];
  const std::uint32_t n = model_.predict(s, a, o);
  SMARTTAXI_CHECK(n <= kOut);
  const std::size_t k = static_cast<std::size_t>(s) * kNumActions + a;
  n_[k] = static_cast<std::uint8_t>(n);
  for (std::uint32_t j = 0; j < n; ++j) {
    next_[k * kOut + j] = o[j].next;
    prob_[k * kOut + j] = o[j].prob;
    reward_[k * kOut + j] = o[j].reward;
    term_[k * kOut + j] = o[j].terminated ? 1 : 0;
  }
}

void FactoredRmaxAgent::refresh(const FactoredTaxiModel::Change& c) {
  if (c.kind == FactoredTaxiModel::Change::none) return;
  dirty_ = true;
  if (c.kind == FactoredTaxiModel::Change::move) {
    // Every state of the cell, for that move.
    const std::uint32_t cell = c.index / 4;
    const std::uint32_t a = c.index % 4;
    const std::uint32_t B = model_.block();
    for (std::uint32_t s = cell * B; s < (cell + 1) * B; ++s) refresh_pair(s, a);
    return;
  }
  const std::uint32_t a = 4 + c.index / 48;  // a context is used by every state with this action
  for (std::uint32_t s = 0; s < model_.num_states(); ++s) refresh_pair(s, a);
}

void FactoredRmaxAgent::refresh_all() {
  for (std::uint32_t s = 0; s < model_.num_states(); ++s) {
    for (std::uint32_t a = 0; a < kNumActions; ++a) refresh_pair(s, a);
  }
  dirty_ = true;
}

std::uint32_t FactoredRmaxAgent::step(std::uint32_t s, std::uint32_t a, double r, std::uint32_t s2, bool terminated,
                                      bool truncated) {
  refresh(model_.observe(s, a, r, s2, terminated));
  if (terminated || truncated) return 0;
  return act(s2);
}

void FactoredRmaxAgent::plan() {
  // Undiscounted value iteration in place (Gauss-Seidel) on the compiled model, from the last
  // values; an unknown pair is worth vmax (R-max). Deterministic worlds: integer values, so the
  // sweeps stop at the exact fixed point.
  const std::uint32_t S = model_.num_states();
  double* q = q_.values().data();
  for (int sweep = 0; sweep < max_sweeps_; ++sweep) {
    double residual = 0;
    for (std::uint32_t s = 0; s < S; ++s) {
      double* row = q + static_cast<std::size_t>(s) * kNumActions;
      if (dead_[s] != 0) {
        for (std::uint32_t a = 0; a < kNumActions; ++a) row[a] = 0;
        v_[s] = 0;
        continue;
      }
      double best = -1e300;
      for (std::uint32_t a = 0; a < kNumActions; ++a) {
        const std::size_t k = static_cast<std::size_t>(s) * kNumActions + a;
        double x = vmax_;
        if (n_[k] != 0) {
          x = 0;
          for (std::uint32_t j = 0; j < n_[k]; ++j) {
            const std::size_t o = k * kOut + j;
            x += prob_[o] * (reward_[o] + (term_[o] != 0 ? 0.0 : v_[next_[o]]));
          }
        }
        row[a] = x;
        best = std::max(best, x);
      }
      residual = std::max(residual, std::fabs(best - v_[s]));
      v_[s] = best;
    }
    if (residual <= tolerance_) break;
  }
  dirty_ = false;
  ++plans_;
}

void FactoredRmaxAgent::save_state(ByteWriter& w) const {
  model_.save_state(w);
  w.put_vector(q_.values());
  w.put_vector(v_);
  w.put(rng_.get_state()[0]);
  w.put(plans_);
  w.put(static_cast<std::uint8_t>(dirty_));
}

void FactoredRmaxAgent::load_state(ByteReader& r) {
  model_.load_state(r);
  q_.values() = r.get_finite_doubles(q_.values().size());
  v_ = r.get_finite_doubles(v_.size());
  rng_.seed_with(r.get<std::uint64_t>());
  plans_ = r.get<std::uint64_t>();
  const bool dirty = r.get<std::uint8_t>() != 0;
  refresh_all();  // the compiled table follows from the model
  dirty_ = dirty;
}

}  // namespace smarttaxi

namespace smarttaxi {

AlgorithmInfo factored_rmax_algorithm() {
  AlgorithmInfo a;
  a.name = "factored-rmax";
  a.description = "factored R-max: a Taxi model learnt per factor, value iteration on it, optimism where unknown";
  a.params = {
      ParamInfo::own_whole("known", "tries of a move (cell, action) before its outcome counts are trusted", 1, 1, 1e6,
                            "[1, 10^6]"),
      ParamInfo::own_number("optimism", "value of a pair the model does not know yet, per passenger (R-max's bound)",
                            20, 0, 1e6, "[0, 10^6]"),
      ParamInfo::field("tolerance", "value iteration stops when the largest change of a sweep is <= this (0 = 1e-9)",
                       "1e-12", "[0, 1]"),
  };
  a.tune = [](Preset& p, bool stochastic) {
    // Deterministic Taxi: one try of a factor is its outcome; 10 episodes are far more than the
    // model needs (docs/agents.md). Noisy moves: 30 tries per (cell, move) before trusting them.
    p.agent.explore = MaskKind::all;
    p.agent.exploit = MaskKind::all;
    p.agent.gamma = 1.0;
    p.agent.params["known"] = stochastic ? 30 : 1;
    p.train.episodes = stochastic ? 200 : 20;
  };
  a.make = [](const LearnerArgs& args) -> std::unique_ptr<Learner> {
    if (args.taxi == nullptr || args.taxi->num_states() != args.num_states) {
      throw Error("factored-rmax learns the Taxi world's factors: it needs the taxi env (not a weather env)");
    }
    return std::make_unique<LearnerOf<FactoredRmaxAgent>>(*args.taxi, args.config, args.seed);
  };
  return a;
}

}  // namespace smarttaxi

// ---------------------------------------------------------------------------------------------

namespace smarttaxi {

std::string FactoredTaxiModel::prediction_key() const {
  std::string key;
  key.reserve(total_.size() * 8 + ctx_.size() * 12);
  for (std::size_t m = 0; m < total_.size(); ++m) {
    const bool known = total_[m] >= known_;
    key += fmt::format("{}:{}:{};", known ? 1 : 0, known ? move_next(static_cast<int>(m / 4), static_cast<std::uint32_t>(m % 4)) : -1,
                       known ? reward_sum_[m] / static_cast<double>(total_[m]) : 0.0);
  }
  for (const auto& list : {std::vector<Context>(ctx_.begin(), ctx_.end()), std::vector<Context>(nothing_.begin(), nothing_.end())}) {
    for (const Context& c : list) key += fmt::format("{}{}{}:{};", c.known, c.effect, c.terminated, c.reward);
  }
  return key;
}

FactoredRmaxWorldAgent::FactoredRmaxWorldAgent(const TaxiModel& world, const AgentConfig& config, std::uint64_t seed,
                                               std::uint32_t max_search)
    : model_(world, static_cast<int>(own_param(config, "known"))), rng_(seed), max_search_(max_search) {
  if (world.config().fickle_passenger) throw Error("factored-rmax does not model a fickle passenger");
  if (max_search < 1) throw Error("factored-rmax: the search needs room for at least one state");
  vmax_ = static_cast<float>(own_param(config, "optimism") * world.passengers());
  std::uint32_t cap = 1;
  while (cap < 2 * max_search) cap *= 2;
  key_.assign(cap, 0);
  stamp_.assign(cap, 0);
  node_state_.resize(max_search);
  node_parent_.resize(max_search);
  node_action_.resize(max_search);
  path_.reserve(max_search);
  path_at_.reserve(max_search);
}

bool FactoredRmaxWorldAgent::search(std::uint32_t s) {
  // Breadth-first over the learnt model's known predictions from s; the first state with an
  // unknown pair ends it. Actions are tried from a random offset, so ties differ by seed.
  ++generation_;
  const auto mask = static_cast<std::uint32_t>(key_.size() - 1);
  auto visit = [&](std::uint32_t x) -> bool {  // true if x is new
    std::uint32_t h = (x * 0x9E3779B1U) & mask;
    while (stamp_[h] == generation_) {
      if (key_[h] == x) return false;
      h = (h + 1) & mask;
    }
    stamp_[h] = generation_;
    key_[h] = x;
    return true;
  };
  std::uint32_t count = 0;
  visit(s);
  node_state_[count] = s;
  node_parent_[count] = 0xFFFFFFFFU;
  node_action_[count] = 0;
  ++count;
  const std::uint32_t offset = rng_.below(kNumActions);
  Outcome out[FactoredTaxiModel::kMaxOutcomes];
  for (std::uint32_t i = 0; i < count; ++i) {
    const std::uint32_t x = node_state_[i];
    if (model_.all_delivered(x)) continue;
    for (std::uint32_t j = 0; j < kNumActions; ++j) {
      const std::uint32_t a = (j + offset) % kNumActions;
      const std::uint32_t n = model_.predict(x, a, out);
      if (n == 0) {
        // Found: the path from s to x, then a (stored last first).
        path_.push_back(a);
        path_at_.push_back(x);
        for (std::uint32_t k = i; node_parent_[k] != 0xFFFFFFFFU; k = node_parent_[k]) {
          path_.push_back(node_action_[k]);
          path_at_.push_back(node_state_[node_parent_[k]]);
        }
        return true;
      }
      for (std::uint32_t k = 0; k < n; ++k) {
        if (out[k].terminated || !visit(out[k].next)) continue;
        if (count == max_search_) return false;
        node_state_[count] = out[k].next;
        node_parent_[count] = i;
        node_action_[count] = static_cast<std::uint8_t>(a);
        ++count;
      }
    }
  }
  return false;
}

std::uint32_t FactoredRmaxWorldAgent::act(std::uint32_t s) {
  if (!path_.empty() && path_at_.back() == s) {
    const std::uint32_t a = path_.back();
    path_.pop_back();
    path_at_.pop_back();
    return a;
  }
  path_.clear();
  path_at_.clear();
  if (search(s)) return act(s);
  if (!planned_ || changed_since_plan_) plan();
  return greedy_action(s);
}

std::uint32_t FactoredRmaxWorldAgent::step(std::uint32_t s, std::uint32_t a, double r, std::uint32_t s2,
                                           bool terminated, bool truncated) {
  if (model_.observe(s, a, r, s2, terminated).kind != FactoredTaxiModel::Change::none) changed_since_plan_ = true;
  if (terminated || truncated) {
    path_.clear();
    path_at_.clear();
    return 0;
  }
  return act(s2);
}

double FactoredRmaxWorldAgent::q_value(std::uint32_t s, std::uint32_t a) const {
  Outcome out[FactoredTaxiModel::kMaxOutcomes];
  const std::uint32_t n = model_.predict(s, a, out);
  if (n == 0) return vmax_;
  double x = 0;
  for (std::uint32_t k = 0; k < n; ++k) {
    x += out[k].prob * (out[k].reward + (out[k].terminated ? 0.0 : static_cast<double>(v_[out[k].next])));
  }
  return x;
}

std::uint32_t FactoredRmaxWorldAgent::greedy_action(std::uint32_t s) const {
  std::uint32_t best = 0;
  double best_q = q_value(s, 0);
  for (std::uint32_t a = 1; a < kNumActions; ++a) {
    const double q = q_value(s, a);
    if (q > best_q) {
      best = a;
      best_q = q;
    }
  }
  return best;
}

void FactoredRmaxWorldAgent::plan() {
  // Value iteration on the learnt model, in place, float32 (exact on a deterministic world as
  // in world_vi.hpp: integer values below 2^24). The model is compiled first: per cell its move
  // outcomes; per stand at the cell (or none) and passengers' part, the Pickup and Dropoff
  // outcome (a state offset), which the contexts make independent of the cell otherwise.
  const std::uint32_t B = model_.block();
  const int cells = model_.cells();
  const int N = [&] {
    int n = 0;
    for (int c = 0; c < cells; ++c) n = std::max(n, model_.stand_at(c) + 1);
    return n;
  }();
  struct Move {
    std::uint32_t n = 0;
    std::array<std::uint32_t, FactoredTaxiModel::kMaxOutcomes> off{};
    std::array<float, FactoredTaxiModel::kMaxOutcomes> prob{};
    float reward = 0;
  };
  std::vector<Move> moves(static_cast<std::size_t>(cells) * 4);
  std::vector<int> rep(static_cast<std::size_t>(N) + 1, -1);  // a cell with stand h (h = N: none)
  Outcome out[FactoredTaxiModel::kMaxOutcomes];
  for (int c = 0; c < cells; ++c) {
    const int h = model_.stand_at(c) < 0 ? N : model_.stand_at(c);
    if (rep[static_cast<std::size_t>(h)] < 0) rep[static_cast<std::size_t>(h)] = c;
    for (std::uint32_t a = 0; a < 4; ++a) {
      Move& m = moves[static_cast<std::size_t>(c) * 4 + a];
      m.n = model_.predict(static_cast<std::uint32_t>(c) * B, a, out);
      for (std::uint32_t k = 0; k < m.n; ++k) {
        m.off[k] = out[k].next;  // the next cell's block (the passengers' part 0)
        m.prob[k] = static_cast<float>(out[k].prob);
        m.reward = static_cast<float>(out[k].reward);
      }
    }
  }
  const std::size_t H = static_cast<std::size_t>(N) + 1;
  std::vector<std::int32_t> delta(H * 2 * B, 0);
  std::vector<float> reward(H * 2 * B, 0);
  std::vector<std::uint8_t> kind(H * 2 * B, 0);  // 0 unknown, 1 known, 2 known and terminal
  std::vector<std::uint8_t> dead(B, 0);
  for (std::uint32_t part = 0; part < B; ++part) dead[part] = model_.all_delivered(part) ? 1 : 0;
  for (std::size_t h = 0; h < H; ++h) {
    if (rep[h] < 0) continue;
    const std::uint32_t base = static_cast<std::uint32_t>(rep[h]) * B;
    for (std::uint32_t a = 4; a < 6; ++a) {
      const std::size_t row = (h * 2 + (a - 4)) * B;
      for (std::uint32_t part = 0; part < B; ++part) {
        if (model_.predict(base + part, a, out) == 0) continue;
        delta[row + part] = static_cast<std::int32_t>(static_cast<std::int64_t>(out[0].next) - (base + part));
        reward[row + part] = static_cast<float>(out[0].reward);
        kind[row + part] = out[0].terminated ? 2 : 1;
      }
    }
  }
  v_.assign(model_.num_states(), 0.0F);
  const float vmax = vmax_;
  float* v = v_.data();
  last_sweeps_ = 0;
  for (int sweep = 1; sweep <= 100000; ++sweep) {
    float residual = 0;
    for (int c = 0; c < cells; ++c) {
      const std::size_t h = model_.stand_at(c) < 0 ? static_cast<std::size_t>(N) : static_cast<std::size_t>(model_.stand_at(c));
      const Move* mv = &moves[static_cast<std::size_t>(c) * 4];
      const std::uint32_t base = static_cast<std::uint32_t>(c) * B;
      const std::int32_t* dp = &delta[h * 2 * B];
      const std::int32_t* dd = &delta[(h * 2 + 1) * B];
      const float* rp = &reward[h * 2 * B];
      const float* rd = &reward[(h * 2 + 1) * B];
      const std::uint8_t* kp = &kind[h * 2 * B];
      const std::uint8_t* kd = &kind[(h * 2 + 1) * B];
      for (std::uint32_t part = 0; part < B; ++part) {
        if (dead[part] != 0) continue;
        const std::uint32_t s = base + part;
        float best = -3.0e38F;
        for (int a = 0; a < 4; ++a) {
          const Move& m = mv[a];
          float q = vmax;
          if (m.n == 1) {
            q = m.reward + v[m.off[0] + part];
          } else if (m.n > 1) {
            q = 0;
            for (std::uint32_t k = 0; k < m.n; ++k) q += m.prob[k] * (m.reward + v[m.off[k] + part]);
          }
          best = std::max(best, q);
        }
        const float qp = kp[part] == 0 ? vmax : rp[part] + (kp[part] == 2 ? 0.0F : v[static_cast<std::int64_t>(s) + dp[part]]);
        const float qd = kd[part] == 0 ? vmax : rd[part] + (kd[part] == 2 ? 0.0F : v[static_cast<std::int64_t>(s) + dd[part]]);
        best = std::max(best, std::max(qp, qd));
        residual = std::max(residual, std::fabs(best - v[s]));
        v[s] = best;
      }
    }
    last_sweeps_ = sweep;
    if (residual <= 1e-4F) break;  // deterministic: 0 (integers); noisy: float32's resolution
  }
  planned_ = true;
  changed_since_plan_ = false;
  ++plans_;
}

}  // namespace smarttaxi
