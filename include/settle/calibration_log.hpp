#pragma once
/// \file calibration_log.hpp
/// Calibration of the pose model from a recorded log (the paper's sec. 4.2.2): find every stop
/// in the joint commands, identify the free decay in the rest after it, one CalibrationSample
/// per stop. This is the real arm's path and needs no simulation (settle::io); the twin's
/// calibration runs (calibration.hpp) extract their logs with the same function. Stops that
/// cannot be identified are kept as failed samples with a reason, never dropped.

#include <cstddef>
#include <span>
#include <string>
#include <utility>
#include <vector>

#include "settle/identify.hpp"
#include "settle/io.hpp"
#include "settle/pose_model.hpp"

namespace settle {

/// A calibration run with the reason of every failed stop.
struct CalibrationReport {
  /// One sample per stop, in run order.
  CalibrationDataset dataset;
  /// reasons[i]: why sample i failed; empty for an identified sample. Same size as samples.
  std::vector<std::string> reasons;
  /// Counts of each distinct failure reason (its identify status name), sorted by name.
  [[nodiscard]] std::vector<std::pair<std::string, std::size_t>> failure_counts() const;
  friend bool operator==(const CalibrationReport&, const CalibrationReport&) = default;
};

/// The extraction shared by the twin and recorded logs: find_stops on the joint commands,
/// identify_principal on acc x, y, z over each stop's rest, one sample per stop. The stop's
/// pose is the command in the middle of its rest; the sample's mode is the lowest-frequency
/// identified mode whose displacement amplitude (a/ω²) is at least 5 % of the dominant mode's;
/// quality is the fit's r². A stop fails (kept, with its reason) when its rest is shorter than
/// 16 samples, identification finds no decay, the decay found covers less than half the rest
/// (the arm moved again inside it) or the damping ratio is outside [0, 1). Throws InvalidData
/// unless there are six commands, InvalidArgument for a negative or non-finite payload.
CalibrationReport extract_calibration(std::span<const double> time_s,
                                      std::span<const std::vector<double>> commands_rad,
                                      std::span<const std::vector<double>> acc, double payload_kg,
                                      const IdentifyOptions& options);

/// The extraction from a recorded log: columns time_s, the six joint commands
/// q1_cmd … q6_cmd (else q1 … q6, else J1_cmd … J6_cmd as `settle simulate` writes) [rad],
/// acc_x, acc_y, acc_z (any consistent unit). When the log also has the encoder angles
/// (q1_actual … q6_actual, or J1 … J6 beside J1_cmd …) the servo lag is fitted from them
/// (CalibrationDataset::servo; left empty when the fit finds none). Throws InvalidData naming a
/// missing column, InvalidArgument for a payload that is negative or not finite.
CalibrationReport calibration_report_from_log(const CsvTable& log, double payload_kg,
                                              const IdentifyOptions& options = {});

/// calibration_report_from_log(…).dataset.
CalibrationDataset calibrate_from_log(const CsvTable& log, double payload_kg,
                                      const IdentifyOptions& options = {});

}  // namespace settle
