// Fuzz target: the map parser (TaxiMap from text lines). An accepted map must give a model whose
// every table row is a probability distribution over valid states, and an env that steps on it.
#include <cmath>
#include <string>
#include <vector>

#include "fuzz_common.hpp"
#include "smarttaxi/env.hpp"
#include "smarttaxi/taxi.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace smarttaxi;
  if (size == 0) return 0;
  std::vector<std::string> lines;
  std::string cur;
  for (std::size_t i = 1; i < size; ++i) {
    if (data[i] == '\n') {
      lines.push_back(cur);
      cur.clear();
    } else {
      cur.push_back(static_cast<char>(data[i]));
    }
  }
  if (!cur.empty()) lines.push_back(cur);
  try {
    const TaxiMap map(lines);
    TaxiConfig config;
    config.version = (data[0] & 1) ? TaxiVersion::v4 : TaxiVersion::v3;
    config.is_rainy = (data[0] & 2) != 0;
    config.fickle_passenger = (data[0] & 4) != 0;
    auto model = std::make_shared<const TaxiModel>(config, map);
    const TabularMdp& m = model->mdp();
    fuzz::require(m.num_states == static_cast<std::uint32_t>(map.rows() * map.cols() * (map.num_locs() + 1) * map.num_locs()),
                  "num_states = rows*cols*(L+1)*L");
    for (std::uint32_t s = 0; s < m.num_states; ++s) {
      for (std::uint32_t a = 0; a < m.num_actions; ++a) {
        double total = 0;
        for (const Outcome& o : m.at(s, a)) {
          fuzz::require(o.next < m.num_states, "next state in range");
          total += o.prob;
        }
        fuzz::require(std::abs(total - 1.0) < 1e-9, "probabilities sum to 1");
      }
    }
    TaxiEnv env(model);
    env.reset(Seed(static_cast<std::uint64_t>(data[0])));
    for (std::size_t i = 1; i < size && i < 64; ++i) env.step(data[i] % 6);
  } catch (const Error& e) {
    fuzz::check_message(e);
  }
  return 0;
}
