#include "smarttaxi/plot.hpp"

#include <errno.h>
#include <fcntl.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <mutex>

#include <fmt/format.h>

#include "smarttaxi/atomic_file.hpp"
#include "smarttaxi/error.hpp"

namespace smarttaxi {

namespace {

// gnuplot string literal (single quotes; a quote is doubled).
std::string q(const std::string& s) {
  std::string out = "'";
  for (char c : s) {
    if (c == '\'') out += "''";
    else out += c;
  }
  return out + "'";
}

constexpr const char* kColors[] = {"#1f77b4", "#d62728", "#2ca02c", "#ff7f0e", "#9467bd",
                                   "#8c564b", "#e377c2", "#7f7f7f", "#bcbd22", "#17becf"};

void publish(const std::filesystem::path& tmp_png, const std::filesystem::path& png) {
  write_file_atomic(png, read_file(tmp_png));
}

}  // namespace

TempDir::TempDir() {
  std::string templ = (std::filesystem::temp_directory_path() / "smart-taxi-XXXXXX").string();
  if (::mkdtemp(templ.data()) == nullptr) throw Error("cannot create a temporary folder");
  path_ = templ;
}

TempDir::~TempDir() {
  std::error_code ec;
  std::filesystem::remove_all(path_, ec);
}

bool gnuplot_available() {
  const char* path = std::getenv("PATH");
  std::string dirs = path != nullptr ? path : "/usr/bin:/bin";
  std::size_t start = 0;
  while (start <= dirs.size()) {
    const std::size_t end = std::min(dirs.find(':', start), dirs.size());
    const std::string d = end > start ? dirs.substr(start, end - start) : ".";
    const std::string exe = d + "/gnuplot";
    if (::access(exe.c_str(), X_OK) == 0) return true;
    start = end + 1;
  }
  return false;
}

void require_gnuplot(const std::string& command, const std::string& without) {
  if (gnuplot_available()) return;
  throw Error(fmt::format("gnuplot is not installed, and {} draws its plots with it: install it (scripts/install-deps.sh "
                          "or apt-get install gnuplot-nox) or {}",
                          command, without));
}

namespace {

// The error of a gnuplot run from its log: its "line N: ..." message, else its first line.
Error gnuplot_error(const std::string& log) {
  std::string first;
  for (std::size_t i = 0; i < log.size() && log[i] != '\n'; ++i) first += log[i];
  const auto pos = log.find("line ");
  if (pos != std::string::npos) first = log.substr(pos, log.find('\n', pos) - pos);
  return Error(fmt::format("gnuplot failed: {}", first.empty() ? "no output" : first));
}

// Writes a plot's script as workdir/plot.gp (a scratch file: not atomic, not synced).
void write_script(const std::string& script, const std::filesystem::path& workdir) {
  const auto script_path = workdir / "plot.gp";
  std::ofstream out(script_path);
  out << script;
  if (!out) throw Error(fmt::format("cannot write '{}'", script_path.string()));
}

// Waits for child `pid`; its wait status, or -1.
int wait_child(pid_t pid) {
  int status = 0;
  while (::waitpid(pid, &status, 0) < 0) {
    if (errno != EINTR) return -1;
  }
  return status;
}

}  // namespace

// A gnuplot that reads its commands from a pipe of this process: `gnuplot -e WARM-UP -` for a
// GnuplotWarm (the warm-up draws a small plot with text to /dev/null: the terminal and its fonts
// set up), `gnuplot -` for a plot's own. `run` sends `cd` to the plot's folder and `load` its
// plot.gp, as `gnuplot plot.gp` would run it there (its errors name the same lines). Its output
// goes to a file already unlinked, and if this process ends first the pipe closes and gnuplot,
// reading its end, exits: nothing is left.
struct GnuplotWarm::Impl {
  pid_t pid = -1;
  int to_gnuplot = -1;  // the pipe's write end
  int log = -1;         // gnuplot's standard output and error
  bool ran = false;

