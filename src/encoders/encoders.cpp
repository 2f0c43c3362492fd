// Observation encoders (encoders.hpp).
#include "smarttaxi/encoders.hpp"

#include <algorithm>

#include <fmt/format.h>

#include "smarttaxi/error.hpp"
#include "smarttaxi/weather.hpp"

namespace smarttaxi {

Encoding parse_encoding(std::string_view text) {
  if (text == "index") return Encoding::index;
  if (text == "one-hot") return Encoding::one_hot;
  if (text == "factored") return Encoding::factored;
  if (text == "relative") return Encoding::relative;
  throw Error(fmt::format("unknown encoding '{}': expected index, one-hot, factored or relative", text));
}

const char* encoding_name(Encoding e) {
  switch (e) {
    case Encoding::index: return "index";
    case Encoding::one_hot: return "one-hot";
    case Encoding::factored: return "factored";
    case Encoding::relative: return "relative";
  }
  return "?";
}

namespace {

std::vector<Factor> taxi_factors(const TaxiModel& m) {
  const auto rows = static_cast<std::uint32_t>(m.map().rows());
  const auto cols = static_cast<std::uint32_t>(m.map().cols());
  const auto locs = static_cast<std::uint32_t>(m.map().num_locs());
  return {{"row", rows}, {"col", cols}, {"passenger", locs + 1}, {"destination", locs}};
}

void push_taxi_values(const TaxiModel& m, std::uint32_t taxi_state, std::vector<std::uint16_t>& out) {
  const TaxiState t = m.decode(taxi_state);
  for (int v : {t.row, t.col, t.pass, t.dest}) out.push_back(static_cast<std::uint16_t>(v));
}

// The relative encoding's blocks of passenger i: "dx i" (2 cols values) and "dy i" (2 rows).
void push_relative_factors(const TaxiModel& m, int i, std::vector<Factor>& out) {
  const std::string tag = m.passengers() == 1 ? "" : fmt::format(" {}", i + 1);
  out.push_back({"dx" + tag, 2 * static_cast<std::uint32_t>(m.map().cols())});
  out.push_back({"dy" + tag, 2 * static_cast<std::uint32_t>(m.map().rows())});
}

// Passenger i's "dx i" and "dy i" values in w: the offset of its target (its stand while it
// waits, its destination while in the taxi) from the taxi, shifted by cols - 1 and rows - 1;
// 2 cols - 1 and 2 rows - 1 where it has none (delivered).
void relative_values(const TaxiModel& m, const WorldState& w, int i, std::uint32_t* out) {
  const int N = m.map().num_locs(), R = m.map().rows(), C = m.map().cols();
  const auto k = static_cast<std::size_t>(i);
  const int loc = w.loc[k];
  if (loc > N) {
    out[0] = static_cast<std::uint32_t>(2 * C - 1);
    out[1] = static_cast<std::uint32_t>(2 * R - 1);
    return;
  }
  const auto [tr, tc] = m.map().loc(loc == N ? w.dest[k] : loc);
  out[0] = static_cast<std::uint32_t>(tc - w.col + C - 1);
  out[1] = static_cast<std::uint32_t>(tr - w.row + R - 1);
}

}  // namespace

ObservationEncoder::ObservationEncoder(Encoding encoding, std::uint32_t num_obs, std::vector<Factor> factors,
                                       std::vector<std::uint16_t> values)
    : encoding_(encoding), num_obs_(num_obs), factors_(std::move(factors)), values_(std::move(values)) {
  std::uint32_t width = 0;
  for (const Factor& f : factors_) {
    offsets_.push_back(width);
    width += f.size;
  }
  switch (encoding_) {
    case Encoding::index: size_ = 1; break;
    case Encoding::one_hot: size_ = num_obs_; break;
    case Encoding::factored:
    case Encoding::relative:
      if (factors_.empty()) throw Error("a plain tabular env has no state factors: use the one-hot or index encoding");
      size_ = width;
      break;
  }
  SMARTTAXI_CHECK(values_.empty() || values_.size() == static_cast<std::size_t>(num_obs_) * factors_.size());
}

ObservationEncoder ObservationEncoder::world(std::shared_ptr<const TaxiModel> model, Encoding encoding) {
  if (!model) throw Error("the world encoder needs a model");
  if (encoding != Encoding::factored && encoding != Encoding::relative) {
    throw Error(fmt::format("the {} encoding of a world's {} observations needs a feature per observation: use the "
                            "factored or relative encoding (encoding = 2 or 3)",
                            encoding_name(encoding), model->num_states()));
  }
  const auto rows = static_cast<std::uint32_t>(model->map().rows());
  const auto cols = static_cast<std::uint32_t>(model->map().cols());
  const auto N = static_cast<std::uint32_t>(model->map().num_locs());
  const int K = model->passengers();
  std::vector<Factor> factors = {{"row", rows}, {"col", cols}};
  for (int i = 0; i < K; ++i) {
    const std::string tag = K == 1 ? "" : fmt::format(" {}", i + 1);
    factors.push_back({"passenger" + tag, static_cast<std::uint32_t>(model->loc_values())});
    factors.push_back({"destination" + tag, N});
  }
  if (encoding == Encoding::relative) {
    for (int i = 0; i < K; ++i) push_relative_factors(*model, i, factors);
  }
  const std::uint32_t n = model->num_states();
  ObservationEncoder e(encoding, n, std::move(factors), {});
  e.world_ = std::move(model);
  return e;
}

std::uint32_t ObservationEncoder::num_active() const {
  switch (encoding_) {
    case Encoding::index: throw Error("the index encoding has no 0/1 features");
    case Encoding::one_hot: return 1;
    case Encoding::factored:
    case Encoding::relative: return static_cast<std::uint32_t>(factors_.size());
  }
  return 0;
}

void ObservationEncoder::world_active(std::uint32_t obs, std::int64_t* out) const {
  const WorldState w = world_->decode_world(obs);
  out[0] = w.row;
  out[1] = offsets_[1] + static_cast<std::uint32_t>(w.col);
  const auto K = static_cast<std::size_t>(world_->passengers());
  for (std::size_t i = 0; i < K; ++i) {
    out[2 + 2 * i] = offsets_[2 + 2 * i] + static_cast<std::uint32_t>(w.loc[i]);
    out[3 + 2 * i] = offsets_[3 + 2 * i] + static_cast<std::uint32_t>(w.dest[i]);
  }
  if (encoding_ != Encoding::relative) return;
  for (std::size_t i = 0; i < K; ++i) {
    const std::size_t f = 2 + 2 * K + 2 * i;
    std::uint32_t v[2];
    relative_values(*world_, w, static_cast<int>(i), v);
    out[f] = offsets_[f] + v[0];
    out[f + 1] = offsets_[f + 1] + v[1];
  }
}

ObservationEncoder ObservationEncoder::taxi(const TaxiModel& model, Encoding encoding) {
  const bool relative = encoding == Encoding::relative;
  std::vector<Factor> factors = taxi_factors(model);
  if (relative) push_relative_factors(model, 0, factors);
  std::vector<std::uint16_t> values;
  values.reserve(model.num_states() * factors.size());
  for (std::uint32_t s = 0; s < model.num_states(); ++s) {
    push_taxi_values(model, s, values);
    if (!relative) continue;
    const TaxiState t = model.decode(s);
    WorldState w;
    w.row = t.row;
    w.col = t.col;
    w.loc[0] = t.pass;
    w.dest[0] = t.dest;
    std::uint32_t v[2];
    relative_values(model, w, 0, v);
    for (std::uint32_t x : v) values.push_back(static_cast<std::uint16_t>(x));
  }
  return ObservationEncoder(encoding, model.num_states(), std::move(factors), std::move(values));
}

ObservationEncoder ObservationEncoder::weather(const WeatherModel& model, Encoding encoding, bool blind) {
  if (encoding == Encoding::relative) {
    throw Error("the relative encoding is defined on Taxi observations only, not on the weather envs: use one-hot or "
                "factored");
  }
  const TaxiModel& geo = model.geometry();
  if (blind) return taxi(geo, encoding);
  std::vector<Factor> factors = taxi_factors(geo);
  factors.push_back({"weather", kNumWeathers});
  std::vector<std::uint16_t> values;
  values.reserve(model.num_states() * 5U);
  for (std::uint32_t s = 0; s < model.num_states(); ++s) {
    push_taxi_values(geo, model.taxi_state(s), values);
    values.push_back(static_cast<std::uint16_t>(weather_index(model.weather(s))));
  }
  return ObservationEncoder(encoding, model.num_states(), std::move(factors), std::move(values));
}

ObservationEncoder ObservationEncoder::tabular(std::uint32_t num_observations, Encoding encoding) {
  if (num_observations == 0) throw Error("an env needs at least one observation");
  return ObservationEncoder(encoding, num_observations, {}, {});
}

std::span<const std::uint16_t> ObservationEncoder::values(std::uint32_t obs) const {
  if (factors_.empty()) throw Error("this encoder's observations have no state factors");
  if (world_) throw Error("the world encoder computes its features on the fly: it has no table of factor values");
  if (obs >= num_obs_) throw Error(fmt::format("observation {} is out of range: there are {}", obs, num_obs_));
  return {values_.data() + static_cast<std::size_t>(obs) * factors_.size(), factors_.size()};
}

void ObservationEncoder::encode_unchecked(std::uint32_t obs, float* out) const {
  switch (encoding_) {
    case Encoding::index: out[0] = static_cast<float>(obs); return;
    case Encoding::one_hot:
      std::fill(out, out + size_, 0.0F);
      out[obs] = 1.0F;
      return;
    case Encoding::factored:
    case Encoding::relative: {
      std::fill(out, out + size_, 0.0F);
      if (world_) {
        std::int64_t act[kMaxActive];
        world_active(obs, act);
        for (std::size_t f = 0; f < factors_.size(); ++f) out[act[f]] = 1.0F;
        return;
      }
      const std::uint16_t* v = values_.data() + static_cast<std::size_t>(obs) * factors_.size();
      for (std::size_t f = 0; f < factors_.size(); ++f) out[offsets_[f] + v[f]] = 1.0F;
      return;
    }
  }
}

void ObservationEncoder::encode(std::uint32_t obs, std::span<float> out) const {
  if (obs >= num_obs_) throw Error(fmt::format("observation {} is out of range: there are {}", obs, num_obs_));
  if (out.size() != size_) {
    throw Error(fmt::format("the feature buffer holds {} floats, the {} encoding writes {}", out.size(),
                            encoding_name(encoding_), size_));
  }
  encode_unchecked(obs, out.data());
}

void ObservationEncoder::encode_batch(std::span<const std::uint32_t> obs, std::span<float> out) const {
  if (out.size() != obs.size() * static_cast<std::size_t>(size_)) {
    throw Error(fmt::format("the feature buffer holds {} floats, {} observations of the {} encoding need {}", out.size(),
                            obs.size(), encoding_name(encoding_), obs.size() * static_cast<std::size_t>(size_)));
  }
  for (std::uint32_t o : obs) {
    if (o >= num_obs_) throw Error(fmt::format("observation {} is out of range: there are {}", o, num_obs_));
  }
  for (std::size_t i = 0; i < obs.size(); ++i) encode_unchecked(obs[i], out.data() + i * size_);
}

}  // namespace smarttaxi
