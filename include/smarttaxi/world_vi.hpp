/// @file world_vi.hpp
/// Value iteration on worlds too large for a transition table: the transitions are computed
/// from the factored state (TaxiModel::moves / stand_at and the passengers' digits), the values
/// updated in place (Gauss-Seidel) in red-black order over the taxi's cells, on several threads
/// with a result that does not depend on the threads (docs/worlds.md).
#pragma once

#include <cstdint>
#include <functional>
#include <vector>

#include "smarttaxi/mdp.hpp"
#include "smarttaxi/rng.hpp"
#include "smarttaxi/taxi.hpp"

namespace smarttaxi {

/// The value type of the sweep.
enum class ValuePrecision {
  automatic,  ///< float32 on deterministic worlds (integer values, exact), float64 on stochastic ones
  f32,
  f64,
};

/// Options of `solve_world`.
struct WorldSolveOptions {
  int threads = 2;  ///< worker threads (>= 1)
  /// Discount in [0, 1]. 1 (the default) is the undiscounted optimum that train and eval report;
  /// below 1 the values are float64 under `automatic` and the sweep stops at the tolerance.
  double gamma = 1.0;
  ValuePrecision precision = ValuePrecision::automatic;
  /// Stochastic worlds and gamma < 1: stop when a sweep's max |dV| <= tolerance. Deterministic
  /// undiscounted worlds stop at the exact fixed point (a sweep that changes no value).
  double tolerance = 1e-12;
  int max_sweeps = 100000;
  /// Called after every sweep on the calling thread: (sweep, values changed by it, its max |dV|).
  std::function<void(int sweep, std::uint64_t changed, double residual)> on_sweep;
};

/// Result of `solve_world`: V* of every state (discounted by `gamma`; all-delivered states are 0).
struct WorldSolveResult {
  double gamma = 1.0;  ///< the discount solved for
  /// Every value is an integer (deterministic and undiscounted): the sweep ends at the exact
  /// fixed point, and float32 holds the values exactly.
  bool integer_values = false;
  bool float32 = false;
  std::vector<float> v32;   ///< the values when float32
  std::vector<double> v64;  ///< the values when float64
  int sweeps = 0;
  bool converged = false;
  double residual = 0;  ///< max |dV| of the last sweep
  std::uint64_t start_states = 0;
  double mean = 0;  ///< mean of V* over the start states (each equally likely, as Gymnasium's reset)
  double min = 0;
  double max = 0;
  double value(std::uint32_t s) const { return float32 ? static_cast<double>(v32[s]) : v64[s]; }
  /// Bytes held by the value array.
  std::uint64_t value_bytes() const { return float32 ? v32.size() * sizeof(float) : v64.size() * sizeof(double); }
};

/// Value iteration on `model`'s world from V = 0 (undiscounted by default), transitions on the
/// fly. Throws smarttaxi::Error on bad options.
WorldSolveResult solve_world(const TaxiModel& model, const WorldSolveOptions& options = {});

/// The greedy action of solved values in state s: the lowest-index action whose lookahead
/// Σ p (r + γ V(s')) (V(s') = 0 after a terminal outcome; γ = `values.gamma`) is within 1e-9 of
/// the best, over all six actions (the table planners' rule, planning.hpp).
std::uint32_t world_greedy_action(const TaxiModel& model, const WorldSolveResult& values, std::uint32_t s);

/// Start state number `k` (0 <= k < num_start_states()) in increasing state order: k is decoded
/// as the taxi's cell, then per passenger (the first most significant) its origin and
/// destination (the destinations other than the origin in increasing order).
std::uint32_t world_start_state(const TaxiModel& model, std::uint64_t k);

/// A world stepped on the fly (no table): the episode state over a TaxiModel, one `random()` per
/// step as Gymnasium's (the outcome drawn by `step_outcome`). Starts are drawn uniformly over the
/// start states with one `random()` (not Gymnasium's reset stream: for worlds without a table).
struct WorldSim {
  const TaxiModel* model = nullptr;
  std::uint32_t state = 0;
  int elapsed = 0;
  int max_steps = 200;  ///< TimeLimit; 0 = no limit

  /// Draws a start state: start number floor(u * starts) (`world_start_state`).
  std::uint32_t reset(Pcg64& rng);
  /// Takes action a (< 6, unchecked). Returns the outcome taken.
  Outcome step(std::uint32_t a, Pcg64& rng) {
    Outcome o[TaxiModel::kMaxOutcomes];
    const std::uint32_t n = model->outcomes(state, a, o);
    const Outcome x = *step_outcome(o, n, rng);
    state = x.next;
    ++elapsed;
    return x;
  }
  bool truncated() const { return max_steps > 0 && elapsed >= max_steps; }
};

}  // namespace smarttaxi
