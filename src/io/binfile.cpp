#include "smarttaxi/binfile.hpp"

#include <bit>
#include <charconv>
#include <cmath>
#include <cstring>
#include <limits>

#include <fmt/format.h>

#include "smarttaxi/crc32.hpp"
#include "smarttaxi/error.hpp"
#include "smarttaxi/format.hpp"

namespace smarttaxi {

namespace {

constexpr char kMagic[8] = {'S', 'M', 'T', 'A', 'X', 'I', '\x1a', '\n'};

std::uint32_t crc(std::string_view bytes) { return crc32(bytes); }

const char* kind_name(std::uint32_t k) {
  switch (k) {
    case 1: return "a Q-table";
    case 2: return "a checkpoint";
    default: return "an unknown kind of file";
  }
}

}  // namespace

std::string ByteReader::get_string() {
  const auto n = get<std::uint64_t>();
  need(n);
  std::string s(bytes_.substr(pos_, n));
  pos_ += n;
  return s;
}

void ByteReader::bad_count(std::uint64_t got, std::size_t expected) const {
  throw Error(fmt::format("{} is corrupt or for another setup ({} values where {} were expected)", what_, got, expected));
}

std::vector<double> ByteReader::get_finite_doubles(std::size_t expected) {
  std::vector<double> v = get_vector<double>(expected);
  for (double x : v) {
    if (!std::isfinite(x)) throw Error(fmt::format("{} holds a non-finite value", what_));
  }
  return v;
}

void ByteReader::too_short() const {
  throw Error(fmt::format("{} is truncated or malformed (payload too short)", what_));
}

void ByteReader::need(std::size_t n) const {
  if (bytes_.size() - pos_ < n) too_short();
}

void ByteReader::need_items(std::uint64_t count, std::size_t item_size) const {
  if (count > (bytes_.size() - pos_) / item_size) too_short();
}

std::size_t begin_binfile(std::string& out, const BinHeader& h) {
  out.assign(kMagic, sizeof kMagic);
  ByteWriter w(std::move(out));
  w.put(kBinFormatVersion);
  w.put(static_cast<std::uint32_t>(h.kind));
  w.put_string(h.env_id);
  w.put(h.num_states);
  w.put(h.num_actions);
  w.put(std::uint64_t{0});  // the payload's length, filled in by end_binfile
  out = w.release();
  return out.size();
}

void end_binfile(std::string& out, std::size_t payload_at) {
  SMARTTAXI_CHECK(payload_at >= sizeof(std::uint64_t) && payload_at <= out.size());
  const auto n = static_cast<std::uint64_t>(out.size() - payload_at);
  std::memcpy(out.data() + payload_at - sizeof n, &n, sizeof n);
  const std::uint32_t c = crc(out);
  out.append(reinterpret_cast<const char*>(&c), sizeof c);
}

std::string encode_binfile(const BinHeader& h, std::string_view payload) {
  std::string out;
  out.reserve(sizeof kMagic + 40 + h.env_id.size() + payload.size());
  const std::size_t at = begin_binfile(out, h);
  out.append(payload);
  end_binfile(out, at);
  return out;
}

std::string decode_binfile(std::string_view bytes, const std::string& what, BinHeader& header) {
  // Shorter than the magic but its beginning (an empty file too): cut short, not foreign.
  if (bytes.size() < sizeof kMagic && bytes == std::string_view(kMagic, bytes.size())) {
    throw Error(fmt::format("{} is truncated ({} bytes)", what, bytes.size()));
  }
  if (bytes.size() < sizeof kMagic || bytes.substr(0, sizeof kMagic) != std::string_view(kMagic, sizeof kMagic)) {
    throw Error(fmt::format("{} is not a Smart Taxi binary file (bad magic)", what));
  }
  if (bytes.size() < sizeof kMagic + 4) throw Error(fmt::format("{} is truncated", what));
  ByteReader r(bytes.substr(sizeof kMagic), what);
  const auto version = r.get<std::uint32_t>();
  if (version < 1 || version > kBinFormatVersion) {
    throw Error(fmt::format("{} has format version {}; this smart-taxi reads version {}", what, version, kBinFormatVersion));
  }
  if (bytes.size() < sizeof kMagic + 4 + 4 + 8 + 4 + 4 + 8 + 4) throw Error(fmt::format("{} is truncated", what));
  const auto kind = r.get<std::uint32_t>();
  const auto id_len = r.get<std::uint64_t>();
  if (id_len > 256) throw Error(fmt::format("{} is corrupt (bad header)", what));
  r.need(id_len);
  ByteReader ids(bytes.substr(sizeof kMagic + 8), what);
  header.kind = static_cast<BinKind>(kind);
  if (version != kBinFormatVersion && header.kind != BinKind::qtable) {
    throw Error(fmt::format("{} has format version {}; this smart-taxi reads version {} (a checkpoint of an older "
                            "smart-taxi cannot be resumed)",
                            what, version, kBinFormatVersion));
  }
  header.env_id = ids.get_string();
  header.num_states = ids.get<std::uint32_t>();
  header.num_actions = ids.get<std::uint32_t>();
  const auto payload_len = ids.get<std::uint64_t>();
  std::uint32_t stored = 0;
  const std::string_view body = bytes.substr(0, bytes.size() - 4);
  std::memcpy(&stored, bytes.data() + body.size(), 4);
  const std::size_t header_len = sizeof kMagic + 8 + 8 + id_len + 4 + 4 + 8;
  if (payload_len > bytes.size() || header_len + payload_len + 4 > bytes.size()) {
    // (A damaged length near 2^64 is shown as it is, not added to: the sum would wrap.)
    const std::uint64_t promised = payload_len <= (std::uint64_t{1} << 62) ? header_len + payload_len + 4 : payload_len;
    throw Error(fmt::format("{} is truncated ({} bytes, the header promises {})", what, bytes.size(), promised));
  }
  if (header_len + payload_len + 4 < bytes.size()) {
    throw Error(fmt::format("{} has {} unexpected bytes at the end", what, bytes.size() - header_len - payload_len - 4));
  }
  if (crc(body) != stored) throw Error(fmt::format("{} is corrupt (checksum mismatch)", what));
  if (kind != 1 && kind != 2) throw Error(fmt::format("{} is {}", what, kind_name(kind)));
  return std::string(bytes.substr(header_len, payload_len));
}

std::string encode_qtable_binary(const std::string& env_id, std::uint32_t S, std::uint32_t A, const std::vector<double>& q) {
  if (q.size() != static_cast<std::size_t>(S) * A) throw InternalError("Q-table size does not match S*A");
  std::string payload(reinterpret_cast<const char*>(q.data()), q.size() * sizeof(double));
  return encode_binfile({BinKind::qtable, env_id, S, A}, payload);
}

std::vector<double> decode_qtable_binary(std::string_view bytes, const std::string& what, const std::string& env_id,
                                         std::uint32_t S, std::uint32_t A) {
  BinHeader h;
  const std::string payload = decode_binfile(bytes, what, h);
  if (h.kind != BinKind::qtable) throw Error(fmt::format("{} is {}, not a Q-table", what, kind_name(static_cast<std::uint32_t>(h.kind))));
  if (h.env_id != env_id) throw Error(fmt::format("{} is a Q-table for environment '{}', not '{}'", what, h.env_id, env_id));
  if (h.num_states != S || h.num_actions != A) {
    throw Error(fmt::format("{} has {} states x {} actions; expected {} x {}", what, h.num_states, h.num_actions, S, A));
  }
  if (payload.size() != static_cast<std::size_t>(S) * A * sizeof(double)) {
    throw Error(fmt::format("{} is corrupt (payload of {} bytes for {} values)", what, payload.size(), S * A));
  }
  std::vector<double> q(static_cast<std::size_t>(S) * A);
  std::memcpy(q.data(), payload.data(), payload.size());
  for (std::size_t i = 0; i < q.size(); ++i) {
    if (!std::isfinite(q[i])) {
      throw Error(fmt::format("{} holds a non-finite value at state {}, action {}", what, i / A, i % A));
    }
  }
  return q;
}

std::string encode_npy_f64(std::uint32_t rows, std::uint32_t cols, const std::vector<double>& values) {
  static_assert(std::endian::native == std::endian::little, "the .npy data are written as little-endian '<f8'");
  SMARTTAXI_CHECK(values.size() == static_cast<std::size_t>(rows) * cols);
  // NumPy's format 1.0: magic, version, a 2-byte little-endian header length, the header (a
  // Python dict literal) padded with spaces to end in '\n' at a multiple of 64 bytes, the data.
  std::string header = fmt::format("{{'descr': '<f8', 'fortran_order': False, 'shape': ({}, {}), }}", rows, cols);
  const std::size_t prefix = 10;
  header.append(63 - (prefix + header.size()) % 64, ' ');
  header += '\n';
  std::string out = "\x93NUMPY";
  out += '\x01';
  out += '\x00';
  out += static_cast<char>(header.size() & 0xFFU);
  out += static_cast<char>(header.size() >> 8);
  out += header;
  const std::size_t at = out.size();
  out.resize(at + values.size() * sizeof(double));
  if (!values.empty()) std::memcpy(out.data() + at, values.data(), values.size() * sizeof(double));
  return out;
}

std::string encode_qtable_csv(std::uint32_t S, std::uint32_t A, const std::vector<double>& q) {
  std::string out = "s";
  for (std::uint32_t a = 0; a < A; ++a) out += fmt::format(",q{}", a);
  out += '\n';
  for (std::uint32_t s = 0; s < S; ++s) {
    out += fmt::format("{}", s);
    for (std::uint32_t a = 0; a < A; ++a) out += "," + python_float_repr(q[static_cast<std::size_t>(s) * A + a]);
    out += '\n';
  }
  return out;
}

std::vector<double> decode_qtable_csv(std::string_view text, const std::string& what, std::uint32_t S, std::uint32_t A,
                                      const std::vector<std::uint8_t>& exploit) {
  if (!exploit.empty() && exploit.size() != S) {
    throw Error(fmt::format("{}: the exploit mask has {} states, the table {}", what, exploit.size(), S));
  }
  std::string expected_header = "s";
  for (std::uint32_t a = 0; a < A; ++a) expected_header += fmt::format(",q{}", a);
  std::vector<double> q(static_cast<std::size_t>(S) * A);
  std::size_t pos = 0;
  std::size_t line_no = 0;
  std::uint32_t rows = 0;
  while (pos < text.size()) {
    std::size_t end = text.find('\n', pos);
    if (end == std::string_view::npos) end = text.size();
    std::string_view line = text.substr(pos, end - pos);
    pos = end + 1;
    ++line_no;
    if (!line.empty() && line.back() == '\r') line.remove_suffix(1);
    if (line_no == 1) {
      if (line != expected_header) {
        throw Error(fmt::format("{}: line 1 is '{}', expected the header '{}'", what, line.substr(0, 80), expected_header));
      }
      continue;
    }
    if (line.empty()) continue;
    if (rows >= S) throw Error(fmt::format("{}: line {}: more than {} state rows", what, line_no, S));
    std::vector<std::string_view> fields;
    std::size_t f = 0;
    while (true) {
      const std::size_t c = line.find(',', f);
      fields.push_back(line.substr(f, c == std::string_view::npos ? std::string_view::npos : c - f));
      if (c == std::string_view::npos) break;
      f = c + 1;
    }
    if (fields.size() != A + 1) {
      throw Error(fmt::format("{}: line {}: {} fields, expected {}", what, line_no, fields.size(), A + 1));
    }
    std::uint32_t s = 0;
    auto [p, ec] = std::from_chars(fields[0].data(), fields[0].data() + fields[0].size(), s);
    if (ec != std::errc() || p != fields[0].data() + fields[0].size() || s != rows) {
      throw Error(fmt::format("{}: line {}: state '{}', expected {}", what, line_no, fields[0], rows));
    }
    for (std::uint32_t a = 0; a < A; ++a) {
      const std::string_view v = fields[a + 1];
      double x = 0;
      auto [p2, ec2] = std::from_chars(v.data(), v.data() + v.size(), x);
      if (ec2 != std::errc() || p2 != v.data() + v.size()) {
        throw Error(fmt::format("{}: line {}: '{}' is not a number", what, line_no, v));
      }
      if (x == -std::numeric_limits<double>::infinity() && !exploit.empty()) {
        if (((exploit[s] >> a) & 1U) != 0) {
          throw Error(fmt::format("{}: line {}: '{}' for action {} of state {}, which the exploit mask allows (only "
                                  "actions outside it are written as -inf)",
                                  what, line_no, v, a, s));
        }
      } else if (!std::isfinite(x)) {
        throw Error(fmt::format("{}: line {}: non-finite value '{}'", what, line_no, v));
      }
      q[static_cast<std::size_t>(s) * A + a] = x;
    }
    ++rows;
  }
  if (rows != S) throw Error(fmt::format("{}: {} state rows, expected {}", what, rows, S));
  return q;
}

}  // namespace smarttaxi
