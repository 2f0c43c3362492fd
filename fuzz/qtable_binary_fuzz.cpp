// Fuzz target: the binary Q-table (decode_qtable_binary), as q_table.bin; each input is tried as
// it is and with its checksum recomputed, so the header and payload checks behind it are reached.
#include <cmath>
#include <cstring>
#include <string>

#include "fuzz_common.hpp"
#include "smarttaxi/binfile.hpp"

namespace {

// The file as this smart-taxi would write it: an accepted Q-table of an older format version (read for
// compatibility) is written as the current version, the rest unchanged, with its checksum.
std::string current_version_of(std::string_view bytes) {
  std::string out(bytes);
  constexpr std::size_t kVersionAt = 8;  // after the 8-byte magic
  const std::uint32_t v = smarttaxi::kBinFormatVersion;
  if (out.size() >= kVersionAt + 4) std::memcpy(out.data() + kVersionAt, &v, 4);
  return smarttaxi::fuzz::reseal(out);
}

void try_decode(std::string_view bytes) {
  using namespace smarttaxi;
  for (const char* env_id : {"taxi-v3", "weather-1500"}) {
    const std::uint32_t S = env_id[0] == 't' ? 500U : 1500U;
    std::vector<double> q;
    try {
      q = decode_qtable_binary(bytes, "q_table.bin", env_id, S, 6);
    } catch (const Error& e) {
      fuzz::check_message(e);
      continue;
    }
    fuzz::require(q.size() == S * 6U, "S*A values");
    for (double x : q) fuzz::require(std::isfinite(x), "finite values only");
    // An accepted file is canonical: encoding its values gives the same bytes (up to the format
    // version, for an older-version file).
    fuzz::require(encode_qtable_binary(env_id, S, 6, q) == current_version_of(bytes), "binary Q-table is canonical");
  }
  BinHeader h;
  try {
    (void)decode_binfile(bytes, "file.bin", h);
  } catch (const Error& e) {
    fuzz::check_message(e);
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view bytes = smarttaxi::fuzz::as_text(data, size);
  try_decode(bytes);
  try_decode(smarttaxi::fuzz::reseal(bytes));
  return 0;
}
