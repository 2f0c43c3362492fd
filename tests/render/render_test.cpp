// render_ansi: nesting of colour wrappers, the '_' taxi, the trailing action line, colour off,
// and its errors. (Byte-exact comparisons with Gymnasium's files: conformance/ansi_test.cpp.)
#include <gtest/gtest.h>

#include <array>
#include <string>

#include "smarttaxi/error.hpp"
#include "smarttaxi/render.hpp"
#include "support/csv.hpp"

namespace smarttaxi {
namespace {

const TaxiModel& model() {
  static const TaxiModel m(TaxiConfig{});
  return m;
}

std::string line(const std::string& text, int i) {
  std::size_t start = 0;
  for (int k = 0; k < i; ++k) start = text.find('\n', start) + 1;
  return text.substr(start, text.find('\n', start) - start);
}

TEST(Render, WrappersNestOnTheSameCell) {
  // Taxi on R, passenger waiting on R, destination R (state 0).
  const std::string text = render_ansi(model(), 0, -1, true);
  EXPECT_EQ(line(text, 1), "|\x1b[35m\x1b[34;1m\x1b[43mR\x1b[0m\x1b[0m\x1b[0m: | : :G|");
  EXPECT_EQ(render_ansi(model(), 0, -1, false), "+---------+\n|R: | : :G|\n| : | : : |\n| : : : : |\n| | : | : |\n"
                                                "|Y| : |B: |\n+---------+\n\n");
}

TEST(Render, PassengerWaitingAndDestinationColours) {
  // Taxi at (2,2), passenger waiting at Y, destination G.
  const std::uint32_t s = model().encode({2, 2, 2, 1});
  const std::string text = render_ansi(model(), s, -1, true);
  EXPECT_EQ(line(text, 1), "|R: | : :\x1b[35mG\x1b[0m|");
  EXPECT_EQ(line(text, 3), "| : :\x1b[43m \x1b[0m: : |");
  EXPECT_EQ(line(text, 5), "|\x1b[34;1mY\x1b[0m| : |B: |");
}

TEST(Render, PassengerAboardShowsUnderscoreOnlyOnABlankCell) {
  const std::uint32_t blank = model().encode({2, 2, 4, 3});
  EXPECT_EQ(line(render_ansi(model(), blank, -1, true), 3), "| : :\x1b[42m_\x1b[0m: : |");
  EXPECT_EQ(line(render_ansi(model(), blank, -1, false), 3), "| : :_: : |");
  const std::uint32_t on_letter = model().encode({4, 0, 4, 3});  // on Y, destination B
  const std::string text = render_ansi(model(), on_letter, -1, true);
  EXPECT_EQ(line(text, 5), "|\x1b[42mY\x1b[0m| : |\x1b[35mB\x1b[0m: |");
  EXPECT_EQ(text.find('_'), std::string::npos);
}

TEST(Render, TrailingLineNamesTheLastAction) {
  const char* names[] = {"South", "North", "East", "West", "Pickup", "Dropoff"};
  const std::string base = render_ansi(model(), 123, -1, true);
  ASSERT_EQ(base.substr(base.size() - 3), "+\n\n");
  for (int a = 0; a < 6; ++a) {
    const std::string text = render_ansi(model(), 123, a, true);
    EXPECT_EQ(text, base.substr(0, base.size() - 1) + "  (" + names[a] + ")\n");
  }
}

TEST(Render, ColourOffIsColourWithEscapesStrippedForEveryStateAndAction) {
  for (std::uint32_t s = 0; s < 500; ++s) {
    for (int a = -1; a < 6; ++a) {
      const std::string plain = render_ansi(model(), s, a, false);
      ASSERT_EQ(plain, test::strip_ansi(render_ansi(model(), s, a, true))) << s << " " << a;
      ASSERT_EQ(plain.size(), 7 * 12 + (a < 0 ? 1U : 5U + std::string(kActionNames[static_cast<std::size_t>(a)]).size()));
    }
  }
}

TEST(Render, NoStateChangeOrRandomness) {
  // render is a pure function of (state, last action): other renders between two calls leave
  // the text the same (nothing is kept from one call to the next).
  const std::string first = render_ansi(model(), 328, 1, true);
  EXPECT_NE(render_ansi(model(), 0, 5, true), first);
  EXPECT_NE(render_ansi(model(), 499, -1, false), first);
  EXPECT_EQ(render_ansi(model(), 328, 1, true), first);
}

TEST(Render, BadStateOrActionIsAnError) {
  EXPECT_THROW(render_ansi(model(), 500, -1), Error);
  EXPECT_THROW(render_ansi(model(), 0xFFFFFFFFU, -1), Error);
  EXPECT_THROW(render_ansi(model(), 0, 6), Error);
  EXPECT_THROW(render_ansi(model(), 0, -2), Error);
  EXPECT_NO_THROW(render_ansi(model(), 499, 5));
}

// The rgb_array picture as render.hpp describes it: Gymnasium's 350 x 550 for its map (50 pixels
// per map character), the stands in Gymnasium's locs_colors (R red ... B blue), the taxi a
// yellow box, green with its passenger aboard, the waiting passenger a blue square on its stand.
TEST(RenderRgb, GymnasiumShapeStandColoursAndTheTaxiYellowOrGreen) {
  const auto px = [](const RgbImage& im, int y, int x) {
    const std::size_t i = (static_cast<std::size_t>(y) * static_cast<std::size_t>(im.width) + static_cast<std::size_t>(x)) * 3;
    return std::array<int, 3>{im.pixels[i], im.pixels[i + 1], im.pixels[i + 2]};
  };
  // The centre of map cell (r, c): line r + 1, character 2c + 1.
  const auto centre = [&](const RgbImage& im, int r, int c) { return px(im, (r + 1) * 50 + 25, (2 * c + 1) * 50 + 25); };
  const auto corner = [&](const RgbImage& im, int r, int c) { return px(im, (r + 1) * 50 + 2, (2 * c + 1) * 50 + 8); };
  // Taxi at (2, 2) empty, passenger waiting at B (4, 3), destination G (0, 4).
  const RgbImage empty = render_rgb(model(), model().encode({2, 2, 3, 1}));
  ASSERT_EQ(empty.height, 350);
  ASSERT_EQ(empty.width, 550);
  ASSERT_EQ(empty.pixels.size(), 350U * 550U * 3U);
  const auto yellow = centre(empty, 2, 2);
  EXPECT_GT(yellow[0], 200);
  EXPECT_GT(yellow[1], 150);
  EXPECT_LT(yellow[2], 60);
  const auto waiting = centre(empty, 4, 3);  // blue square on the blue stand B
  EXPECT_GT(waiting[2], waiting[0] + 100);
  EXPECT_EQ(corner(empty, 0, 0), (std::array<int, 3>{255, 0, 0}));  // R, no frame there (not the destination)
  EXPECT_EQ(corner(empty, 4, 0), (std::array<int, 3>{255, 255, 0}));  // Y
  // The same cells with the passenger aboard: the taxi turns green.
  const RgbImage full = render_rgb(model(), model().encode({2, 2, 4, 1}));
  const auto green = centre(full, 2, 2);
  EXPECT_GT(green[1], green[0] + 80);
  EXPECT_GT(green[1], green[2] + 80);
  EXPECT_NE(green, yellow);
  EXPECT_EQ(corner(full, 4, 3), (std::array<int, 3>{0, 0, 255}));  // B, no passenger waiting now
}

}  // namespace
}  // namespace smarttaxi
