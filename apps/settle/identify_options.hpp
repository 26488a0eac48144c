#pragma once
// The identification options that settle identify and settle tune share: the estimator, the
// band, the decay window and the sensor's range and quantisation.

#include <CLI/CLI.hpp>
#include <optional>
#include <string>

#include "settle/identify.hpp"

namespace settle::cli {

/// The parsed options, before they become IdentifyOptions.
struct IdentifyCliOptions {
  std::string method = "auto";
  std::string band_hz;
  std::optional<double> start_s;
  std::optional<double> end_s;
  double sensor_range = 0.0;
  double lsb = 0.0;
};

/// Adds --method, --band-hz, --start-s, --end-s, --sensor-range and --lsb.
void add_identify_options(CLI::App& command, IdentifyCliOptions& options);

/// The IdentifyOptions they give (not validated: a caller may set more fields first); throws
/// InvalidArgument for an unknown method or a malformed band.
IdentifyOptions to_identify_options(const IdentifyCliOptions& options);

}  // namespace settle::cli
