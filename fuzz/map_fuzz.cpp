// Fuzz target: the map parser (TaxiMap::parse, check_connected; docs/worlds.md). An accepted map
// must give a model (1 or 2 passengers) whose every table row is a probability distribution over
// valid states, equal to the transitions on the fly, and an env that steps on it. The same text
// as a run config's map (`[env] map`, what config.toml keeps of a map file): load_map and
// resolve_map_spec take it as parse does, and the config's TOML gives it back unchanged.
#include <cmath>
#include <string>
#include <vector>

#include "fuzz_common.hpp"
#include "smarttaxi/env.hpp"
#include "smarttaxi/run_config.hpp"
#include "smarttaxi/run_config_read.hpp"
#include "smarttaxi/taxi.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace smarttaxi;
  if (size == 0) return 0;
  const std::string text(reinterpret_cast<const char*>(data) + 1, size - 1);
  try {
    // The text form (docs/worlds.md): a bad map is one Error naming its line and column.
    const TaxiMap map = TaxiMap::parse(text);
    fuzz::require(TaxiMap::parse(map.text()).lines() == map.lines(), "text() parses back to the same map");
    map.check_connected();
    // The run config's form of the map: its text, through load_map (a spec with a newline is
    // the text itself), resolve_map_spec and config.toml.
    const std::string spec = resolve_map_spec(map.text());
    fuzz::require(spec == map.text(), "resolve_map_spec keeps a map's text as text() writes it");
    fuzz::require(load_map(spec).lines() == map.lines(), "load_map of the text is the parsed map");
    if (data[0] & 16) {  // on half the inputs: the TOML round trip costs more than the rest
      RunConfig c;
      c.map = spec;
      c.validate();
      RunConfig back;
      apply_toml(back, to_toml(c), "fuzz.toml");
      fuzz::require(back.map == c.map && back.env_id() == c.env_id(), "config.toml gives the map back");
    }
    const int passengers = 1 + ((data[0] >> 3) & 1);
    TaxiConfig config;
    config.version = (data[0] & 1) ? TaxiVersion::v4 : TaxiVersion::v3;
    config.is_rainy = (data[0] & 2) != 0;
    config.fickle_passenger = (data[0] & 4) != 0;
    auto model = std::make_shared<const TaxiModel>(config, map, passengers);
    const TabularMdp& m = model->mdp();
    const int lv = passengers == 1 ? map.num_locs() + 1 : map.num_locs() + 2;
    fuzz::require(m.num_states == static_cast<std::uint32_t>(map.rows() * map.cols() *
                                                             (passengers == 1 ? 1 : lv * map.num_locs()) * lv *
                                                             map.num_locs()),
                  "num_states = cells * (Lv*N)^K");
    for (std::uint32_t s = 0; s < m.num_states; ++s) {
      for (std::uint32_t a = 0; a < m.num_actions; ++a) {
        double total = 0;
        Outcome fly[TaxiModel::kMaxOutcomes];
        const std::uint32_t n = model->outcomes(s, a, fly);
        fuzz::require(n == m.at(s, a).size(), "on the fly: as many outcomes as the table");
        std::uint32_t k = 0;
        for (const Outcome& o : m.at(s, a)) {
          fuzz::require(o.next < m.num_states, "next state in range");
          fuzz::require(fly[k].next == o.next && fly[k].reward == o.reward && fly[k].cum == o.cum, "on the fly = table");
          ++k;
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