  explicit Impl(bool warm_up) {
    std::string templ = (std::filesystem::temp_directory_path() / "smart-taxi-gnuplot-XXXXXX").string();
    log = ::mkostemp(templ.data(), O_CLOEXEC);
    if (log < 0) return;
    ::unlink(templ.c_str());
    int fds[2];
    if (::pipe2(fds, O_CLOEXEC) != 0) return;
    posix_spawn_file_actions_t fa;
    posix_spawn_file_actions_init(&fa);
    posix_spawn_file_actions_adddup2(&fa, fds[0], 0);
    posix_spawn_file_actions_adddup2(&fa, log, 1);
    posix_spawn_file_actions_adddup2(&fa, log, 2);
    std::string gnuplot = "gnuplot";
    std::string e = "-e";
    std::string warm =
        "set terminal pngcairo size 320,200 enhanced font 'Sans,11'; set output '/dev/null'; "
        "set title 'warm-up'; plot x title 'x'; set output";
    std::string from_stdin = "-";
    char* warm_argv[] = {gnuplot.data(), e.data(), warm.data(), from_stdin.data(), nullptr};
    char* cold_argv[] = {gnuplot.data(), from_stdin.data(), nullptr};
    char** argv = warm_up ? warm_argv : cold_argv;
    pid_t child = -1;
    const bool started = ::posix_spawnp(&child, "gnuplot", &fa, nullptr, argv, environ) == 0;
    posix_spawn_file_actions_destroy(&fa);
    ::close(fds[0]);
    if (!started) {
      ::close(fds[1]);
      return;
    }
    pid = child;
    to_gnuplot = fds[1];
  }
  ~Impl() {
    stop();
    if (log >= 0) ::close(log);
  }
  Impl(const Impl&) = delete;
  Impl& operator=(const Impl&) = delete;

  // What gnuplot wrote to its log.
  std::string log_text() const {
    std::string out;
    char buf[4096];
    for (off_t at = 0;;) {
      const ssize_t n = ::pread(log, buf, sizeof buf, at);
      if (n <= 0) break;
      out.append(buf, static_cast<std::size_t>(n));
      at += n;
    }
    return out;
  }

  // Runs `script` in `workdir` by this gnuplot and waits for it: true once it ran (throws its
  // error if it failed), false if this gnuplot is gone (the caller runs its own).
  bool run(const std::string& script, const std::filesystem::path& workdir) {
    if (pid < 0) return false;
    write_script(script, workdir);
    const std::string command = "cd " + q(workdir.string()) + "; load 'plot.gp'\n";
    // A gnuplot that died (its warm-up failed) makes the write raise SIGPIPE: blocked here, and
    // taken if it came.
    sigset_t pipe_set, old_set;
    sigemptyset(&pipe_set);
    sigaddset(&pipe_set, SIGPIPE);
    ::pthread_sigmask(SIG_BLOCK, &pipe_set, &old_set);
    bool written = true;
    for (std::size_t off = 0; off < command.size();) {
      const ssize_t n = ::write(to_gnuplot, command.data() + off, command.size() - off);
      if (n < 0 && errno == EINTR) continue;
      if (n <= 0) {
        written = false;
        break;
      }
      off += static_cast<std::size_t>(n);
    }
    ::close(to_gnuplot);  // its end of input: gnuplot exits after the plot
    to_gnuplot = -1;
    const timespec now{0, 0};
    while (::sigtimedwait(&pipe_set, nullptr, &now) == SIGPIPE) {
    }
    ::pthread_sigmask(SIG_SETMASK, &old_set, nullptr);
    const int status = wait_child(pid);
    pid = -1;
    if (!written) return false;
    ran = true;
    if (status == -1 || !WIFEXITED(status) || WEXITSTATUS(status) != 0) throw gnuplot_error(log_text());
    return true;
  }

