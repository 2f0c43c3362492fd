// The DQN network's hand-written backward pass and Adam (smarttaxi/deep/qnet.hpp) against
// libtorch's own: autograd's gradient of g * Q(obs, a) through QNet::forward (libtorch ops over
// the same weights), and torch::optim::Adam's steps, for plain and dueling heads, one and two
// hidden layers, one-hot (one active feature) and factored (several) inputs.
#include "qnet.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <vector>

#include "smarttaxi/rng.hpp"

namespace smarttaxi {
namespace {

using deep_detail::FlatAdam;
using deep_detail::QNet;

struct NetCase {
  std::uint32_t layers;
  bool dueling;
  std::uint32_t active;       // active features per observation
  std::uint32_t hidden = 16;  // units per layer: the H x H product runs 8 at a time, then a tail
};

class QNetGradient : public ::testing::TestWithParam<NetCase> {};

TEST_P(QNetGradient, BackwardOneIsAutogradsGradient) {
  const NetCase c = GetParam();
  constexpr std::uint32_t kFeatures = 40, kActions = 6;
  const std::uint32_t kHidden = c.hidden;
  FastRng rng(11);
  QNet net(kFeatures, kHidden, c.layers, kActions, c.dueling, rng);
  // Biases away from zero, so that some units are off and some on (ReLU's two sides).
  float* w = net.flat.data_ptr<float>();
  for (std::int64_t i = 0; i < net.size(); ++i) w[i] += static_cast<float>(0.1 * (rng.uniform() - 0.5));
  int checked_off = 0;
  for (int trial = 0; trial < 20; ++trial) {
    std::vector<std::int64_t> active(c.active);
    for (std::uint32_t k = 0; k < c.active; ++k) {
      active[k] = static_cast<std::int64_t>(k * (kFeatures / c.active) + rng.below(kFeatures / c.active));
    }
    const std::uint32_t a = rng.below(kActions);
    const auto g = static_cast<float>(2 * rng.uniform() - 1);
    std::vector<float> q(kActions), h(static_cast<std::size_t>(c.layers) * kHidden), d(2 * kHidden);
    std::vector<float> grad(static_cast<std::size_t>(net.size()), 0.0f);
    net.forward_one(active.data(), c.active, q.data(), h.data());
    net.backward_one(active.data(), c.active, a, g, h.data(), grad.data(), d.data());
    for (float x : h) checked_off += x == 0 ? 1 : 0;

    // Autograd's gradient of the same function, through libtorch's forward over the weights.
    QNet ref = net.clone();
    ref.flat.requires_grad_(true);
    ref.make_views();
    const torch::Tensor idx = torch::tensor(active, torch::kInt64).view({1, static_cast<std::int64_t>(c.active)});
    const torch::Tensor out = ref.forward(idx);
    for (std::uint32_t i = 0; i < kActions; ++i) EXPECT_NEAR(out[0][i].item<float>(), q[i], 1e-5) << "Q" << i;
    (out[0][static_cast<std::int64_t>(a)] * g).backward();
    const torch::Tensor want = ref.flat.grad();
    ASSERT_TRUE(want.defined());
    const float* wg = want.data_ptr<float>();
    double norm = 0;
    for (std::int64_t i = 0; i < net.size(); ++i) norm += static_cast<double>(wg[i]) * wg[i];
    ASSERT_GT(norm, 0.0);
    for (std::int64_t i = 0; i < net.size(); ++i) {
      ASSERT_NEAR(grad[static_cast<std::size_t>(i)], wg[i], 1e-5 + 1e-4 * std::abs(wg[i])) << "parameter " << i << ", trial " << trial;
    }
  }
  EXPECT_GT(checked_off, 0) << "no hidden unit was ever off: ReLU's zero side went untested";
}

INSTANTIATE_TEST_SUITE_P(Nets, QNetGradient,
                         ::testing::Values(NetCase{1, false, 1}, NetCase{1, true, 1}, NetCase{2, false, 4},
                                           NetCase{2, true, 4}, NetCase{3, true, 3},
                                           // widths with a tail past the 8-wide sums, and below 8
                                           NetCase{2, false, 4, 21}, NetCase{3, true, 3, 5}));

TEST(FlatAdam, StepsAsTorchOptimAdam) {
  constexpr std::int64_t kN = 257;
  FastRng rng(3);
  torch::Tensor p0 = torch::empty({kN}, torch::kFloat32);
  for (std::int64_t i = 0; i < kN; ++i) p0[i] = static_cast<float>(2 * rng.uniform() - 1);
  torch::Tensor mine = p0.clone();
  torch::Tensor theirs = p0.clone().requires_grad_(true);
  const double lr = 0.003;
  FlatAdam adam(mine, lr);
  torch::optim::Adam torch_adam({theirs}, torch::optim::AdamOptions(lr));
  for (int step = 0; step < 50; ++step) {
    std::vector<float> g(kN);
    // Gradients of varied sizes and signs, some zero (Adam's moments then only decay).
    for (float& x : g) x = rng.below(5) == 0 ? 0.0f : static_cast<float>((2 * rng.uniform() - 1) * std::pow(10.0, rng.below(4) - 2.0));
    adam.update(mine.data_ptr<float>(), g.data(), kN);
    theirs.mutable_grad() = torch::from_blob(g.data(), {kN}, torch::kFloat32).clone();
    torch_adam.step();
  }
  EXPECT_EQ(adam.step, 50);
  const float* a = mine.data_ptr<float>();
  const float* b = theirs.detach().data_ptr<float>();
  for (std::int64_t i = 0; i < kN; ++i) {
    ASSERT_NEAR(a[i], b[i], 1e-6 + 1e-5 * std::abs(b[i])) << i;
    ASSERT_NE(a[i], p0[i].item<float>()) << i << " never moved";
  }
}

}  // namespace
}  // namespace smarttaxi
