// Value iteration on big worlds: in place, red-black over the taxi's cells, transitions on the fly.
//
// Why red-black: a move takes the taxi to a 4-neighbour cell or leaves it where it is, and Pickup
// and Dropoff keep it in its cell. Colour the cells like a chessboard, (row + col) % 2: while the
// cells of one colour are updated, every value they read is either in their own cell's block
// (updated by the one thread that owns the block, in increasing state order) or in a cell of the
// other colour (not written in this phase). So the sweep is a Gauss-Seidel sweep whose result
// does not depend on how many threads share a phase or in which order they take the blocks.
#include "smarttaxi/world_vi.hpp"

#include <algorithm>
#include <array>
#include <atomic>
#include <cmath>
#include <limits>
#include <thread>
#include <type_traits>

#include <fmt/format.h>

#include "smarttaxi/error.hpp"

namespace smarttaxi {

namespace {

struct WorldDigits {
  int K = 1;
  int N = 0;
  int L = 0;
  std::uint32_t B = 0;
  std::array<std::uint32_t, kMaxPassengers> loc_weight{};  // weight of passenger i's location digit
};

WorldDigits world_digits(const TaxiModel& m) {
  WorldDigits d;
  d.K = m.passengers();
  d.N = m.map().num_locs();
  d.L = m.loc_values();
  d.B = m.block();
  std::uint32_t w = 1;
  for (int i = d.K - 1; i >= 0; --i) {
    d.loc_weight[static_cast<std::size_t>(i)] = w * static_cast<std::uint32_t>(d.N);
    w *= static_cast<std::uint32_t>(d.L * d.N);
  }
  return d;
}

// Steps the passengers' digits to the next part (passenger K-1 is the least significant, its
// destination below its location).
inline void next_digits(const WorldDigits& d, std::array<int, kMaxPassengers>& loc,
                        std::array<int, kMaxPassengers>& dst) {
  for (int i = d.K - 1; i >= 0; --i) {
    const auto k = static_cast<std::size_t>(i);
    if (++dst[k] < d.N) return;
    dst[k] = 0;
    if (++loc[k] < d.L) return;
    loc[k] = 0;
  }
}

struct SweepStats {
  std::uint64_t changed = 0;
  double residual = 0;
};

// One cell's block of states, in increasing state order, in place.
// g: the discount (1 multiplies exactly, so γ = 1 computes what the undiscounted sweep did).
template <class T, bool Rainy>
SweepStats update_block(const TaxiModel& m, const WorldDigits& d, T* v, int cell, T g) {
  SweepStats st;
  const std::uint32_t base = static_cast<std::uint32_t>(cell) * d.B;
  const int here = m.stand_at(cell);
  const int N = d.N;
  const std::size_t K = static_cast<std::size_t>(d.K);
  std::array<std::uint32_t, 4 * TaxiModel::kMaxOutcomes> off{};
  std::array<T, 4 * TaxiModel::kMaxOutcomes> prob{};
  std::array<std::uint32_t, 4> n{};
  for (std::uint32_t a = 0; a < 4; ++a) {
    const TaxiModel::CellMoves& mv = m.moves(cell, a);
    n[a] = mv.n;
    for (std::uint32_t k = 0; k < mv.n; ++k) {
      off[a * TaxiModel::kMaxOutcomes + k] = mv.cell[k] * d.B;
      prob[a * TaxiModel::kMaxOutcomes + k] = static_cast<T>(mv.prob[k]);
    }
  }
  std::array<int, kMaxPassengers> loc{};
  std::array<int, kMaxPassengers> dst{};
  const T minus1 = T(-1);
  for (std::uint32_t part = 0; part < d.B; ++part, next_digits(d, loc, dst)) {
    const std::uint32_t s = base + part;
    int in_taxi = -1;
    int first_here = -1;
    std::size_t delivered = 0;
    for (std::size_t i = 0; i < K; ++i) {
      if (loc[i] == N) {
        in_taxi = static_cast<int>(i);
      } else if (loc[i] == N + 1) {
        ++delivered;
      } else if (loc[i] == here && first_here < 0) {
        first_here = static_cast<int>(i);
      }
    }
    if (K >= 2 && delivered == K) continue;  // every passenger delivered: V = 0
    T best;
    if constexpr (!Rainy) {
      best = g * std::max(std::max(v[off[0] + part], v[off[3] + part]), std::max(v[off[6] + part], v[off[9] + part])) +
             minus1;
    } else {
      best = -std::numeric_limits<T>::infinity();
      for (std::uint32_t a = 0; a < 4; ++a) {
        T q = 0;
        for (std::uint32_t k = 0; k < n[a]; ++k) {
          const std::uint32_t j = a * TaxiModel::kMaxOutcomes + k;
          q += prob[j] * (minus1 + g * v[off[j] + part]);
        }
        best = std::max(best, q);
      }
    }
    // Pickup: the lowest-numbered passenger waiting here, if the taxi is empty.
    const T stay = v[s];
    if (in_taxi < 0 && first_here >= 0) {
      best = std::max(best, minus1 + g * v[s + static_cast<std::uint32_t>(N - here) * d.loc_weight[static_cast<std::size_t>(first_here)]]);
    } else {
      best = std::max(best, T(-10) + g * stay);
    }
    // Dropoff.
    if (in_taxi >= 0 && here >= 0) {
      const auto i = static_cast<std::size_t>(in_taxi);
      const std::uint32_t w = d.loc_weight[i];
      const std::uint32_t zero = s - static_cast<std::uint32_t>(N) * w;
      if (here == dst[i]) {
        const bool last = K == 1 || delivered + 1 == K;
        best = std::max(best, last ? T(20) : T(20) + g * v[zero + static_cast<std::uint32_t>(N + 1) * w]);
      } else {
        best = std::max(best, minus1 + g * v[zero + static_cast<std::uint32_t>(here) * w]);
      }
    } else {
      best = std::max(best, T(-10) + g * stay);
    }
    if (best != stay) {
      ++st.changed;
      st.residual = std::max(st.residual, std::fabs(static_cast<double>(best) - static_cast<double>(stay)));
      v[s] = best;
    }
  }
  return st;
}

template <class T>
void solve_values(const TaxiModel& m, const WorldSolveOptions& o, std::vector<T>& v, WorldSolveResult& r) {
  const WorldDigits d = world_digits(m);
  const int C = m.map().cols();
  const int cells = m.map().rows() * C;
  std::array<std::vector<int>, 2> colour;
  for (int c = 0; c < cells; ++c) colour[static_cast<std::size_t>((c / C + c % C) % 2)].push_back(c);
  v.assign(m.num_states(), T(0));
  const bool rainy = m.config().is_rainy;
  // Integer values reach the exact fixed point; others stop at the tolerance.
  const bool to_tolerance = !r.integer_values;
  const double tol = std::is_same_v<T, float> && to_tolerance ? std::max(o.tolerance, 1e-4) : o.tolerance;
  const auto g = static_cast<T>(o.gamma);
  const auto threads = static_cast<std::size_t>(o.threads);
  for (int sweep = 1; sweep <= o.max_sweeps; ++sweep) {
    SweepStats total;
    for (const std::vector<int>& list : colour) {
      std::atomic<std::size_t> next{0};
      std::vector<SweepStats> per(threads);
      auto work = [&](std::size_t t) {
        for (std::size_t i = next.fetch_add(1); i < list.size(); i = next.fetch_add(1)) {
          const SweepStats st = rainy ? update_block<T, true>(m, d, v.data(), list[i], g)
                                      : update_block<T, false>(m, d, v.data(), list[i], g);
          per[t].changed += st.changed;
          per[t].residual = std::max(per[t].residual, st.residual);
        }
      };
      std::vector<std::thread> pool;
      for (std::size_t t = 1; t < std::min(threads, list.size()); ++t) pool.emplace_back(work, t);
      work(0);
      for (std::thread& th : pool) th.join();
      for (const SweepStats& st : per) {
        total.changed += st.changed;
        total.residual = std::max(total.residual, st.residual);
      }
    }
    r.sweeps = sweep;
    r.residual = total.residual;
    if (o.on_sweep) o.on_sweep(sweep, total.changed, total.residual);
    if (total.changed == 0 || (to_tolerance && total.residual <= tol)) {
      r.converged = true;
      break;
    }
  }
  // The mean over the start states: every passenger waiting at its origin, not its destination.
  double sum = 0;
  double lo = std::numeric_limits<double>::infinity();
  double hi = -lo;
  std::uint64_t count = 0;
  for (int c = 0; c < cells; ++c) {
    std::array<int, kMaxPassengers> loc{};
    std::array<int, kMaxPassengers> dst{};
    const std::uint32_t base = static_cast<std::uint32_t>(c) * d.B;
    for (std::uint32_t part = 0; part < d.B; ++part, next_digits(d, loc, dst)) {
      bool start = true;
      for (std::size_t i = 0; i < static_cast<std::size_t>(d.K); ++i) start = start && loc[i] < d.N && loc[i] != dst[i];
      if (!start) continue;
      const auto x = static_cast<double>(v[base + part]);
      sum += x;
      lo = std::min(lo, x);
      hi = std::max(hi, x);
      ++count;
    }
  }
  r.start_states = count;
  r.mean = sum / static_cast<double>(count);
  r.min = lo;
  r.max = hi;
}

}  // namespace

WorldSolveResult solve_world(const TaxiModel& model, const WorldSolveOptions& o) {
  if (o.threads < 1) throw Error(fmt::format("value iteration needs at least 1 thread, got {}", o.threads));
  if (o.max_sweeps < 1) throw Error("value iteration needs max_sweeps >= 1");
  if (!(o.tolerance >= 0)) throw Error("value iteration tolerance must be >= 0");
  if (!(o.gamma >= 0 && o.gamma <= 1)) throw Error(fmt::format("value iteration discount must be in [0, 1], got {}", o.gamma));
  WorldSolveResult r;
  r.gamma = o.gamma;
  r.integer_values = !model.config().is_rainy && o.gamma == 1.0;
  r.float32 = o.precision == ValuePrecision::f32 || (o.precision == ValuePrecision::automatic && r.integer_values);
  if (r.float32) {
    solve_values(model, o, r.v32, r);
  } else {
    solve_values(model, o, r.v64, r);
  }
  return r;
}

std::uint32_t world_greedy_action(const TaxiModel& m, const WorldSolveResult& r, std::uint32_t s) {
  double q[kNumActions];
  double best = -std::numeric_limits<double>::infinity();
  for (std::uint32_t a = 0; a < kNumActions; ++a) {
    Outcome o[TaxiModel::kMaxOutcomes];
    const std::uint32_t n = m.outcomes(s, a, o);
    double x = 0;
    for (std::uint32_t k = 0; k < n; ++k) x += o[k].prob * (o[k].reward + (o[k].terminated ? 0.0 : r.gamma * r.value(o[k].next)));
    q[a] = x;
    best = std::max(best, x);
  }
  std::uint32_t a = 0;
  while (q[a] < best - 1e-9) ++a;
  return a;
}

std::uint32_t world_start_state(const TaxiModel& m, std::uint64_t idx) {
  const auto N = static_cast<std::uint64_t>(m.map().num_locs());
  WorldState w;
  for (int i = m.passengers() - 1; i >= 0; --i) {
    const std::uint64_t pair = idx % (N * (N - 1));
    idx /= N * (N - 1);
    const auto origin = static_cast<int>(pair / (N - 1));
    auto dest = static_cast<int>(pair % (N - 1));
    if (dest >= origin) ++dest;
    w.loc[static_cast<std::size_t>(i)] = origin;
    w.dest[static_cast<std::size_t>(i)] = dest;
  }
  w.row = static_cast<int>(idx) / m.map().cols();
  w.col = static_cast<int>(idx) % m.map().cols();
  return m.encode_world(w);
}

std::uint32_t WorldSim::reset(Pcg64& rng) {
  const std::uint64_t starts = model->num_start_states();
  auto idx = static_cast<std::uint64_t>(rng.random() * static_cast<double>(starts));
  if (idx >= starts) idx = starts - 1;
  state = world_start_state(*model, idx);
  elapsed = 0;
  return state;
}

}  // namespace smarttaxi
