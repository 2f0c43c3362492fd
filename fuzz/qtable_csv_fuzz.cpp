// Fuzz target: the Q-table CSV (decode_qtable_csv), 500 states x 6 actions as q_table.csv.
#include <cmath>

#include "fuzz_common.hpp"
#include "smarttaxi/binfile.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace smarttaxi;
  for (const std::uint32_t S : {500U, 3U}) {
    std::vector<double> q;
    try {
      q = decode_qtable_csv(fuzz::as_text(data, size), "q_table.csv", S, 6);
    } catch (const Error& e) {
      fuzz::check_message(e);
      continue;
    }
    fuzz::require(q.size() == S * 6U, "S*A values");
    for (double x : q) fuzz::require(std::isfinite(x), "finite values only");
    // Full precision: writing and reading again gives the same bits.
    const std::vector<double> again = decode_qtable_csv(encode_qtable_csv(S, 6, q), "again", S, 6);
    fuzz::require(std::memcmp(again.data(), q.data(), q.size() * sizeof(double)) == 0, "CSV round-trip is exact");
  }
  return 0;
}
