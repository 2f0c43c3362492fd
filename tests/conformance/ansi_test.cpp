// Every file of ansi/ equals render_ansi(...) byte for byte with colour, and the colourless
// render equals the file with its escape codes stripped.
#include <gtest/gtest.h>

#include <algorithm>
#include <filesystem>
#include <regex>
#include <string>
#include <vector>

#include "smarttaxi/render.hpp"
#include "support/csv.hpp"

namespace smarttaxi::test {
namespace {

struct AnsiCase {
  std::string file;
  std::uint32_t state = 0;
  int last_action = -1;
};

std::vector<AnsiCase> ansi_cases() {
  std::vector<AnsiCase> out;
  const std::regex name_re(R"(s(\d+)_a(none|[0-5])\.txt)");
  for (const auto& e : std::filesystem::directory_iterator(gymnasium_data("ansi"))) {
    const std::string name = e.path().filename().string();
    std::smatch m;
    if (!std::regex_match(name, m, name_re)) throw std::runtime_error("unexpected file ansi/" + name);
    AnsiCase c;
    c.file = name;
    c.state = static_cast<std::uint32_t>(parse_int(m[1].str()));
    c.last_action = m[2] == "none" ? -1 : static_cast<int>(parse_int(m[2].str()));
    out.push_back(c);
  }
  std::sort(out.begin(), out.end(), [](const AnsiCase& a, const AnsiCase& b) { return a.file < b.file; });
  return out;
}

TEST(Ansi, EveryFileByteExactWithColour) {
  const TaxiModel model(TaxiConfig{});
  const auto cases = ansi_cases();
  ASSERT_EQ(cases.size(), 80U);
  int with_action = 0;
  for (const AnsiCase& c : cases) {
    const std::string expected = read_file_bytes(gymnasium_data("ansi/" + c.file));
    EXPECT_EQ(render_ansi(model, c.state, c.last_action, true), expected) << c.file;
    with_action += c.last_action >= 0;
  }
  EXPECT_EQ(with_action, 40);
}

TEST(Ansi, ColourOffIsTheFileWithoutEscapeCodes) {
  const TaxiModel model(TaxiConfig{});
  for (const AnsiCase& c : ansi_cases()) {
    const std::string expected = read_file_bytes(gymnasium_data("ansi/" + c.file));
    const std::string plain = render_ansi(model, c.state, c.last_action, false);
    EXPECT_EQ(plain, strip_ansi(expected)) << c.file;
    EXPECT_EQ(plain.find('\x1b'), std::string::npos) << c.file;
  }
}

// Render is the same for every version and variant (it reads only the state and the map).
TEST(Ansi, SameForV4RainyFickle) {
  TaxiConfig config;
  config.version = TaxiVersion::v4;
  config.is_rainy = true;
  config.fickle_passenger = true;
  const TaxiModel model(config);
  for (const AnsiCase& c : ansi_cases()) {
    EXPECT_EQ(render_ansi(model, c.state, c.last_action, true), read_file_bytes(gymnasium_data("ansi/" + c.file)))
        << c.file;
  }
}

}  // namespace
}  // namespace smarttaxi::test
