/// @file qnet.hpp
/// The DQN agents' network and optimizer (dqn.cpp): a small MLP whose forward and
/// backward passes are plain C++ over one flat float tensor, and Adam on that vector. In a
/// header so that tests/deep/qnet_test.cpp can check both against libtorch's autograd and
/// torch::optim::Adam. A private header of smarttaxi::deep (libtorch stays private to it).
#pragma once

#include <torch/torch.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <string>
#include <utility>
#include <vector>

#include <fmt/format.h>

#include "smarttaxi/error.hpp"
#include "smarttaxi/rng.hpp"

namespace smarttaxi::deep_detail {

// The Q network: a first layer over the encoder's 0/1 features (computed as the sum of the weight
// rows of the active features: the product with the feature vector, without multiplying zeros),
// `layers` - 1 more hidden layers, ReLU, and a linear or dueling head.
//
// All parameters are views into one flat tensor (torch's, for the archives), and the forward and
// backward passes of training are plain C++ over it (forward_one, backward_one): libtorch's
// per-op dispatch, not arithmetic, bounded the update of a net this small (docs/deep.md).
struct QNet {
  struct Slot {
    std::string name;
    std::vector<std::int64_t> shape;
    std::int64_t offset = 0, size = 0;
  };
  std::vector<Slot> slots;
  torch::Tensor flat;                 // every parameter
  std::vector<torch::Tensor> params;  // views of flat, one per parameter tensor
  bool dueling = false;
  std::uint32_t layers = 1, hidden = 0, actions = 0;

  QNet() = default;
  QNet(std::uint32_t features, std::uint32_t hidden_, std::uint32_t layers_, std::uint32_t actions_, bool dueling_,
       FastRng& rng)
      : dueling(dueling_), layers(layers_), hidden(hidden_), actions(actions_) {
    const auto H = static_cast<std::int64_t>(hidden), A = static_cast<std::int64_t>(actions);
    std::vector<double> fan_in;
    auto slot = [&](std::string name, std::vector<std::int64_t> shape, double fan) {
      Slot sl{std::move(name), shape, slots.empty() ? 0 : slots.back().offset + slots.back().size, 1};
      for (std::int64_t d : shape) sl.size *= d;
      slots.push_back(std::move(sl));
      fan_in.push_back(fan);
    };
    slot("w1", {static_cast<std::int64_t>(features), H}, features);  // rows: one per feature
    slot("b1", {H}, features);
    for (std::uint32_t l = 1; l < layers; ++l) {
      slot(fmt::format("w{}", l + 1), {H, H}, static_cast<double>(H));
      slot(fmt::format("b{}", l + 1), {H}, static_cast<double>(H));
    }
    if (dueling) {
      slot("value_w", {1, H}, static_cast<double>(H));
      slot("value_b", {1}, static_cast<double>(H));
    }
    slot(dueling ? "advantage_w" : "q_w", {A, H}, static_cast<double>(H));
    slot(dueling ? "advantage_b" : "q_b", {A}, static_cast<double>(H));
    flat = torch::empty({slots.back().offset + slots.back().size}, torch::kFloat32);
    // PyTorch's default Linear init, U(-1/sqrt(fan_in), 1/sqrt(fan_in)), drawn from the agent's
    // generator (not torch's global one), so construction is deterministic and thread-safe.
    float* p = flat.data_ptr<float>();
    for (std::size_t i = 0; i < slots.size(); ++i) {
      const double bound = 1.0 / std::sqrt(fan_in[i]);
      for (std::int64_t k = 0; k < slots[i].size; ++k) {
        p[slots[i].offset + k] = static_cast<float>((2 * rng.uniform() - 1) * bound);
      }
    }
    make_views();
  }

  void make_views() {
    params.clear();
    for (const Slot& sl : slots) params.push_back(flat.narrow(0, sl.offset, sl.size).view(sl.shape));
  }
  std::int64_t size() const { return flat.numel(); }

