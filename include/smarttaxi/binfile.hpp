/// @file binfile.hpp
/// Smart Taxi's binary files (Q-tables, checkpoints): a fixed header with a magic, a format
/// version, the kind of file, the environment's identity and sizes, then the payload, then a
/// CRC-32 (zlib's, computed by smarttaxi/crc32.hpp) of everything before it. A file for another
/// environment, a truncated file or a flipped byte is refused with a message that says which.
#pragma once

#include <cstdint>
#include <cstring>
#include <type_traits>
#include <filesystem>
#include <string>
#include <string_view>
#include <vector>

namespace smarttaxi {

/// What a binary file holds.
enum class BinKind : std::uint32_t { qtable = 1, checkpoint = 2 };

/// The header fields that identify a file.
struct BinHeader {
  BinKind kind = BinKind::qtable;
  std::string env_id;  ///< e.g. "taxi-v3" or "taxi-v4-rainy"
  std::uint32_t num_states = 0;
  std::uint32_t num_actions = 0;
};

/// Version 2: checkpoints hold the agents' SplitMix64 state (version 1 held xoshiro256++'s; such
/// a checkpoint cannot be resumed bit-identically and is refused). Version 3: each episode record
/// in a checkpoint holds its start state, and the checkpoint ends with the first optimal episode
/// and its steps. Version 4: the episode records are written field by field (version 3 wrote the
/// structs, padding and all). Version 5: a checkpoint holds running sums over the episodes and
/// where the run's logs stood (metrics.csv, trips.csv), not the episode records and the trip
/// ledger. A checkpoint of an older version is refused; Q-tables are the same in all versions,
/// and older Q-tables are read.
inline constexpr std::uint32_t kBinFormatVersion = 5;

/// Serializes header + payload into the file bytes.
std::string encode_binfile(const BinHeader& header, std::string_view payload);
/// encode_binfile in place, for a payload appended straight after the header: `out` becomes
/// the header (with room for the payload's length) and the returned offset is where the payload
/// starts; after appending the payload, end_binfile(out, offset) fills in its length and appends
/// the CRC. The same bytes as encode_binfile, without copying the payload (`out`'s capacity is
/// reused).
std::size_t begin_binfile(std::string& out, const BinHeader& header);
void end_binfile(std::string& out, std::size_t payload_at);

/// Checks and splits file bytes. `what` names the file in messages. Throws smarttaxi::Error:
/// "not a Smart Taxi file", "format version N is not supported", "is truncated",
/// "is corrupt (checksum mismatch)", "is a checkpoint, not a Q-table", ... Returns the payload.
std::string decode_binfile(std::string_view bytes, const std::string& what, BinHeader& header);

/// Q-table as binary: S*A little-endian doubles. Refuses NaN or infinite values.
std::string encode_qtable_binary(const std::string& env_id, std::uint32_t S, std::uint32_t A, const std::vector<double>& q);
/// Loads a binary Q-table, checking it is for `env_id` with S states and A actions.
std::vector<double> decode_qtable_binary(std::string_view bytes, const std::string& what, const std::string& env_id,
                                         std::uint32_t S, std::uint32_t A);

/// A rows × cols table of doubles as a NumPy .npy file (format 1.0, `<f8`, C order), which
/// `numpy.load` reads bit for bit (a CSV read by pandas' default parser can be one unit in the
/// last place off, and a tie then moves `np.argmax`). Any values, -inf and NaN included.
std::string encode_npy_f64(std::uint32_t rows, std::uint32_t cols, const std::vector<double>& values);

/// Q-table as CSV: header `s,q0,...,q{A-1}`, one row per state, values in full precision.
std::string encode_qtable_csv(std::uint32_t S, std::uint32_t A, const std::vector<double>& q);
/// Parses a CSV Q-table with S rows and A columns. Throws smarttaxi::Error naming the line.
/// `exploit` (ActionMasks: one mask per state, or empty for all actions) is the exploit mask of
/// the run that wrote it: q_table.csv is an exploit_view, so `-inf` is accepted exactly for the
/// actions outside `exploit[s]` and refused anywhere else; NaN and +inf are always refused.
/// Finite values outside the mask are accepted (files written before the view held the raw
/// values there).
std::vector<double> decode_qtable_csv(std::string_view text, const std::string& what, std::uint32_t S, std::uint32_t A,
                                      const std::vector<std::uint8_t>& exploit = {});

/// Little helpers for payloads: append / read fixed-size little-endian values.
class ByteWriter {
 public:
  ByteWriter() = default;
  /// Appends to `buffer` (its bytes kept, its capacity reused); release() gives it back.
  explicit ByteWriter(std::string&& buffer) : bytes_(std::move(buffer)) {}
  template <class T>
  void put(const T& v) {
    static_assert(std::is_trivially_copyable_v<T>);
    bytes_.append(reinterpret_cast<const char*>(&v), sizeof v);
  }
  void put_string(std::string_view s) {
    put(static_cast<std::uint64_t>(s.size()));
    bytes_.append(s);
  }
  /// A vector of padding-free trivially copyable values (count, then the raw values).
  template <class T>
  void put_vector(const std::vector<T>& v) {
    static_assert(std::is_arithmetic_v<T>, "plain numbers only: structs may carry padding");
    put(static_cast<std::uint64_t>(v.size()));
    bytes_.append(reinterpret_cast<const char*>(v.data()), v.size() * sizeof(T));
  }
  const std::string& bytes() const { return bytes_; }
  /// The bytes written, the writer left empty.
  std::string release() { return std::move(bytes_); }

 private:
  std::string bytes_;
};

/// Reads what ByteWriter wrote; throws smarttaxi::Error if the payload is too short.
class ByteReader {
 public:
  ByteReader(std::string_view bytes, std::string what) : bytes_(bytes), what_(std::move(what)) {}
  template <class T>
  T get() {
    static_assert(std::is_trivially_copyable_v<T>);
    need(sizeof(T));
    T v;
    std::memcpy(&v, bytes_.data() + pos_, sizeof v);
    pos_ += sizeof v;
    return v;
  }
  std::string get_string();
  /// Reads what put_vector wrote; the count must be `expected` (or at most `expected` if
  /// `exact` is false).
  template <class T>
  std::vector<T> get_vector(std::size_t expected, bool exact = true) {
    const auto n = get<std::uint64_t>();
    if (exact ? n != expected : n > expected) bad_count(n, expected);
    need(n * sizeof(T));
    std::vector<T> v(n);
    if (n != 0) std::memcpy(v.data(), bytes_.data() + pos_, n * sizeof(T));  // data() may be null
    pos_ += n * sizeof(T);
    return v;
  }
  /// Like get_vector<double>, refusing NaN and infinite values.
  std::vector<double> get_finite_doubles(std::size_t expected);
  bool at_end() const { return pos_ == bytes_.size(); }
  /// The name of what is read (for error messages).
  const std::string& what() const { return what_; }
  void need(std::size_t n) const;
  /// Throws unless `count` items of `item_size` bytes are left (no overflow for a huge count).
  void need_items(std::uint64_t count, std::size_t item_size) const;
  [[noreturn]] void bad_count(std::uint64_t got, std::size_t expected) const;

 private:
  [[noreturn]] void too_short() const;

  std::string_view bytes_;
  std::string what_;
  std::size_t pos_ = 0;
};

}  // namespace smarttaxi
