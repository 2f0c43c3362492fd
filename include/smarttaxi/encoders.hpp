/// @file encoders.hpp
/// Observation encoders: the seam between the envs' discrete observations and function
/// approximators. A network needs features, not an index: `one_hot` gives one input per
/// observation (SB3's preprocessing of a Discrete space), `factored` one one-hot block per factor
/// of the state (taxi row, taxi column, passenger location, destination, and the weather where the
/// env has one), which grows with the sum of the factor sizes instead of their product. `index`
/// (the observation as one number) is there for tabular code and for completeness; feeding it to
/// a network as one scalar is the trap CleanRL's DQN falls into, and the deep agents refuse it.
/// `relative` is `factored` plus, per passenger, where the taxi must go next for it relative to
/// the taxi: a coordinate transform of the observation (no walls, no distances), so that a
/// network need not learn the conjunction of the taxi's cell with every target's (docs/deep.md).
#pragma once

#include <cstdint>
#include <memory>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "smarttaxi/taxi.hpp"

namespace smarttaxi {

class WeatherModel;

/// How an observation becomes features.
enum class Encoding : std::uint8_t {
  index,     ///< "index": one feature, the observation id as a float
  one_hot,   ///< "one-hot": num_observations features, a 1 at the observation's id
  factored,  ///< "factored": one one-hot block per state factor
  /// "relative": the factored blocks and, per passenger i, two more one-hot blocks: "dx i" (2 *
  /// cols values: the column of its target minus the taxi's, shifted by cols - 1, or 2 * cols - 1
  /// = no target) and "dy i" (2 * rows values, rows likewise). Its target is its stand while it
  /// waits, its destination while in the taxi, none once delivered. Taxi observations only.
  relative,
};
/// "index" / "one-hot" / "factored" / "relative". Throws smarttaxi::Error otherwise.
Encoding parse_encoding(std::string_view text);
const char* encoding_name(Encoding e);

/// One factor of a factored observation.
struct Factor {
  std::string name;       ///< "row", "col", "passenger", "destination", "weather"
  std::uint32_t size = 0; ///< number of values (the width of its one-hot block)
};

/// Turns observation ids into feature vectors (float32, row-major for batches). Built once per
/// env from its constant model; encoding is a table lookup and a few stores, no allocation.
class ObservationEncoder {
 public:
  /// Taxi observations: factors row (rows), col (cols), passenger (L + 1 values: a stand, or L =
  /// in the taxi) and destination (L), as TaxiModel::decode gives them; relative: and "dx", "dy"
  /// (Encoding::relative).
  static ObservationEncoder taxi(const TaxiModel& model, Encoding encoding);
  /// Weather-env observations: the taxi factors and weather (3: sunny, rainy, snowy); with
  /// `blind`, the weather-blind env's observations (the taxi part only). The relative encoding
  /// throws smarttaxi::Error (not defined on the weather envs).
  static ObservationEncoder weather(const WeatherModel& model, Encoding encoding, bool blind = false);
  /// Taxi observations of any world (K passengers), computed on the fly from the state by
  /// `TaxiModel::decode_world`, with no per-observation table (docs/deep.md): factors row, col
  /// and, per passenger i, its place (loc_values: a stand, in the taxi, delivered where K >= 2)
  /// and its destination (N); relative: then per passenger i "dx i" and "dy i"
  /// (Encoding::relative). With one passenger these are `taxi`'s factors and features.
  /// Factored or relative only (one-hot over a world without a table would be a table of its own: throws
  /// smarttaxi::Error); `values` is unavailable (use `active_features`).
  static ObservationEncoder world(std::shared_ptr<const TaxiModel> model, Encoding encoding);
  /// Any tabular env with `num_observations` ids: index or one-hot (a plain table has no factors:
  /// factored and relative throw smarttaxi::Error).
  static ObservationEncoder tabular(std::uint32_t num_observations, Encoding encoding);

  Encoding encoding() const { return encoding_; }
  std::uint32_t num_observations() const { return num_obs_; }
  /// Features per observation: 1 (index), num_observations (one-hot), the sum of the factor
  /// sizes (factored, relative).
  std::uint32_t size() const { return size_; }
  /// The factors, in feature order (empty for a tabular encoder).
  const std::vector<Factor>& factors() const { return factors_; }
  /// The factor values of `obs` (factors().size() of them). Throws smarttaxi::Error for an
  /// observation out of range or an encoder without factors.
  std::span<const std::uint16_t> values(std::uint32_t obs) const;

  /// Features that are 1 in each observation (one-hot: 1, factored and relative: the factors; the index
  /// encoding has none and throws smarttaxi::Error).
  std::uint32_t num_active() const;
  /// The indices of the features that are 1 for `obs` (num_active() of them, in feature order)
  /// into `out`; every other feature is 0. Unchecked (obs < num_observations()): the deep
  /// agents' first layer reads these per step.
  void active_features(std::uint32_t obs, std::int64_t* out) const {
    if (encoding_ == Encoding::one_hot) {
      out[0] = obs;
    } else if (world_) {
      world_active(obs, out);
    } else {
      const std::uint16_t* v = values_.data() + static_cast<std::size_t>(obs) * factors_.size();
      for (std::size_t f = 0; f < factors_.size(); ++f) out[f] = offsets_[f] + v[f];
    }
  }

  /// Writes the features of `obs` into `out` (size() floats). Throws smarttaxi::Error for an
  /// observation out of range or a span of another size.
  void encode(std::uint32_t obs, std::span<float> out) const;
  /// Writes obs.size() rows of size() features each into `out` (obs.size() * size() floats).
  void encode_batch(std::span<const std::uint32_t> obs, std::span<float> out) const;

  /// The most features active in one observation (relative, kMaxPassengers passengers).
  static constexpr std::uint32_t kMaxActive = 2 + 4 * kMaxPassengers;

 private:
  ObservationEncoder(Encoding encoding, std::uint32_t num_obs, std::vector<Factor> factors,
                     std::vector<std::uint16_t> values);
  void encode_unchecked(std::uint32_t obs, float* out) const;
  void world_active(std::uint32_t obs, std::int64_t* out) const;

  Encoding encoding_ = Encoding::one_hot;
  std::uint32_t num_obs_ = 0;
  std::uint32_t size_ = 0;
  std::vector<Factor> factors_;
  std::vector<std::uint32_t> offsets_;  ///< first feature of each factor's block
  std::vector<std::uint16_t> values_;   ///< num_obs * factors values, row per observation
  std::shared_ptr<const TaxiModel> world_;  ///< `world`: the model decoded on the fly (no values_)
};

}  // namespace smarttaxi
