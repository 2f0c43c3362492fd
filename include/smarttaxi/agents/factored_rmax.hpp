/// @file factored_rmax.hpp
/// Factored R-max for the Taxi worlds (docs/agents.md, "factored-rmax"): a model learnt per
/// factor, shared by every passenger configuration, planned on by value iteration, with R-max's
/// optimism (Brafman & Tennenholtz 2002; the factored form of Kearns & Koller 1999, with the
/// dependency structure given and the outcomes learnt, as in Diuk, Cohen & Littman 2008).
///
/// The factors (what the agent is told is the structure; everything else it learns):
/// * the taxi's move: the next cell and the reward of move action a (0..3) from cell c, as counts
///   over the five cells it can reach (stay or one of four neighbours), known after `known`
///   tries of (c, a); a move leaves the passengers as they are; Pickup and Dropoff leave the cell;
/// * the effect of Pickup / Dropoff on one passenger i: which of none / boards / is left at this
///   stand / is delivered, the reward and the termination, from a context made of the cell (read
///   through the stand letter the map shows there, if any), the passenger's place and its
///   destination: place relative to the cell (waiting at this stand, waiting elsewhere, in the
///   taxi, delivered), destination relative to it (this stand, another stand is here, no stand
///   here), whether another passenger is in the taxi and whether every other passenger is
///   delivered. The contexts are shared by all passengers and configurations: 96 in all.
///   Combination rule: the first passenger (lowest number) whose context predicts a change is the
///   one the action changes; if none does, nothing changes, with the reward (and termination) of
///   a Pickup / Dropoff that changes nothing, a factor of its own per action. So when passenger j
///   changes, the contexts of the passengers before j learn "none"; a transition that changes
///   nobody teaches every passenger's context "none" and the action's no-change reward.
///   A context is known after one observation (the world's Pickup and Dropoff are deterministic).
/// An unknown pair (s, a) is worth `optimism` x K (R-max: every passenger delivered at once).
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "smarttaxi/agents/config.hpp"
#include "smarttaxi/agents/explore.hpp"
#include "smarttaxi/agents/masks.hpp"
#include "smarttaxi/agents/qtable.hpp"
#include "smarttaxi/binfile.hpp"
#include "smarttaxi/mdp.hpp"
#include "smarttaxi/rng.hpp"
#include "smarttaxi/taxi.hpp"

namespace smarttaxi {

struct AlgorithmInfo;  // registry.hpp
/// The registry entry of "factored-rmax" (its parameters, tuned preset and factory).
AlgorithmInfo factored_rmax_algorithm();

/// The learnt factored model of a Taxi world. It reads from the world only what an agent sees:
/// the grid size, the stand letters of the map, the number of passengers and the state encoding
/// (never its moves, rewards or table).
class FactoredTaxiModel {
 public:
  /// `known`: tries of a move (cell, action) before its counts are trusted (>= 1).
  explicit FactoredTaxiModel(const TaxiModel& world, int known = 1);

  /// What an observation changed: nothing, a move factor (index cell*4 + a), or a context.
  struct Change {
    enum Kind : std::uint8_t { none, move, context } kind = none;
    std::uint32_t index = 0;
  };
  /// Records one real transition. A transition the structure cannot explain (it never happens
  /// in a Taxi world without a fickle passenger) teaches nothing.
  Change observe(std::uint32_t s, std::uint32_t a, double reward, std::uint32_t next, bool terminated);

  /// The predicted outcomes of (s, a): their number (at most kMaxOutcomes), 0 if the model does
  /// not know the pair yet. Probabilities are the learnt frequencies (1 where deterministic).
  std::uint32_t predict(std::uint32_t s, std::uint32_t a, Outcome* out) const;
  static constexpr std::uint32_t kMaxOutcomes = 5;

