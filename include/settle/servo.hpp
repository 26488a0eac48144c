#pragma once
/// \file servo.hpp
/// The controller's servo lag, estimated from a log of commanded and measured joint angles.
///
/// Model: the controller moves a reference between the setpoints it receives (linearly over
/// one command period, as ServoJ and servoj do, or by holding each one) and the joint follows
/// the reference through a critically damped second-order lag of bandwidth ω_s,
/// θ̈ = ω_s² (r − θ) − 2 ω_s θ̇. The bandwidth (and which interpolation fits better) is the
/// least-squares fit of that model's response to the logged setpoints against the logged
/// encoder angles over the moving parts of the log. The model command (model_command.hpp)
/// inverts this lag; docs/commands.md shows why it matters (a 40 Hz servo left 17 % of the
/// residual when ignored).

#include <cstddef>
#include <span>
#include <string>
#include <vector>

#include "settle/error.hpp"

namespace settle {

/// A fitted servo lag.
struct ServoEstimate {
  /// Bandwidth of the critically damped second-order lag [Hz], > 0.
  double bandwidth_hz = 0.0;
  /// Standard deviation [Hz]: the larger of the least-squares one (noise only) and half the
  /// difference between the fits of the log's two halves (model misfit).
  double bandwidth_std_hz = 0.0;
  /// True when linear interpolation between setpoints fitted better than holding them.
  bool linear_interpolation = true;
  /// Setpoint period found in the log [s] (median spacing of setpoint changes while moving).
  double command_period_s = 0.0;
  /// RMS of the fit's residual [rad] and RMS of the lag it explains (command − encoder) [rad].
  double residual_rms_rad = 0.0;
  /// See residual_rms_rad.
  double lag_rms_rad = 0.0;
  /// Log samples the fit used.
  std::size_t samples = 0;

  /// A C++ expression reproducing this value.
  [[nodiscard]] std::string to_string() const;
  /// "servo_bandwidth_hz=… servo_bandwidth_std_hz=… interpolation=linear|hold
  /// command_period_s=… residual_rms_rad=… lag_rms_rad=… samples=…": the form a calibration
  /// dataset carries in its "# settle servo:" comment line.
  [[nodiscard]] std::string to_fields() const;
  /// Parses to_fields(); throws InvalidData naming `source` for a malformed line.
  static ServoEstimate from_fields(std::string_view fields, std::string_view source);
  friend bool operator==(const ServoEstimate&, const ServoEstimate&) = default;
};

/// Fits the servo lag to a log: sample times [s] (strictly increasing, close to uniform),
/// per joint the setpoint in force at each sample and the encoder angle [rad]. Joints that do
/// not move are skipped. Throws InvalidData when the sizes disagree, nothing moves, or the
/// setpoints never change at a steady rate. An empty Outcome, with the reason, when no
/// bandwidth in [0.5, 2000] Hz explains the lag (the fit's optimum is at a bound).
Outcome<ServoEstimate> estimate_servo(std::span<const double> time_s,
                                      std::span<const std::vector<double>> command_rad,
                                      std::span<const std::vector<double>> encoder_rad);

}  // namespace settle
