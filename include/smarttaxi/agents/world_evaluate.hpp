/// @file world_evaluate.hpp
/// The greedy policy of an agent on a world without a table (10x10 with 3 passengers: 51.2
/// million states), evaluated through the model: the deterministic policy is rolled out
/// exactly (`TaxiModel::outcomes`, no table) from M starts drawn uniformly from the start
/// distribution with a fixed seed, or from every start once where M covers them all (then the
/// figure is the exact one of `evaluate_deterministic`), and compared with V* of the same starts.
#pragma once

#include <cstdint>
#include <functional>

#include "smarttaxi/taxi.hpp"
#include "smarttaxi/world_vi.hpp"

namespace smarttaxi {

/// How `evaluate_world_greedy` samples.
struct WorldEvalOptions {
  std::uint64_t samples = 10'000;  ///< M; at least the world's start count = every start once (exact)
  std::uint64_t seed = 0;          ///< the draws of the starts (a FastRng)
  int max_steps = -1;              ///< step limit of a rollout; -1 = the world's time limit
};

/// A greedy policy against the optimum over the same starts.
struct WorldEvaluation {
  std::uint64_t starts = 0;          ///< rollouts (M, or the world's start count when exact)
  bool exact = false;                ///< every start once, each equally likely (no sampling)
  double mean_return = 0;            ///< mean undiscounted return of the rollouts
  double half_width = 0;             ///< 95% normal interval of mean_return (0 when exact)
  double optimal_mean = 0;           ///< mean V* over the same starts
  double fraction = 0;               ///< fraction_of_optimum(mean_return, optimal_mean): mean / optimum where it is positive
  double fraction_lo = 0, fraction_hi = 0;  ///< 95% interval of the fraction (paired differences)
  std::uint64_t optimal_starts = 0;  ///< rollouts whose return equals V*(start)
  std::uint64_t cut = 0;             ///< rollouts that reached the step limit (a loop, or too slow)
};

/// Rolls the deterministic policy `greedy(s)` out from the starts (see the file comment) and
/// compares each return with `v_star(start)`. The paired differences G - V* give the
/// fraction's interval: 1 + (mean diff ± 1.96 sd / sqrt(M)) / |optimal_mean| (fraction_of_optimum's
/// scale; 1 for an optimum of 0). Throws
/// smarttaxi::Error on a stochastic world (rainy), a world without a time limit (a looping
/// policy would never stop) or M = 0.
WorldEvaluation evaluate_world_greedy(const TaxiModel& model, const std::function<std::uint32_t(std::uint32_t)>& greedy,
                                      const std::function<double(std::uint32_t)>& v_star,
                                      const WorldEvalOptions& options = {});

/// What a discount costs: the greedy policy of solved values (`world_greedy_action` of
/// `values`, e.g. solve_world below gamma 1) against `v_star` (solve_world at gamma 1), as
/// `evaluate_world_greedy` rolls it out.
WorldEvaluation evaluate_solved_greedy(const TaxiModel& model, const WorldSolveResult& values,
                                       const WorldSolveResult& v_star, const WorldEvalOptions& options = {});

}  // namespace smarttaxi
