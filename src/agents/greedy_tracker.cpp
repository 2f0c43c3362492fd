// Incremental exact-optimality check of a greedy policy (see greedy_tracker.hpp).
//
// What it keeps, as of the last check: the greedy action of every state (pi_), and per start
// its status (optimal, short of optimal, or dirty = to be rolled out again) with the states its
// greedy path consults, also as a bitset per state over the starts (passes_). A clean start's
// status stays true as long as no state on its path changes its greedy action, because the
// path and its return depend on those actions only. A check therefore recomputes the greedy
// action of the touched rows, marks dirty the starts whose path passes a state whose action
// changed, and answers: not optimal if a clean start is short; else it rolls out the dirty
// starts until one is short (the answer is then no) or none is left (yes). Dirty starts left
// over stay dirty for the next check.
#include "smarttaxi/agents/greedy_tracker.hpp"

#include <algorithm>
#include <bit>
#include <cmath>

#include "smarttaxi/agents/evaluate.hpp"
#include "smarttaxi/error.hpp"

namespace smarttaxi {

GreedyOptimalityTracker::GreedyOptimalityTracker(const TabularMdp& mdp, std::vector<double> v_star,
                                                 std::vector<std::uint32_t> starts, int max_steps)
    : mdp_(&mdp),
      v_star_(std::move(v_star)),
      starts_(std::move(starts)),
      equal_starts_(equal_start_probabilities(mdp)),
      max_steps_(max_steps),
      words_((starts_.size() + 63) / 64) {
  SMARTTAXI_CHECK(v_star_.size() == mdp.num_states);
  for (std::uint32_t s : starts_) SMARTTAXI_CHECK(s < mdp.num_states);
  pi_.assign(mdp.num_states, 0);
  passes_.assign(static_cast<std::size_t>(mdp.num_states) * words_, 0);
  status_.assign(starts_.size(), kDirty);
  ret_.assign(starts_.size(), 0.0);
  paths_.resize(starts_.size());
  dirty_.reserve(starts_.size());
  touched_mark_.assign(mdp.num_states, 0);
  touched_.reserve(mdp.num_states);
}

void GreedyOptimalityTracker::reset() {
  built_ = false;
  for (std::uint32_t s : touched_) touched_mark_[s] = 0;
  touched_.clear();
  off_path_ = 0;
  all_touched_ = false;
}

void GreedyOptimalityTracker::mark_dirty(std::uint32_t i) {
  if (status_[i] == kDirty) return;
  if (status_[i] == kShort) --short_;
  status_[i] = kDirty;
  dirty_.push_back(i);
}

namespace {
// Row s's greedy action: the agent's greedy byte where its table is given (in step), else the argmax.
std::uint32_t greedy_of(const QTable& q, const ActionMasks& exploit, const GreedyTable* table, std::uint32_t s) {
  return table != nullptr ? table->best(s) : q.argmax(s, exploit[s]);
}
}  // namespace

void GreedyOptimalityTracker::update_row(const QTable& q, const ActionMasks& exploit, const GreedyTable* table,
                                         std::uint32_t s) {
  const std::uint32_t a = greedy_of(q, exploit, table, s);
  if (a == pi_[s]) return;
  pi_[s] = a;
  const std::uint64_t* w = passes_.data() + static_cast<std::size_t>(s) * words_;
  for (std::size_t k = 0; k < words_; ++k) {
    for (std::uint64_t bits = w[k]; bits != 0; bits &= bits - 1) {
      mark_dirty(static_cast<std::uint32_t>(k * 64 + static_cast<std::size_t>(std::countr_zero(bits))));
    }
  }
}

void GreedyOptimalityTracker::roll_out(std::uint32_t i) {
  const std::size_t word = i / 64;
  const std::uint64_t bit = std::uint64_t{1} << (i % 64);
  std::vector<std::uint32_t>& path = paths_[i];
  for (std::uint32_t s : path) passes_[static_cast<std::size_t>(s) * words_ + word] &= ~bit;
  path.clear();
  // The rollout of is_exactly_optimal (the same LoopAwareRollout), recording each state it acts in once
  // (a state met again means the greedy path loops until the time limit: the start is short).
  const std::uint32_t s0 = starts_[i];
  const PolicyRollout r = rollout_.run(*mdp_, pi_, s0, max_steps_, [&](std::uint32_t s) { path.push_back(s); });
  const double ret = r.ret;
  const bool terminated = r.terminated;
  for (std::uint32_t p : path) passes_[static_cast<std::size_t>(p) * words_ + word] |= bit;
  status_[i] = terminated && ret == v_star_[s0] ? kOptimal : kShort;
  ret_[i] = ret;
  if (status_[i] == kShort) ++short_;
  ++rollouts_;
}

double GreedyOptimalityTracker::mean_return() const {
  SMARTTAXI_CHECK(built_ && dirty_.empty());
  // evaluate_deterministic's sum: the starts in state order, each weighted by its probability
  // (by 1 where all are equal: the plain mean).
  double sum = 0, w = 0;
  for (std::size_t i = 0; i < starts_.size(); ++i) {
    const double p = equal_starts_ ? 1.0 : mdp_->initial[starts_[i]];
    sum += p * ret_[i];
    w += p;
  }
  return w > 0 ? sum / w : 0.0;
}

bool GreedyOptimalityTracker::check_impl(const QTable& q, const ActionMasks& exploit, bool all,
                                         const GreedyTable* table) {
  const std::uint32_t S = mdp_->num_states;
  if (table != nullptr && !table->in_step_for(*mdp_)) table = nullptr;
  SMARTTAXI_CHECK(q.num_states() == S && q.num_actions() == mdp_->num_actions && exploit.size() == S);
  if (!built_) {
    // From scratch: every action, every start dirty, no path known.
    for (std::uint32_t s = 0; s < S; ++s) pi_[s] = greedy_of(q, exploit, table, s);
    std::fill(passes_.begin(), passes_.end(), 0);
    for (auto& p : paths_) p.clear();
    std::fill(status_.begin(), status_.end(), kDirty);
    dirty_.clear();
    for (std::uint32_t i = static_cast<std::uint32_t>(starts_.size()); i-- > 0;) dirty_.push_back(i);
    short_ = 0;
    built_ = true;
  } else if (all_touched_) {
    for (std::uint32_t s = 0; s < S; ++s) update_row(q, exploit, table, s);
  } else {
    if (!all && short_ > 0 && status_[witness_] == kShort) {
      // A clean start known to fall short answers no as long as no state on its path changed
      // its greedy action: only the touched rows on its path are looked at now; the others
      // stay touched (their pi_ may be stale, and so the statuses of the starts through them)
      // until the witness's path changes, when all of them are.
      // The rows before touched_[off_path_] were looked at by an earlier check of this witness.
      const std::size_t word = witness_ / 64;
      const std::uint64_t bit = std::uint64_t{1} << (witness_ % 64);
      std::size_t kept = off_path_;
      for (std::size_t k = off_path_; k < touched_.size(); ++k) {
        const std::uint32_t s = touched_[k];
        if ((passes_[static_cast<std::size_t>(s) * words_ + word] & bit) != 0) {
          touched_mark_[s] = 0;
          update_row(q, exploit, table, s);
        } else {
          touched_[kept++] = s;
        }
      }
      touched_.resize(kept);
      off_path_ = kept;
      if (status_[witness_] == kShort) return false;
    }
    for (std::uint32_t s : touched_) update_row(q, exploit, table, s);
  }
  for (std::uint32_t s : touched_) touched_mark_[s] = 0;
  touched_.clear();
  off_path_ = 0;
  all_touched_ = false;
  // Every row is up to date here: any start still short may be the next witness.
  if (short_ > 0 && !all) return keep_witness();
  while (!dirty_.empty()) {
    const std::uint32_t i = dirty_.back();
    dirty_.pop_back();
    roll_out(i);
    if (short_ > 0 && !all) return keep_witness();
  }
  if (short_ > 0) keep_witness();
  return short_ == 0;
}

bool GreedyOptimalityTracker::keep_witness() {
  if (status_[witness_] != kShort) {
    witness_ = static_cast<std::uint32_t>(std::find(status_.begin(), status_.end(), kShort) - status_.begin());
    SMARTTAXI_CHECK(witness_ < status_.size());
  }
  return false;
}

}  // namespace smarttaxi
