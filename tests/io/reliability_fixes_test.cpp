// Regression tests of the bugs the fuzz targets found (their inputs are kept in fuzz/corpus/).
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "smarttaxi/binfile.hpp"
#include "smarttaxi/error.hpp"
#include "smarttaxi/fare_config.hpp"
#include "smarttaxi/run_config.hpp"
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
            "config.toml: line 2: a non-ASCII character outside a string or comment");
  Tariff t;
  WeatherConfig w;
  EXPECT_NE(error_of([&] { apply_fare_weather_toml("[fare]\n\xc2\xa1" "flag_drop = 3.0\n", "fare.toml", t, w); })
                .find("fare.toml: line 2: a non-ASCII"),
            std::string::npos);
  // Comments and strings may hold any UTF-8; the value read is unchanged.
  EXPECT_EQ(error_of([&] { apply_toml(c, "# \xce\xb1 = 0.1, \xce\xb5 decays\npreset = \"tuned\" # \xc3\xa9\n", "c.toml"); }),
            "");
  EXPECT_EQ(guard_toml_text("a = \"\xc3\xa9 # not a comment\" # \xc3\xa9\n", "x"), "a = \"\xc3\xa9 # not a comment\" #   \n");
  EXPECT_EQ(guard_toml_text("a = '''x\xc3\xa9'''''\nb = \"\"\"\\\"\"\"\"\n", "x"), "a = '''x\xc3\xa9'''''\nb = \"\"\"\\\"\"\"\"\n");
  EXPECT_NE(error_of([&] { (void)guard_toml_text("a = \"x\"\n\xc3\xa9", "x"); }).find("line 2"), std::string::npos);
}

TEST(ReliabilityFixes, AQuoteInsideAValueDoesNotHideNonAsciiFromTheGuard) {
  // The parser reads `0."""01` as one bad number and scans on to the non-ASCII character: the
  // guard took the quotes for a string's start and let U+033E through to __builtin_unreachable()
  // (fuzz/corpus/run_config/run_config-crash-5ad4e307...).
  RunConfig c;
  const char* crash = "[weather]\ntransition = [[0.98, 0.\"\"\"01\xcc\xbe" "9, 0.005], [0.03, 0.96, 0]]\n";
  EXPECT_EQ(error_of([&] { apply_toml(c, crash, "c.toml"); }),
            "c.toml: line 2: a non-ASCII character outside a string or comment");
  for (const char* text :
       {"a = 1\"\xc3\xa9\"\n", "a = 1'\xc3\xa9'\n", "a = \"x\"\"\xc3\xa9\"\n", "a = [1 \"\xc3\xa9\"]\n"}) {
    EXPECT_NE(error_of([&] { (void)guard_toml_text(text, "x"); }).find("non-ASCII"), std::string::npos) << text;
  }
  // Strings where TOML starts them still hold any UTF-8: values, array items (on later lines
  // too), inline tables, quoted keys and table names.
  for (const char* text : {"a = \"\xc3\xa9\"\n", "a = [\"x\", '\xc3\xa9']\n",
                           "a = [\n  \"\xc3\xa9\",\n  \"y\" ]\nb = \"\xc3\xa9\"\n", "a = { b = \"\xc3\xa9\" }\n",
                           "\"\xc3\xa9\" = 1\n", "[t.\"\xc3\xa9\"]\nk = 1\n", "a.'\xc3\xa9' = 1\n",
                           "a = \"\"\"\n\xc3\xa9\n\"\"\"\n"}) {
    EXPECT_EQ(guard_toml_text(text, "x"), text);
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

}  // namespace
}  // namespace smarttaxi
