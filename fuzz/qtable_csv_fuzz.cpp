// Fuzz target: the Q-table CSV (decode_qtable_csv), 500 states x 6 actions as q_table.csv, without
// a mask and with an exploit mask (Gymnasium's on Taxi-v3 for 500 states, a fixed one for 3), as a
// run's argmax-safe q_table.csv is read: -inf only outside the mask.
#include <cmath>
#include <limits>
#include <vector>

#include "fuzz_common.hpp"
#include "smarttaxi/agents/masks.hpp"
#include "smarttaxi/binfile.hpp"
#include "smarttaxi/taxi.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace smarttaxi;
  static const std::vector<std::uint8_t> gym500 = gym_masks(TaxiModel(TaxiConfig{}));
  static const std::vector<std::uint8_t> three = {0x3F, 0b000011, 0b100000};
  for (const std::uint32_t S : {500U, 3U}) {
    for (const bool masked : {false, true}) {
      const std::vector<std::uint8_t> none;
      const std::vector<std::uint8_t>& exploit = !masked ? none : S == 500 ? gym500 : three;
      std::vector<double> q;
      try {
        q = decode_qtable_csv(fuzz::as_text(data, size), "q_table.csv", S, 6, exploit);
      } catch (const Error& e) {
        fuzz::check_message(e);
        continue;
      }
      fuzz::require(q.size() == S * 6U, "S*A values");
      for (std::size_t i = 0; i < q.size(); ++i) {
        const bool outside = masked && ((exploit[i / 6] >> (i % 6)) & 1U) == 0;
        fuzz::require(std::isfinite(q[i]) || (outside && q[i] == -std::numeric_limits<double>::infinity()),
                      "finite values, or -inf outside the exploit mask");
      }
      // Full precision: writing and reading again gives the same bits.
      const std::vector<double> again = decode_qtable_csv(encode_qtable_csv(S, 6, q), "again", S, 6, exploit);
      fuzz::require(std::memcmp(again.data(), q.data(), q.size() * sizeof(double)) == 0, "CSV round-trip is exact");
    }
  }
  return 0;
}
