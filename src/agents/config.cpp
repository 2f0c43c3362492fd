#include "smarttaxi/agents/config.hpp"

#include <array>
#include <cmath>

#include <fmt/format.h>

#include "smarttaxi/error.hpp"

namespace smarttaxi {

namespace {

constexpr std::array<const char*, kNumAlgos> kAlgoNames = {
    "sarsa", "expected-sarsa", "q-learning", "double-q", "dyna-q", "prioritized-sweeping",
    "random", "shortest-path", "value-iteration", "policy-iteration"};

}  // namespace

Algo parse_algo(std::string_view text) {
  for (int i = 0; i < kNumAlgos; ++i) {
    if (text == kAlgoNames[static_cast<std::size_t>(i)]) return static_cast<Algo>(i);
  }
  throw Error(fmt::format("unknown algorithm '{}': expected one of {}", text, algo_names()));
}

const char* algo_name(Algo a) { return kAlgoNames[static_cast<std::size_t>(a)]; }

namespace {

// The names of the algorithms `keep` accepts, comma separated, in enum order.
template <class Keep>
std::string joined_algo_names(Keep keep) {
  std::string s;
  for (int i = 0; i < kNumAlgos; ++i) {
    if (!keep(static_cast<Algo>(i))) continue;
    if (!s.empty()) s += ", ";
    s += kAlgoNames[static_cast<std::size_t>(i)];
  }
  return s;
}

}  // namespace

std::string algo_names() {
  return joined_algo_names([](Algo) { return true; });
}

std::string learning_algo_names() { return joined_algo_names(is_learning_algo); }

bool is_learning_algo(Algo a) {
  return a != Algo::shortest_path && a != Algo::value_iteration && a != Algo::policy_iteration;
}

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
  if (static_cast<int>(algo) >= kNumAlgos) throw Error("unknown algorithm id");
  alpha.validate("alpha", 0.0, 1.0, true);
  epsilon.validate("epsilon", 0.0, 1.0, false);
  if (!(gamma >= 0.0 && gamma <= 1.0)) throw Error(fmt::format("gamma must be in [0, 1], got {}", gamma));
  if (!std::isfinite(initial_q)) throw Error(fmt::format("initial_q must be finite, got {}", initial_q));
  if (!(lambda >= 0.0 && lambda < 1.0)) throw Error(fmt::format("lambda must be in [0, 1), got {}", lambda));
  if (planning_steps < 0) throw Error(fmt::format("planning_steps must be >= 0, got {}", planning_steps));
  if (!(kappa >= 0.0 && std::isfinite(kappa))) throw Error(fmt::format("kappa must be >= 0, got {}", kappa));
  if (!(priority_threshold >= 0.0 && std::isfinite(priority_threshold))) {
    throw Error(fmt::format("priority_threshold must be >= 0, got {}", priority_threshold));
  }
  if (!(tolerance >= 0.0 && std::isfinite(tolerance))) {
    throw Error(fmt::format("tolerance must be >= 0, got {}", tolerance));
  }
}

void TrainConfig::validate() const {
  if (episodes < 1) throw Error(fmt::format("train.episodes must be >= 1, got {}", episodes));
  if (max_steps < 0) throw Error(fmt::format("train.max_steps must be >= 0 (0 = the env's limit), got {}", max_steps));
}

}  // namespace smarttaxi
