// The Taxi model, following Gymnasium's toy_text/taxi.py (1.2.3 for v3, 1.3+ for v4).
#include "smarttaxi/taxi.hpp"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <iterator>

#include <fmt/format.h>

#include "smarttaxi/format.hpp"

#include "smarttaxi/crc32.hpp"
#include "smarttaxi/error.hpp"
#include "smarttaxi/rng.hpp"

namespace smarttaxi {

void TaxiConfig::validate() const {
  auto check_prob = [](const char* name, double p) {
    if (!(p >= 0.0 && p <= 1.0)) throw Error(fmt::format("{} must be in [0, 1], got {}", name, p));
  };
  check_prob("rainy_probability", rainy_probability);
  check_prob("fickle_probability", fickle_probability);
  if (max_episode_steps < 0) {
    throw Error(fmt::format("max_episode_steps must be >= 0 (0 = no limit), got {}", max_episode_steps));
  }
  if (version == TaxiVersion::v3 && (rainy_probability != 0.8 || fickle_probability != 0.3)) {
    throw Error("rainy_probability and fickle_probability exist only in Taxi-v4 (use version v4)");
  }
}

TaxiVersion parse_version(std::string_view text) {
  if (text == "v3") return TaxiVersion::v3;
  if (text == "v4") return TaxiVersion::v4;
  throw Error(fmt::format("unknown Taxi version '{}': expected v3 or v4", text));
}

const char* version_name(TaxiVersion v) { return v == TaxiVersion::v3 ? "v3" : "v4"; }

int parse_action(std::string_view text) {
  int a = -1;
  const auto* end = text.data() + text.size();
  auto [ptr, ec] = std::from_chars(text.data(), end, a);
  if (ec != std::errc() || ptr != end || a < 0 || a >= static_cast<int>(kNumActions)) {
    throw Error(fmt::format("invalid action {}: expected an integer 0..5", quoted_input(text)));
  }
  return a;
}

// ---------------------------------------------------------------------------------------------
// Map

namespace {

// "map line L, column C: what" (1-based, as an editor shows them).
[[noreturn]] void map_error(std::size_t line, std::size_t col, const std::string& what) {
  throw Error(fmt::format("map line {}, column {}: {}", line + 1, col + 1, what));
}

std::string shown(char ch) {
  if (ch >= 32 && ch < 127) return fmt::format("'{}'", ch);
  return fmt::format("byte 0x{:02x}", static_cast<unsigned char>(ch));
}

}  // namespace

TaxiMap::TaxiMap(const std::vector<std::string>& lines) : lines_(lines) {
  if (lines_.size() < 3) {
    throw Error(fmt::format("map has {} line(s): needs at least 3 (top border, a row, bottom border)", lines_.size()));
  }
  const std::size_t width = lines_[0].size();
  if (width < 3 || width % 2 == 0) {
    throw Error(fmt::format("map line 1 has {} characters: the width must be odd and >= 3 (\"+-+\")", width));
  }
  for (std::size_t i = 0; i < lines_.size(); ++i) {
    if (lines_[i].size() != width) {
      map_error(i, std::min(lines_[i].size(), width),
                fmt::format("the line has {} characters, expected {} (the width of line 1)", lines_[i].size(), width));
    }
  }
  rows_ = static_cast<int>(lines_.size()) - 2;
  cols_ = static_cast<int>(width - 1) / 2;
  if (rows_ > kMaxMapSide || cols_ > kMaxMapSide) {
    throw Error(fmt::format("map is {}x{}: at most {}x{} is supported", rows_, cols_, kMaxMapSide, kMaxMapSide));
  }
  for (std::size_t i : {std::size_t{0}, lines_.size() - 1}) {
    const std::string& ln = lines_[i];
    for (std::size_t k = 0; k < width; ++k) {
      const char want = (k == 0 || k + 1 == width) ? '+' : '-';
      if (ln[k] != want) map_error(i, k, fmt::format("border: expected '{}', got {}", want, shown(ln[k])));
    }
  }
  std::array<std::pair<std::size_t, std::size_t>, 26> first_seen{};
  for (int r = 0; r < rows_; ++r) {
    const auto li = static_cast<std::size_t>(1 + r);
    const std::string& ln = lines_[li];
    if (ln.front() != '|') map_error(li, 0, fmt::format("expected the outer wall '|', got {}", shown(ln.front())));
    if (ln.back() != '|') map_error(li, width - 1, fmt::format("expected the outer wall '|', got {}", shown(ln.back())));
    for (int c = 0; c < cols_; ++c) {
      const auto ci = static_cast<std::size_t>(2 * c + 1);
      const char ch = ln[ci];
      if (ch >= 'A' && ch <= 'Z') {
        auto& seen = first_seen[static_cast<std::size_t>(ch - 'A')];
        if (seen.first != 0) {
          map_error(li, ci, fmt::format("stand letter '{}' appears twice (first at line {}, column {})", ch, seen.first,
                                        seen.second));
        }
        seen = {li + 1, ci + 1};
        locs_.emplace_back(r, c);
      } else if (ch != ' ') {
        map_error(li, ci, fmt::format("cell ({}, {}) is {}: expected a space or a stand letter A-Z", r, c, shown(ch)));
      }
      if (c + 1 < cols_) {
        const char sep = ln[ci + 1];
        if (sep != ':' && sep != '|') {
          map_error(li, ci + 1, fmt::format("separator east of cell ({}, {}) is {}: expected ':' (open) or '|' (wall)",
                                            r, c, shown(sep)));
        }
      }
    }
  }
  if (locs_.size() < static_cast<std::size_t>(kMinStands)) {
    throw Error(fmt::format("map has {} stand(s) (letters A-Z): a world needs at least {}", locs_.size(), kMinStands));
  }
}

TaxiMap TaxiMap::parse(std::string_view text) {
  std::vector<std::string> lines;
  std::size_t pos = 0;
  while (pos < text.size()) {
    std::size_t nl = text.find('\n', pos);
    if (nl == std::string_view::npos) nl = text.size();
    std::string_view ln = text.substr(pos, nl - pos);
    if (!ln.empty() && ln.back() == '\r') ln.remove_suffix(1);
    lines.emplace_back(ln);
    pos = nl + 1;
  }
  if (lines.empty()) throw Error("map is empty");
  return TaxiMap(lines);
}

const TaxiMap& TaxiMap::gymnasium() {
  static const TaxiMap map(std::vector<std::string>(kGymnasiumMap.begin(), kGymnasiumMap.end()));
  return map;
}

const TaxiMap& TaxiMap::taxi10x10() {
  static const TaxiMap map(std::vector<std::string>{
      "+-------------------+",
      "|R: : | : :G: : |C: |",
      "| : : | : : : : | : |",
      "| : : | : : | : | : |",
      "| : : |W: : | : | : |",
      "| : : : : : |M: : : |",
      "| : : : : : | : : : |",
      "| | : : | : : : | : |",
      "| | : : | : : : | : |",
      "|Y| : : | : : : | : |",
      "| | : : |B: : : | :P|",
      "+-------------------+",
  });
  return map;
}

std::string TaxiMap::text() const {
  std::string out;
  for (const std::string& ln : lines_) out += ln + '\n';
  return out;
}

void TaxiMap::check_connected() const {
  // Moves: north/south always within the column (the grammar has no horizontal walls), east/west
  // through ':' separators. Flood from stand 0.
  std::vector<std::uint8_t> seen(static_cast<std::size_t>(rows_ * cols_), 0);
  std::vector<int> todo{loc(0).first * cols_ + loc(0).second};
  seen[static_cast<std::size_t>(todo[0])] = 1;
  while (!todo.empty()) {
    const int cell = todo.back();
    todo.pop_back();
    const int r = cell / cols_, c = cell % cols_;
    auto visit = [&](int nr, int nc) {
      const int n = nr * cols_ + nc;
      if (!seen[static_cast<std::size_t>(n)]) {
        seen[static_cast<std::size_t>(n)] = 1;
        todo.push_back(n);
      }
    };
    if (r > 0) visit(r - 1, c);
    if (r + 1 < rows_) visit(r + 1, c);
    if (c + 1 < cols_ && open_east(r, c)) visit(r, c + 1);
    if (c > 0 && open_west(r, c)) visit(r, c - 1);
  }
  for (int i = 1; i < num_locs(); ++i) {
    if (!seen[static_cast<std::size_t>(loc(i).first * cols_ + loc(i).second)]) {
      throw Error(fmt::format("stand '{}' at ({}, {}) is walled off: no road leads there from stand '{}'",
                              loc_letter(i), loc(i).first, loc(i).second, loc_letter(0)));
    }
  }
  for (int cell = 0; cell < rows_ * cols_; ++cell) {
    if (!seen[static_cast<std::size_t>(cell)]) {
      throw Error(fmt::format("cell ({}, {}) is walled off: a taxi starting there reaches no stand", cell / cols_,
                              cell % cols_));
    }
  }
}

TaxiMap city_map(int rows, int cols, int stands, std::uint64_t seed, double wall_density) {
  if (rows < 1 || cols < 1 || rows > kMaxMapSide || cols > kMaxMapSide) {
    throw Error(fmt::format("city is {}x{}: rows and columns must be 1..{}", rows, cols, kMaxMapSide));
  }
  if (stands < kMinStands || stands > kMaxStands || stands > rows * cols) {
    throw Error(fmt::format("city with {} stands: needs {}..{} stands and at most one per cell ({} cells)", stands,
                            kMinStands, kMaxStands, rows * cols));
  }
  if (!(wall_density >= 0.0 && wall_density <= 1.0)) throw Error("city wall density must be in [0, 1]");
  Pcg64 rng{Seed(seed)};
  // 1. Each interior separator, in reading order, is a wall with probability wall_density.
  std::vector<std::string> lines(static_cast<std::size_t>(rows + 2));
  lines.front() = lines.back() = "+" + std::string(static_cast<std::size_t>(2 * cols - 1), '-') + "+";
  for (int r = 0; r < rows; ++r) {
    std::string ln(static_cast<std::size_t>(2 * cols + 1), ' ');
    ln.front() = ln.back() = '|';
    for (int c = 0; c + 1 < cols; ++c) ln[static_cast<std::size_t>(2 * c + 2)] = rng.random() < wall_density ? '|' : ':';
    lines[static_cast<std::size_t>(1 + r)] = std::move(ln);
  }
  // 2. Connected: a separator column walled on every row would cut the city in two (there are no
  //    horizontal walls); open it on one row drawn uniformly.
  for (int c = 0; c + 1 < cols; ++c) {
    const auto k = static_cast<std::size_t>(2 * c + 2);
    bool open = false;
    for (int r = 0; r < rows; ++r) open = open || lines[static_cast<std::size_t>(1 + r)][k] == ':';
    if (!open) lines[static_cast<std::size_t>(1 + rng.integers_u32(static_cast<std::uint32_t>(rows)))][k] = ':';
  }
  // 3. Stands: `stands` distinct cells (a partial Fisher-Yates shuffle), lettered A, B, ... in
  //    reading order, so stand i is the i-th letter.
  std::vector<int> cells(static_cast<std::size_t>(rows * cols));
  for (std::size_t i = 0; i < cells.size(); ++i) cells[i] = static_cast<int>(i);
  for (int i = 0; i < stands; ++i) {
    const auto j = static_cast<std::size_t>(i) + rng.integers_u32(static_cast<std::uint32_t>(cells.size()) - static_cast<std::uint32_t>(i));
    std::swap(cells[static_cast<std::size_t>(i)], cells[j]);
  }
  std::sort(cells.begin(), cells.begin() + stands);
  for (int i = 0; i < stands; ++i) {
    const int cell = cells[static_cast<std::size_t>(i)];
    lines[static_cast<std::size_t>(1 + cell / cols)][static_cast<std::size_t>(2 * (cell % cols) + 1)] =
        static_cast<char>('A' + i);
  }
  TaxiMap map(lines);
  map.check_connected();
  return map;
}

namespace {

int parse_int_field(std::string_view spec, std::string_view text, const char* what, long long lo, long long hi) {
  long long v = 0;
  const auto* end = text.data() + text.size();
  auto [ptr, ec] = std::from_chars(text.data(), end, v);
  if (text.empty() || ec != std::errc() || ptr != end || v < lo || v > hi) {
    throw Error(fmt::format("map '{}': {} '{}' must be an integer {}..{} (city:ROWSxCOLS:STANDS:SEED)", spec, what,
                            text, lo, hi));
  }
  return static_cast<int>(v);
}

// A built-in name or a generated city (what a config keeps as given).
bool is_named_map(std::string_view spec) {
  return spec == "taxi5x5" || spec == "taxi10x10" || spec.substr(0, 5) == "city:";
}

// The text of a map file (at most 1 MiB), or one clear line.
std::string read_map_file(std::string_view spec) {
  std::error_code ec;
  if (std::filesystem::is_directory(std::string(spec), ec)) {
    throw Error(fmt::format("map '{}' is a folder: give a map file (Gymnasium's text grammar) in it", spec));
  }
  std::ifstream in{std::string(spec), std::ios::binary};
  if (!in) {
    throw Error(fmt::format("map '{}': not a built-in map (taxi5x5, taxi10x10, city:ROWSxCOLS:STANDS:SEED) and no such "
                            "file",
                            spec));
  }
  // At most 1 MiB and one byte is read: a device or an endless file (/dev/zero) ends here too.
  constexpr std::size_t kMaxMapFile = std::size_t{1} << 20;
  std::string text(kMaxMapFile + 1, '\0');
  in.read(text.data(), static_cast<std::streamsize>(text.size()));
  text.resize(static_cast<std::size_t>(in.gcount()));
  if (text.size() > kMaxMapFile) throw Error(fmt::format("map file '{}' is larger than 1 MiB", spec));
  return text;
}

}  // namespace

TaxiMap load_map(std::string_view spec) {
  if (spec == "taxi5x5") return TaxiMap::gymnasium();
  if (spec == "taxi10x10") return TaxiMap::taxi10x10();
  if (spec.substr(0, 5) == "city:") {
    // city:ROWSxCOLS:STANDS:SEED
    const std::string_view rest = spec.substr(5);
    const auto c1 = rest.find(':');
    const auto c2 = c1 == std::string_view::npos ? c1 : rest.find(':', c1 + 1);
    const std::string_view size = rest.substr(0, c1);
    const auto x = size.find('x');
    if (c1 == std::string_view::npos || c2 == std::string_view::npos || x == std::string_view::npos) {
      throw Error(fmt::format("map '{}': expected city:ROWSxCOLS:STANDS:SEED, e.g. city:32x32:8:1", spec));
    }
    const int rows = parse_int_field(spec, size.substr(0, x), "ROWS", 1, kMaxMapSide);
    const int cols = parse_int_field(spec, size.substr(x + 1), "COLS", 1, kMaxMapSide);
    const int stands = parse_int_field(spec, rest.substr(c1 + 1, c2 - c1 - 1), "STANDS", kMinStands, kMaxStands);
    const std::string_view seed_text = rest.substr(c2 + 1);
    std::uint64_t seed = 0;
    auto [ptr, ec] = std::from_chars(seed_text.data(), seed_text.data() + seed_text.size(), seed);
    if (seed_text.empty() || ec != std::errc() || ptr != seed_text.data() + seed_text.size()) {
      throw Error(fmt::format("map '{}': SEED '{}' must be an integer 0..2^64-1", spec, seed_text));
    }
    return city_map(rows, cols, stands, seed);
  }
  if (spec.find('\n') != std::string_view::npos) {
    TaxiMap map = TaxiMap::parse(spec);
    map.check_connected();
    return map;
  }
  const std::string text = read_map_file(spec);
  try {
    TaxiMap map = TaxiMap::parse(text);
    map.check_connected();
    return map;
  } catch (const Error& e) {
    throw Error(fmt::format("{}: {}", spec, e.what()));
  }
}

std::string resolve_map_spec(std::string_view spec) {
  if (is_named_map(spec)) {
    (void)load_map(spec);
    return std::string(spec);
  }
  return load_map(spec).text();
}

std::string map_label(std::string_view spec) {
  if (is_named_map(spec)) return std::string(spec);
  const TaxiMap map = TaxiMap::parse(spec);
  return fmt::format("map {}x{}", map.rows(), map.cols());
}

std::string map_tag(std::string_view spec) {
  if (is_named_map(spec)) {
    std::string tag(spec);
    std::replace(tag.begin(), tag.end(), ':', '-');
    return tag;
  }
  const TaxiMap map = TaxiMap::parse(spec);
  return fmt::format("map-{}x{}-{:08x}", map.rows(), map.cols(), crc32(map.text()));
}

int TaxiMap::loc_at(int r, int c) const {
  for (int i = 0; i < num_locs(); ++i) {
    if (locs_[static_cast<std::size_t>(i)] == std::pair{r, c}) return i;
  }
  return -1;
}

// ---------------------------------------------------------------------------------------------
// Model
//
// State = cell * block + passengers' part, the passengers' part built as Gymnasium builds its
// one-passenger state: part = 0; for i in 0..K-1: part = (part * loc_values + loc_i) * N + dest_i.
// With one passenger that is ((row*cols + col) * (N+1) + pass) * N + dest, Gymnasium's encoding.

TaxiModel::TaxiModel(const TaxiConfig& config, const TaxiMap& map, int passengers, bool with_table)
    : config_(config), map_(map), passengers_(passengers) {
  config_.validate();
  if (passengers < 1 || passengers > kMaxPassengers) {
    throw Error(fmt::format("passengers = {}: a world has 1 to {} passengers", passengers, kMaxPassengers));
  }
  const int N = map_.num_locs();
  if (N < kMinStands || N > kMaxStands) {
    throw Error(fmt::format("map has {} stands: a world needs {} to {}", N, kMinStands, kMaxStands));
  }
  loc_values_ = passengers == 1 ? N + 1 : N + 2;
  std::uint64_t block = 1;
  for (int i = passengers - 1; i >= 0; --i) {
    dest_weight_[static_cast<std::size_t>(i)] = static_cast<std::uint32_t>(block);
    block *= static_cast<std::uint64_t>(loc_values_) * static_cast<std::uint64_t>(N);
    if (block > 0xFFFFFFFFULL) break;
  }
  const std::uint64_t states = block * static_cast<std::uint64_t>(map_.rows() * map_.cols());
  if (states > 0xFFFFFFFFULL) {
    throw Error(fmt::format("a {}x{} map with {} stands and {} passengers has more than 2^32-1 states: not supported",
                            map_.rows(), map_.cols(), N, passengers));
  }
  block_ = static_cast<std::uint32_t>(block);
  num_states_ = static_cast<std::uint32_t>(states);
  build_moves();
  if (with_table) {
    if (num_states_ > kMaxTableStates) {
      throw Error(fmt::format("this world has {} states: more than the {} a transition table holds (solve it with "
                              "'smart-taxi solve', which computes transitions on the fly)",
                              num_states_, kMaxTableStates));
    }
    build_table();
  }
}

TaxiModelPtr make_taxi_model(const TaxiConfig& config) { return std::make_shared<const TaxiModel>(config); }

TaxiModelPtr make_taxi_model(const TaxiConfig& config, std::string_view map_spec, int passengers) {
  if (map_spec == "taxi5x5" && passengers == 1) return make_taxi_model(config);
  return std::make_shared<const TaxiModel>(config, load_map(map_spec), passengers);
}

std::uint64_t TaxiModel::num_start_states() const {
  const auto N = static_cast<std::uint64_t>(map_.num_locs());
  std::uint64_t n = static_cast<std::uint64_t>(map_.rows() * map_.cols());
  for (int i = 0; i < passengers_; ++i) n *= N * (N - 1);
  return n;
}

std::uint32_t TaxiModel::encode(const TaxiState& t) const {
  const int L = map_.num_locs();
  return static_cast<std::uint32_t>(((t.row * map_.cols() + t.col) * (L + 1) + t.pass) * L + t.dest);
}

TaxiState TaxiModel::decode(std::uint32_t s) const {
  const auto L = static_cast<std::uint32_t>(map_.num_locs());
  TaxiState t;
  t.dest = static_cast<int>(s % L);
  s /= L;
  t.pass = static_cast<int>(s % (L + 1));
  s /= L + 1;
  t.col = static_cast<int>(s % static_cast<std::uint32_t>(map_.cols()));
  t.row = static_cast<int>(s / static_cast<std::uint32_t>(map_.cols()));
  return t;
}

std::uint32_t TaxiModel::encode_world(const WorldState& w) const {
  std::uint32_t s = static_cast<std::uint32_t>(w.row * map_.cols() + w.col);
  const auto L = static_cast<std::uint32_t>(loc_values_), N = static_cast<std::uint32_t>(map_.num_locs());
  for (std::size_t i = 0; i < static_cast<std::size_t>(passengers_); ++i) {
    s = (s * L + static_cast<std::uint32_t>(w.loc[i])) * N + static_cast<std::uint32_t>(w.dest[i]);
  }
  return s;
}

WorldState TaxiModel::decode_world(std::uint32_t s) const {
  const auto L = static_cast<std::uint32_t>(loc_values_), N = static_cast<std::uint32_t>(map_.num_locs());
  WorldState w;
  for (int i = passengers_ - 1; i >= 0; --i) {
    w.dest[static_cast<std::size_t>(i)] = static_cast<int>(s % N);
    s /= N;
    w.loc[static_cast<std::size_t>(i)] = static_cast<int>(s % L);
    s /= L;
  }
  w.col = static_cast<int>(s % static_cast<std::uint32_t>(map_.cols()));
  w.row = static_cast<int>(s / static_cast<std::uint32_t>(map_.cols()));
  return w;
}

void TaxiModel::check_state(std::uint64_t s) const {
  if (s >= num_states()) {
    throw Error(fmt::format("state {} is out of range: states are 0..{}", s, num_states() - 1));
  }
}

int TaxiModel::carried(std::uint32_t s) const {
  const WorldState w = decode_world(s);
  for (int i = 0; i < passengers_; ++i) {
    if (w.loc[static_cast<std::size_t>(i)] == map_.num_locs()) return i;
  }
  return -1;
}

int TaxiModel::dest_of(std::uint32_t s, int i) const {
  return static_cast<int>((s / dest_weight(i)) % static_cast<std::uint32_t>(map_.num_locs()));
}

std::uint32_t TaxiModel::with_dest_of(std::uint32_t s, int i, int d) const {
  const std::uint32_t old = static_cast<std::uint32_t>(dest_of(s, i));
  return s - old * dest_weight(i) + static_cast<std::uint32_t>(d) * dest_weight(i);
}

bool TaxiModel::is_start(std::uint32_t s) const {
  const WorldState w = decode_world(s);
  for (std::size_t i = 0; i < static_cast<std::size_t>(passengers_); ++i) {
    if (w.loc[i] >= map_.num_locs() || w.loc[i] == w.dest[i]) return false;
  }
  return true;
}

bool TaxiModel::all_delivered(std::uint32_t s) const {
  if (passengers_ == 1) return false;
  const WorldState w = decode_world(s);
  for (std::size_t i = 0; i < static_cast<std::size_t>(passengers_); ++i) {
    if (w.loc[i] != map_.num_locs() + 1) return false;
  }
  return true;
}

namespace {

struct TaxiStep {
  int dr, dc;
};

}  // namespace

void TaxiModel::build_moves() {
  const int R = map_.rows(), C = map_.cols();
  const int max_row = R - 1, max_col = C - 1;
  const bool v4 = config_.version == TaxiVersion::v4;
  const double p_fwd = v4 ? config_.rainy_probability : 0.8;
  const double p_side = v4 ? (1.0 - config_.rainy_probability) / 2.0 : 0.1;
  moves_.assign(static_cast<std::size_t>(R * C) * 4, CellMoves{});
  stand_at_.assign(static_cast<std::size_t>(R * C), -1);
  auto clamp_r = [&](int r) { return std::clamp(r, 0, max_row); };
  auto clamp_c = [&](int c) { return std::clamp(c, 0, max_col); };
  for (int row = 0; row < R; ++row) {
    for (int col = 0; col < C; ++col) {
      const int here = row * C + col;
      stand_at_[static_cast<std::size_t>(here)] = map_.loc_at(row, col);
      const bool east_ok = map_.open_east(row, col);
      const bool west_ok = map_.open_west(row, col);
      for (std::uint32_t a = 0; a < 4; ++a) {
        CellMoves& m = moves_[static_cast<std::size_t>(here) * 4 + a];
        auto add = [&](double p, int r, int c) {
          m.prob[m.n] = p;
          m.cell[m.n] = static_cast<std::uint16_t>(r * C + c);
          ++m.n;
        };
        if (!config_.is_rainy) {
          int nr = row, nc = col;
          if (a == kSouth) nr = std::min(row + 1, max_row);
          if (a == kNorth) nr = std::max(row - 1, 0);
          if (a == kEast && east_ok) nc = std::min(col + 1, max_col);
          if (a == kWest && west_ok) nc = std::max(col - 1, 0);
          add(1.0, nr, nc);
          continue;
        }
        static constexpr TaxiStep kForward[4] = {{1, 0}, {-1, 0}, {0, 1}, {0, -1}};
        const TaxiStep fwd = kForward[a];
        if (!v4) {
          // Gymnasium 1.2.3 `_build_rainy_transitions`.
          static constexpr TaxiStep kLat[4][2] = {
              {{0, -1}, {0, 1}}, {{0, -1}, {0, 1}}, {{1, 0}, {-1, 0}}, {{1, 0}, {-1, 0}}};
          const bool allowed = a == kSouth || a == kNorth || (a == kEast && east_ok) || (a == kWest && west_ok);
          if (!allowed) {
            add(0.8, row, col);
            add(0.1, row, col);
            add(0.1, row, col);
            continue;
          }
          add(p_fwd, clamp_r(row + fwd.dr), clamp_c(col + fwd.dc));
          for (int k = 0; k < 2; ++k) {
            const int nr = clamp_r(row + kLat[a][k].dr), nc = clamp_c(col + kLat[a][k].dc);
            // The v3 quirk: lateral 1 checks the target's east separator, lateral 2 its west one.
            const bool ok = k == 0 ? map_.open_east(nr, nc) : map_.open_west(nr, nc);
            if (ok) {
              add(p_side, nr, nc);
            } else {
              add(p_side, row, col);
            }
          }
        } else {
          // Gymnasium 1.3+: correct wall tests, drift left/right of the heading.
          static constexpr TaxiStep kLat[4][2] = {
              {{0, 1}, {0, -1}}, {{0, -1}, {0, 1}}, {{-1, 0}, {1, 0}}, {{1, 0}, {-1, 0}}};
          const bool allowed = (a == kSouth && row < max_row) || (a == kNorth && row > 0) ||
                               (a == kEast && east_ok) || (a == kWest && west_ok);
          if (!allowed) {
            add(p_fwd, row, col);
            add(p_side, row, col);
            add(p_side, row, col);
            continue;
          }
          add(p_fwd, clamp_r(row + fwd.dr), clamp_c(col + fwd.dc));
          for (int k = 0; k < 2; ++k) {
            const TaxiStep d = kLat[a][k];
            bool ok = true;
            if (d.dc == 1) ok = east_ok;
            if (d.dc == -1) ok = west_ok;
            if (ok) {
              add(p_side, clamp_r(row + d.dr), clamp_c(col + d.dc));
            } else {
              add(p_side, row, col);
            }
          }
        }
      }
    }
  }
}

std::uint32_t TaxiModel::outcomes(std::uint32_t s, std::uint32_t a, Outcome* out) const {
  const std::uint32_t cell = s / block_;
  if (a < 4) {
    const std::uint32_t part = s - cell * block_;
    const CellMoves& m = moves(static_cast<int>(cell), a);
    double cum = 0;
    for (std::uint32_t k = 0; k < m.n; ++k) {
      cum += m.prob[k];
      out[k] = Outcome{m.prob[k], cum, -1, m.cell[k] * block_ + part, false};
    }
    return m.n;
  }
  const int N = map_.num_locs();
  const int here = stand_at(static_cast<int>(cell));
  const WorldState w = decode_world(s);
  const auto K = static_cast<std::size_t>(passengers_);
  const std::uint32_t loc_unit = static_cast<std::uint32_t>(N);  // weight of loc_i = N * dest_weight(i)
  int in_taxi = -1;
  for (std::size_t i = 0; i < K; ++i) {
    if (w.loc[i] == N) in_taxi = static_cast<int>(i);
  }
  if (a == kPickup) {
    if (in_taxi < 0 && here >= 0) {
      for (std::size_t i = 0; i < K; ++i) {
        if (w.loc[i] == here) {
          const std::uint32_t next = s + static_cast<std::uint32_t>(N - here) * loc_unit * dest_weight_[i];
          out[0] = Outcome{1.0, 1.0, -1, next, false};
          return 1;
        }
      }
    }
    out[0] = Outcome{1.0, 1.0, -10, s, false};
    return 1;
  }
  // Dropoff.
  if (in_taxi >= 0 && here >= 0) {
    const auto i = static_cast<std::size_t>(in_taxi);
    const std::uint32_t unit = loc_unit * dest_weight_[i];
    const std::uint32_t base = s - static_cast<std::uint32_t>(N) * unit;  // loc_i = 0
    if (here == w.dest[i]) {
      if (passengers_ == 1) {
        out[0] = Outcome{1.0, 1.0, 20, base + static_cast<std::uint32_t>(here) * unit, true};
        return 1;
      }
      bool last = true;
      for (std::size_t j = 0; j < K; ++j) {
        if (j != i && w.loc[j] != N + 1) last = false;
      }
      out[0] = Outcome{1.0, 1.0, 20, base + static_cast<std::uint32_t>(N + 1) * unit, last};
      return 1;
    }
    out[0] = Outcome{1.0, 1.0, -1, base + static_cast<std::uint32_t>(here) * unit, false};
    return 1;
  }
  out[0] = Outcome{1.0, 1.0, -10, s, false};
  return 1;
}

std::uint8_t TaxiModel::compute_mask(std::uint32_t s) const {
  const int C = map_.cols();
  const auto cell = static_cast<int>(s / block_);
  const int row = cell / C, col = cell % C;
  const int here = stand_at(cell);
  const WorldState w = decode_world(s);
  const int N = map_.num_locs();
  bool aboard = false, waiting_here = false;
  for (std::size_t i = 0; i < static_cast<std::size_t>(passengers_); ++i) {
    if (w.loc[i] == N) aboard = true;
    if (here >= 0 && w.loc[i] == here) waiting_here = true;
  }
  std::uint8_t m = 0;
  if (row < map_.rows() - 1) m |= 1U << 0;
  if (row > 0) m |= 1U << 1;
  if (col < C - 1 && map_.open_east(row, col)) m |= 1U << 2;
  if (col > 0 && map_.open_west(row, col)) m |= 1U << 3;
  if (!aboard && waiting_here) m |= 1U << 4;
  if (aboard && here >= 0) m |= 1U << 5;
  return m;
}

void TaxiModel::build_table() {
  const std::uint32_t S = num_states_;
  MdpBuilder b(S, kNumActions);
  std::vector<double> initial(S, 0.0);
  mask_.assign(S, 0);
  cell_.assign(S, 0);
  on_board_.assign(S, 0);
  Outcome out[kMaxOutcomes];
  for (std::uint32_t s = 0; s < S; ++s) {
    if (is_start(s)) initial[s] += 1.0;
    cell_[s] = static_cast<std::uint16_t>(s / block_);
    on_board_[s] = carried(s) >= 0;
    mask_[s] = compute_mask(s);
    for (std::uint32_t a = 0; a < kNumActions; ++a) {
      b.next_pair();
      const std::uint32_t n = outcomes(s, a, out);
      for (std::uint32_t k = 0; k < n; ++k) b.add(out[k].prob, out[k].next, out[k].reward, out[k].terminated);
    }
  }
  double total = 0;
  for (double w : initial) total += w;
  for (double& w : initial) w /= total;
  mdp_ = b.finish(std::move(initial));
}

}  // namespace smarttaxi
