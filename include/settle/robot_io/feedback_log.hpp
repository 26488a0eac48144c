#pragma once
/// \file feedback_log.hpp
/// The robot feedback log and its CSV form, which `settle calibrate --log` reads, and the
/// alignment of an external accelerometer's record to it (docs/robots.md, "Recording").
///
/// Columns: time_s (the controller's clock, 0 at the first sample), unix_time_s (the host's
/// clock when the sample arrived), q1_cmd … q6_cmd (the controller's joint targets [rad]),
/// q1_actual … q6_actual (measured joints [rad]), acc_x, acc_y, acc_z (the tool accelerometer as
/// the controller reports it), robot_mode, safety_mode, program_state (vendor codes).

#include <array>
#include <cstddef>
#include <span>
#include <string>
#include <vector>

#include "settle/io.hpp"
#include "settle/robot_io/driver.hpp"

namespace settle::robot_io {

/// Collects feedback samples. Reserve enough for a run so that on_feedback() never
/// allocates while streaming; beyond the reserve it grows (allocating) and counts nothing as
/// lost unless the allocation fails.
class FeedbackLog : public FeedbackSink {
 public:
  /// A log with room for `reserve` samples.
  explicit FeedbackLog(std::size_t reserve = 0);
  void on_feedback(const RobotState& state) noexcept override;
  /// The samples in arrival order.
  [[nodiscard]] const std::vector<RobotState>& samples() const noexcept { return samples_; }
  /// Samples lost to a failed allocation.
  [[nodiscard]] std::size_t dropped() const noexcept { return dropped_; }

 private:
  std::vector<RobotState> samples_;
  std::size_t dropped_ = 0;
};

/// The log's column names (see the file comment).
const std::vector<std::string>& feedback_log_columns();

/// The log as a table with feedback_log_columns(). Throws NoResult for an empty log.
CsvTable feedback_log_table(std::span<const RobotState> samples);

/// How an external accelerometer record is aligned to a feedback log.
struct AccelAlignment {
  /// Time column of the accelerometer CSV [s].
  std::string time_column = "unix_time_s";
  /// Its three axis columns (any consistent unit).
  std::array<std::string, 3> axes{"acc_x", "acc_y", "acc_z"};
  /// Added to the accelerometer's times before alignment [s] (a known clock offset).
  double offset_s = 0.0;
  /// False: the accelerometer's times are Unix times, compared with the log's unix_time_s
  /// (mapped onto the controller clock by a least-squares line through the log's pairs, so
  /// the host's receive jitter averages out). True: they are already on the log's time_s.
  bool log_clock = false;
};

/// One row per accelerometer sample inside the log's time span: time_s (on the log's
/// controller clock), unix_time_s, q1_cmd … q6_cmd and q1_actual … q6_actual linearly interpolated
/// from the log, and acc_x, acc_y, acc_z from the accelerometer. Throws InvalidData naming the file
/// and column for a missing column, times that do not increase, times beyond ±1e12 s or joints
/// beyond ±100 rad (the row named), or records that do not overlap; InvalidArgument for an
/// offset that is not a number within ±1e12 s.
CsvTable align_accelerometer(const CsvTable& log, const CsvTable& accel,
                             const AccelAlignment& alignment);

}  // namespace settle::robot_io
