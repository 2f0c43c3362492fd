// Regression tests of the bugs the fuzz targets found (their inputs are kept in fuzz/corpus/).
#include <cmath>
#include <cstring>
#include <limits>
#include <string>
#include <vector>

#include <fmt/format.h>
#include <gtest/gtest.h>

#include "smarttaxi/agents/presets.hpp"
#include "smarttaxi/binfile.hpp"
#include "smarttaxi/error.hpp"
#include "smarttaxi/fare_config.hpp"
#include "smarttaxi/run_config_read.hpp"
#include "smarttaxi/session.hpp"
#include "smarttaxi/toml_text.hpp"
#include "support/error_of.hpp"

namespace smarttaxi {
namespace {

using test::error_of;

TEST(ReliabilityFixes, ErrorMessagesAreOneLine) {
  const Error e(std::string("line 8: expected 'false', saw 'fa\n'\r\t\x01"));
  EXPECT_STREQ(e.what(), "line 8: expected 'false', saw 'fa\\n'\\r\\t\\x01");
  // A TOML parse error quoting a line break used to end the line mid-message.
  RunConfig c;
  const std::string msg = error_of([&] { apply_toml(c, "[env]\nrainy = fa\n", "config.toml"); });
  EXPECT_NE(msg.find("config.toml: line 2"), std::string::npos) << msg;
  EXPECT_EQ(msg.find('\n'), std::string::npos) << msg;
}

TEST(ReliabilityFixes, NonAsciiBetweenTokensIsRefusedBeforeTheTomlParser) {
  // 'é' where whitespace may stand reached __builtin_unreachable() in tomlplusplus 3.3.
  RunConfig c;
  EXPECT_EQ(error_of([&] { apply_toml(c, "preset = \"tuned\"\n[env]\xc3\xa9 \n", "config.toml"); }),
            "config.toml: line 2: a non-ASCII character outside a comment (keys and values are ASCII)");
  Tariff t;
  WeatherConfig w;
  EXPECT_NE(error_of([&] { apply_fare_weather_toml("[fare]\n\xc2\xa1" "flag_drop = 3.0\n", "fare.toml", t, w); })
                .find("fare.toml: line 2: a non-ASCII"),
            std::string::npos);
  // Comments may hold any UTF-8 (blanked); the value read is unchanged.
  EXPECT_EQ(error_of([&] { apply_toml(c, "# \xce\xb1 = 0.1, \xce\xb5 decays\npreset = \"tuned\" # \xc3\xa9\n", "c.toml"); }),
            "");
  EXPECT_EQ(c.preset, "tuned");
  EXPECT_EQ(guard_toml_text("a = \"# not a comment\" # \xc3\xa9\n", "x"), "a = \"# not a comment\" #   \n");
  EXPECT_EQ(guard_toml_text("a = '''x#'''''\nb = \"\"\"\\\"\"\"\"\n# \xc3\xa9", "x"),
            "a = '''x#'''''\nb = \"\"\"\\\"\"\"\"\n#   ");
  EXPECT_NE(error_of([&] { (void)guard_toml_text("a = \"x\"\n\xc3\xa9", "x"); }).find("line 2"), std::string::npos);
}

TEST(ReliabilityFixes, TheTomlParserIsHandedAsciiOnly) {
  // The parser reads `0."""01` as one bad number and scans on to the non-ASCII character: the
  // guard took the quotes for a string's start and let U+033E through to __builtin_unreachable()
  // (fuzz/corpus/run_config/run_config-crash-5ad4e307...); then `0.""{"01` and U+033E
  // (run_config-crash-0f5cfb42...), after the guard had learnt where TOML starts a string. Now
  // no non-ASCII byte outside a comment reaches the parser, in a string or not.
  RunConfig c;
  for (const char* crash : {"[weather]\ntransition = [[0.98, 0.\"\"\"01\xcc\xbe" "9, 0.005], [0.03, 0.96, 0]]\n",
                            "[weather]\ntransition = [[0.98, 0.\"\"{\"01\xcc\xbe" "9, 0.005], [0.03, 0.96, 0]]\n"}) {
    EXPECT_EQ(error_of([&] { apply_toml(c, crash, "c.toml"); }),
              "c.toml: line 2: a non-ASCII character outside a comment (keys and values are ASCII)");
  }
  for (const char* text : {"a = 1\"\xc3\xa9\"\n", "a = 1'\xc3\xa9'\n", "a = \"x\"\"\xc3\xa9\"\n", "a = [1 \"\xc3\xa9\"]\n",
                           "a = \"\xc3\xa9\"\n", "a = [\"x\", '\xc3\xa9']\n", "a = { b = \"\xc3\xa9\" }\n", "\"\xc3\xa9\" = 1\n",
                           "[t.\"\xc3\xa9\"]\nk = 1\n", "a = \"\"\"\n\xc3\xa9\n\"\"\"\n", "a = \"#\xc3\xa9\"\n"}) {
    EXPECT_NE(error_of([&] { (void)guard_toml_text(text, "x"); }).find("non-ASCII"), std::string::npos) << text;
  }
  // Whatever the scan makes of the quotes, what it returns is ASCII.
  for (const char* text : {"a = 0.\"\"{\"# \xcc\xbe\n", "a = '# \xcc\xbe\n", "# \"\xcc\xbe\n", "a = 1 # '\n\xcc\xbe"}) {
    try {
      for (char ch : guard_toml_text(text, "x")) EXPECT_LT(static_cast<unsigned char>(ch), 0x80) << text;
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find("non-ASCII"), std::string::npos) << text;
    }
  }
}

TEST(ReliabilityFixes, AnEmptyVectorInAPayloadIsReadWithoutTouchingNull) {
  ByteWriter w;
  w.put_vector(std::vector<std::uint64_t>{});
  ByteReader r(w.bytes(), "payload");
  EXPECT_TRUE(r.get_vector<std::uint64_t>(0).empty());
  EXPECT_TRUE(r.at_end());
}

TEST(ReliabilityFixes, AFileCutInsideTheMagicIsTruncatedNotForeign) {
  const std::string file = encode_qtable_binary("taxi-v3", 1, 6, std::vector<double>(6, 0.0));
  BinHeader h;
  EXPECT_EQ(error_of([&] { (void)decode_binfile("", "q.bin", h); }), "q.bin is truncated (0 bytes)");
  EXPECT_EQ(error_of([&] { (void)decode_binfile(file.substr(0, 5), "q.bin", h); }), "q.bin is truncated (5 bytes)");
  EXPECT_NE(error_of([&] { (void)decode_binfile("SMTAXY", "q.bin", h); }).find("not a Smart Taxi"), std::string::npos);
}

// A file cut inside its payload names its size and the whole size its header promises (it
// printed the size plus the header's length: "1000 bytes, the header promises 1056").
TEST(ReliabilityFixes, ATruncatedFileNamesTheSizeItsHeaderPromises) {
  const std::string file = encode_qtable_binary("taxi-v3", 500, 6, std::vector<double>(3000, 0.0));
  BinHeader h;
  EXPECT_EQ(error_of([&] { (void)decode_binfile(file.substr(0, 1000), "q.bin", h); }),
            fmt::format("q.bin is truncated (1000 bytes, the header promises {})", file.size()));
}


// A checkpoint of a weather run (fares, weathers), its payload, and the payload re-sealed: a
// run's numbers can be changed behind the checksum, as the fuzz target's reseal does.
struct CheckpointPayload {
  RunConfig config;
  BinHeader header;
  std::string payload;
  std::int64_t episodes = 0;
  std::int64_t trips = 0;