  // Q values [B, A] of observations given by their active features `idx` [B, K], through
  // libtorch (network_q_table: a network file read back); the agent uses forward_one.
  torch::Tensor forward(const torch::Tensor& idx) const {
    const std::int64_t B = idx.size(0), K = idx.size(1);
    torch::Tensor h = K == 1 ? torch::embedding(params[0], idx.view({B})) : torch::embedding(params[0], idx).sum(1);
    h = torch::relu(h + params[1]);
    std::size_t p = 2;
    for (std::uint32_t l = 1; l < layers; ++l, p += 2) h = torch::relu(torch::linear(h, params[p], params[p + 1]));
    if (!dueling) return torch::linear(h, params[p], params[p + 1]);
    const torch::Tensor v = torch::linear(h, params[p], params[p + 1]);
    const torch::Tensor a = torch::linear(h, params[p + 2], params[p + 3]);
    return v + a - a.mean(1, true);
  }

  // The same function for n observations (`active` n x K) in one pass, q n x A: each row gets
  // the bits forward_one gives it (the same arithmetic in the same order).
  void forward_batch(const std::int64_t* active, std::uint32_t K, std::uint32_t n, float* q, float* h) const {
    for (std::uint32_t r = 0; r < n; ++r) forward_one(active + static_cast<std::size_t>(r) * K, K, q + r * actions, h);
  }

  // The same function for one observation in plain C++ over the weights (acting, the greedy
  // table and training: no torch dispatch). Agrees with forward() to rounding (the sums run in
  // another order); tests/deep/dqn_test.cpp compares them. `h` receives the hidden units, layer
  // by layer (layers x hidden floats: what backward_one reads).
  void forward_one(const std::int64_t* active, std::uint32_t K, float* q, float* h) const {
    const float* w = flat.data_ptr<float>();
    const std::uint32_t H = hidden;
    const float* b1 = w + slots[1].offset;
    for (std::uint32_t j = 0; j < H; ++j) h[j] = b1[j];
    for (std::uint32_t k = 0; k < K; ++k) {
      const float* row = w + slots[0].offset + active[k] * H;
      for (std::uint32_t j = 0; j < H; ++j) h[j] += row[j];
    }
    for (std::uint32_t j = 0; j < H; ++j) h[j] = std::max(h[j], 0.0f);
    std::size_t p = 2;
    for (std::uint32_t l = 1; l < layers; ++l, p += 2) {
      const float* W = w + slots[p].offset;
      const float* b = w + slots[p + 1].offset;
      float* out = h + H;
      // Eight partial sums a row, in two 4-float vectors: one chain of dependent scalar adds
      // made a 128 x 128 layer several times slower (docs/deep.md).
      using F4 = float __attribute__((vector_size(16)));
      for (std::uint32_t o = 0; o < H; ++o) {
        const float* Wo = W + static_cast<std::size_t>(o) * H;
        F4 a0 = {0, 0, 0, 0}, a1 = {0, 0, 0, 0};
        std::uint32_t j = 0;
        for (; j + 8 <= H; j += 8) {
          F4 w0, w1, x0, x1;
          std::memcpy(&w0, Wo + j, sizeof w0);
          std::memcpy(&w1, Wo + j + 4, sizeof w1);
          std::memcpy(&x0, h + j, sizeof x0);
          std::memcpy(&x1, h + j + 4, sizeof x1);
          a0 += w0 * x0;
          a1 += w1 * x1;
        }
        float tail = 0;
        for (; j < H; ++j) tail += Wo[j] * h[j];
        const float sum = ((a0[0] + a1[0]) + (a0[1] + a1[1])) + ((a0[2] + a1[2]) + (a0[3] + a1[3]));
        out[o] = std::max(sum + tail + b[o], 0.0f);
      }
      h = out;
    }
    auto linear = [&](std::size_t slot, std::uint32_t outs, float* out) {
      const float* W = w + slots[slot].offset;
      const float* b = w + slots[slot + 1].offset;
      for (std::uint32_t o = 0; o < outs; ++o) {
        float acc = 0;
        for (std::uint32_t j = 0; j < H; ++j) acc += W[o * H + j] * h[j];
        out[o] = acc + b[o];
      }
    };
    if (!dueling) {
      linear(p, actions, q);
      return;
    }
    float v = 0;
    linear(p, 1, &v);
    linear(p + 2, actions, q);
    float mean = 0;
    for (std::uint32_t a = 0; a < actions; ++a) mean += q[a];
    mean /= static_cast<float>(actions);
    for (std::uint32_t a = 0; a < actions; ++a) q[a] = v + q[a] - mean;
  }

