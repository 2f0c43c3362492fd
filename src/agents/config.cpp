#include "smarttaxi/agents/config.hpp"

#include <cmath>

#include <fmt/format.h>

#include "smarttaxi/agents/registry.hpp"
#include "smarttaxi/error.hpp"

namespace smarttaxi {

MaskKind parse_mask_kind(std::string_view text) {
  if (text == "all") return MaskKind::all;
  if (text == "gym") return MaskKind::gym;
  if (text == "study") return MaskKind::study;
  throw Error(fmt::format("unknown action mask '{}': expected all, gym or study", text));
}

const char* mask_kind_name(MaskKind k) {
  switch (k) {
    case MaskKind::all: return "all";
    case MaskKind::gym: return "gym";
    case MaskKind::study: return "study";
  }
  return "all";
}

ModelKind parse_model_kind(std::string_view text) {
  if (text == "deterministic") return ModelKind::deterministic;
  if (text == "counts") return ModelKind::counts;
  throw Error(fmt::format("unknown model '{}': expected deterministic or counts", text));
}

const char* model_kind_name(ModelKind k) { return k == ModelKind::counts ? "counts" : "deterministic"; }

StartOrder parse_start_order(std::string_view text) {
  if (text == "env") return StartOrder::env;
  if (text == "shuffled") return StartOrder::shuffled;
  throw Error(fmt::format("unknown start order '{}': expected env or shuffled", text));
}

const char* start_order_name(StartOrder o) { return o == StartOrder::shuffled ? "shuffled" : "env"; }

void AgentConfig::validate() const {
  const AlgorithmInfo& info = find_algorithm(algo);
  alpha.validate("alpha", 0.0, 1.0, true);
  epsilon.validate("epsilon", 0.0, 1.0, false);
  if (!(gamma >= 0.0 && gamma <= 1.0)) throw Error(fmt::format("gamma must be in [0, 1], got {}", gamma));
  if (!(std::abs(initial_q) <= kMaxAbsInitialQ)) {
    throw Error(fmt::format("initial_q must be in [-10^6, 10^6], got {}", initial_q));
  }
  if (!(lambda >= 0.0 && lambda < 1.0)) throw Error(fmt::format("lambda must be in [0, 1), got {}", lambda));
  if (planning_steps < 0 || planning_steps > kMaxPlanningSteps) {
    throw Error(fmt::format("planning_steps must be in [0, 10^5], got {}", planning_steps));
  }
  if (!(kappa >= 0.0 && std::isfinite(kappa))) throw Error(fmt::format("kappa must be >= 0, got {}", kappa));
  if (!(priority_threshold >= 0.0 && std::isfinite(priority_threshold))) {
    throw Error(fmt::format("priority_threshold must be >= 0, got {}", priority_threshold));
  }
  if (!(tolerance >= 0.0 && std::isfinite(tolerance))) {
    throw Error(fmt::format("tolerance must be >= 0, got {}", tolerance));
  }
  for (const auto& [name, value] : params) {
    const ParamInfo* p = info.find_own(name);
    if (!p) throw Error(fmt::format("{} has no parameter '{}'", algo, name));
    if (!(value >= p->min && value <= p->max)) {
      throw Error(fmt::format("{} must be in {}, got {}", name, p->range, value));
    }
    if (p->whole && value != std::floor(value)) {
      throw Error(fmt::format("{} must be a whole number in {}, got {}", name, p->range, value));
    }
  }
}

void TrainConfig::validate() const {
  if (episodes < 1 || episodes > kMaxEpisodes) {
    throw Error(fmt::format("train.episodes must be in [1, 10^9], got {}", episodes));
  }
  if (step_cap < 0 || step_cap > kMaxEpisodeSteps) {
    throw Error(fmt::format("train.step_cap must be in [0, 10^6] (0 = the env's time limit alone), got {}", step_cap));
  }
}

}  // namespace smarttaxi
