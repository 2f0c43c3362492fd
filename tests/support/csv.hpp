/// @file csv.hpp
/// Test support: the paths of the copied Gymnasium data, whole-file reads, one small CSV
/// reader with a checked header (the conformance CSVs are comma separated, one header line,
/// `\n` line ends, no quoting). Header-only so that the tests' `*_test.cpp` glob stays the
/// whole build recipe.
#pragma once

#include <charconv>
#include <cstddef>
#include <cstdint>
#include <fstream>
#include <iterator>
#include <memory>
#include <sstream>
#include <stdexcept>
#include <string>
#include <string_view>
#include <system_error>
#include <utility>
#include <vector>

namespace smarttaxi::test {

/// `tests/data/gymnasium/<rel>` in the source tree (the copied conformance set).
inline std::string gymnasium_data(std::string_view rel) {
  return std::string(SMARTTAXI_TEST_DATA) + "/gymnasium/" + std::string(rel);
}

/// The bytes of a file. Throws std::runtime_error if it cannot be read.
inline std::string read_file_bytes(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw std::runtime_error("cannot open " + path);
  std::ostringstream ss;
  ss << in.rdbuf();
  return std::move(ss).str();
}

/// Splits `line` at commas (no quoting: the conformance files never need it). The fields view
/// into `line`.
inline std::vector<std::string_view> split_csv_line(std::string_view line) {
  std::vector<std::string_view> out;
  std::size_t start = 0;
  while (true) {
    const std::size_t comma = line.find(',', start);
    if (comma == std::string_view::npos) {
      out.emplace_back(line.substr(start));
      return out;
    }
    out.emplace_back(line.substr(start, comma - start));
    start = comma + 1;
  }
}

/// Parses a whole decimal integer; throws std::runtime_error on anything else.
inline long long parse_int(std::string_view text) {
  long long v = 0;
  const char* end = text.data() + text.size();
  const auto [ptr, ec] = std::from_chars(text.data(), end, v);
  if (ec != std::errc() || ptr != end || text.empty()) {
    throw std::runtime_error("not an integer: '" + std::string(text) + "'");
  }
  return v;
}

/// Parses a whole floating-point number (shortest round-trip text gives the exact double).
inline double parse_double(std::string_view text) {
  double v = 0;
  const char* end = text.data() + text.size();
  const auto [ptr, ec] = std::from_chars(text.data(), end, v);
  if (ec != std::errc() || ptr != end || text.empty()) {
    throw std::runtime_error("not a number: '" + std::string(text) + "'");
  }
  return v;
}

/// Parses 16 lowercase hex digits.
inline std::uint64_t parse_hex_u64(std::string_view text) {
  std::uint64_t v = 0;
  const char* end = text.data() + text.size();
  const auto [ptr, ec] = std::from_chars(text.data(), end, v, 16);
  if (ec != std::errc() || ptr != end || text.size() != 16) {
    throw std::runtime_error("not 16 hex digits: '" + std::string(text) + "'");
  }
  return v;
}

/// One CSV row: its fields and the raw line (for byte-exact comparisons and messages), as views
/// into the text owned by its CsvFile.
struct CsvRow {
  std::vector<std::string_view> fields;
  std::string_view line;
  std::size_t line_no = 0;  ///< 1-based line number in the file (the header is line 1)

  std::string_view operator[](std::size_t i) const { return fields.at(i); }
  std::string str(std::size_t i) const { return std::string(fields.at(i)); }
  long long integer(std::size_t i) const { return parse_int(fields.at(i)); }
  double number(std::size_t i) const { return parse_double(fields.at(i)); }
  /// 0/1 column as bool; throws on anything else.
  bool flag(std::size_t i) const {
    const std::string_view f = fields.at(i);
    if (f != "0" && f != "1") throw std::runtime_error("not a 0/1 flag: '" + std::string(f) + "'");
    return f == "1";
  }
};

/// A whole CSV file whose header must be exactly `expected_header`. Every row must have as
/// many fields as the header; the file must end with `\n`. Throws std::runtime_error otherwise.
class CsvFile {
 public:
  CsvFile(const std::string& path, const std::vector<std::string>& expected_header)
      : CsvFile(read_file_bytes(path), path, expected_header) {}

