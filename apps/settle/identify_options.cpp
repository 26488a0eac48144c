#include "identify_options.hpp"

#include "cli.hpp"

namespace settle::cli {

void add_identify_options(CLI::App& command, IdentifyCliOptions& o) {
  std::string methods;
  for (IdentifyMethod m : kAllIdentifyMethods)
    methods += (methods.empty() ? "" : ", ") + std::string(to_string(m));
  command.add_option("--method", o.method, "Estimator: " + methods)->capture_default_str();
  command.add_option("--band-hz", o.band_hz, "Only modes in the band LO:HI [Hz]");
  command.add_option("--start-s", o.start_s,
                     "The decay window starts exactly at this time [s] (default: found in the "
                     "record, after the motion)");
  command.add_option("--end-s", o.end_s, "The decay window ends no later than this [s]");
  command
      .add_option("--sensor-range", o.sensor_range,
                  "Sensor range in signal units (samples at or beyond it are clipped); "
                  "0 detects clipping from the samples")
      ->capture_default_str();
  command
      .add_option("--lsb", o.lsb,
                  "Quantisation step in signal units (e.g. 0.000488 for 0.488 mg/LSB in g); "
                  "0 detects it")
      ->capture_default_str();
}

IdentifyOptions to_identify_options(const IdentifyCliOptions& o) {
  IdentifyOptions options;
  options.method = parse_identify_method(o.method);
  if (!o.band_hz.empty()) options.band_hz = parse_band(o.band_hz, "--band-hz");
  options.start_s = o.start_s;
  options.end_s = o.end_s;
  options.sensor_range = o.sensor_range;
  options.quantum = o.lsb;
  return options;
}

}  // namespace settle::cli