  /// Move factor (cell, a < 4): known, and its most frequent next cell (-1 if never tried).
  bool move_known(int cell, std::uint32_t a) const { return total_[move_index(cell, a)] >= known_; }
  int move_next(int cell, std::uint32_t a) const;
  /// The context of passenger i in state s for action a (4 or 5), and whether it is known.
  std::uint32_t context_of(std::uint32_t s, std::uint32_t a, int i) const;
  bool context_known(std::uint32_t c) const { return ctx_[c].known != 0; }
  static constexpr std::uint32_t kContexts = 96;
  /// The no-change outcome of action a (4 or 5) is known.
  bool nothing_known(std::uint32_t a) const { return nothing_[a - 4].known != 0; }
  /// Every move factor and every context known.
  std::uint32_t known_moves() const;
  std::uint32_t known_contexts() const;

  /// The predictions as text (each move factor's known flag, most frequent next cell and mean
  /// reward, then each context): two models with the same key predict the same.
  std::string prediction_key() const;
  /// Stand at a cell (-1 if none), as the map shows it.
  int stand_at(int cell) const { return stand_at_[static_cast<std::size_t>(cell)]; }
  int cells() const { return rows_ * cols_; }

  std::uint32_t num_states() const { return S_; }
  int passengers() const { return K_; }
  /// States per cell (a move changes only s / block()).
  std::uint32_t block() const { return B_; }
  /// True if every passenger is delivered in s (K >= 2; V = 0 there).
  bool all_delivered(std::uint32_t s) const;

  void save_state(ByteWriter& w) const;
  /// Throws smarttaxi::Error on a damaged payload.
  void load_state(ByteReader& r);

 private:
  static constexpr int kSlots = 5;  // stay, south, north, east, west
  struct Context {
    std::uint8_t known = 0;
    std::uint8_t effect = 0;  // 0 none, 1 boards, 2 left at this stand, 3 delivered
    std::uint8_t terminated = 0;
    double reward = 0;  // of a change (a "none" has the action's no-change reward)
  };
  std::size_t move_index(int cell, std::uint32_t a) const { return static_cast<std::size_t>(cell) * 4 + a; }
  void digits(std::uint32_t s, int& cell, std::array<int, kMaxPassengers>& loc,
              std::array<int, kMaxPassengers>& dst) const;
  std::uint32_t context(std::uint32_t a, int here, const std::array<int, kMaxPassengers>& loc,
                        const std::array<int, kMaxPassengers>& dst, int i) const;
  int slot_cell(int cell, int slot) const;

  std::uint32_t S_ = 0;
  std::uint32_t B_ = 0;
  int rows_ = 0;
  int cols_ = 0;
  int N_ = 0;
  int K_ = 1;
  int L_ = 0;
  std::uint32_t known_ = 1;
  std::array<std::uint32_t, kMaxPassengers> loc_weight_{};
  std::vector<int> stand_at_;
  std::vector<std::uint32_t> counts_;  // (cell*4 + a)*kSlots + slot
  std::vector<std::uint32_t> total_;
  std::vector<double> reward_sum_;
  std::array<Context, kContexts> ctx_{};
  std::array<Context, 2> nothing_{};  // Pickup / Dropoff changing nothing: known, reward, terminated
};

/// The factored R-max agent on a world small enough for a Q table (num_states <= 2^21): the
/// learnt model is compiled into a flat table of predicted outcomes (refreshed per changed
/// factor) and value iteration (undiscounted, in place, from the last values) runs whenever
/// the model changed, before the next action. A `LearningAgent` (runner.hpp).
class FactoredRmaxAgent {
 public:
  /// Throws smarttaxi::Error for a world without a table-sized state space or a fickle one.
  FactoredRmaxAgent(const TaxiModel& world, const AgentConfig& config, std::uint64_t seed);

  void seed(std::uint64_t s) { rng_.seed_with(s); }
  void begin_episode(std::int64_t) {}
  std::uint32_t begin(std::uint32_t s) { return act(s); }
  std::uint32_t step(std::uint32_t s, std::uint32_t a, double r, std::uint32_t s2, bool terminated, bool truncated);
  void end_episode() {}
  double epsilon() const { return 0; }
  double alpha() const { return 0; }

