// DQN (Mnih et al. 2015) and Double DQN (van Hasselt et al. 2016) on libtorch, with dueling
// heads (Wang et al. 2016), n-step returns and prioritized replay (Schaul et al. 2016) as options.
// The only file of the project that includes a torch header.
#include <sstream>
#include <torch/torch.h>

#include <algorithm>
#include <cmath>
#include <memory>
#include <span>
#include <string>
#include <utility>
#include <vector>

#include <fmt/format.h>

#include "smarttaxi/agents/masks.hpp"
#include "smarttaxi/agents/presets.hpp"
#include "smarttaxi/agents/qtable.hpp"
#include "smarttaxi/agents/registry.hpp"
#include "smarttaxi/deep.hpp"
#include "qnet.hpp"
#include "smarttaxi/deep/replay.hpp"
#include "smarttaxi/encoders.hpp"
#include "smarttaxi/error.hpp"
#include "smarttaxi/rng.hpp"

namespace smarttaxi {

namespace {

using deep_detail::FlatAdam;
using deep_detail::QNet;

// An own parameter that must be a whole number.
std::uint32_t whole_param(const AgentConfig& c, const char* name) {
  const double v = own_param(c, name);
  if (v != std::floor(v) || v < 0 || v > 4e9) throw Error(fmt::format("{} = {}: expected a whole number", name, v));
  return static_cast<std::uint32_t>(v);
}

// What a DQN agent reads from its config (the registry lists these as its own parameters).
struct DqnSettings {
  bool double_q = false;
  Encoding encoding = Encoding::one_hot;
  std::uint32_t hidden = 64, layers = 1;
  bool dueling = false;
  double lr = 1e-3;
  std::uint32_t batch = 64, buffer = 100'000, learning_starts = 1000, train_every = 4;
  std::uint32_t target_every = 250;  // gradient updates between hard target copies; 0 = Polyak
  double tau = 0.005;                // Polyak: target <- (1 - tau) target + tau online, every update
  std::uint32_t n_step = 1;
  bool prioritized = false;
  double priority_alpha = 0.6, priority_beta = 0.4;
  double huber_delta = 1.0;
  double grad_clip = 10.0;  // max global gradient norm; 0 = none
  std::uint32_t epsilon_steps = 0;  // > 0: the epsilon schedule's index is env steps / epsilon_steps
  // > 0: the discount and Adam's rate move linearly from gamma / lr to gamma_final / lr_final
  // over that many env steps, then stay.
  std::uint32_t gamma_steps = 0, lr_steps = 0;
  double gamma_final = 0.99, lr_final = 1e-4;
  std::uint32_t envs = 1;           // envs stepped in lockstep (batched collection)

