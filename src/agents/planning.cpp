// Value iteration and policy iteration on a TabularMdp (Sutton & Barto 2018, §4.3–4.4).
#include "smarttaxi/agents/planning.hpp"

#include <algorithm>
#include <cmath>

#include <fmt/format.h>

#include "smarttaxi/error.hpp"

namespace smarttaxi {

namespace {

void check_gamma(double gamma) {
  if (!(gamma >= 0.0 && gamma <= 1.0)) throw Error(fmt::format("gamma must be in [0, 1], got {}", gamma));
}

// Q(s,a) from V for one pair.
inline double backup(const TabularMdp& m, std::uint32_t k, const std::vector<double>& v, double gamma) {
  double x = 0;
  for (std::uint32_t i = m.begin[k]; i < m.begin[k + 1]; ++i) {
    const Outcome& o = m.outcomes[i];
    x += o.prob * (o.terminated ? o.reward : o.reward + gamma * v[o.next]);
  }
  return x;
}

void finish(const TabularMdp& m, PlanningResult& r, double gamma, double tie_tol) {
  r.q = q_from_v(m, r.v, gamma);
  const std::uint32_t S = m.num_states;
  const std::uint32_t A = m.num_actions;
  r.policy.assign(S, 0);
  r.optimal_actions.assign(S, 0);
  for (std::uint32_t s = 0; s < S; ++s) {
    const double* q = r.q.row(s);
    const double best = *std::max_element(q, q + A);
    bool first = true;
    for (std::uint32_t a = 0; a < A; ++a) {
      if (q[a] >= best - tie_tol) {
        r.optimal_actions[s] = static_cast<std::uint8_t>(r.optimal_actions[s] | (1U << a));
        if (first) r.policy[s] = a;
        first = false;
      }
    }
  }
}

}  // namespace

bool is_deterministic(const TabularMdp& mdp) {
  for (std::size_t k = 0; k + 1 < mdp.begin.size(); ++k) {
    if (mdp.begin[k + 1] - mdp.begin[k] != 1) return false;
  }
  return true;
}

QTable q_from_v(const TabularMdp& mdp, const std::vector<double>& v, double gamma) {
  SMARTTAXI_CHECK(v.size() == mdp.num_states);
  QTable q(mdp.num_states, mdp.num_actions);
  for (std::uint32_t k = 0; k < mdp.num_states * mdp.num_actions; ++k) q.values()[k] = backup(mdp, k, v, gamma);
  return q;
}

PlanningResult value_iteration(const TabularMdp& mdp, const ValueIterationOptions& o) {
  check_gamma(o.gamma);
  if (!(o.tolerance >= 0)) throw Error("value iteration tolerance must be >= 0");
  if (o.horizon < 0) throw Error("value iteration horizon must be >= 0");
  const std::uint32_t S = mdp.num_states;
  const std::uint32_t A = mdp.num_actions;
  PlanningResult r;
  r.v.assign(S, 0.0);
  std::vector<double> next(S);
  const int limit = o.horizon > 0 ? o.horizon : o.max_iterations;
  for (int it = 0; it < limit; ++it) {
    double delta = 0;
    for (std::uint32_t s = 0; s < S; ++s) {
      double best = backup(mdp, s * A, r.v, o.gamma);
      for (std::uint32_t a = 1; a < A; ++a) best = std::max(best, backup(mdp, s * A + a, r.v, o.gamma));
      delta = std::max(delta, std::fabs(best - r.v[s]));
      next[s] = best;
    }
    r.v.swap(next);
    r.iterations = it + 1;
    r.residual = delta;
    if (o.horizon == 0 && delta <= o.tolerance) {
      r.converged = true;
      break;
    }
  }
  if (o.horizon > 0) r.converged = true;
  finish(mdp, r, o.gamma, o.tie_tolerance);
  return r;
}

PlanningResult policy_iteration(const TabularMdp& mdp, const PolicyIterationOptions& o) {
  check_gamma(o.gamma);
  const std::uint32_t S = mdp.num_states;
  const std::uint32_t A = mdp.num_actions;
  PlanningResult r;
  r.v.assign(S, 0.0);
  Policy pi(S, 0);
  std::vector<double> next(S);
  for (int round = 0; round < o.max_rounds; ++round) {
    // Policy evaluation (S&B §4.1), synchronous sweeps from the previous values.
    for (int sweep = 0; sweep < o.max_eval_sweeps; ++sweep) {
      double delta = 0;
      for (std::uint32_t s = 0; s < S; ++s) {
        next[s] = backup(mdp, s * A + pi[s], r.v, o.gamma);
        delta = std::max(delta, std::fabs(next[s] - r.v[s]));
      }
      r.v.swap(next);
      r.residual = delta;
      if (delta <= o.tolerance) break;
    }
    // Policy improvement (S&B §4.2): keep the current action unless another is clearly better.
    bool stable = true;
    for (std::uint32_t s = 0; s < S; ++s) {
      double best = backup(mdp, s * A + pi[s], r.v, o.gamma);
      std::uint32_t best_a = pi[s];
      for (std::uint32_t a = 0; a < A; ++a) {
        const double x = backup(mdp, s * A + a, r.v, o.gamma);
        if (x > best + o.tie_tolerance) {
          best = x;
          best_a = a;
        }
      }
      if (best_a != pi[s]) {
        pi[s] = best_a;
        stable = false;
      }
    }
    r.iterations = round + 1;
    if (stable && r.residual <= o.tolerance) {
      r.converged = true;
      break;
    }
  }
  finish(mdp, r, o.gamma, o.tie_tolerance);
  return r;
}

}  // namespace smarttaxi
