#pragma once
/// \file io.hpp
/// CSV and JSON readers and writers for settle's value types. Every reader reports malformed
/// input as InvalidData naming the source, the line and the column; every writer writes to a
/// temporary file beside the target and renames it, so a failed run leaves no partial file.

#include <filesystem>
#include <string>
#include <string_view>
#include <vector>

#include "settle/identify.hpp"
#include "settle/pose_model.hpp"
#include "settle/shaper.hpp"

namespace settle {

/// A numeric CSV table: a header row of column names, then rows of finite numbers.
struct CsvTable {
  /// Where the table came from (file path or "<stdin>"), for messages.
  std::string source;
  /// Column names, in file order.
  std::vector<std::string> columns;
  /// data[c][r]: column-major values, every column of the same length.
  std::vector<std::vector<double>> data;

  /// Number of data rows.
  [[nodiscard]] std::size_t rows() const { return data.empty() ? 0 : data.front().size(); }
  /// Index of a column by exact name; throws InvalidData listing the available columns.
  [[nodiscard]] std::size_t index_of(std::string_view name) const;
  /// True when a column of that name exists.
  [[nodiscard]] bool has(std::string_view name) const;
  /// A column by name; throws InvalidData listing the available columns.
  [[nodiscard]] const std::vector<double>& column(std::string_view name) const;
  friend bool operator==(const CsvTable&, const CsvTable&) = default;
};

/// Parses CSV text (comma-separated, header first, blank lines and lines starting with '#'
/// skipped). Throws InvalidData for a row with the wrong number of fields, an empty field,
/// text where a number belongs, NaN or infinity, naming `source`, the 1-based line and the
/// column. Requires at least one column and one data row.
CsvTable parse_csv(std::string_view text, std::string source);

/// Reads and parses a CSV file; throws IoError if it cannot be read.
CsvTable read_csv(const std::filesystem::path& path);

/// Formats a table as CSV with shortest round-trip numbers.
std::string format_csv(const std::vector<std::string>& columns,
                       const std::vector<std::vector<double>>& column_data);

/// Writes `content` to `path` atomically (temporary file in the same directory, then rename),
/// keeping an existing file's permissions. Through a symlink the file it points to is
/// replaced (the link stays); a device, FIFO or socket (or a link to one) is written in
/// place, never replaced by a regular file. Throws IoError naming `path` (never the
/// temporary file) and the reason on failure, leaving no partial file behind.
void write_file_atomic(const std::filesystem::path& path, std::string_view content);

/// The whole content of a file; throws IoError naming the path when it cannot be opened or
/// read. Every reader of settle::io reads through it.
std::string read_text_file(const std::filesystem::path& path);

/// The JSON form of a shaper, settle's JSON contract (docs/shapers.md): {"shaper", "modes":
/// [{"frequency_hz", "damping_ratio"}], "impulses": [{"time_s", "amplitude"}], "duration_s"} plus
/// "sample_rate_hz" (0 for continuous). Indented by `indent` spaces (−1: compact).
std::string shaper_to_json(const Shaper& shaper, int indent = 2);

/// Parses shaper_to_json()'s output back; throws InvalidData on a malformed document.
Shaper shaper_from_json(std::string_view text, std::string_view source);

// ---- Pose model: calibration dataset CSV (docs/pose_model.md; model files: model_io.hpp) ----

/// Columns of the calibration dataset CSV, in order: q1_rad … q6_rad, payload_kg,
/// frequency_hz, damping_ratio, frequency_std_hz, damping_std, quality, identified (1 for an
/// identified stop, 0 for a failed one, whose mode columns hold 0).
const std::vector<std::string>& calibration_dataset_columns();

/// Formats a dataset as CSV with calibration_dataset_columns(), one row per sample.
std::string format_calibration_dataset(const CalibrationDataset& dataset);

/// Parses a dataset CSV. Every column but `identified` is required (a missing one is named;
/// without `identified` every row is identified); extra columns are ignored. Throws
/// InvalidData naming `source` and the 1-based line for a NaN or text, an `identified` value
/// other than 0 or 1, or a sample sample_problem() rejects.
CalibrationDataset parse_calibration_dataset(std::string_view text, std::string source);

/// Reads a dataset CSV file; throws IoError if it cannot be read.
CalibrationDataset read_calibration_dataset(const std::filesystem::path& path);

/// The JSON form of a prediction, the `settle predict` contract: {"frequency_hz",
/// "damping_ratio", "frequency_std_hz", "damping_std", "extrapolated", "clamped"}.
std::string mode_prediction_to_json(const ModePrediction& prediction, int indent = 2);

/// The JSON form of an identification, settle's JSON contract (docs/identification.md): {"method",
/// "segment":
/// {"start_s", "end_s"}, "modes": [{"frequency_hz", "damping_ratio", "amplitude",
/// "frequency_std_hz", "damping_std"}]} (modes dominant first) plus "status", "message",
/// each mode's "phase_rad", "amplitude_std", "snr_db", the fit's quality ("noise_std",
/// "r_squared", "misfit"), the pre-processing ("sample_rate_hz", "fit_sample_rate_hz",
/// "decimation", "fit_samples", "model_order", "clipped_samples", "quantum", "resampled",
/// "offset"), "persistent" oscillations and, for several axes, "direction". Non-finite
/// numbers are written as null. Indented by `indent` spaces (−1: compact).
std::string identify_result_to_json(const IdentifyResult& result, int indent = 2);

}  // namespace settle