  DqnSettings(const AgentConfig& c, bool dq) : double_q(dq) {
    const std::uint32_t e = whole_param(c, "encoding");
    if (e == 0) {
      throw Error(
          "encoding 0 (index) would feed the observation id to the network as one scalar, which makes "
          "neighbouring ids look alike (CleanRL's DQN on Taxi does): use 1 (one-hot), 2 (factored) or 3 (relative)");
    }
    encoding = e == 1 ? Encoding::one_hot : e == 2 ? Encoding::factored : Encoding::relative;
    hidden = whole_param(c, "hidden");
    layers = whole_param(c, "layers");
    dueling = own_param(c, "dueling") != 0;
    lr = own_param(c, "lr");
    batch = whole_param(c, "batch");
    buffer = whole_param(c, "buffer");
    learning_starts = whole_param(c, "learning_starts");
    train_every = whole_param(c, "train_every");
    target_every = whole_param(c, "target_every");
    tau = own_param(c, "tau");
    n_step = whole_param(c, "n_step");
    prioritized = own_param(c, "prioritized") != 0;
    priority_alpha = own_param(c, "priority_alpha");
    priority_beta = own_param(c, "priority_beta");
    huber_delta = own_param(c, "huber_delta");
    grad_clip = own_param(c, "grad_clip");
    epsilon_steps = whole_param(c, "epsilon_steps");
    gamma_steps = whole_param(c, "gamma_steps");
    gamma_final = own_param(c, "gamma_final");
    lr_steps = whole_param(c, "lr_steps");
    lr_final = own_param(c, "lr_final");
    envs = whole_param(c, "envs");
    if (envs == 0) throw Error("envs = 0: at least one env");
    if (target_every == 0 && !(tau > 0)) throw Error("target_every = 0 (Polyak updates) needs tau > 0");
  }
};

std::string archive_bytes(torch::serialize::OutputArchive& ar) {
  std::ostringstream out;
  ar.save_to(out);
  return std::move(out).str();
}

// The network's input is the encoder's feature vector, whose entries are all 0 or 1 (one-hot, factored
// and relative encodings), so the first layer sums the weight rows of the active ones: the
// encoder's `active_features`, computed per observation (no table: worlds of 51.2M states).
constexpr std::uint32_t kMaxActive = ObservationEncoder::kMaxActive;

class DqnAgent {
 public:
  DqnAgent(const LearnerArgs& args, bool double_q)
      : S_(args.num_states),
        A_(args.num_actions),
        s_(args.config, double_q),
        epsilon_schedule_(args.config.epsilon),
        gamma_(args.config.gamma),
        rng_(args.seed),
        enc_(make_encoder(args, s_.encoding)),
        replay_(replay_options(s_, args.config.gamma)) {
    args.config.validate();
    torch::set_num_threads(1);
    if (args.taxi != nullptr && !args.taxi->has_table()) {
      // A world without a table: the masks of the config's kinds, per state from the model.
      world_ = args.taxi;
      explore_kind_ = args.config.explore;
      exploit_kind_ = args.config.exploit;
      if (!args.explore.empty() || !args.exploit.empty()) throw InternalError("a world without a table takes no mask tables");
    } else {
      explore_ = resolve_masks(args.explore, S_, A_);
      exploit_ = resolve_masks(args.exploit, S_, A_);
    }
    if (enc_.num_observations() != S_) {
      throw InternalError(fmt::format("encoder of {} observations for {} states", enc_.num_observations(), S_));
    }
    features_ = enc_.size();
    K_ = enc_.num_active();
    SMARTTAXI_CHECK(K_ >= 1 && K_ <= kMaxActive);
    online_ = QNet(features_, s_.hidden, s_.layers, A_, s_.dueling, rng_);
    target_ = online_.clone();
    adam_ = FlatAdam(online_.flat, s_.lr);
    h_.resize(static_cast<std::size_t>(s_.layers) * s_.hidden);
    grad_.assign(static_cast<std::size_t>(online_.size()), 0.0f);
    d_.resize(2 * static_cast<std::size_t>(s_.hidden));
    eps_.assign(s_.envs, 0.0);
    batch_active_.resize(static_cast<std::size_t>(s_.envs) * K_);
    batch_q_.resize(static_cast<std::size_t>(s_.envs) * A_);
    greedy_rows_.reserve(s_.envs);
    td_.resize(s_.batch);
    begin_episode(0);
  }

  // LearningAgent (runner.hpp).
  void seed(std::uint64_t s) { rng_.seed_with(s); }
  void begin_episode(std::int64_t episode) {
    epsilon_ = epsilon_schedule_.at(s_.epsilon_steps > 0 ? static_cast<std::int64_t>(env_steps_ / s_.epsilon_steps) : episode);
  }
  std::uint32_t begin(std::uint32_t s) { return act(s); }
  std::uint32_t step(std::uint32_t s, std::uint32_t a, double r, std::uint32_t s2, bool terminated, bool truncated) {
    step_of(0, s, a, r, s2, terminated, truncated);
    if (terminated || truncated) return 0;
    return act(s2);
  }

