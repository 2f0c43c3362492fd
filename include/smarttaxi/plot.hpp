/// @file plot.hpp
/// PNG plots and animated GIFs drawn by gnuplot (Debian's gnuplot-nox, pngcairo and gif
/// terminals): the data goes to a temporary folder, gnuplot draws, the picture is renamed into
/// place whole. Throws smarttaxi::Error if gnuplot is missing or fails.
#pragma once

#include <filesystem>
#include <memory>
#include <string>
#include <utility>
#include <vector>

namespace smarttaxi {

/// One line of a line plot, optionally with a shaded band (lo..hi) around it.
struct PlotSeries {
  std::string label;
  std::vector<double> x;
  std::vector<double> y;
  std::vector<double> lo;  ///< band lower edge (empty: no band)
  std::vector<double> hi;  ///< band upper edge
  bool points = false;     ///< draw faint points instead of a line
  bool right_axis = false; ///< plot against the right-hand y axis (LinePlot::y2label)
};

/// A line plot with axes, labels (with units) and a legend.
struct LinePlot {
  std::string title;
  /// The command that made it (smart-taxi train ...), in small grey type at the bottom left (a
  /// picture with its command can be made again); empty: none.
  std::string footnote;
  std::string xlabel;
  std::string ylabel;
  std::string y2label;  ///< label of the right-hand y axis, drawn when a series uses it
  std::vector<PlotSeries> series;
  bool y_from_zero = false;  ///< counts: the left y axis starts at 0, not below it
  int width = 1000;
  int height = 600;
};

/// Where a line plot's key goes: below the x label, in `columns` columns (as many as fit the
/// picture's width), `rows` rows; the bottom margin (in character heights) and the picture's
/// height grown to hold them; labels longer than `max_label_chars` are cut to fit.
struct KeyLayout {
  int columns = 1;
  int rows = 0;
  int bottom_margin = 4;
  int height = 0;
  std::size_t max_label_chars = 0;
};
KeyLayout key_layout(const LinePlot& plot);

/// The left and right y axes of a plot with a right axis: each axis's data range [lo, hi] padded
/// by 4% of its span, widened to hold 0, then one end of one axis moved outwards until 0 sits at
/// the same height on both (so "zero dollars" is one line across the plot). Never narrows a range.
struct YRange {
  double lo = 0;
  double hi = 0;
};
std::pair<YRange, YRange> zero_aligned_ranges(YRange left, YRange right);

/// Draws `plot` to `png`.
void draw_line_plot(const LinePlot& plot, const std::filesystem::path& png);

/// A heatmap: values[row][col], one row per y label, one column per x label.
struct Heatmap {
  std::string title;
  std::string footnote;  ///< as LinePlot's, in the picture's bottom left corner
  std::string xlabel;
  std::string ylabel;
  std::string zlabel;
  std::vector<std::string> xticks;
  std::vector<std::string> yticks;
  std::vector<std::vector<double>> values;
  int width = 900;
  int height = 700;
};

/// Draws `map` to `png`, each cell labelled with its value.
void draw_heatmap(const Heatmap& map, const std::filesystem::path& png);

/// gnuplot is on PATH (an executable file named gnuplot in one of its folders).
bool gnuplot_available();
/// Throws smarttaxi::Error naming `command` and what to do `without` it (--no-plots) unless
/// gnuplot is on PATH: the commands that draw call it before they train, not after.
void require_gnuplot(const std::string& command, const std::string& without = "add --no-plots");

/// Runs a gnuplot script (the caller writes its data files into `workdir`). Throws
/// smarttaxi::Error with gnuplot's first error line on failure.
void run_gnuplot(const std::string& script, const std::filesystem::path& workdir);

/// A gnuplot started ahead of the plot it will draw: its start-up and the pngcairo terminal's
/// font set-up (about 60 ms on this machine, most of a batch's plot) run while the batch trains.
/// While it lives, the next run_gnuplot of this process hands its script to it (through a FIFO)
/// instead of starting gnuplot; errors read as they would there, and if this gnuplot could not
/// start or has died, run_gnuplot starts its own. One plot each; stopped when destroyed unused.
class GnuplotWarm {
 public:
  GnuplotWarm();
  ~GnuplotWarm();
  GnuplotWarm(const GnuplotWarm&) = delete;
  GnuplotWarm& operator=(const GnuplotWarm&) = delete;
  /// A run_gnuplot's script ran in it (whether or not gnuplot then failed).
  bool ran_a_script() const;
  struct Impl;

 private:
  std::unique_ptr<Impl> impl_;
};

/// A fresh temporary folder, removed when the object goes out of scope.
class TempDir {
 public:
  TempDir();
  ~TempDir();
  TempDir(const TempDir&) = delete;
  TempDir& operator=(const TempDir&) = delete;
  const std::filesystem::path& path() const { return path_; }

 private:
  std::filesystem::path path_;
};

/// A moving average over a window (the first points average what is available).
std::vector<double> moving_average(const std::vector<double>& y, std::size_t window);

}  // namespace smarttaxi
