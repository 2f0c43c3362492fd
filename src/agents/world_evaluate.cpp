// The greedy policy on a world without a table, rolled out through the model (world_evaluate.hpp).
#include "smarttaxi/agents/world_evaluate.hpp"

#include <algorithm>
#include <cmath>

#include <fmt/format.h>

#include "smarttaxi/agents/evaluate.hpp"
#include "smarttaxi/error.hpp"
#include "smarttaxi/rng.hpp"
#include "smarttaxi/world_vi.hpp"

namespace smarttaxi {

WorldEvaluation evaluate_world_greedy(const TaxiModel& model, const std::function<std::uint32_t(std::uint32_t)>& greedy,
                                      const std::function<double(std::uint32_t)>& v_star,
                                      const WorldEvalOptions& options) {
  if (model.config().is_rainy) throw Error("the greedy evaluation through the model needs a deterministic world (not rainy)");
  const int limit = options.max_steps >= 0 ? options.max_steps : model.config().max_episode_steps;
  if (limit <= 0) throw Error("the greedy evaluation through the model needs a step limit (the world's time limit is 0)");
  if (options.samples == 0) throw Error("the greedy evaluation needs at least one start (samples = 0)");
  const std::uint64_t n = model.num_start_states();
  if (n > 0xffffffffULL) throw Error(fmt::format("{} start states: at most 2^32-1 are supported", n));
  WorldEvaluation e;
  e.exact = options.samples >= n;
  e.starts = e.exact ? n : options.samples;
  FastRng rng(options.seed);
  double sum = 0, sum_opt = 0, sum_d = 0, sq_d = 0, sq = 0;
  Outcome out[TaxiModel::kMaxOutcomes];
  for (std::uint64_t i = 0; i < e.starts; ++i) {
    const std::uint64_t k = e.exact ? i : rng.below(static_cast<std::uint32_t>(n));
    const std::uint32_t start = world_start_state(model, k);
    std::uint32_t s = start;
    double ret = 0;
    int steps = 0;
    for (; steps < limit; ++steps) {
      const std::uint32_t a = greedy(s);
      if (a >= kNumActions) throw InternalError(fmt::format("greedy action {} at state {}", a, s));
      model.outcomes(s, a, out);  // deterministic: one outcome
      ret += out[0].reward;
      if (out[0].terminated) break;
      s = out[0].next;
    }
    if (steps == limit) ++e.cut;
    const double opt = v_star(start);
    e.optimal_starts += ret == opt ? 1 : 0;
    sum += ret;
    sq += ret * ret;
    sum_opt += opt;
    sum_d += ret - opt;
    sq_d += (ret - opt) * (ret - opt);
  }
  const auto m = static_cast<double>(e.starts);
  e.mean_return = sum / m;
  e.optimal_mean = sum_opt / m;
  e.fraction = fraction_of_optimum(e.mean_return, e.optimal_mean);
  const double mean_d = sum_d / m;
  double hw_d = 0;
  if (!e.exact && e.starts > 1) {
    e.half_width = 1.96 * std::sqrt(std::max(0.0, (sq - m * e.mean_return * e.mean_return) / (m - 1)) / m);
    hw_d = 1.96 * std::sqrt(std::max(0.0, (sq_d - m * mean_d * mean_d) / (m - 1)) / m);
  }
  if (e.exact) {
    e.fraction_lo = e.fraction_hi = e.fraction;
  } else {
    // fraction_of_optimum is 1 + (mean − optimum) / scale: the paired differences' interval.
    const double scale = e.optimal_mean == 0.0 ? 1.0 : std::fabs(e.optimal_mean);
    e.fraction_lo = 1 + (mean_d - hw_d) / scale;
    e.fraction_hi = 1 + (mean_d + hw_d) / scale;
  }
  return e;
}

WorldEvaluation evaluate_solved_greedy(const TaxiModel& model, const WorldSolveResult& values,
                                       const WorldSolveResult& v_star, const WorldEvalOptions& options) {
  return evaluate_world_greedy(
      model, [&](std::uint32_t s) { return world_greedy_action(model, values, s); },
      [&](std::uint32_t s) { return v_star.value(s); }, options);
}

}  // namespace smarttaxi