  // BatchAgent (runner.hpp's train_batched): `envs` envs in lockstep.
  std::uint32_t num_envs() const { return s_.envs; }
  void begin_episode_of(std::uint32_t i, std::int64_t episode) {
    begin_episode(episode);
    eps_[i] = epsilon_;
  }
  double epsilon_of(std::uint32_t i) const { return eps_[i]; }
  // Env i's step: into its own window of the replay (no transition spans two envs or a reset).
  void step_of(std::uint32_t i, std::uint32_t s, std::uint32_t a, double r, std::uint32_t s2, bool terminated, bool truncated) {
    if (s_.gamma_steps > 0) replay_.set_gamma(along(gamma_, s_.gamma_final, s_.gamma_steps));
    replay_.add(i, s, a, r, s2, terminated, truncated);
    ++env_steps_;
    if (s_.epsilon_steps > 0 && env_steps_ % s_.epsilon_steps == 0) {
      epsilon_ = epsilon_schedule_.at(static_cast<std::int64_t>(env_steps_ / s_.epsilon_steps));
      std::fill(eps_.begin(), eps_.end(), epsilon_);
    }
    if (env_steps_ >= s_.learning_starts && env_steps_ % s_.train_every == 0) update();
  }
  // The actions of envs[k] at states[k]: the exploration draws env by env (as act() draws them),
  // then one forward pass over the observations that act greedily.
  void act_batch(std::span<const std::uint32_t> envs, std::span<const std::uint32_t> states, std::span<std::uint32_t> actions) {
    greedy_rows_.clear();
    for (std::size_t k = 0; k < envs.size(); ++k) {
      if (rng_.uniform() < eps_[envs[k]]) {
        actions[k] = uniform_action(explore_mask(states[k]), rng_);
      } else {
        enc_.active_features(states[k], batch_active_.data() + greedy_rows_.size() * K_);
        greedy_rows_.push_back(static_cast<std::uint32_t>(k));
      }
    }
    const auto n = static_cast<std::uint32_t>(greedy_rows_.size());
    online_.forward_batch(batch_active_.data(), K_, n, batch_q_.data(), h_.data());
    for (std::uint32_t g = 0; g < n; ++g) {
      const std::uint32_t k = greedy_rows_[g];
      double row[8];
      for (std::uint32_t a = 0; a < A_; ++a) row[a] = batch_q_[static_cast<std::size_t>(g) * A_ + a];
      actions[k] = argmax_masked(row, A_, exploit_mask(states[k]));
    }
  }
  void end_episode() {}
  double epsilon() const { return epsilon_; }
  double alpha() const { return s_.lr; }

  // For the session.
  const QTable& q() const {
    if (q_stale_) {
      refresh_q();
      q_stale_ = false;
    }
    return q_;
  }
  Policy greedy() const { return greedy_policy(q(), exploit_); }
  /// The lowest-index argmax over the exploit mask of the network's Q(s, ·) (no table).
  std::uint32_t greedy_action(std::uint32_t s) const {
    float qf[8];
    std::int64_t act[kMaxActive];
    enc_.active_features(s, act);
    online_.forward_one(act, K_, qf, h_.data());
    double row[8];
    for (std::uint32_t a = 0; a < A_; ++a) row[a] = qf[a];
    return argmax_masked(row, A_, exploit_mask(s));
  }
  const ActionMasks& exploit_masks() const { return exploit_; }

  std::vector<std::pair<std::string, std::string>> files() const {
    torch::serialize::OutputArchive ar;
    online_.save(ar, "");
    return {{"network.pt", archive_bytes(ar)}};
  }

  void save_state(ByteWriter& w) const {
    w.put(env_steps_);
    w.put(updates_);
    for (std::uint64_t x : rng_.get_state()) w.put(x);
    replay_.save_state(w);
    torch::serialize::OutputArchive ar;
    online_.save(ar, "online.");
    target_.save(ar, "target.");
    adam_.save(ar);
    w.put_string(archive_bytes(ar));
  }
  void load_state(ByteReader& r) {
    env_steps_ = r.get<std::uint64_t>();
    updates_ = r.get<std::uint64_t>();
    FastRng::State st;
    for (auto& x : st) x = r.get<std::uint64_t>();
    rng_.set_state(st);
    replay_.load_state(r, S_, A_);
    const std::string bytes = r.get_string();
    const std::string what = r.what() + " (networks)";
    try {
      torch::serialize::InputArchive ar;
      ar.load_from(bytes.data(), bytes.size());
      online_.load(ar, "online.", what);
      target_.load(ar, "target.", what);
      adam_.load(ar, what);
    } catch (const c10::Error& e) {
      throw Error(fmt::format("{} is damaged: {}", what, first_line(e.what_without_backtrace())));
    }
    q_stale_ = true;
  }

  std::uint64_t updates() const { return updates_; }

 private:
  static ReplayOptions replay_options(const DqnSettings& s, double gamma) {
    ReplayOptions o;
    o.capacity = s.buffer;
    o.n_step = s.n_step;
    o.num_envs = s.envs;
    o.gamma = gamma;
    o.prioritized = s.prioritized;
    o.priority_alpha = s.priority_alpha;
    o.priority_beta = s.priority_beta;
    return o;
  }
  static std::string first_line(const char* text) {
    std::string t(text);
    return t.substr(0, t.find('\n'));
  }

