#include "smarttaxi/picture.hpp"

#include <algorithm>

#include <fmt/format.h>

#include "smarttaxi/atomic_file.hpp"
#include "smarttaxi/error.hpp"
#include "smarttaxi/plot.hpp"

namespace smarttaxi {

namespace {

// The passenger's dot: waiting at its stand, or delivered at its destination.
constexpr const char* kWaitingColor = "#1f4fd6";
constexpr const char* kDeliveredColor = "#2ca02c";

constexpr const char* kLetterColors[] = {"#f4b6b6", "#b6e3b6", "#f4ecb0", "#b6c8f4", "#e0c8f0", "#c8f0f0"};

// The legend under the grid (set in every frame: each frame starts with `unset label`).
std::string legend(bool weather) {
  std::string g =
      "set label 1000 'taxi: yellow empty, green with the passenger   passenger dot: blue waiting, green delivered' "
      "at screen 0.5,0.055 center font 'Sans,9'\n";
  g += fmt::format("set label 1001 'magenta frame: destination{}' at screen 0.5,0.02 center font 'Sans,9'\n",
                   weather ? "   red wall: road closed by the weather" : "");
  return g;
}

// gnuplot commands that draw one frame (the grid has y growing downwards: row 0 at the top).
std::string frame_commands(const TaxiModel& model, const EpisodeFrame& f) {
  const TaxiMap& base = model.map();
  const TaxiMap& map = f.roads ? f.roads->map() : base;
  if (map.rows() != base.rows() || map.cols() != base.cols() || map.num_locs() != base.num_locs()) {
    throw Error("episode picture: a frame's road map has another grid than the drawing's");
  }
  const int R = map.rows(), C = map.cols(), L = map.num_locs();
  const TaxiState t = model.decode(f.taxi_state);
  std::string g = "unset object\nunset label\nunset arrow\n";
  g += legend(f.roads != nullptr);
  int obj = 1;
  const std::string sky = f.weather == "rainy" ? "#dfe8f2" : f.weather == "snowy" ? "#f4f7fb" : "#ffffff";
  g += fmt::format("set object {} rect from 0,0 to {},{} fc rgb '{}' fs solid 1.0 noborder behind\n", obj++, C, R, sky);
  for (int i = 0; i < L; ++i) {
    auto [r, c] = map.loc(i);
    g += fmt::format("set object {} rect from {},{} to {},{} fc rgb '{}' fs solid 1.0 noborder behind\n", obj++, c, r,
                     c + 1, r + 1, kLetterColors[i % 6]);
    g += fmt::format("set label {} '{}' at {},{} left font 'Sans Bold,14' tc rgb '#555555' front\n", obj++,
                     map.loc_letter(i), c + 0.06, r + 0.2);
  }
  // Destination: a magenta frame around its stand.
  auto [dr, dc] = map.loc(t.dest);
  g += fmt::format("set object {} rect from {},{} to {},{} fs empty border lc rgb '#c000c0' lw 5 front\n", obj++,
                   dc + 0.05, dr + 0.05, dc + 0.95, dr + 0.95);
  // Grid lines and walls.
  int arrow = 1;
  for (int r = 0; r <= R; ++r) {
    g += fmt::format("set arrow {} from 0,{} to {},{} nohead lc rgb '{}' lw {} front\n", arrow++, r, C, r,
                     (r == 0 || r == R) ? "#222222" : "#dddddd", (r == 0 || r == R) ? 6 : 1);
  }
  for (int c = 0; c <= C; ++c) {
    for (int r = 0; r < R; ++r) {
      const bool wall = c == 0 || c == C || !map.open_east(r, c - 1);
      const bool closed = wall && c > 0 && c < C && base.open_east(r, c - 1);  // closed by the weather
      g += fmt::format("set arrow {} from {},{} to {},{} nohead lc rgb '{}' lw {} front\n", arrow++, c, r, c, r + 1,
                       closed ? "#d62728" : wall ? "#222222" : "#dddddd", wall ? 6 : 1);
    }
  }
  // Taxi and passenger.
  const bool aboard = t.pass == L;
  g += fmt::format("set object {} rect from {},{} to {},{} fc rgb '{}' fs solid 1.0 border lc rgb '#333333' lw 2 front\n",
                   obj++, t.col + 0.22, t.row + 0.3, t.col + 0.78, t.row + 0.72, aboard ? "#2ca02c" : "#ffcc00");
  g += fmt::format("set label {} 'TAXI' at {},{} center font 'Sans Bold,9' tc rgb '#222222' front\n", obj++,
                   t.col + 0.5, t.row + 0.51);
  if (!aboard) {
    auto [pr, pc] = map.loc(t.pass);
    g += fmt::format("set object {} circle at {},{} size 0.13 fc rgb '{}' fs solid 1.0 front\n", obj++, pc + 0.78, pr + 0.8,
                     f.delivered ? kDeliveredColor : kWaitingColor);
  }
  std::string title = f.episode >= 0 ? fmt::format("episode {}   step {}", f.episode, f.step) : fmt::format("step {}", f.step);
  if (f.last_action >= 0) {
    title += fmt::format("   {}  reward {:g}", kActionNames[static_cast<std::size_t>(f.last_action)], f.reward);
  }
  title += fmt::format("   return {:g}", f.ret);
  if (f.delivered) title += "   delivered";
  if (!f.weather.empty()) title += fmt::format("   weather: {}", f.weather);
  g += fmt::format("set title '{}' font 'Sans,11'\n", title);
  g += "plot -10 notitle\n";
  return g;
}

// The picture's size in pixels, sized to the map: cells of 96 px on maps up to 6x6 (560 x 520
// for Gymnasium's 5x5), smaller on bigger maps (down to 16 px), with room for the title and the
// legend.
std::string picture_size(const TaxiModel& model) {
  const TaxiMap& map = model.map();
  const int cell = std::clamp(640 / std::max(map.rows(), map.cols()), 16, 96);
  return fmt::format("size {},{}", std::max(560, cell * map.cols() + 80), cell * map.rows() + 40);
}

std::string preamble(const TaxiModel& model) {
  const TaxiMap& map = model.map();
  return fmt::format(
      "unset key\nunset tics\nunset border\nset size ratio -1\nset bmargin 3\n"
      "set xrange [-0.05:{}]\nset yrange [{}:-0.05]\n",
      map.cols() + 0.05, map.rows() + 0.05);
}

}  // namespace

void draw_episode_gif(const TaxiModel& model, const std::vector<EpisodeFrame>& frames, const std::filesystem::path& gif,
                      int delay_ms) {
  if (frames.empty()) throw Error("no frames to draw");
  TempDir dir;
  std::string script = fmt::format("set terminal gif animate delay {} loop 0 {} font 'Sans,10'\nset output 'out.gif'\n",
                                   std::max(1, delay_ms / 10), picture_size(model));
  script += preamble(model);
  for (const EpisodeFrame& f : frames) script += frame_commands(model, f);
  script += "set output\n";
  run_gnuplot(script, dir.path());
  write_file_atomic(gif, read_file(dir.path() / "out.gif"));
}

void draw_episode_pngs(const TaxiModel& model, const std::vector<EpisodeFrame>& frames, const std::filesystem::path& dir) {
  if (frames.empty()) throw Error("no frames to draw");
  ensure_writable_dir(dir);
  TempDir tmp;
  std::string script = fmt::format("set terminal pngcairo {} font 'Sans,10'\n", picture_size(model)) + preamble(model);
  for (std::size_t i = 0; i < frames.size(); ++i) {
    script += fmt::format("set output 'frame_{:03d}.png'\n", i);
    script += frame_commands(model, frames[i]);
  }
  script += "set output\n";
  run_gnuplot(script, tmp.path());
  for (std::size_t i = 0; i < frames.size(); ++i) {
    const std::string name = fmt::format("frame_{:03d}.png", i);
    write_file_atomic(dir / name, read_file(tmp.path() / name));
  }
  // Frames of an earlier, longer episode in the same folder would read as this one's: the
  // folder's frame_NNN.png past the last written go (only names this function writes).
  for (std::size_t i = frames.size();; ++i) {
    std::error_code ec;
    if (!std::filesystem::remove(dir / fmt::format("frame_{:03d}.png", i), ec)) break;
  }
}

}  // namespace smarttaxi
