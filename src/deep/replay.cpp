#include "smarttaxi/deep/replay.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

#include <fmt/format.h>

#include "smarttaxi/error.hpp"

namespace smarttaxi {

NStepReplay::NStepReplay(const ReplayOptions& options) : o_(options) {
  if (o_.capacity == 0) throw Error("replay: the capacity must be at least 1");
  if (o_.n_step < 1 || o_.n_step > 64) throw Error(fmt::format("replay: n_step {} is outside [1, 64]", o_.n_step));
  if (o_.num_envs == 0) throw Error("replay: it needs at least one env");
  if (!(o_.priority_alpha >= 0 && o_.priority_alpha <= 1) || !(o_.priority_beta >= 0 && o_.priority_beta <= 1)) {
    throw Error("replay: the priority exponents alpha and beta must lie in [0, 1]");
  }
  set_gamma(o_.gamma);
  obs_.resize(o_.capacity);
  next_.resize(o_.capacity);
  ret_.resize(o_.capacity);
  action_.resize(o_.capacity);
  steps_.resize(o_.capacity);
  flags_.resize(o_.capacity);
  window_.assign(o_.num_envs, std::vector<Pending>(o_.n_step));
  window_start_.assign(o_.num_envs, 0);
  window_len_.assign(o_.num_envs, 0);
  if (o_.prioritized) {
    tree_leaves_ = 1;
    while (tree_leaves_ < o_.capacity) tree_leaves_ *= 2;
    tree_.assign(2 * static_cast<std::size_t>(tree_leaves_), 0.0);
  }
}

void NStepReplay::store(std::uint32_t s, std::uint32_t a, double ret, std::uint32_t next, std::uint32_t steps,
                        std::uint8_t flags) {
  const std::uint32_t row = head_;
  obs_[row] = s;
  action_[row] = static_cast<std::uint8_t>(a);
  ret_[row] = static_cast<float>(ret);
  next_[row] = next;
  steps_[row] = static_cast<std::uint8_t>(steps);
  flags_[row] = flags;
  if (o_.prioritized) set_priority(row, max_priority_);  // new transitions: the largest priority seen
  head_ = head_ + 1 == o_.capacity ? 0 : head_ + 1;
  size_ = std::min(size_ + 1, o_.capacity);
  ++added_;
}

// The oldest pending step of `env` becomes a transition to `next` over all the window's steps.
void NStepReplay::flush_oldest(std::uint32_t env, std::uint32_t next, std::uint8_t flags) {
  std::vector<Pending>& w = window_[env];
  const std::uint32_t len = window_len_[env];
  std::uint32_t& start = window_start_[env];
  double ret = 0;
  for (std::uint32_t k = 0; k < len; ++k) ret += discount_[k] * w[(start + k) % o_.n_step].r;
  store(w[start].s, w[start].a, ret, next, len, flags);
  start = (start + 1) % o_.n_step;
  --window_len_[env];
}

void NStepReplay::add(std::uint32_t env, std::uint32_t s, std::uint32_t a, double r, std::uint32_t s2, bool terminated,
                      bool truncated) {
  if (env >= o_.num_envs) throw InternalError(fmt::format("replay: env {} of {}", env, o_.num_envs));
  std::vector<Pending>& w = window_[env];
  w[(window_start_[env] + window_len_[env]) % o_.n_step] = Pending{s, a, r};
  ++window_len_[env];
  if (terminated || truncated) {
    // The episode's end: every pending step's return stops here.
    const std::uint8_t flags = terminated ? kTerminated : kTruncated;
    while (window_len_[env] > 0) flush_oldest(env, s2, flags);
    window_start_[env] = 0;
  } else if (window_len_[env] == o_.n_step) {
    flush_oldest(env, s2, 0);
  }
}

void NStepReplay::set_priority(std::uint32_t row, double p) {
  std::size_t i = tree_leaves_ + row;
  const double delta = p - tree_[i];
  for (; i >= 1; i /= 2) tree_[i] += delta;
}

void NStepReplay::sample(std::uint32_t n, FastRng& rng, ReplayBatch& out) const {
  if (size_ == 0) throw InternalError("replay: sample from an empty memory");
  out.rows.resize(n);
  out.weights.resize(n);
  if (!o_.prioritized) {
    for (std::uint32_t k = 0; k < n; ++k) out.rows[k] = rng.below(size_);
    std::fill(out.weights.begin(), out.weights.end(), 1.0f);
    return;
  }
  const double total = tree_[1];
  const double slice = total / n;
  double max_w = 0;
  for (std::uint32_t k = 0; k < n; ++k) {
    double u = (k + rng.uniform()) * slice;
    std::size_t i = 1;
    while (i < tree_leaves_) {
      const double left = tree_[2 * i];
      if (u < left) {
        i = 2 * i;
      } else {
        u -= left;
        i = 2 * i + 1;
      }
    }
    // Rounding may walk past the last filled row (a zero leaf): take the last one.
    const auto row = static_cast<std::uint32_t>(std::min<std::size_t>(i - tree_leaves_, size_ - 1));
    out.rows[k] = row;
    const double p = tree_[tree_leaves_ + row] / total;
    const double wt = std::pow(static_cast<double>(size_) * p, -o_.priority_beta);
    out.weights[k] = static_cast<float>(wt);
    max_w = std::max(max_w, wt);
  }
  for (float& x : out.weights) x = static_cast<float>(x / max_w);
}

void NStepReplay::update_priorities(std::span<const std::uint32_t> rows, std::span<const float> td_errors) {
  if (!o_.prioritized) return;
  for (std::size_t k = 0; k < rows.size(); ++k) {
    const double p = std::pow(std::abs(static_cast<double>(td_errors[k])) + o_.priority_eps, o_.priority_alpha);
    set_priority(rows[k], p);
    max_priority_ = std::max(max_priority_, p);
  }
}

void NStepReplay::save_state(ByteWriter& w) const {
  w.put(o_.capacity);
  w.put(o_.n_step);
  w.put(o_.num_envs);
  w.put(static_cast<std::uint8_t>(o_.prioritized));
  w.put(size_);
  w.put(head_);
  w.put(added_);
  w.put_vector(obs_);
  w.put_vector(next_);
  w.put_vector(ret_);
  w.put_vector(action_);
  w.put_vector(steps_);
  w.put_vector(flags_);
  for (std::uint32_t e = 0; e < o_.num_envs; ++e) {
    w.put(window_start_[e]);
    w.put(window_len_[e]);
    for (const Pending& p : window_[e]) {
      w.put(p.s);
      w.put(p.a);
      w.put(p.r);
    }
  }
  if (o_.prioritized) {
    w.put_vector(tree_);
    w.put(max_priority_);
  }
}

void NStepReplay::set_gamma(double gamma) {
  o_.gamma = gamma;
  discount_.resize(o_.n_step + 1);
  discount_[0] = 1.0;
  for (std::uint32_t k = 1; k <= o_.n_step; ++k) discount_[k] = discount_[k - 1] * o_.gamma;
}

void NStepReplay::load_state(ByteReader& r, std::uint32_t num_observations, std::uint32_t num_actions) {
  const auto bad = [&](const char* what) { return Error(fmt::format("{} is corrupt (replay memory: {})", r.what(), what)); };
  if (r.get<std::uint32_t>() != o_.capacity || r.get<std::uint32_t>() != o_.n_step ||
      r.get<std::uint32_t>() != o_.num_envs || r.get<std::uint8_t>() != static_cast<std::uint8_t>(o_.prioritized)) {
    throw bad("stored with other options");
  }
  size_ = r.get<std::uint32_t>();
  head_ = r.get<std::uint32_t>();
  added_ = r.get<std::uint64_t>();
  // Until the ring is full the next row is the first empty one (the rows past size are unread).
  if (size_ > o_.capacity || head_ >= o_.capacity || added_ < size_ || (size_ < o_.capacity && head_ != size_)) {
    throw bad("size");
  }
  obs_ = r.get_vector<std::uint32_t>(o_.capacity);
  next_ = r.get_vector<std::uint32_t>(o_.capacity);
  ret_ = r.get_vector<float>(o_.capacity);
  action_ = r.get_vector<std::uint8_t>(o_.capacity);
  steps_ = r.get_vector<std::uint8_t>(o_.capacity);
  flags_ = r.get_vector<std::uint8_t>(o_.capacity);
  for (std::uint32_t row = 0; row < size_; ++row) {
    if (steps_[row] < 1 || steps_[row] > o_.n_step || flags_[row] > kTruncated || !std::isfinite(ret_[row])) {
      throw bad("a transition");
    }
    if (obs_[row] >= num_observations || next_[row] >= num_observations || action_[row] >= num_actions) {
      throw bad("a transition out of range");
    }
  }
  for (std::uint32_t e = 0; e < o_.num_envs; ++e) {
    window_start_[e] = r.get<std::uint32_t>();
    window_len_[e] = r.get<std::uint32_t>();
    if (window_start_[e] >= o_.n_step || window_len_[e] >= o_.n_step) throw bad("a window");
    for (Pending& p : window_[e]) {
      p.s = r.get<std::uint32_t>();
      p.a = r.get<std::uint32_t>();
      p.r = r.get<double>();
      // Its return is stored as a float: n such rewards (discount <= 1) must stay in its range.
      if (!(std::abs(p.r) <= static_cast<double>(std::numeric_limits<float>::max()) / o_.n_step)) throw bad("a window");
    }
    // The pending steps (the others are stale slots, overwritten before they are read).
    for (std::uint32_t k = 0; k < window_len_[e]; ++k) {
      const Pending& p = window_[e][(window_start_[e] + k) % o_.n_step];
      if (p.s >= num_observations || p.a >= num_actions) throw bad("a pending step out of range");
    }
  }
  if (o_.prioritized) {
    tree_ = r.get_vector<double>(tree_.size());
    max_priority_ = r.get<double>();
    // Priorities are 1 (new rows) or (|TD error| + eps)^alpha of a float TD error, and the
    // largest seen starts at 1: so it lies in [1, float max], and each filled row's priority in
    // [eps^alpha, largest] (halved and doubled: room for the rounding of the tree's updates).
    bool ok = max_priority_ >= 1 && max_priority_ <= std::numeric_limits<float>::max();
    for (double x : tree_) ok = ok && std::isfinite(x) && x >= 0;
    // Sampling walks the tree by its inner sums and weighs a row by its leaf over the root: a
    // filled row needs a leaf in that range, an empty one a zero leaf (else it could be drawn),
    // and each inner node the sum of its children (up to the rounding its delta updates add).
    const double smallest = std::pow(o_.priority_eps, o_.priority_alpha);
    for (std::uint32_t row = 0; ok && row < tree_leaves_; ++row) {
      const double leaf = tree_[tree_leaves_ + row];
      ok = row < size_ ? leaf >= 0.5 * smallest && leaf <= 2 * max_priority_ : leaf == 0;
    }
    const double tolerance = 1e-6 * tree_[1];
    for (std::size_t i = 1; ok && i < tree_leaves_; ++i) ok = std::abs(tree_[i] - (tree_[2 * i] + tree_[2 * i + 1])) <= tolerance;
    if (!ok) throw bad("priorities");
  }
}

}  // namespace smarttaxi
