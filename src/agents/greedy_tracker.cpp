// Incremental exact-optimality check of a greedy policy (see greedy_tracker.hpp).
//
// What it keeps, as of the last check: the greedy action of every state (pi_), and per start
// its status (optimal, short of optimal, or dirty = to be rolled out again) with the states its
// greedy path consults, also indexed by state (passes_: the starts whose path passes it). A clean start's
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

void PathIndex::init(std::uint32_t states, std::uint32_t starts, Layout layout) {
  words_ = (static_cast<std::size_t>(starts) + 63) / 64;
  lists_ = layout == Layout::lists ||
           (layout == Layout::automatic && static_cast<double>(states) * static_cast<double>(words_) * 8.0 >
                                               static_cast<double>(kMaxBitmapBytes));
  bits_.clear();
  entries_.clear();
  generation_.clear();
  if (lists_) {
    entries_.resize(states);
    generation_.assign(starts, 0);
  } else {
    bits_.assign(static_cast<std::size_t>(states) * words_, 0);
  }
  total_ = live_ = 0;
}

void PathIndex::clear() {
  if (!lists_) {
    std::fill(bits_.begin(), bits_.end(), 0);
    return;
  }
  for (auto& list : entries_) std::vector<std::uint64_t>().swap(list);
  std::fill(generation_.begin(), generation_.end(), 0);
  total_ = live_ = 0;
}

void PathIndex::remove(std::uint32_t i, const std::vector<std::uint32_t>& path) {
  if (!lists_) {
    const std::size_t word = i / 64;
    const std::uint64_t bit = std::uint64_t{1} << (i % 64);
    for (std::uint32_t s : path) bits_[static_cast<std::size_t>(s) * words_ + word] &= ~bit;
    return;
  }
  ++generation_[i];  // the old path's entries are stale now
  live_ -= path.size();
}

void PathIndex::add(std::uint32_t i, const std::vector<std::uint32_t>& path) {
  if (!lists_) {
    const std::size_t word = i / 64;
    const std::uint64_t bit = std::uint64_t{1} << (i % 64);
    for (std::uint32_t s : path) bits_[static_cast<std::size_t>(s) * words_ + word] |= bit;
    return;
  }
  const std::uint64_t e = i | static_cast<std::uint64_t>(generation_[i]) << 32;
  for (std::uint32_t s : path) entries_[s].push_back(e);
  total_ += path.size();
  live_ += path.size();
  if (total_ > 2 * live_ + entries_.size()) compact_all();
}

void PathIndex::compact_all() {
  for (std::uint32_t s = 0; s < entries_.size(); ++s) for_each(s, [](std::uint32_t) {});
}

GreedyOptimalityTracker::GreedyOptimalityTracker(const TabularMdp& mdp, std::vector<double> v_star,
                                                 std::vector<std::uint32_t> starts, int max_steps,
                                                 PathIndex::Layout layout)
    : mdp_(&mdp),
      v_star_(std::move(v_star)),
      starts_(std::move(starts)),
      equal_starts_(equal_start_probabilities(mdp)),
      max_steps_(max_steps) {
  SMARTTAXI_CHECK(v_star_.size() == mdp.num_states);
  for (std::uint32_t s : starts_) SMARTTAXI_CHECK(s < mdp.num_states);
  pi_.assign(mdp.num_states, 0);
  passes_.init(mdp.num_states, static_cast<std::uint32_t>(starts_.size()), layout);
  on_path_.assign(mdp.num_states, 0);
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
  passes_.for_each(s, [&](std::uint32_t i) { mark_dirty(i); });
}

void GreedyOptimalityTracker::roll_out(std::uint32_t i) {
  std::vector<std::uint32_t>& path = paths_[i];
  passes_.remove(i, path);
  path.clear();
  // The rollout of is_exactly_optimal (the same LoopAwareRollout), recording each state it acts in once
  // (a state met again means the greedy path loops until the time limit: the start is short).
  const std::uint32_t s0 = starts_[i];
  const PolicyRollout r = rollout_.run(*mdp_, pi_, s0, max_steps_, [&](std::uint32_t s) { path.push_back(s); });
  const double ret = r.ret;
  passes_.add(i, path);
  status_[i] = ret == v_star_[s0] ? kOptimal : kShort;  // as is_exactly_optimal: the return counts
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

bool GreedyOptimalityTracker::check_impl(const QTable& q, const ActionMasks& exploit_in, bool all,
                                         const GreedyTable* table) {
  const std::uint32_t S = mdp_->num_states;
  // Empty masks are every action (Learner::exploit_masks of an agent that keeps none: an agent
  // written as docs/adding-an-algorithm.md shows failed this check's size test).
  if (exploit_in.empty() && all_actions_.size() != S) all_actions_ = resolve_masks({}, S, mdp_->num_actions);
  const ActionMasks& exploit = exploit_in.empty() ? all_actions_ : exploit_in;
  if (table != nullptr && !table->in_step_for(*mdp_)) table = nullptr;
  SMARTTAXI_CHECK(q.num_states() == S && q.num_actions() == mdp_->num_actions && exploit.size() == S);
  if (!built_) {
    // From scratch: every action, every start dirty, no path known.
    for (std::uint32_t s = 0; s < S; ++s) pi_[s] = greedy_of(q, exploit, table, s);
    passes_.clear();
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
      if (++path_stamp_ == 0) {  // wrapped: no state may look on this path
        std::fill(on_path_.begin(), on_path_.end(), 0);
        path_stamp_ = 1;
      }
      for (std::uint32_t s : paths_[witness_]) on_path_[s] = path_stamp_;
      std::size_t kept = off_path_;
      for (std::size_t k = off_path_; k < touched_.size(); ++k) {
        const std::uint32_t s = touched_[k];
        if (on_path_[s] == path_stamp_) {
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