  void stop() {
    if (to_gnuplot >= 0) {
      ::close(to_gnuplot);
      to_gnuplot = -1;
    }
    if (pid < 0) return;
    ::kill(pid, SIGTERM);
    (void)wait_child(pid);
    pid = -1;
  }
};

namespace {
std::mutex g_warm_mu;
GnuplotWarm::Impl* g_warm = nullptr;  // the one a run_gnuplot may take
}  // namespace

GnuplotWarm::GnuplotWarm() : impl_(std::make_unique<Impl>(true)) {
  std::lock_guard lock(g_warm_mu);
  if (g_warm == nullptr) g_warm = impl_.get();
}

bool GnuplotWarm::ran_a_script() const { return impl_ && impl_->ran; }

GnuplotWarm::~GnuplotWarm() {
  if (!impl_) return;
  {
    std::lock_guard lock(g_warm_mu);
    if (g_warm == impl_.get()) g_warm = nullptr;
  }
  impl_->stop();
}

void run_gnuplot(const std::string& script, const std::filesystem::path& workdir) {
  GnuplotWarm::Impl* warm = nullptr;
  {
    std::lock_guard lock(g_warm_mu);
    std::swap(warm, g_warm);  // one plot each
  }
  if (warm != nullptr && warm->run(script, workdir)) return;
  GnuplotWarm::Impl own(false);  // no warm one (or it is gone): one for this plot
  if (own.pid < 0) {
    throw Error("gnuplot is not installed (run scripts/install-deps.sh or apt-get install gnuplot-nox, or add --no-plots)");
  }
  if (!own.run(script, workdir)) throw gnuplot_error(own.log_text());  // it died before it read the script
}

std::vector<double> moving_average(const std::vector<double>& y, std::size_t window) {
  std::vector<double> out(y.size());
  double sum = 0;
  for (std::size_t i = 0; i < y.size(); ++i) {
    sum += y[i];
    if (i >= window) sum -= y[i - window];
    out[i] = sum / static_cast<double>(std::min(i + 1, window));
  }
  return out;
}

namespace {

// The footnote's gnuplot label: small grey type in the top left corner, above the title (the
// top margin grown by a line for it; the bottom holds the x label and the key), cut with "..."
// to about the characters that fit the width (Sans 8: about 5 pixels a character).
std::string footnote_label(const std::string& text, int width, int height) {
  if (text.empty()) return "";
  const auto fit = static_cast<std::size_t>(std::max(20, width / 5 - 4));
  const std::string shown = text.size() <= fit ? text : text.substr(0, fit - 3) + "...";
  const double y = 1.0 - 12.0 / static_cast<double>(std::max(height, 100));
  return fmt::format("set tmargin 4\nset label 99 {} at screen 0.008, screen {} left font 'Sans,8' tc rgb '#707070' "
                     "noenhanced\n",
                     q(shown), y);
}

}  // namespace

KeyLayout key_layout(const LinePlot& plot) {
  KeyLayout k;
  std::size_t entries = 0, longest = 0;
  for (const PlotSeries& s : plot.series) {
    ++entries;
    longest = std::max(longest, s.label.size());
  }
  if (entries == 0) return k;
  // About 7 pixels a character at Sans 11, the line sample and gaps about 7 characters more.
  constexpr int kCharPx = 7;
  const int usable = std::max(kCharPx * 20, plot.width - 4 * kCharPx);
  k.max_label_chars = static_cast<std::size_t>(usable / kCharPx - 7);
  const std::size_t label = std::min(longest, k.max_label_chars);
  const int entry_px = static_cast<int>(label + 7) * kCharPx;
  k.columns = std::max(1, std::min(static_cast<int>(entries), usable / entry_px));
  k.rows = static_cast<int>((entries + static_cast<std::size_t>(k.columns) - 1) / static_cast<std::size_t>(k.columns));
  // Below the plot: the tic labels, the x label, then the key's rows (character heights).
  k.bottom_margin = 5 + k.rows;  // one more line: the key's top row clear of the x label
  k.height = plot.height + std::max(0, k.rows - 1) * 18;
  if (!plot.footnote.empty()) k.height += 16;  // a line above the title for the command
  return k;
}

std::pair<YRange, YRange> zero_aligned_ranges(YRange left, YRange right) {
  YRange r[2] = {left, right};
  double f[2];  // the height of 0 on each axis, as a fraction of it from the bottom
  for (int i = 0; i < 2; ++i) {
    const double pad = 0.04 * (r[i].hi - r[i].lo);
    r[i].lo = std::min(0.0, r[i].lo - pad);
    r[i].hi = std::max(0.0, r[i].hi + pad);
    if (r[i].hi == r[i].lo) r[i] = {-1, 1};
    f[i] = -r[i].lo / (r[i].hi - r[i].lo);
  }
  // One height for both: the higher zero if below the top, else the lower if above the bottom.
  const double hi_f = std::max(f[0], f[1]), lo_f = std::min(f[0], f[1]);
  const double target = hi_f < 1 ? hi_f : lo_f > 0 ? lo_f : 0.5;
  for (int i = 0; i < 2; ++i) {
    if (f[i] < target) r[i].lo = -target * r[i].hi / (1 - target);  // lower the bottom
    if (f[i] > target) r[i].hi = -r[i].lo * (1 - target) / target;  // raise the top
  }
  return {r[0], r[1]};
}

void draw_line_plot(const LinePlot& plot, const std::filesystem::path& png) {
  const KeyLayout key = key_layout(plot);
  auto title_of = [&](const std::string& label) {
    // A label too long for the picture is cut (its end kept: run folders differ there).
    if (label.size() <= key.max_label_chars) return label;
    return "..." + label.substr(label.size() - (key.max_label_chars - 3));
  };
  TempDir dir;
  std::string cmds;
  bool y2 = false;
  for (std::size_t k = 0; k < plot.series.size(); ++k) {
    const PlotSeries& s = plot.series[k];
    const char* axes = s.right_axis ? " axes x1y2" : "";
    y2 = y2 || s.right_axis;
    std::string data;
    const bool band = !s.lo.empty() && s.lo.size() == s.x.size() && s.hi.size() == s.x.size();
    for (std::size_t i = 0; i < s.x.size() && i < s.y.size(); ++i) {
      data += band ? fmt::format("{} {} {} {}\n", s.x[i], s.y[i], s.lo[i], s.hi[i]) : fmt::format("{} {}\n", s.x[i], s.y[i]);
    }
    const std::string file = fmt::format("series{}.dat", k);
    write_file_atomic(dir.path() / file, data);
    const char* color = kColors[k % std::size(kColors)];
    if (band) {
      cmds += fmt::format("{} using 1:3:4{} with filledcurves fc rgb '{}' fs transparent solid 0.2 noborder notitle, ",
                          q(file), axes, color);
    }
    if (s.points) {
      cmds += fmt::format("{} using 1:2{} with points pt 7 ps 0.3 lc rgb '{}' title {}, ", q(file), axes, color,
                          q(title_of(s.label)));
    } else {
      cmds += fmt::format("{} using 1:2{} with lines lw 2 lc rgb '{}' title {}, ", q(file), axes, color,
                          q(title_of(s.label)));
    }
  }
  if (cmds.empty()) throw Error("nothing to plot");
  // With a right axis: both y ranges set, zero level across (zero_aligned_ranges).
  std::string ranges;
  if (y2) {
    YRange side[2] = {{INFINITY, -INFINITY}, {INFINITY, -INFINITY}};
    for (const PlotSeries& s : plot.series) {
      YRange& r = side[s.right_axis ? 1 : 0];
      for (double v : s.y) {
        if (!std::isfinite(v)) continue;
        r.lo = std::min(r.lo, v);
        r.hi = std::max(r.hi, v);
      }
    }
    for (YRange& r : side) {
      if (!(r.lo <= r.hi)) r = {0, 0};  // an axis without data
    }
    const auto [left, right] = zero_aligned_ranges(side[0], side[1]);
    ranges = fmt::format("set yrange [{}:{}]\nset y2range [{}:{}]\n", left.lo, left.hi, right.lo, right.hi);
  }
  cmds.resize(cmds.size() - 2);
  const std::string script = fmt::format(
      "set terminal pngcairo size {},{} enhanced font 'Sans,11'\n"
      "set output 'out.png'\n"
      "set title {} noenhanced\nset xlabel {} noenhanced\nset ylabel {} noenhanced\n"
      "set grid lc rgb '#dddddd'\n"
      // The key below the x label, in as many columns as fit the width, the bottom margin
      // grown by its rows (it neither covers the x label nor runs off the right edge).
      "set key outside below center horizontal maxcols {} noenhanced\nset bmargin {}\n"
      "{}"
      "set border lw 1\n"
      "{}"
      "{}"
      "plot {}\n",
      plot.width, key.height, q(plot.title), q(plot.xlabel), q(plot.ylabel), key.columns, key.bottom_margin,
      !ranges.empty()    ? ranges
      : plot.y_from_zero ? "set offsets graph 0, graph 0, graph 0.04, graph 0\nset yrange [0:*]\n"
                         : "set offsets graph 0, graph 0, graph 0.04, graph 0.04\n",
      y2 ? fmt::format("set y2label {} noenhanced\nset y2tics\nset ytics nomirror\n", q(plot.y2label)) : std::string(),
      footnote_label(plot.footnote, plot.width, key.height), cmds);
  run_gnuplot(script, dir.path());
  publish(dir.path() / "out.png", png);
}

void draw_heatmap(const Heatmap& map, const std::filesystem::path& png) {
  if (map.values.empty() || map.values.size() != map.yticks.size()) throw Error("heatmap: rows do not match the y labels");
  TempDir dir;
  std::string data;
  for (std::size_t r = 0; r < map.values.size(); ++r) {
    if (map.values[r].size() != map.xticks.size()) throw Error("heatmap: columns do not match the x labels");
    for (std::size_t c = 0; c < map.values[r].size(); ++c) data += fmt::format("{} {} {}\n", c, r, map.values[r][c]);
    data += "\n";
  }
  write_file_atomic(dir.path() / "grid.dat", data);
  // Every cell the same value: gnuplot warns of an empty colour range; a range around it instead.
  double lo = std::numeric_limits<double>::infinity(), hi = -lo;
  for (const auto& row : map.values) {
    for (const double v : row) {
      if (std::isfinite(v)) {
        lo = std::min(lo, v);
        hi = std::max(hi, v);
      }
    }
  }
  const std::string one_value_range =
      lo == hi ? fmt::format("set cbrange [{}:{}]\n", lo - 0.5 - std::fabs(lo) * 0.01, hi + 0.5 + std::fabs(hi) * 0.01) : "";
  std::string xt, yt;
  for (std::size_t c = 0; c < map.xticks.size(); ++c) xt += fmt::format("{}{} {}", c ? ", " : "", q(map.xticks[c]), c);
  for (std::size_t r = 0; r < map.yticks.size(); ++r) yt += fmt::format("{}{} {}", r ? ", " : "", q(map.yticks[r]), r);
  const std::string script = fmt::format(
      "set terminal pngcairo size {},{} enhanced font 'Sans,11'\n"
      "set output 'out.png'\n"
      "set title {} noenhanced\nset xlabel {} noenhanced\nset ylabel {} noenhanced\n"
      "set cblabel {} noenhanced\n"
      "set xtics ({})\nset ytics ({})\n"
      "set xrange [-0.5:{}]\nset yrange [-0.5:{}]\n"
      "set palette defined (0 '#440154', 1 '#31688e', 2 '#35b779', 3 '#fde725')\n"
      "{}{}"
      // Each cell a box of its own ("with image" infers a cell's size from its neighbours, and
      // drew nothing for a grid of one row or one column).
      "plot 'grid.dat' using 1:2:(0.5):(0.5):3 with boxxy fs solid 1.0 noborder fc palette notitle, "
      "'grid.dat' using 1:2:(sprintf('%.3g',$3)) with labels tc rgb 'white' font 'Sans,10' notitle\n",
      map.width, map.height, q(map.title), q(map.xlabel), q(map.ylabel), q(map.zlabel), xt, yt,
      static_cast<double>(map.xticks.size()) - 0.5, static_cast<double>(map.yticks.size()) - 0.5, one_value_range,
      footnote_label(map.footnote, map.width, map.height));
  run_gnuplot(script, dir.path());
  publish(dir.path() / "out.png", png);
}

}  // namespace smarttaxi
