#include "cli.hpp"
#include "run_flags.hpp"

#include "smarttaxi/error.hpp"

namespace smarttaxi::cli {

void EnvFlags::add_to(CLI::App& cmd, bool with_fickle, bool with_time_limit) {
  // Help texts and checks from the field table (config_fields.hpp), as train's flags.
  add_field_option(cmd, "--version", version)->capture_default_str();
  cmd.add_flag("--rainy", rainy, flag_field("--rainy").help);
  add_field_option(cmd, "--rainy-probability", rainy_probability)
      ->capture_default_str()
      ->each([this](const std::string&) { rainy_probability_set = true; });
  if (with_fickle) {
    cmd.add_flag("--fickle", fickle, flag_field("--fickle").help);
    add_field_option(cmd, "--fickle-probability", fickle_probability)
        ->capture_default_str()
        ->each([this](const std::string&) { fickle_probability_set = true; });
  }
  if (with_time_limit) add_field_option(cmd, "--max-steps", max_steps)->capture_default_str();
  add_field_option(cmd, "--map", map)->capture_default_str();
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
