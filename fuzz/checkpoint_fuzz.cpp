// Fuzz target: checkpoints (TrainingSession::resume), as `smart-taxi train --resume` reads
// checkpoint.bin. Each input is tried against small runs of a few algorithms and environments
// (the configs the seed corpus was written with), as it is and with its checksum recomputed; an
// accepted checkpoint must give a session that trains on and checkpoints again.
#include <fstream>
#include <sstream>
#include <vector>

#include "fuzz_common.hpp"
#include "smarttaxi/binfile.hpp"
#include "smarttaxi/run_config_read.hpp"
#include "smarttaxi/session.hpp"

#ifndef SMARTTAXI_FUZZ_CONFIG_DIR
#error "SMARTTAXI_FUZZ_CONFIG_DIR must name fuzz/configs"
#endif

namespace {

using namespace smarttaxi;

const std::vector<RunConfig>& configs() {
  static const std::vector<RunConfig> all = [] {
    std::vector<RunConfig> out;
    for (const char* name : {"q-learning-v3", "dyna-q-v4-rainy", "sarsa-weather"}) {
      const std::string path = std::string(SMARTTAXI_FUZZ_CONFIG_DIR) + "/" + name + ".toml";
      RunConfig c;
      load_toml(c, path);
      out.push_back(c);
    }
    return out;
  }();
  return all;
}

void try_resume(std::string_view bytes) {
  // resume() builds the session (up to 90 ms for the weather env under the sanitizers) before
  // it checks the file: refuse here what its first checks (the container, the env) would
  // refuse, with the same message, and resume only with the configs the header fits.
  BinHeader h;
  try {
    (void)decode_binfile(bytes, "checkpoint.bin", h);
  } catch (const Error& e) {
    fuzz::check_message(e);
    return;
  }
  for (const RunConfig& config : configs()) {
    if (h.env_id != config.env_id()) continue;
    try {
      LogPositions logs;
      TrainingSession s = TrainingSession::resume(config, bytes, "checkpoint.bin", &logs);
      // Read back everything a resumed run reads: the sums, the log positions, the table.
      const EpisodeStats& st = s.stats();
      double sum = st.return_sum() + st.tail_sum() + static_cast<double>(st.steps() + st.successes() + st.penalties()) +
                   static_cast<double>(logs.metrics.bytes + logs.metrics.rows + logs.trips.bytes + logs.trips.rows);
      (void)sum;
      (void)s.meter();
      (void)s.greedy();
      s.run(1);
      (void)s.checkpoint();
    } catch (const Error& e) {
      fuzz::check_message(e);
    }
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view bytes = fuzz::as_text(data, size);
  try_resume(bytes);
  try_resume(fuzz::reseal(bytes));
  return 0;
}
