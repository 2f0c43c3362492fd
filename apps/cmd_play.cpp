// smart-taxi play RUN: drive episodes with a trained run's greedy policy, shown with Gymnasium's
// ANSI render, and optionally drawn as an animated GIF or one PNG per step.
#include <fcntl.h>
#include <unistd.h>

#include <chrono>
#include <cstdint>
#include <cstdio>
#include <string_view>
#include <filesystem>
#include <memory>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include <fmt/format.h>

#include "cli.hpp"
#include "run_common.hpp"
#include "smarttaxi/error.hpp"
#include "smarttaxi/format.hpp"
#include "smarttaxi/metered.hpp"
#include "smarttaxi/picture.hpp"
#include "smarttaxi/plot.hpp"
#include "smarttaxi/render.hpp"

namespace smarttaxi::cli {

namespace {

struct PlayOpts {
  std::string run;
  std::int64_t episodes = 1;
  std::uint64_t seed = 0;
  std::optional<int> delay;
  std::string color = "auto";
  std::string gif;
  std::string png;
  bool quiet = false;
};

// What the terminal shows of an env's current state: the render of its road map (a weather env's
// map of the current weather, closures included) and the weather name ("" for Taxi).
struct View {
  const TaxiModel* model;
  std::uint32_t taxi_state;
  int last_action;
  std::string weather;
};
View view_of(const TaxiEnv& e) { return {&e.model(), e.state(), e.last_action(), ""}; }
View view_of(const WeatherEnv& e) {
  return {&e.model().taxi(e.weather()), e.taxi_state(), e.last_action(), weather_name(e.weather())};
}
View view_of(const WeatherBlindEnv& e) { return view_of(e.inner()); }

std::size_t count_lines(const std::string& s) {
  std::size_t n = 0;
  for (char ch : s) n += ch == '\n' ? 1 : 0;
  return n;
}


// Whether a file can be made in `folder`: tried (permission bits say yes to root in /proc).
bool can_create_in(const std::filesystem::path& folder) {
  const std::filesystem::path probe = folder / fmt::format(".smart-taxi-probe-{}", ::getpid());
  const int fd = ::open(probe.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, 0600);
  if (fd < 0) return false;
  ::close(fd);
  ::unlink(probe.c_str());
  return true;
}

void play_main(const PlayOpts& o) {
  if (o.seed > static_cast<std::uint64_t>(INT64_MAX)) throw Error("--seed must be below 2^63");
  // The pictures are drawn with gnuplot: checked before playing, not after the episodes were shown.
  if (!o.gif.empty() || !o.png.empty()) require_gnuplot("play --gif/--png", "play without --gif and --png");
  if (!o.gif.empty()) {
    // Checked before playing, not after the episodes have been shown.
    const std::filesystem::path folder = std::filesystem::path(o.gif).parent_path();
    std::error_code ec;
    if (!folder.empty() && !std::filesystem::is_directory(folder, ec)) {
      throw Error(fmt::format("--gif {}: {}", o.gif,
                              std::filesystem::exists(folder, ec)
                                  ? fmt::format("{} is a file, not a folder", folder.string())
                                  : fmt::format("the folder {} does not exist", folder.string())));
    }
    if (std::filesystem::is_directory(o.gif, ec)) {
      throw Error(fmt::format("--gif {}: is a folder (give the GIF's file name, e.g. {}/episode.gif)", o.gif,
                              std::filesystem::path(o.gif).lexically_normal().string()));
    }
    const std::string where = folder.empty() ? "." : folder.string();
    if (!can_create_in(where)) throw Error(fmt::format("--gif {}: cannot write in {}", o.gif, where));
    // An earlier GIF is replaced, and an empty file (mktemp's), but no other file (a typo must
    // not cost the user a file: --gif RUN/q_table.bin wrote over the run's Q table).
    if (std::filesystem::exists(o.gif, ec) && std::filesystem::file_size(o.gif, ec) > 0 && !ec &&
        !file_starts_with(o.gif, "GIF8")) {
      throw Error(fmt::format("--gif {}: the file exists and is not a GIF: it is not replaced (give a new file name)",
                              o.gif));
    }
  }
  if (!o.png.empty()) {
    // The frames' folder (made if missing) must be one this process can write in.
    std::error_code ec;
    std::filesystem::path p = std::filesystem::absolute(o.png, ec).lexically_normal();
    while (!p.empty() && !std::filesystem::exists(p, ec) && p.has_parent_path() && p != p.parent_path()) p = p.parent_path();
    if (std::filesystem::exists(p, ec) && !std::filesystem::is_directory(p, ec)) {
      throw Error(fmt::format("--png {}: {} is a file, not a folder", o.png, p.string()));
    }
    if (!can_create_in(p)) throw Error(fmt::format("--png {}: cannot write in {}", o.png, p.string()));
    refuse_output_in_run_folder("--png", o.png, o.png);
  }
  const LoadedRun run = load_run(o.run);
  const RunConfig& c = run.config;
  RunEnv env = make_run_env(c);
  const bool tty = isatty(STDOUT_FILENO) != 0;
  const bool color = o.color == "always" || (o.color == "auto" && tty);
  const int delay = o.delay ? *o.delay : tty ? 300 : 0;
  const bool redraw = tty && delay > 0 && !o.quiet;  // animate in place on a terminal
  FareMeter meter(run_geometry(env), c.tariff);
  std::vector<EpisodeFrame> frames;
  std::size_t shown_lines = 0;

  fmt::print("{} ({} preset) on {}: {} episode{} of the greedy policy from seed {}\n", c.agent.algo,
             c.preset, c.env_id(), o.episodes, o.episodes == 1 ? "" : "s", o.seed);
  double total_return = 0;
  std::visit(
      [&](auto& e) {
        Metered metered(e, meter);
        for (std::int64_t ep = 0; ep < o.episodes; ++ep) {
          std::uint32_t obs = ep == 0 ? metered.reset(Seed(o.seed)).obs : metered.reset().obs;
          double ret = 0;
          int step = 0;
          double reward = 0;
          Cents fare = 0;
          bool done = false;
          bool delivered = false;
          for (;;) {
            const View v = view_of(e);
            EpisodeFrame frame{v.taxi_state, step, v.last_action, reward, ret, v.weather};
            frame.episode = o.episodes > 1 ? static_cast<int>(ep + 1) : -1;
            frame.roads = v.weather.empty() ? nullptr : v.model;  // the weather's map, closures included
            frame.delivered = delivered;
            frames.push_back(frame);
            if (!o.quiet) {
              std::string text = render_ansi(*v.model, v.taxi_state, v.last_action, color);
              text += fmt::format("episode {}/{}  step {}", ep + 1, o.episodes, step);
              if (v.last_action >= 0) {
                text += fmt::format("  action {}  reward {}", kActionNames[static_cast<std::size_t>(v.last_action)],
                                    number_repr(reward));
              }
              text += fmt::format("  return {}", number_repr(ret));
              if (!v.weather.empty()) text += fmt::format("  weather {}", v.weather);
              if (!color) {
                // Without colour the render does not mark the taxi, the passenger or the destination.
                const TaxiMap& map = v.model->map();
                const TaxiState t = v.model->decode(v.taxi_state);
                text += fmt::format("  taxi ({},{})  passenger {}  destination {}", t.row, t.col,
                                    t.pass == map.num_locs() ? std::string("in taxi") : std::string(1, map.loc_letter(t.pass)),
                                    map.loc_letter(t.dest));
              }
              if (fare != 0) text += fmt::format("  fare {}", format_money(fare));
              text += '\n';
              if (redraw && shown_lines > 0) fmt::print("\x1b[{}A\x1b[J", shown_lines);
              fmt::print("{}", text);
              std::fflush(stdout);
              shown_lines = count_lines(text);
              if (delay > 0) std::this_thread::sleep_for(std::chrono::milliseconds(delay));
            }
            if (done) break;
            const StepResult r = metered.step_unchecked(run.policy[obs]);
            obs = r.obs;
            reward = r.reward;
            ret += r.reward;
            ++step;
            fare = meter.last_fare();
            delivered = delivered || r.terminated;
            done = r.terminated || r.truncated;
          }
          meter.end_episode();
          total_return += ret;
          const IncomeTotals& t = meter.episode();
          shown_lines = 0;  // keep the finished episode on screen
          fmt::print("episode {}: return {} in {} steps, {}, fares {}, net {}\n", ep + 1, number_repr(ret), step,
                     delivered ? "delivered" : "not delivered (time limit)", format_money(t.fare), format_money(t.net()));
        }
      },
      env);
  if (o.episodes > 1) {
    const IncomeTotals& t = meter.cumulative();
    fmt::print("{} episodes: mean return {:.3f}, {} trips, fares {}, net {}\n", o.episodes,
               total_return / static_cast<double>(o.episodes), t.trips, format_money(t.fare), format_money(t.net()));
  }

  // Pictures: the taxi part of each state on the sunny map, with each frame's weather (its name,
  // sky and closed roads).
  const TaxiModel& geometry = run_geometry(env);
  if (!o.gif.empty()) {
    draw_episode_gif(geometry, frames, o.gif, o.delay && *o.delay > 0 ? *o.delay : 500);
    fmt::print("wrote {} ({} frames)\n", o.gif, frames.size());
  }
  if (!o.png.empty()) {
    draw_episode_pngs(geometry, frames, o.png);
    fmt::print("wrote {} .. frame_{:03d}.png\n", (std::filesystem::path(o.png) / "frame_000.png").lexically_normal().string(),
               frames.size() - 1);
  }
}

}  // namespace

void add_play(CLI::App& app) {
  auto o = std::make_shared<PlayOpts>();
  CLI::App* cmd = app.add_subcommand(
      "play",
      "Drive episodes with the greedy policy of a trained run (its config.toml and q_table.bin) and\n"
      "show each step with Gymnasium's ANSI render and a status line (step, action, reward, return,\n"
      "weather, fare at the drop-off); each episode ends with its return, fares and net income.\n"
      "--gif writes the episodes as one animated GIF of the grid, --png one PNG per step. The run\n"
      "folder is not changed.\n\n"
      "Examples:\n"
      "  smart-taxi play runs/sarsa-taxi-v3-seed0-2026-12-14T01-02-03\n"
      "  smart-taxi play rainy --episodes 3 --seed 7 --delay 100     # runs/rainy\n"
      "  smart-taxi play runs/weather --quiet --gif episode.gif --png frames/");
  cmd->add_option("RUN", o->run, "The run: a run folder, or a run name under runs/")->required();
  cmd->add_option("--episodes", o->episodes, "Episodes to drive, in [1, 10^6]")
      ->capture_default_str()
      ->check(count_check(1, kMaxPlayEpisodes, "[1, 10^6]"));
  cmd->add_option("--seed", o->seed, "Seed of the first reset (later episodes continue its generator)")
      ->capture_default_str()
      ->check(seed_check());
  cmd->add_option("--delay", o->delay,
                  "Milliseconds to wait after each frame (default 300 on a terminal, 0 otherwise); also the GIF's "
                  "frame time when given (else 500), in [0, 60000]")
      ->check(count_check(0, 60000, "[0, 60000]"));
  cmd->add_option("--color", o->color, "Colour codes in the render: auto (when stdout is a terminal), always or never")
      ->capture_default_str()
      ->check(CLI::IsMember({"auto", "always", "never"}));
  cmd->add_option("--gif", o->gif, "Write an animated GIF of the episodes to this file")
      ->check(non_empty_check());
  cmd->add_option("--png", o->png, "Write one PNG per step into this folder (frame_000.png, ...)")
      ->check(non_empty_check());
  cmd->add_flag("--quiet,-q", o->quiet, "Do not show the frames, only each episode's result");
  cmd->callback([o] { play_main(*o); });
}

}  // namespace smarttaxi::cli