  // Adds to `grad` (laid out as flat) the gradient of g * Q(obs, a), given the hidden units `h`
  // forward_one computed for obs (its active features `active`); `d` is scratch of 2 x hidden.
  // Backpropagation by hand: ReLU passes where its output is positive (as torch's), the first
  // layer's gradient is added to the rows of the active features only.
  void backward_one(const std::int64_t* active, std::uint32_t K, std::uint32_t a, float g, const float* h, float* grad,
                    float* d) const {
    const float* w = flat.data_ptr<float>();
    const std::uint32_t H = hidden;
    const float* x = h + static_cast<std::size_t>(layers - 1) * H;  // the last hidden layer
    std::size_t p = 2 + 2 * static_cast<std::size_t>(layers - 1);     // the head's slot
    float* dh = d;
    auto head_row = [&](std::size_t slot, std::uint32_t row, float gr) {
      const float* W = w + slots[slot].offset + static_cast<std::size_t>(row) * H;
      float* gW = grad + slots[slot].offset + static_cast<std::size_t>(row) * H;
      for (std::uint32_t j = 0; j < H; ++j) gW[j] += gr * x[j];
      grad[slots[slot + 1].offset + row] += gr;
      for (std::uint32_t j = 0; j < H; ++j) dh[j] += gr * W[j];
    };
    std::fill_n(dh, H, 0.0f);
    if (!dueling) {
      head_row(p, a, g);
    } else {
      // Q_a = V + A_a - mean A: dV = g, dA_i = g ([i = a] - 1/actions).
      head_row(p, 0, g);
      const float inv = 1.0f / static_cast<float>(actions);
      for (std::uint32_t i = 0; i < actions; ++i) head_row(p + 2, i, g * ((i == a ? 1.0f : 0.0f) - inv));
    }
    float* dprev = d + H;
    for (std::uint32_t l = layers - 1; l >= 1; --l) {
      p -= 2;
      const float* y = h + static_cast<std::size_t>(l) * H;
      const float* in = y - H;
      const float* W = w + slots[p].offset;
      float* gW = grad + slots[p].offset;
      float* gb = grad + slots[p + 1].offset;
      std::fill_n(dprev, H, 0.0f);
      for (std::uint32_t o = 0; o < H; ++o) {
        const float dz = y[o] > 0 ? dh[o] : 0.0f;
        if (dz == 0) continue;
        gb[o] += dz;
        // Row pointers, not o * H + j: that index in 32 bits may wrap, which kept the compiler
        // from vectorising these loops (a scalar add a float).
        float* __restrict gWo = gW + static_cast<std::size_t>(o) * H;
        const float* __restrict Wo = W + static_cast<std::size_t>(o) * H;
        for (std::uint32_t j = 0; j < H; ++j) gWo[j] += dz * in[j];
        for (std::uint32_t j = 0; j < H; ++j) dprev[j] += dz * Wo[j];
      }
      std::swap(dh, dprev);
    }
    for (std::uint32_t j = 0; j < H; ++j) dh[j] = h[j] > 0 ? dh[j] : 0.0f;
    float* gb1 = grad + slots[1].offset;
    for (std::uint32_t j = 0; j < H; ++j) gb1[j] += dh[j];
    for (std::uint32_t k = 0; k < K; ++k) {
      float* row = grad + slots[0].offset + active[k] * H;
      for (std::uint32_t j = 0; j < H; ++j) row[j] += dh[j];
    }
  }

