#include "cli.hpp"

#include "smarttaxi/error.hpp"

namespace smarttaxi::cli {

void EnvFlags::add_to(CLI::App& cmd, bool with_fickle, bool with_time_limit) {
  cmd.add_option("--version", version, "Taxi version: v3 (Gymnasium 1.2.3) or v4 (Gymnasium 1.3+)")
      ->check(CLI::IsMember({"v3", "v4"}))
      ->capture_default_str();
  cmd.add_flag("--rainy", rainy, "Slippery roads (is_rainy=True): moves may drift sideways");
  cmd.add_option("--rainy-probability", rainy_probability,
                 "v4 only: probability a move goes forward when rainy, in [0, 1]")
      ->capture_default_str()
      ->each([this](const std::string&) { rainy_probability_set = true; });
  if (with_fickle) {
    cmd.add_flag("--fickle", fickle, "Fickle passenger (fickle_passenger=True): may change destination once");
    cmd.add_option("--fickle-probability", fickle_probability,
                   "v4 only: probability a passenger is fickle, in [0, 1]")
        ->capture_default_str()
        ->each([this](const std::string&) { fickle_probability_set = true; });
  }
  if (with_time_limit) {
    cmd.add_option("--max-steps", max_steps, "Time limit in steps (TimeLimit wrapper); 0 = none")
        ->capture_default_str();
  }
}

TaxiConfig EnvFlags::config() const {
  if (version == "v3" && (rainy_probability_set || fickle_probability_set)) {
    throw Error("--rainy-probability and --fickle-probability exist only in Taxi-v4 (add --version v4)");
  }
  TaxiConfig c;
  c.version = parse_version(version);
  c.is_rainy = rainy;
  c.fickle_passenger = fickle;
  c.rainy_probability = rainy_probability;
  c.fickle_probability = fickle_probability;
  c.max_episode_steps = max_steps;
  c.validate();
  return c;
}

}  // namespace smarttaxi::cli