  /// From text already in memory (`name` is used in messages).
  CsvFile(std::string text_in, const std::string& name, const std::vector<std::string>& expected_header)
      : text_(std::make_unique<const std::string>(std::move(text_in))), header_(expected_header) {
    const std::string& text = *text_;
    const std::vector<std::string_view> header_views(header_.begin(), header_.end());
    if (text.empty() || text.back() != '\n') throw std::runtime_error(name + ": empty or no final newline");
    std::size_t pos = 0;
    std::size_t line_no = 0;
    while (pos < text.size()) {
      const std::size_t nl = text.find('\n', pos);
      const std::string_view line(text.data() + pos, nl - pos);
      pos = nl + 1;
      ++line_no;
      if (line_no == 1) {
        if (split_csv_line(line) != header_views) {
          throw std::runtime_error(name + ": unexpected header '" + std::string(line) + "'");
        }
        continue;
      }
      CsvRow row{split_csv_line(line), line, line_no};
      if (row.fields.size() != header_.size()) {
        throw std::runtime_error(name + ":" + std::to_string(line_no) + ": expected " +
                                 std::to_string(header_.size()) + " fields: '" + std::string(line) + "'");
      }
      rows_.push_back(std::move(row));
    }
    if (line_no == 0) throw std::runtime_error(name + ": no header");
  }

  const std::vector<std::string>& header() const { return header_; }
  const std::vector<CsvRow>& rows() const { return rows_; }
  std::size_t size() const { return rows_.size(); }
  const CsvRow& operator[](std::size_t i) const { return rows_.at(i); }
  auto begin() const { return rows_.begin(); }
  auto end() const { return rows_.end(); }

  /// Index of a header column; throws if absent.
  std::size_t column(std::string_view name) const {
    for (std::size_t i = 0; i < header_.size(); ++i) {
      if (header_[i] == name) return i;
    }
    throw std::runtime_error("no column '" + std::string(name) + "'");
  }

 private:
  std::unique_ptr<const std::string> text_;  // stable address: rows view into it
  std::vector<std::string> header_;
  std::vector<CsvRow> rows_;
};

/// Headers of the conformance files (README.md of the data folder).
inline const std::vector<std::string> kPTableHeader = {"s", "a", "prob", "next_s", "reward", "terminated"};
inline const std::vector<std::string> kTrajectoryHeader = {"variant", "policy", "seed", "episode", "t", "action",
                                                           "obs", "reward", "terminated", "truncated", "prob",
                                                           "action_mask"};
/// Header of `smart-taxi rollout` output (the trajectory columns from `t` on).
inline const std::vector<std::string> kRolloutHeader = {"t",         "action",    "obs",  "reward",
                                                        "terminated", "truncated", "prob", "action_mask"};

/// A CSV without its last column (the fault tests drop train_seconds, a wall time, before
/// comparing results.csv and points.csv with an uninterrupted run's).
inline std::string without_last_column(const std::string& csv) {
  std::string out;
  std::size_t pos = 0;
  while (pos < csv.size()) {
    std::size_t nl = csv.find('\n', pos);
    if (nl == std::string::npos) nl = csv.size();
    const std::string line = csv.substr(pos, nl - pos);
    out += line.substr(0, line.rfind(',')) + '\n';
    pos = nl + 1;
  }
  return out;
}

/// Removes ANSI colour escape sequences (`ESC [ ... m`).
inline std::string strip_ansi(std::string_view text) {
  std::string out;
  for (std::size_t i = 0; i < text.size(); ++i) {
    if (text[i] == '\x1b' && i + 1 < text.size() && text[i + 1] == '[') {
      const std::size_t m = text.find('m', i);
      if (m == std::string_view::npos) break;
      i = m;
      continue;
    }
    out.push_back(text[i]);
  }
  return out;
}

}  // namespace smarttaxi::test