  // A copy (a target net).
  QNet clone() const {
    QNet n = *this;
    n.flat = flat.detach().clone();
    n.make_views();
    return n;
  }
  void save(torch::serialize::OutputArchive& ar, const std::string& prefix) const {
    for (std::size_t i = 0; i < slots.size(); ++i) ar.write(prefix + slots[i].name, params[i].detach());
  }
  // Reads tensors of the same names and shapes into the parameters; throws smarttaxi::Error.
  void load(torch::serialize::InputArchive& ar, const std::string& prefix, const std::string& what) {
    torch::NoGradGuard ng;
    for (std::size_t i = 0; i < slots.size(); ++i) {
      const std::string key = prefix + slots[i].name;
      torch::Tensor t;
      if (!ar.try_read(key, t)) throw Error(fmt::format("{} lacks the tensor '{}'", what, key));
      if (t.sizes() != params[i].sizes() || t.scalar_type() != torch::kFloat32) {
        throw Error(fmt::format("{}: tensor '{}' has shape {} (expected {} of float32)", what, key,
                                fmt::join(t.sizes(), "x"), fmt::join(params[i].sizes(), "x")));
      }
      if (!torch::isfinite(t).all().item<bool>()) throw Error(fmt::format("{}: tensor '{}' holds NaN or infinite values", what, key));
      flat.narrow(0, slots[i].offset, slots[i].size).copy_(t.reshape({-1}));
    }
  }
};

// Adam (Kingma & Ba 2015) on a flat parameter vector: torch::optim::Adam's update (1.13, no
// weight decay, no AMSGrad) as one loop over the floats (the moments stay tensors, for the archive).
struct FlatAdam {
  double lr = 1e-3, beta1 = 0.9, beta2 = 0.999, eps = 1e-8;
  std::int64_t step = 0;
  torch::Tensor m, v;

  FlatAdam() = default;
  FlatAdam(const torch::Tensor& like, double lr_) : lr(lr_), m(torch::zeros_like(like)), v(torch::zeros_like(like)) {}
  // p -= lr / bc1 * m / (sqrt(v) / sqrt(bc2) + eps), over n floats.
  void update(float* p, const float* g, std::int64_t n) {
    ++step;
    const double bc1 = 1 - std::pow(beta1, static_cast<double>(step));
    const double bc2 = 1 - std::pow(beta2, static_cast<double>(step));
    const float b1 = static_cast<float>(beta1), b2 = static_cast<float>(beta2);
    const float c1 = static_cast<float>(1 - beta1), c2 = static_cast<float>(1 - beta2);
    const float step_size = static_cast<float>(lr / bc1), inv_sq = static_cast<float>(1 / std::sqrt(bc2));
    const float e = static_cast<float>(eps);
    float* mm = m.data_ptr<float>();
    float* vv = v.data_ptr<float>();
    for (std::int64_t i = 0; i < n; ++i) {
      mm[i] = b1 * mm[i] + c1 * g[i];
      vv[i] = b2 * vv[i] + c2 * g[i] * g[i];
      p[i] -= step_size * mm[i] / (std::sqrt(vv[i]) * inv_sq + e);
    }
  }
  void save(torch::serialize::OutputArchive& ar) const {
    ar.write("adam.step", torch::tensor({step}, torch::kInt64));
    ar.write("adam.m", m);
    ar.write("adam.v", v);
  }
  void load(torch::serialize::InputArchive& ar, const std::string& what) {
    torch::Tensor st, mm, vv;
    if (!ar.try_read("adam.step", st) || !ar.try_read("adam.m", mm) || !ar.try_read("adam.v", vv)) {
      throw Error(fmt::format("{} lacks the optimizer state", what));
    }
    if (st.numel() != 1 || st.scalar_type() != torch::kInt64 || st.item<std::int64_t>() < 0 || mm.sizes() != m.sizes() ||
        vv.sizes() != v.sizes() || mm.scalar_type() != torch::kFloat32 || vv.scalar_type() != torch::kFloat32 ||
        !torch::isfinite(mm).all().item<bool>() || !(vv >= 0).all().item<bool>()) {
      throw Error(fmt::format("{}: the optimizer state is damaged", what));
    }
    step = st.item<std::int64_t>();
    m.copy_(mm);
    v.copy_(vv);
  }
};

// The bytes of an archive, and an archive from bytes (torch's own format: a zip of tensors).

}  // namespace smarttaxi::deep_detail