  static ObservationEncoder make_encoder(const LearnerArgs& args, Encoding e) {
    if (!args.encoder) throw Error(fmt::format("{} needs the env's observation encoder (train it through a session)", args.config.algo));
    return args.encoder(e);
  }
  std::uint8_t explore_mask(std::uint32_t s) const { return world_ ? world_mask(*world_, explore_kind_, s) : explore_[s]; }
  std::uint8_t exploit_mask(std::uint32_t s) const { return world_ ? world_mask(*world_, exploit_kind_, s) : exploit_[s]; }

  std::uint32_t act(std::uint32_t s) {
    if (rng_.uniform() < epsilon_) return uniform_action(explore_mask(s), rng_);
    return greedy_action(s);
  }

  void refresh_q() const {
    if (world_) {
      throw Error(fmt::format("the network's Q table over {} observations is not built (a world without a table): "
                              "read its greedy actions one state at a time",
                              S_));
    }
    if (q_.num_states() != S_) q_ = QTable(S_, A_, 0.0);
    float qf[8];
    std::int64_t act[kMaxActive];
    for (std::uint32_t s = 0; s < S_; ++s) {
      enc_.active_features(s, act);
      online_.forward_one(act, K_, qf, h_.data());
      for (std::uint32_t a = 0; a < A_; ++a) q_(s, a) = qf[a];
    }
  }

  // The index of the largest of q over the actions of mask m (the lowest on ties; all actions
  // where m allows none).
  std::uint32_t masked_argmax(const float* q, std::uint8_t m) const {
    if (m == 0) m = static_cast<std::uint8_t>((1U << A_) - 1);
    std::uint32_t best = A_;
    for (std::uint32_t a = 0; a < A_; ++a) {
      if (((m >> a) & 1U) && (best == A_ || q[a] > q[best])) best = a;
    }
    return best;
  }

  // The value `env_steps_` of the way from a to b over `steps` env steps (linear, then b).
  double along(double a, double b, std::uint32_t steps) const {
    const double f = std::min(1.0, static_cast<double>(env_steps_) / static_cast<double>(steps));
    return a + f * (b - a);
  }

  // One gradient update of `batch` transitions: targets r + gamma^k max_a' Q_target(s', a') (the
  // online net picks a' for Double DQN) over the exploit mask of s', Huber loss (mean over the
  // batch, weighted for prioritized replay), the global gradient norm clipped, Adam. Plain C++
  // per transition: the target pass, the online pass and its backward (the weights change only at
  // Adam, after the whole batch).
  void update() {
    if (s_.lr_steps > 0) adam_.lr = along(s_.lr, s_.lr_final, s_.lr_steps);
    replay_.sample(s_.batch, rng_, batch_);
    std::fill(grad_.begin(), grad_.end(), 0.0f);
    const float inv_b = 1.0f / static_cast<float>(s_.batch);
    const auto delta = static_cast<float>(s_.huber_delta);
    std::int64_t obs[kMaxActive], next[kMaxActive];
    float q[8], qn[8];
    for (std::uint32_t k = 0; k < s_.batch; ++k) {
      const std::uint32_t row = batch_.rows[k];
      const std::uint32_t n = replay_.next(row);
      enc_.active_features(replay_.obs(row), obs);
      enc_.active_features(n, next);
      const std::uint8_t m = exploit_mask(n);
      target_.forward_one(next, K_, qn, h_.data());
      float best = 0;
      if (s_.double_q) {
        // Double DQN: the online net picks the action, the target net values it.
        online_.forward_one(next, K_, q, h_.data());
        best = qn[masked_argmax(q, m)];
      } else {
        best = qn[masked_argmax(qn, m)];
      }
      const float y = replay_.ret(row) + replay_.discount(row) * best;
      const std::uint32_t a = replay_.action(row);
      online_.forward_one(obs, K_, q, h_.data());
      const float td = q[a] - y;
      td_[k] = td;
      float g = (std::abs(td) <= delta ? td : std::copysign(delta, td)) * inv_b;  // d Huber / d q, mean
      if (s_.prioritized) g *= batch_.weights[k];
      online_.backward_one(obs, K_, a, g, h_.data(), grad_.data(), d_.data());
    }
    if (s_.grad_clip > 0) {
      // The global norm clipped to grad_clip (torch::nn::utils::clip_grad_norm_ on one vector).
      double sq = 0;
      for (float x : grad_) sq += static_cast<double>(x) * x;
      const double norm = std::sqrt(sq);
      if (norm > s_.grad_clip) {
        const auto c = static_cast<float>(s_.grad_clip / (norm + 1e-6));
        for (float& x : grad_) x *= c;
      }
    }
    adam_.update(online_.flat.data_ptr<float>(), grad_.data(), online_.size());
    if (s_.prioritized) replay_.update_priorities(batch_.rows, std::span<const float>(td_.data(), s_.batch));
    ++updates_;
    float* t = target_.flat.data_ptr<float>();
    const float* o = online_.flat.data_ptr<float>();
    if (s_.target_every > 0) {
      if (updates_ % s_.target_every == 0) std::copy_n(o, online_.size(), t);
    } else {
      const auto tau = static_cast<float>(s_.tau);
      for (std::int64_t i = 0; i < online_.size(); ++i) t[i] += tau * (o[i] - t[i]);
    }
    q_stale_ = true;
  }

