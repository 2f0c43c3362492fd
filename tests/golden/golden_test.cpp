// Golden results: SHA-256 of trained Q-tables and per-episode metrics, pinned for every learning
// algorithm on fixed seeds (a few hundred episodes, Taxi-v3 and v4, a stochastic and a weather
// run). Two runs of one binary agreeing proves determinism only; these hashes also catch a change
// in RNG use, update order or episode bookkeeping between commits. A deliberate change of results
// updates the hash in the same commit, saying why (run with SMARTTAXI_PRINT_GOLDEN=1 to print).
#include <openssl/evp.h>

#include <gtest/gtest.h>

#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <vector>

#include <fmt/format.h>

#include "smarttaxi/agents/presets.hpp"
#include "smarttaxi/session.hpp"

namespace smarttaxi {
namespace {

std::string sha256_hex(const std::string& bytes) {
  unsigned char digest[EVP_MAX_MD_SIZE];
  unsigned int len = 0;
  if (EVP_Digest(bytes.data(), bytes.size(), digest, &len, EVP_sha256(), nullptr) != 1) return "EVP_Digest failed";
  std::string hex;
  for (unsigned int i = 0; i < len; ++i) hex += fmt::format("{:02x}", digest[i]);
  return hex;
}

struct Golden {
  const char* name;      // what the case is
  const char* algo;      // registry name
  const char* env;       // "v3", "v4", "v4-rainy", "v3-fickle", "weather"
  std::int64_t episodes;
  const char* q_sha256;        // the Q-table's doubles, in row order, as little-endian bytes
  const char* metrics_sha256;  // one text line per episode (doubles in hex-float form)
};

RunConfig config_of(const Golden& g) {
  RunConfig c;
  const std::string env = g.env;
  if (env == "weather") {
    c.env_kind = EnvKind::weather;
  } else {
    c.taxi.version = env.rfind("v4", 0) == 0 ? TaxiVersion::v4 : TaxiVersion::v3;
    c.taxi.is_rainy = env.find("rainy") != std::string::npos;
    c.taxi.fickle_passenger = env.find("fickle") != std::string::npos;
  }
  const Preset p = tuned_preset(g.algo, c.stochastic());
  c.agent = p.agent;
  c.train = p.train;
  c.train.episodes = g.episodes;
  c.train.env_seed = 20261218;
  c.train.agent_seed = 5;
  if (c.agent.planning_steps > 10) c.agent.planning_steps = 10;
  return c;
}

struct Hashes {
  std::string q;
  std::string metrics;
};

Hashes train_and_hash(const RunConfig& c) {
  TrainingSession s(c);
  std::string lines;
  s.run(c.train.episodes, [&](const EpisodeMetrics& m) {
    const EpisodeRecord& r = m.rec;
    lines += fmt::format("{},{},{:a},{},{},{:d},{:d},{:a},{:a},{},{},{}\n", r.episode, r.start, r.ret, r.steps,
                         r.penalties, r.success, r.truncated, r.epsilon, r.alpha, m.fare, m.cost, m.weather);
  });
  EXPECT_TRUE(s.finished());
  const std::vector<double>& v = s.q().values();
  std::string bytes(v.size() * sizeof(double), '\0');
  for (std::size_t i = 0; i < v.size(); ++i) {
    std::uint64_t u = 0;
    static_assert(sizeof(u) == sizeof(double));
    std::memcpy(&u, &v[i], sizeof(u));
    for (int b = 0; b < 8; ++b) bytes[i * 8 + static_cast<std::size_t>(b)] = static_cast<char>((u >> (8 * b)) & 0xFF);
  }
  return {sha256_hex(bytes), sha256_hex(lines)};
}

// clang-format off
const Golden kGolden[] = {
    // sarsa and q-learning on the deterministic tables: the tuned presets train with shuffled starts
    // since 2026-12-23 (issue 18: each preset's own budget reaches the optimum on >= 29/30 seeds).
    {"sarsa v3", "sarsa", "v3", 300, "745020af35c584b99900c7bcb32d5324d9c1c55b68477f5775e5b56233fc9b1f", "963a7be107e1b9d87a6931d5e4378743fe6a2b198b2a73b85cbb1505495d6ec7"},
    {"expected-sarsa v3", "expected-sarsa", "v3", 300, "bd0835ae535cd33525e0db8f3a16b05bd416c5dce645487ceee201723f455440", "699ce9f4115d4468b57a2c7c822c1263378cff04a2386bf44d53e4cc3e20aead"},
    {"q-learning v3", "q-learning", "v3", 300, "27c080c79cfaf00abe5e9876f2e605359f9a7d7a5b4e841c1387bbf3af6ba4b1", "55093fc069d9c41411f6cb29e2b2e1f9d72bfad74b9f30a60b53408dd9437ae4"},
    {"double-q v3", "double-q", "v3", 300, "0bc55a982b0b027268e64d2658dab9369a69928a6e6d0101571ceca3f91f2755", "f5bc8adbeb0f045be5a3edd1296793ace49bea23bf3ca8086a208ec9cf5f9f39"},
    {"dyna-q v3", "dyna-q", "v3", 200, "0928db57ed407e67b39ebd6589de3fabe551b0d46c27e364bbc64ffe8ce4c996", "bc1eaaa71023952bd7ed9171ad59cb17b540f0658777cd6ffa970d36e3c9e0cc"},
    {"prioritized-sweeping v3", "prioritized-sweeping", "v3", 200, "e0aa5e9a2415a4422ca2bc3657ee675af1baf771a1cc9a6bea3fc2d40bab87b2", "36e56b8a1bec08c3505b4a2925e7a2b060b66b1dfb4eb9a2e9513c2332bed140"},
    {"random v3", "random", "v3", 100, "151ff79f29e96d211576b9a2e3e78f518b26109916616945d50cdee82dd2ba8b", "2a1abeb5dd389ca0449defa8b75701f44c0d2b1cbec6f1280a3c8d7750788fa2"},
    {"sarsa v4", "sarsa", "v4", 300, "745020af35c584b99900c7bcb32d5324d9c1c55b68477f5775e5b56233fc9b1f", "963a7be107e1b9d87a6931d5e4378743fe6a2b198b2a73b85cbb1505495d6ec7"},
    {"q-learning v3 rainy", "q-learning", "v3-rainy", 300, "6f30ad58177defdc5e745e91337b64c1551b12394de927093c32ad633273129d", "be45c3117538ce1945bcef508d26b94a3d751240ba459c8e551ab7fa8318585b"},
    {"sarsa v4 fickle", "sarsa", "v4-fickle", 300, "016cff30e3abc56045610dbe97d856261811f9f84cb365e409d1d0efea744311", "d4e0b4f7607298644d810999b8fb1e665ecaa899afb7193c9c9b614eba9e08de"},
    {"q-learning v4 rainy", "q-learning", "v4-rainy", 300, "375b502f11abd8968ab309941e2404df06e0bf35ba6a4e89337c93312798822b", "3850db61a05432338840ecb9922304db874975a29332f3a08967605a2e9bf412"},
    {"dyna-q v4 rainy (counts model)", "dyna-q", "v4-rainy", 100, "b28a9f7a40cde90999b01a3e27f13bb71408ecce751dda7c77e110e53ab7afd5", "dc3720d7e804753c3b9850a3a005dab9382f12e936c67615ac6c428a89fcb2ed"},
    {"expected-sarsa v3 fickle", "expected-sarsa", "v3-fickle", 300, "8b8400292fa4c92c57bb00243e74012c6555507ce001c2a2a92df3d8483f093d", "9ca7c376836ec224a2e92c832332ff390f40598826c3d968cd0ef92a78038dee"},
    // weather: each weather's own map's masks (weather_masks.hpp; training used to repeat the sunny ones).
    {"sarsa weather", "sarsa", "weather", 300, "f940965ab631e9f7ca5d327313c403e150a38f1dcaa22abef43f812267dbb5cc", "82af87b5c742b41587ea2716bbe8d0f08b8a4ea1898dd97d9e383dcebe96e481"},
    {"dyna-q weather", "dyna-q", "weather", 100, "168cb0d822a9b9d5a52217e75bf410126ec8a103283c7acdeeaa6012df79c8ea", "6ae495d5c127997faccb68f1bd6a5e894c6de3e5f6e08e32ee11e3f9c81d2a61"},
};
// clang-format on

TEST(Golden, TrainedTablesAndMetricsMatchThePinnedHashes) {
  const bool print = std::getenv("SMARTTAXI_PRINT_GOLDEN") != nullptr;
  for (const Golden& g : kGolden) {
    const Hashes h = train_and_hash(config_of(g));
    if (print) std::printf("    {\"%s\", \"%s\", \"%s\", %lld, \"%s\", \"%s\"},\n", g.name, g.algo, g.env,
                           static_cast<long long>(g.episodes), h.q.c_str(), h.metrics.c_str());
    EXPECT_EQ(h.q, g.q_sha256) << g.name << ": Q-table";
    EXPECT_EQ(h.metrics, g.metrics_sha256) << g.name << ": metrics";
  }
}

}  // namespace
}  // namespace smarttaxi
