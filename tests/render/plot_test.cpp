// Plots and pictures drawn from known data and read back: their size, that they are not blank,
// the colours the code gives each series, heatmap cell or taxi where they can be predicted, the
// number of GIF frames, and the moving average against a hand computation.
#include <gtest/gtest.h>

#include <filesystem>
#include <vector>

#include "smarttaxi/atomic_file.hpp"
#include "smarttaxi/error.hpp"
#include "smarttaxi/picture.hpp"
#include "smarttaxi/plot.hpp"
#include "smarttaxi/taxi.hpp"
#include "support/image.hpp"
#include "support/scratch.hpp"

namespace smarttaxi {
namespace {

namespace fs = std::filesystem;

constexpr std::uint32_t kWhite = 0xffffff;
constexpr std::uint32_t kBlue = 0x1f77b4;  // the first series (plot.cpp's kColors)
constexpr std::uint32_t kRed = 0xd62728;   // the second

TEST(MovingAverage, HandComputed) {
  // Window 3; the first points average what is there: 1, (1+2)/2, (1+2+3)/3, then (2+3+7)/3...
  const std::vector<double> y = {1, 2, 3, 7, -2, 4};
  const std::vector<double> want = {1, 1.5, 2, 4, 8.0 / 3.0, 3};
  const std::vector<double> got = moving_average(y, 3);
  ASSERT_EQ(got.size(), want.size());
  for (std::size_t i = 0; i < want.size(); ++i) EXPECT_NEAR(got[i], want[i], 1e-12) << i;
  EXPECT_EQ(moving_average(y, 1), y);
  // A window longer than the data: the running mean.
  const std::vector<double> run = moving_average(y, 100);
  EXPECT_NEAR(run.back(), 15.0 / 6.0, 1e-12);
  EXPECT_TRUE(moving_average({}, 5).empty());
}

TEST(LinePlot, ALongKeyStaysInsideThePictureBelowTheXLabel) {
  // report runs/A runs/B: long run-folder labels. The key used to go in one row past the right
  // edge, and over the x label when it took two rows.
  const test::ScratchDir scratch("smarttaxi-plot-key");
  LinePlot p;
  p.title = "key";
  p.xlabel = "episode";
  p.ylabel = "return";
  for (int k = 0; k < 5; ++k) {
    PlotSeries s{"runs/q-learning-taxi-v3-seed" + std::to_string(k) + "-2026-12-18T17-34-04 (median of 30 seeds)",
                 {0, 1, 2}, {0, 1, static_cast<double>(k)}, {}, {}, false, false};
    p.series.push_back(s);
  }
  const KeyLayout key = key_layout(p);
  EXPECT_GE(key.columns * key.rows, 5);
  EXPECT_GE(key.bottom_margin, key.rows + 4) << "room for the tic labels and the x label above the key";
  EXPECT_GT(key.height, p.height) << "the picture grows with the key's rows";
  const fs::path png = scratch.path() / "key.png";
  draw_line_plot(p, png);
  const test::Rgb img = test::read_png(png.string());
  EXPECT_EQ(img.height, key.height);
  for (int y = 0; y < img.height; ++y) {
    for (int x = img.width - 4; x < img.width; ++x) ASSERT_EQ(img.at(x, y), kWhite) << "drawn at the right edge: " << x << "," << y;
  }
  // Two short labels: one row, the picture as asked.
  LinePlot two = p;
  two.series.resize(2);
  two.series[0].label = "a";
  two.series[1].label = "b";
  EXPECT_EQ(key_layout(two).rows, 1);
  EXPECT_EQ(key_layout(two).height, p.height);
}

TEST(LinePlot, SizeSeriesColoursAndBand) {
  const test::ScratchDir scratch("smarttaxi-plot");
  LinePlot p;
  p.title = "known data";
  p.xlabel = "episode";
  p.ylabel = "return";
  p.width = 640;
  p.height = 480;
  PlotSeries a{"a", {}, {}, {}, {}, false, false};
  for (int i = 0; i < 50; ++i) {
    a.x.push_back(i);
    a.y.push_back(i % 10);
  }
  p.series.push_back(a);
  const fs::path one = scratch.path() / "one.png";
  draw_line_plot(p, one);
  const test::Rgb img1 = test::read_png(one.string());
  EXPECT_EQ(img1.width, 640);
  EXPECT_EQ(img1.height, 480);
  EXPECT_EQ(img1.at(0, 0), kWhite);  // the background at the corner
  EXPECT_GT(img1.count_not(kWhite), 640U * 480U / 100U) << "not blank";
  EXPECT_GT(img1.count(kBlue, 8), 200U) << "the first series is drawn in its colour";
  EXPECT_EQ(img1.count(kRed, 8), 0U) << "no second series";

  // A second series with a band: its line in the second colour, and the band a light tint of it
  // (20% of the colour over white: #f7d3d4).
  PlotSeries b{"b", a.x, {}, {}, {}, false, false};
  for (int i = 0; i < 50; ++i) {
    b.y.push_back(20 - (i % 10));
    b.lo.push_back(b.y.back() - 1);
    b.hi.push_back(b.y.back() + 1);
  }
  p.series.push_back(b);
  const fs::path two = scratch.path() / "two.png";
  draw_line_plot(p, two);
  const test::Rgb img2 = test::read_png(two.string());
  EXPECT_GT(img2.count(kBlue, 8), 200U);
  EXPECT_GT(img2.count(kRed, 8), 200U);
  EXPECT_GT(img2.count(0xf7d3d4, 4), 2000U) << "the band is filled";
}

// A 3x2 heatmap of the values 0..5.
Heatmap known_grid() {
  Heatmap h;
  h.title = "known grid";
  h.xlabel = "alpha";
  h.ylabel = "gamma";
  h.zlabel = "value";
  h.xticks = {"0.1", "0.5", "0.9"};
  h.yticks = {"0.9", "0.99"};
  h.values = {{0, 1, 2}, {3, 4, 5}};
  return h;
}

TEST(Heatmap, EndsOfThePaletteAreTheSmallestAndLargestCells) {
  const test::ScratchDir scratch("smarttaxi-plot");
  Heatmap h = known_grid();
  const fs::path png = scratch.path() / "h.png";
  draw_heatmap(h, png);
  const test::Rgb img = test::read_png(png.string());
  EXPECT_EQ(img.width, 900);
  EXPECT_EQ(img.height, 700);
  EXPECT_EQ(img.at(0, 0), kWhite);
  // Six cells of roughly (600/3)·(500/2) pixels: the smallest value is the palette's first colour,
  // the largest its last (plot.cpp's viridis-like palette), each over a whole cell.
  EXPECT_GT(img.count(0x440154, 3), 10000U) << "the cell of the smallest value";
  EXPECT_GT(img.count(0xfde725, 3), 10000U) << "the cell of the largest value";
  // A flat grid is one colour: no cell is the largest's yellow unless it is the top.
  h.values = {{1, 1, 1}, {1, 1, 2}};
  draw_heatmap(h, png);
  const test::Rgb img2 = test::read_png(png.string());
  EXPECT_GT(img2.count(0x440154, 3), 5U * 10000U) << "five cells at the minimum";
  EXPECT_GT(img2.count(0xfde725, 3), 10000U);
}

// A grid of one row (a sweep whose second parameter has one value) and one cell: each cell is
// drawn ("with image" drew none: axes, ticks and a colour bar around nothing).
TEST(Heatmap, OneRowAndOneCellAreDrawn) {
  const test::ScratchDir scratch("smarttaxi-plot");
  Heatmap h = known_grid();
  h.yticks = {"0.9"};
  h.values = {{0, 1, 2}};
  const fs::path png = scratch.path() / "row.png";
  draw_heatmap(h, png);
  const test::Rgb img = test::read_png(png.string());
  EXPECT_GT(img.count(0x440154, 3), 30000U) << "the smallest value's cell, a third of the plot";
  EXPECT_GT(img.count(0xfde725, 3), 30000U) << "the largest value's cell";
  EXPECT_EQ(test::columns_of_cells(img, 100), 3);
  h.xticks = {"0.1"};
  h.values = {{-505}};
  draw_heatmap(h, png);
  const test::Rgb one = test::read_png(png.string());
  EXPECT_EQ(test::columns_of_cells(one, 300), 1) << "one cell across the plot";
}

// A gnuplot started ahead (GnuplotWarm) draws the next plot as one started for it would: the same
// bytes; the plot after it starts its own; a script error reads as without it.
TEST(GnuplotWarm, DrawsTheNextPlotAsAFreshGnuplotAndReportsItsErrors) {
  const test::ScratchDir scratch("smarttaxi-plot");
  const Heatmap h = known_grid();
  draw_heatmap(h, scratch.path() / "cold.png");
  {
    const GnuplotWarm warm;
    draw_heatmap(h, scratch.path() / "warm.png");
    EXPECT_TRUE(warm.ran_a_script());
    draw_heatmap(h, scratch.path() / "after.png");  // the warm one is used up: a fresh gnuplot
  }
  const std::string cold = read_file(scratch.path() / "cold.png");
  EXPECT_EQ(read_file(scratch.path() / "warm.png"), cold);
  EXPECT_EQ(read_file(scratch.path() / "after.png"), cold);

  const TempDir dir;
  std::string cold_error, warm_error;
  try {
    run_gnuplot("set output 'x.png'\nplot nosuchfunction(x)\n", dir.path());
  } catch (const Error& e) {
    cold_error = e.what();
  }
  {
    const GnuplotWarm warm;
    try {
      run_gnuplot("set output 'x.png'\nplot nosuchfunction(x)\n", dir.path());
    } catch (const Error& e) {
      warm_error = e.what();
    }
    EXPECT_TRUE(warm.ran_a_script());
  }
  EXPECT_NE(cold_error.find("gnuplot failed: line 2: undefined function"), std::string::npos) << cold_error;
  EXPECT_EQ(warm_error, cold_error);
  // One left unused is stopped with its folder: nothing waits on it.
  {
    const GnuplotWarm unused;
    EXPECT_FALSE(unused.ran_a_script());
  }
}

// income.png's two axes: the cumulative income on the left, the moving average on the right,
// with zero dollars at one height across the plot (it was not: 0 on the left sat below 0 on the
// right).
TEST(LinePlot, TheTwoYAxesPutZeroAtOneHeightAndHoldTheirData) {
  const auto zero_at = [](const YRange& r) { return -r.lo / (r.hi - r.lo); };
  const auto check = [&](YRange left, YRange right) {
    const auto [l, r] = zero_aligned_ranges(left, right);
    EXPECT_NEAR(zero_at(l), zero_at(r), 1e-12) << left.lo << ".." << left.hi << " / " << right.lo << ".." << right.hi;
    EXPECT_LE(l.lo, std::min(0.0, left.lo));
    EXPECT_GE(l.hi, std::max(0.0, left.hi));
    EXPECT_LE(r.lo, std::min(0.0, right.lo));
    EXPECT_GE(r.hi, std::max(0.0, right.hi));
    EXPECT_GT(l.hi, l.lo);
    EXPECT_GT(r.hi, r.lo);
  };
  check({-200, 10000}, {-10, 15});  // the picture that showed it: 0 at 2% on the left, 40% on the right
  check({0, 10000}, {-10, 15});     // all income positive on the left
  check({-50, 0}, {2, 5});          // all negative on one axis, all positive on the other
  check({-3, -1}, {-8, -2});        // both below zero
  check({0, 0}, {1, 3});            // a flat zero line
  // The example by hand: padded left [-608, 10408] puts 0 at 608/11016 = 5.5%; right [-11, 16]
  // at 11/27 = 40.7%; the left bottom is lowered to -0.407 * 10408 / 0.593 = -7145.
  const auto [l, r] = zero_aligned_ranges({-200, 10000}, {-10, 15});
  EXPECT_NEAR(r.lo, -11, 1e-9);
  EXPECT_NEAR(r.hi, 16, 1e-9);
  EXPECT_NEAR(l.hi, 10408, 1e-9);
  EXPECT_NEAR(l.lo, -11.0 / 27 * 10408 / (16.0 / 27), 1e-6);
}

TEST(EpisodeGif, OneFramePerStepAndTheTaxiColourFollowsThePassenger) {
  const test::ScratchDir scratch("smarttaxi-plot");
  const TaxiModel m{TaxiConfig{}};
  // Taxi at (1,0), passenger waiting at R (0,0), destination G: North, Pickup, East.
  std::vector<EpisodeFrame> frames;
  const std::uint32_t states[] = {m.encode({1, 0, 0, 1}), m.encode({0, 0, 0, 1}), m.encode({0, 0, 4, 1}),
                                  m.encode({0, 1, 4, 1})};
  const int actions[] = {-1, 1, 4, 2};
  double ret = 0;
  for (int i = 0; i < 4; ++i) {
    EpisodeFrame f;
    f.taxi_state = states[i];
    f.step = i;
    f.last_action = actions[i];
    f.reward = i == 0 ? 0 : -1;
    ret += f.reward;
    f.ret = ret;
    f.episode = 1;
    frames.push_back(f);
  }
  const fs::path gif = scratch.path() / "e.gif";
  draw_episode_gif(m, frames, gif, 100);
  const std::vector<test::Rgb> shown = test::read_gif_frames(gif.string());
  ASSERT_EQ(shown.size(), 4U);
  constexpr std::uint32_t kEmpty = 0xffcc00, kAboard = 0x2ca02c, kPassenger = 0x1f4fd6;
  for (std::size_t i = 0; i < shown.size(); ++i) {
    EXPECT_EQ(shown[i].width, 560);
    EXPECT_EQ(shown[i].height, 520);
    const bool aboard = i >= 2;
    EXPECT_EQ(shown[i].count(kEmpty, 6) > 300, !aboard) << "frame " << i;
    EXPECT_EQ(shown[i].count(kAboard, 6) > 300, aboard) << "frame " << i;
    EXPECT_EQ(shown[i].count(kPassenger, 6) > 50, !aboard) << "the waiting passenger, frame " << i;
  }
}

// After the drop-off the state's passenger index is the destination (Gymnasium's encoding), so
// without the delivered mark the last frame showed a passenger waiting at G.
TEST(EpisodeGif, TheLastFrameOfADeliveryShowsThePassengerDelivered) {
  const test::ScratchDir scratch("smarttaxi-plot");
  const TaxiModel m{TaxiConfig{}};
  EpisodeFrame before;  // at G with the passenger aboard, destination G
  before.taxi_state = m.encode({0, 4, 4, 1});
  EpisodeFrame after = before;  // Dropoff: the passenger is at G, its destination
  after.taxi_state = m.encode({0, 4, 1, 1});
  after.step = 1;
  after.last_action = 5;
  after.reward = 20;
  after.ret = 20;
  after.delivered = true;
  const fs::path gif = scratch.path() / "d.gif";
  draw_episode_gif(m, {before, after}, gif, 100);
  const std::vector<test::Rgb> shown = test::read_gif_frames(gif.string());
  ASSERT_EQ(shown.size(), 2U);
  constexpr std::uint32_t kEmpty = 0xffcc00, kGreen = 0x2ca02c, kWaiting = 0x1f4fd6;
  EXPECT_GT(shown[1].count(kEmpty, 6), 300U) << "the taxi is empty again";
  EXPECT_LT(shown[1].count(kWaiting, 6), 10U) << "no passenger waiting";
  EXPECT_GT(shown[1].count(kGreen, 6), 50U) << "the delivered passenger's dot";
  // The same state not marked delivered is drawn as a passenger waiting at G.
  after.delivered = false;
  draw_episode_gif(m, {after}, gif, 100);
  EXPECT_GT(test::read_gif_frames(gif.string()).at(0).count(kWaiting, 6), 50U);
}

}  // namespace
}  // namespace smarttaxi