  CheckpointPayload() {
    const Preset p = tuned_preset("q-learning", true);
    config.env_kind = EnvKind::weather;
    config.agent = p.agent;
    config.train = p.train;
    config.train.episodes = 40;
    TrainingSession s(config);
    episodes = s.run(12);
    trips = s.meter().cumulative().trips;
    LogPositions logs;
    logs.kept = true;
    logs.metrics = {1000, static_cast<std::uint64_t>(episodes), 0x1234, true};
    logs.trips = {500, static_cast<std::uint64_t>(trips), 0x5678, true};
    payload = decode_binfile(s.checkpoint(logs), "checkpoint.bin", header);
  }
  // The payload ends with the log positions (a kept flag, then bytes and rows of metrics.csv
  // and of trips.csv, 8 bytes each, then their CRC-32s, 4 bytes each); before them the first optimal episode and its steps (8
  // bytes each); before those the episode sums (episodes, return sum, steps, successes,
  // penalties, then 100 returns: 840 bytes); before those the fare meter (episode index 8,
  // weather 1, the last episode's totals, the cumulative totals, 3 weathers' totals: 40 each).
  std::size_t logs() const { return payload.size() - 41; }
  std::size_t first_optimal() const { return logs() - 16; }
  std::size_t stats() const { return first_optimal() - 840; }
  std::size_t meter() const { return stats() - 209; }
  std::size_t cumulative() const { return meter() + 49; }
  // The message of resuming with `value` written at `at` (and `value2` at `at2`, if given).
  template <class T>
  std::string resume_with(std::size_t at, T value, std::size_t at2 = 0, T value2 = {}) const {
    std::string p = payload;
    std::memcpy(p.data() + at, &value, sizeof value);
    if (at2 != 0) std::memcpy(p.data() + at2, &value2, sizeof value2);
    return error_of([&] { (void)TrainingSession::resume(config, encode_binfile(header, p), "checkpoint.bin"); });
  }
};

TEST(ReliabilityFixes, ACheckpointHoldingNumbersNoRunWritesIsRefused) {
  // The fuzz target summed a record's fare and cost after a resume and overflowed: sums or a
  // fare meter total behind a valid checksum were taken as they were.
  const CheckpointPayload ck;
  ASSERT_EQ(ck.episodes, 12);
  auto int64_at = [&](std::size_t at) {
    std::int64_t v = 0;
    std::memcpy(&v, ck.payload.data() + at, 8);
    return v;
  };
  // The layout this test pokes at.
  ASSERT_EQ(int64_at(ck.stats()), 12);
  ASSERT_EQ(int64_at(ck.meter()), 11);  // the last episode's index
  ASSERT_EQ(int64_at(ck.cumulative()), int64_at(ck.stats() + 16));  // steps
  ASSERT_EQ(int64_at(ck.logs() + 9), 12);
  ASSERT_EQ(int64_at(ck.logs() + 25), ck.trips);
  const std::int64_t fare = int64_at(ck.cumulative() + 24);
  EXPECT_EQ(ck.resume_with(ck.cumulative() + 24, fare), "");  // the same bytes resume

  const std::string sums = "checkpoint.bin is corrupt (episode sums)";
  const std::string mismatch = "checkpoint.bin is corrupt (the episodes do not match the fare meter)";
  EXPECT_EQ(ck.resume_with(ck.stats() + 8, std::nan("")), sums);                    // return sum
  EXPECT_EQ(ck.resume_with(ck.stats() + 8, HUGE_VAL), sums);
  EXPECT_EQ(ck.resume_with(ck.stats() + 16, std::int64_t{5}), sums);                // steps < episodes
  EXPECT_EQ(ck.resume_with(ck.stats() + 24, std::int64_t{13}), sums);               // successes
  EXPECT_EQ(ck.resume_with(ck.stats() + 32, std::int64_t{-1}), sums);               // penalties
  EXPECT_EQ(ck.resume_with(ck.stats() + 40 + 8 * 3, std::nan("")), sums);           // a return
  EXPECT_EQ(ck.resume_with(ck.stats() + 40 + 8 * 50, 1.0), sums);                   // an unused slot
  EXPECT_EQ(ck.resume_with(ck.stats(), std::int64_t{13}), mismatch);                // episodes
  EXPECT_EQ(ck.resume_with(ck.stats(), std::int64_t{41}), "checkpoint.bin holds too many episodes");
  EXPECT_EQ(ck.resume_with(ck.stats() + 16, int64_at(ck.stats() + 16) + 1), mismatch);  // steps
  // The meter's totals are bounded and add up.
  constexpr auto kMax = std::numeric_limits<std::int64_t>::max();
  EXPECT_EQ(ck.resume_with(ck.cumulative() + 24, kMax), "checkpoint holds a damaged fare meter (totals)");
  EXPECT_EQ(ck.resume_with(ck.cumulative() + 24, std::int64_t{-1}), "checkpoint holds a damaged fare meter (totals)");
  EXPECT_EQ(ck.resume_with(ck.cumulative() + 24, fare + 1), "checkpoint holds a damaged fare meter (weather totals)");
  EXPECT_EQ(ck.resume_with(ck.meter() + 8, std::uint8_t{3}), "checkpoint holds a damaged fare meter (weather)");
  EXPECT_EQ(ck.resume_with(ck.meter() + 9, kMax), "checkpoint holds a damaged fare meter (last episode)");
  EXPECT_EQ(ck.resume_with(ck.meter(), std::int64_t{-2}), "checkpoint holds a damaged fare meter (episode count)");
  EXPECT_EQ(ck.resume_with(ck.meter(), std::int64_t{7}), mismatch);
  // The first optimal episode is one of the run's, with its steps.
  const std::string first = "checkpoint.bin is corrupt (first optimal episode)";
  EXPECT_EQ(ck.resume_with(ck.first_optimal(), std::int64_t{12}, ck.first_optimal() + 8, std::int64_t{12}), first);
  EXPECT_EQ(ck.resume_with(ck.first_optimal(), std::int64_t{3}), first);  // without its steps
  EXPECT_EQ(ck.resume_with(ck.first_optimal(), std::int64_t{3}, ck.first_optimal() + 8, std::int64_t{2}), first);
  EXPECT_EQ(ck.resume_with(ck.first_optimal(), std::int64_t{3}, ck.first_optimal() + 8, std::int64_t{4}), "");
  // The logs' rows are the episodes and the trips.
  const std::string logs = "checkpoint.bin is corrupt (log positions)";
  EXPECT_EQ(ck.resume_with(ck.logs(), std::uint8_t{2}), logs);
  EXPECT_EQ(ck.resume_with(ck.logs(), std::uint8_t{0}), logs);  // not kept, yet positions
  EXPECT_EQ(ck.resume_with(ck.logs() + 9, std::uint64_t{13}), logs);
  EXPECT_EQ(ck.resume_with(ck.logs() + 25, static_cast<std::uint64_t>(ck.trips + 1)), logs);
  EXPECT_EQ(ck.resume_with(ck.logs() + 1, std::uint64_t{12}), logs);  // 12 rows need more than 12 bytes
  EXPECT_EQ(ck.resume_with(ck.logs() + 1, std::uint64_t{1} << 63), logs);
}

TEST(ReliabilityFixes, AHugeCountCannotWrapTheLengthCheck) {
  // 50 * count wrapped to a small number and passed the check before reserve(count).
  const std::string bytes(100, '\0');
  ByteReader r(bytes, "payload");
  EXPECT_NO_THROW(r.need_items(2, 50));
  EXPECT_THROW(r.need_items(3, 50), Error);
  EXPECT_THROW(r.need_items(std::numeric_limits<std::uint64_t>::max() / 50 + 1, 50), Error);
  EXPECT_THROW(r.need_items(std::numeric_limits<std::uint64_t>::max(), 48), Error);
}

}  // namespace
}  // namespace smarttaxi