  const QTable& q() const { return q_; }
  Policy greedy() const { return greedy_policy(q_); }
  /// Every action in every state (the agent ignores the masks; the session's checks read this).
  const EpsilonGreedy& policy() const { return policy_; }
  const FactoredTaxiModel& model() const { return model_; }
  /// Value-iteration runs so far (one per step that changed the model).
  std::uint64_t plans() const { return plans_; }
  void save_state(ByteWriter& w) const;
  void load_state(ByteReader& r);

 private:
  std::uint32_t act(std::uint32_t s) {
    if (dirty_) plan();
    return q_.argmax_random(s, 0xFF, rng_);
  }
  void refresh_pair(std::uint32_t s, std::uint32_t a);
  void refresh(const FactoredTaxiModel::Change& c);
  void refresh_all();
  void plan();

  static constexpr std::uint32_t kOut = 3;  // outcomes kept per pair (a Taxi move has at most 3)
  FactoredTaxiModel model_;
  double vmax_ = 20;
  double tolerance_ = 1e-9;
  int max_sweeps_ = 100000;
  QTable q_;
  std::vector<double> v_;
  std::vector<std::uint8_t> n_;  // outcomes of pair k (0 = unknown)
  std::vector<std::uint32_t> next_;
  std::vector<double> prob_;
  std::vector<double> reward_;
  std::vector<std::uint8_t> term_;
  std::vector<std::uint8_t> dead_;  // every passenger delivered: V = 0
  bool dirty_ = true;
  std::uint64_t plans_ = 0;
  EpsilonGreedy policy_;
  FastRng rng_;
};

/// Factored R-max on a world of any size (10x10 with 3 passengers: 51.2 million states, no Q
/// table): the same learnt model; while some pair the model does not know is reachable from the
/// current state through known predictions, it walks the shortest such path (breadth-first
/// over the learnt model: R-max's plan when the optimism bound exceeds every return plus the
/// path's cost); once none is, it plans once by value iteration on the learnt model (float32,
/// in place; again whenever the model has changed since) and acts greedily on the values.
class FactoredRmaxWorldAgent {
 public:
  /// `max_search`: states a breadth-first search may visit (its tables are allocated here).
  FactoredRmaxWorldAgent(const TaxiModel& world, const AgentConfig& config, std::uint64_t seed,
                         std::uint32_t max_search = 1U << 21);

  std::uint32_t begin(std::uint32_t s) { return act(s); }
  std::uint32_t step(std::uint32_t s, std::uint32_t a, double r, std::uint32_t s2, bool terminated, bool truncated);

  const FactoredTaxiModel& model() const { return model_; }
  /// A plan exists for the model as it is now (no unknown pair was reachable when it was made).
  bool planned() const { return planned_ && !changed_since_plan_; }
  /// The values of the last plan (float32, one per state).
  const std::vector<float>& values() const { return v_; }
  /// Sweeps of the last plan and plans so far.
  int last_sweeps() const { return last_sweeps_; }
  int plans() const { return plans_; }
  /// Value iteration on the learnt model now (what `step` does once nothing unknown is reachable).
  void plan();
  /// The greedy action of the last plan in s (lowest index among ties).
  std::uint32_t greedy_action(std::uint32_t s) const;

 private:
  std::uint32_t act(std::uint32_t s);
  bool search(std::uint32_t s);  // fills path_ toward the nearest unknown pair; false if none
  double q_value(std::uint32_t s, std::uint32_t a) const;

  FactoredTaxiModel model_;
  float vmax_ = 20;
  FastRng rng_;
  std::uint32_t max_search_;
  // Breadth-first search tables (hash set with generation stamps; nodes with their parent).
  std::vector<std::uint32_t> key_;
  std::vector<std::uint32_t> stamp_;
  std::vector<std::uint32_t> node_state_;
  std::vector<std::uint32_t> node_parent_;
  std::vector<std::uint8_t> node_action_;
  std::uint32_t generation_ = 0;
  std::vector<std::uint32_t> path_;      // actions, last first
  std::vector<std::uint32_t> path_at_;   // the state each action is taken in
  // The plan.
  std::vector<float> v_;
  bool planned_ = false;
  bool changed_since_plan_ = false;
  int last_sweeps_ = 0;
  int plans_ = 0;
};

}  // namespace smarttaxi
