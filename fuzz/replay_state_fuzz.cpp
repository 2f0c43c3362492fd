// Fuzz target: the DQN agents' replay memory as a checkpoint stores it (NStepReplay::load_state,
// the part of a deep checkpoint that is our own format; the networks after it are libtorch's
// archive). The input is a saved replay state: its first 13 bytes (capacity, n_step, envs,
// prioritized) choose the memory it is loaded into, capped so one input stays small. An accepted
// state must
// - save back to exactly the bytes it was read from;
// - sample rows below its size with importance weights in [0, 1] (a weight far below the
//   largest may round to 0 as a float), before and after new
//   priorities;
// - take new steps on every env and store only transitions in range (steps in [1, n], the
//   observations and actions given).
// Built without libtorch (replay.cpp is torch-free), as the deep library cannot be under clang 14.
#include <cmath>
#include <cstring>
#include <string>
#include <vector>

#include "fuzz_common.hpp"
#include "smarttaxi/deep/replay.hpp"

namespace {

using namespace smarttaxi;

constexpr std::uint32_t kObservations = 500;  // Taxi-v3's, as the DQN agent passes them
constexpr std::uint32_t kActions = 6;

template <class T>
T peek(std::string_view bytes, std::size_t at) {
  T v{};
  if (at + sizeof v <= bytes.size()) std::memcpy(&v, bytes.data() + at, sizeof v);
  return v;
}

void check_batch(const NStepReplay& m, const ReplayBatch& b, std::uint32_t n) {
  fuzz::require(b.rows.size() == n && b.weights.size() == n, "a batch of the size asked for");
  for (std::uint32_t k = 0; k < n; ++k) {
    fuzz::require(b.rows[k] < m.size(), "a sampled row below the memory's size");
    fuzz::require(std::isfinite(b.weights[k]) && b.weights[k] >= 0 && b.weights[k] <= 1, "a weight in [0, 1]");
    const std::uint32_t row = b.rows[k];
    fuzz::require(m.obs(row) < kObservations && m.next(row) < kObservations && m.action(row) < kActions,
                  "a sampled transition in range");
    fuzz::require(m.steps(row) >= 1 && m.steps(row) <= m.options().n_step, "a step count in [1, n]");
    fuzz::require(std::isfinite(m.ret(row)) && std::isfinite(m.discount(row)), "a finite return and discount");
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view bytes = fuzz::as_text(data, size);
  ReplayOptions o;
  o.capacity = peek<std::uint32_t>(bytes, 0);
  o.n_step = peek<std::uint32_t>(bytes, 4);
  o.num_envs = peek<std::uint32_t>(bytes, 8);
  o.prioritized = peek<std::uint8_t>(bytes, 12) != 0;
  o.gamma = 0.9;
  if (o.capacity == 0 || o.capacity > 4096 || o.n_step < 1 || o.n_step > 64 || o.num_envs == 0 || o.num_envs > 8) {
    return 0;
  }
  NStepReplay m(o);
  try {
    ByteReader r(bytes, "replay state");
    m.load_state(r, kObservations, kActions);
  } catch (const Error& e) {
    fuzz::check_message(e);
    return 0;
  }
  ByteWriter w;
  m.save_state(w);
  fuzz::require(w.bytes().size() <= bytes.size() && bytes.substr(0, w.bytes().size()) == w.bytes(),
                "an accepted state saves back to the bytes it was read from");

  FastRng rng(7);
  ReplayBatch b;
  constexpr std::uint32_t kBatch = 32;
  if (m.size() > 0) {
    m.sample(kBatch, rng, b);
    check_batch(m, b, kBatch);
    std::vector<float> td(kBatch);
    for (std::uint32_t k = 0; k < kBatch; ++k) td[k] = static_cast<float>(k) - 10.5f;
    m.update_priorities(b.rows, td);
    m.sample(kBatch, rng, b);
    check_batch(m, b, kBatch);
  }
  // New steps on every env, the last one ending its episode: every pending window completes.
  const std::uint64_t before = m.added();
  for (std::uint32_t e = 0; e < o.num_envs; ++e) {
    for (std::uint32_t t = 0; t < o.n_step + 1; ++t) {
      const bool last = t == o.n_step;
      m.add(e, (e * 7 + t) % kObservations, t % kActions, -1.0, (e * 7 + t + 1) % kObservations, last && e % 2 == 0,
            last && e % 2 == 1);
    }
  }
  // Each new step completes one transition, and so does each step pending when it was loaded
  // (a counter, so the difference wraps as the counter does).
  fuzz::require(m.size() > 0 && m.size() <= o.capacity && m.added() - before >= o.num_envs * (o.n_step + 1ULL),
                "every new step is stored");
  m.sample(kBatch, rng, b);
  check_batch(m, b, kBatch);
  return 0;
}
