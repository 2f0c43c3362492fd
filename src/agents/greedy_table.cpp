#include "smarttaxi/agents/greedy_table.hpp"

#include <algorithm>
#include <memory>
#include <mutex>

namespace smarttaxi {

bool GreedyTable::fits(const TabularMdp& m) {
  if (!m.one_outcome_each || m.num_states == 0 || m.num_states > 65536 || m.num_actions == 0 || m.num_actions > 8) {
    return false;
  }
  std::vector<double> seen;
  for (const Outcome& o : m.outcomes) {
    if (std::find(seen.begin(), seen.end(), o.reward) != seen.end()) continue;
    if (seen.size() == 64) return false;
    seen.push_back(o.reward);
  }
  return true;
}

namespace {

// The last table built in this process, with the exploit masks it was built for: the runs of a
// batch share their table (the run config's model cache) and mostly their masks, and a copy of
// the built table costs less than building it again (2 % of a sweep's time). A table's id is
// never reused, so an id and masks equal to the template's are the same table.
struct Built {
  std::shared_ptr<const GreedyTable> table;
  ActionMasks exploit;
};
std::mutex g_built_mu;
Built g_built;

}  // namespace

GreedyTable* GreedyTable::make_ready(const TabularMdp& m, const ActionMasks& exploit, const QTable& q) {
  if (table_id_ != m.id.value()) {
    synced_ = false;
    table_id_ = 0;
    if (q.num_states() != m.num_states || q.num_actions() != m.num_actions || exploit.size() != m.num_states) {
      return nullptr;
    }
    std::shared_ptr<const GreedyTable> built;
    {
      std::lock_guard lock(g_built_mu);
      if (g_built.table && g_built.table->table_id_ == m.id.value() && g_built.exploit == exploit) built = g_built.table;
    }
    if (built) {
      *this = *built;  // its greedy bytes are resynced below
    } else {
      if (!fits(m)) return nullptr;
      build(m, exploit);
      table_id_ = m.id.value();
      auto copy = std::make_shared<GreedyTable>(*this);
      std::lock_guard lock(g_built_mu);
      g_built = {std::move(copy), exploit};
    }
    synced_ = false;
  }
  if (!synced_) resync(q);
  return this;
}

void GreedyTable::build(const TabularMdp& m, const ActionMasks& exploit) {
  num_states_ = m.num_states;
  num_actions_ = m.num_actions;
  const std::size_t n = static_cast<std::size_t>(num_states_) * num_actions_;
  entries_.assign(n, GreedyEntry{0, action_byte(0), 0});
  rewards_.clear();
  pred_begin_.assign(num_states_ + 1, 0);
  for (std::size_t k = 0; k < n; ++k) {
    const Outcome& o = m.outcomes[k];
    auto it = std::find(rewards_.begin(), rewards_.end(), o.reward);
    if (it == rewards_.end()) it = rewards_.insert(rewards_.end(), o.reward);
    const auto r = static_cast<std::uint8_t>(it - rewards_.begin());
    const unsigned flags = (o.terminated ? 0x80U : 0U) | (o.reward == -10.0 ? 0x40U : 0U);
    entries_[k] = {static_cast<std::uint16_t>(o.next), action_byte(0), static_cast<std::uint8_t>(r | flags)};
    ++pred_begin_[o.next + 1];
  }
  // Predecessors of each state, as a CSR list by next state.
  for (std::uint32_t s = 0; s < num_states_; ++s) pred_begin_[s + 1] += pred_begin_[s];
  preds_.assign(n, 0);
  std::vector<std::uint32_t> fill(pred_begin_.begin(), pred_begin_.end() - 1);
  for (std::size_t k = 0; k < n; ++k) preds_[fill[m.outcomes[k].next]++] = static_cast<std::uint32_t>(k);
  states_.assign(num_states_, GreedyStateInfo{0.0, action_byte(0), action_byte(0), 0});
  for (std::uint32_t s = 0; s < num_states_; ++s) states_[s].exploit = exploit[s];
}

void GreedyTable::resync(const QTable& q) {
  const View v = view();
  for (std::uint32_t s = 0; s < num_states_; ++s) v.rescan(s, q.row(s));
  for (GreedyEntry& e : entries_) e.greedy_action = states_[e.next].best;
  synced_ = true;
}

}  // namespace smarttaxi