  std::uint32_t S_, A_;
  DqnSettings s_;
  Schedule epsilon_schedule_;
  double gamma_;
  double epsilon_ = 0;
  FastRng rng_;
  ObservationEncoder enc_;
  ActionMasks explore_, exploit_;       // per state (worlds with a table)
  const TaxiModel* world_ = nullptr;    // a world without a table: masks per state from the model
  MaskKind explore_kind_ = MaskKind::all, exploit_kind_ = MaskKind::all;
  NStepReplay replay_;
  std::uint32_t features_ = 0, K_ = 0;
  QNet online_, target_;
  FlatAdam adam_;
  mutable std::vector<float> h_;  // forward_one's hidden units (layers x hidden)
  std::vector<float> grad_, d_;   // update: the gradient (laid out as the flat parameters), backward scratch
  std::vector<double> eps_;       // batched: each env's epsilon
  std::vector<std::int64_t> batch_active_;  // batched: the greedy rows' active features
  std::vector<float> batch_q_;
  std::vector<std::uint32_t> greedy_rows_;
  std::uint64_t env_steps_ = 0, updates_ = 0;
  ReplayBatch batch_;
  std::vector<float> td_;  // the batch's TD errors (prioritized replay)
  mutable QTable q_;
  mutable bool q_stale_ = true;
};

std::vector<ParamInfo> dqn_params() {
  return {
      ParamInfo::field("epsilon", "exploration rate per episode (a number or a schedule table)", "tuned: linear 1 -> 0.02", "[0, 1]"),
      ParamInfo::field("gamma", "discount", "0.99", "[0, 1]"),
      ParamInfo::field("explore", "actions drawn when exploring", "gym (tuned)", "all, gym, study"),
      ParamInfo::field("exploit", "actions the greedy choice and the targets' max range over", "gym (tuned)", "all, gym, study"),
      ParamInfo::own_whole("encoding", "network input: 1 = one-hot, 2 = factored one-hots, 3 = relative (factored and each passenger's target offset; 0 = index is refused)", 1, 0, 3),
      ParamInfo::own_whole("hidden", "units per hidden layer", 64, 1, 4096),
      ParamInfo::own_whole("layers", "hidden layers", 1, 1, 4),
      ParamInfo::own_whole("dueling", "1 = dueling head V + A - mean A", 0, 0, 1),
      ParamInfo::own_number("lr", "Adam's learning rate", 1e-3, 1e-7, 1),
      ParamInfo::own_whole("batch", "transitions per gradient update", 64, 1, 65536),
      ParamInfo::own_whole("buffer", "replay capacity (transitions)", 100000, 1, 1e8),
      ParamInfo::own_whole("learning_starts", "env steps before the first update", 1000, 0, 1e9),
      ParamInfo::own_whole("train_every", "env steps per gradient update", 4, 1, 1e6),
      ParamInfo::own_whole("target_every", "updates between hard target-net copies; 0 = Polyak with tau", 250, 0, 1e9),
      ParamInfo::own_number("tau", "Polyak rate of the target net (target_every = 0)", 0.005, 0, 1),
      ParamInfo::own_whole("n_step", "steps per return (n-step targets)", 1, 1, 64),
      ParamInfo::own_whole("prioritized", "1 = proportional prioritized replay", 0, 0, 1),
      ParamInfo::own_number("priority_alpha", "prioritized replay: p = (|td| + 1e-3)^alpha", 0.6, 0, 1),
      ParamInfo::own_number("priority_beta", "prioritized replay: importance weight exponent", 0.4, 0, 1),
      ParamInfo::own_number("huber_delta", "Huber loss threshold", 1, 1e-6, 1e6),
      ParamInfo::own_number("grad_clip", "max global gradient norm; 0 = none", 10, 0, 1e6),
      ParamInfo::own_whole("gamma_steps", "> 0: the discount moves linearly from gamma to gamma_final over that many env steps", 0, 0, 1e9),
      ParamInfo::own_number("gamma_final", "the discount after gamma_steps env steps", 0.99, 0, 1),
      ParamInfo::own_whole("lr_steps", "> 0: Adam's rate moves linearly from lr to lr_final over that many env steps", 0, 0, 1e9),
      ParamInfo::own_number("lr_final", "Adam's rate after lr_steps env steps", 1e-4, 0, 1),
      ParamInfo::own_whole("envs", "envs stepped in lockstep, acted on with one batched pass (batched collection)", 1, 1, 1024),
      ParamInfo::own_whole("epsilon_steps", "> 0: the epsilon schedule's index is env steps / epsilon_steps, not the episode", 0, 0, 1e9),
  };
}

AlgorithmInfo dqn_entry(const char* name, const char* description, bool double_q) {
  AlgorithmInfo a;
  a.name = name;
  a.description = description;
  a.params = dqn_params();
  a.tune = [](Preset& p, bool stochastic) {
    // docs/deep.md: exactly optimal from all 300 Taxi-v3 starts well within 300,000 env steps.
    AgentConfig& ag = p.agent;
    ag.epsilon = Schedule::linear(1.0, 0.02, 200);
    ag.gamma = 0.99;
    p.train.episodes = stochastic ? 4000 : 2000;
  };
  a.make = [double_q](const LearnerArgs& args) -> std::unique_ptr<Learner> {
    return std::make_unique<LearnerOf<DqnAgent>>(args, double_q);
  };
  return a;
}

}  // namespace

void register_deep_algorithms() {
  torch::set_num_threads(1);
  if (is_registered_algorithm("dqn")) return;
  for (const DeepAlgorithm& d : kDeepAlgorithms) {
    register_algorithm(dqn_entry(d.name, d.description, std::string_view(d.name) == "double-dqn"));
  }
}

std::string torch_version() { return TORCH_VERSION; }

QTable network_q_table(std::string_view bytes, const AgentConfig& agent, const ObservationEncoder& encoder,
                       std::uint32_t num_actions, const std::string& what) {
  const DqnSettings s(agent, false);
  const std::uint32_t K = encoder.num_active();
  const std::uint32_t S = encoder.num_observations();
  std::vector<std::int64_t> active(static_cast<std::size_t>(S) * K);
  for (std::uint32_t o = 0; o < S; ++o) encoder.active_features(o, active.data() + static_cast<std::size_t>(o) * K);
  FastRng rng(0);
  QNet net(encoder.size(), s.hidden, s.layers, num_actions, s.dueling, rng);
  QTable q(S, num_actions, 0.0);
  try {
    torch::serialize::InputArchive ar;
    ar.load_from(bytes.data(), bytes.size());
    net.load(ar, "", what);
    c10::InferenceMode guard;
    const torch::Tensor idx = torch::from_blob(active.data(), {static_cast<std::int64_t>(S), static_cast<std::int64_t>(K)}, torch::kInt64);
    const torch::Tensor qv = net.forward(idx).contiguous();
    const float* p = qv.data_ptr<float>();
    for (std::size_t i = 0; i < q.values().size(); ++i) q.values()[i] = p[i];
  } catch (const c10::Error& e) {
    std::string t = e.what_without_backtrace();
    throw Error(fmt::format("{} is not a network file of this agent: {}", what, t.substr(0, t.find('\n'))));
  }
  return q;
}

}  // namespace smarttaxi
