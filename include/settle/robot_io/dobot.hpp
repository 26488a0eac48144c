#pragma once
/// \file dobot.hpp
/// Dobot CR controllers over Dobot's TCP/IP remote-control protocol: the wire formats (the
/// 1440-byte real-time feedback packet, the ASCII commands and their `ErrorID,{values},Cmd(…);`
/// replies) and the driver.
///
/// Sources: Dobot, "TCP/IP Remote Control Interface Guide" (CR series, controller V3.5.x, and
/// the V4.x edition, DOBOT TCP_IP Remote Control Interface Guide V4.6), and Dobot's public
/// Python SDKs TCP-IP-Python-V3 / TCP-IP-Python-V4 (github.com/Dobot-Arm), whose feedback
/// record lists the same fields at the same offsets.
///
/// Ports: V3 controllers take dashboard commands on 29999 (EnableRobot, ClearError, RobotMode,
/// SpeedFactor, GetErrorID, ResetRobot…) and motion commands on 30003; V4 controllers take
/// every command on 29999 (its stop is Stop()). Both send the feedback packet every 8 ms on 30004.
///
/// ServoJ: joints in degrees. V3 (Dobot's V3 SDK): `ServoJ(j1,…,j6,t=T,lookahead_time=L,
/// gain=G)`, T ∈ [0.02, 3600] s, L ∈ [20, 100] (default 50), G ∈ [200, 1000] (default 500).
/// V4: `ServoJ(J1,…,J6,t=T,aheadtime=L,gain=G)`, T ∈ [0.004, 3600] s, same L and G.

#include <array>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <span>
#include <string>
#include <string_view>

#include "settle/robot_io/driver.hpp"

namespace settle::robot_io {

/// Firmware generation of a Dobot CR controller.
enum class DobotFirmware { v3, v4 };

/// "v3" or "v4".
std::string_view to_string(DobotFirmware firmware);
/// Parses "v3" or "v4"; throws InvalidArgument naming the value and both choices.
DobotFirmware parse_dobot_firmware(std::string_view name);

/// Size of the real-time feedback packet [bytes].
inline constexpr std::size_t kDobotPacketSize = 1440;
/// The feedback's TestValue: always this constant; a different value means the stream is
/// misaligned or read with the wrong byte order.
inline constexpr std::uint64_t kDobotTestValue = 0x0123456789ABCDEFull;

/// Byte offsets of the feedback fields settle reads (little-endian; doubles are IEEE 754).
namespace dobot_offset {
/// uint16 message size (1440), followed by 6 reserved bytes.
inline constexpr std::size_t message_size = 0;
/// uint64 robot mode (DobotMode).
inline constexpr std::size_t robot_mode = 24;
/// uint64 time stamp [ms].
inline constexpr std::size_t time_stamp = 32;
/// uint64 test value (kDobotTestValue).
inline constexpr std::size_t test_value = 48;
/// double speed scaling.
inline constexpr std::size_t speed_scaling = 64;
/// 3 doubles: tool accelerometer x, y, z (hardware with a tool accelerometer only).
inline constexpr std::size_t tool_accelerometer = 120;
/// 6 doubles: target joint positions QTarget [deg].
inline constexpr std::size_t q_target = 192;
/// 6 doubles: target joint velocities QDTarget [deg/s].
inline constexpr std::size_t qd_target = 240;
/// 6 doubles: actual joint positions QActual [deg].
inline constexpr std::size_t q_actual = 432;
/// 6 doubles: actual joint velocities QDActual [deg/s].
inline constexpr std::size_t qd_actual = 480;
/// uint8 brake status, then enable, drag, running and error status (one byte each).
inline constexpr std::size_t brake_status = 1025;
/// uint8 enable status.
inline constexpr std::size_t enable_status = 1026;
/// uint8 running status.
inline constexpr std::size_t running_status = 1028;
/// uint8 error status (1: the robot is in alarm).
inline constexpr std::size_t error_status = 1029;
}  // namespace dobot_offset

/// Dobot's RobotMode codes (RobotMode() and the feedback's robot mode field).
enum class DobotMode : int {
  init = 1,
  brake_open = 2,
  disabled = 4,
  enabled = 5,
  backdrive = 6,
  running = 7,
  recording = 8,
  error = 9,
  pause = 10,
  jog = 11,
};

/// The mode's name ("ROBOT_MODE_ENABLE (5)", "unknown mode 3").
std::string dobot_mode_name(int mode);

/// The fields of a feedback packet settle uses, in the wire's units (degrees).
struct DobotFeedback {
  /// Message size field (1440 in a valid packet).
  std::uint16_t message_size = kDobotPacketSize;
  /// Robot mode (DobotMode).
  std::uint64_t robot_mode = 5;
  /// Time stamp [ms].
  std::uint64_t time_stamp_ms = 0;
  /// Test value (kDobotTestValue in a valid packet).
  std::uint64_t test_value = kDobotTestValue;
  /// Speed scaling.
  double speed_scaling = 100.0;
  /// Tool accelerometer x, y, z.
  std::array<double, 3> tool_accelerometer{};
  /// QTarget [deg].
  std::array<double, 6> q_target_deg{};
  /// QDTarget [deg/s].
  std::array<double, 6> qd_target_deg_s{};
  /// QActual [deg].
  std::array<double, 6> q_actual_deg{};
  /// QDActual [deg/s].
  std::array<double, 6> qd_actual_deg_s{};
  /// Brake, enable, running and error status bytes.
  std::uint8_t brake_status = 0, enable_status = 1, running_status = 0, error_status = 0;
  /// A C++ expression reproducing this value.
  [[nodiscard]] std::string to_string() const;
  friend bool operator==(const DobotFeedback&, const DobotFeedback&) = default;
};

/// Writes `feedback` into a 1440-byte packet (every other byte zero). noexcept.
void encode_dobot_feedback(const DobotFeedback& feedback,
                           std::span<std::uint8_t, kDobotPacketSize> packet) noexcept;
/// Reads the fields of a 1440-byte packet (no validation). noexcept.
DobotFeedback decode_dobot_feedback(
    std::span<const std::uint8_t, kDobotPacketSize> packet) noexcept;
/// Validates a decoded packet: writes a message into `fault` (malformed_packet for a message
/// size other than 1440, test_value for a wrong TestValue) and returns false, else true.
bool check_dobot_feedback(const DobotFeedback& feedback, Fault& fault) noexcept;

/// A parsed reply `ErrorID,{v1,…,vn},Cmd(…);`.
struct DobotReply {
  /// The ErrorID: 0 accepted; negative: a protocol error (dobot_error_name()).
  int error_id = 0;
  /// The text between the braces (e.g. "5" for RobotMode()).
  std::string values;
  /// The echoed command ("RobotMode()").
  std::string command;
  friend bool operator==(const DobotReply&, const DobotReply&) = default;
};

/// Parses one reply (trailing ';' and whitespace optional). Throws RobotError(protocol)
/// naming `source` and quoting the text when it does not have the form above.
DobotReply parse_dobot_reply(std::string_view text, std::string_view source);

/// The ErrorID of one reply read without allocating, as the driver reads the replies to its
/// motion commands while streaming: leading whitespace, then the integer and its comma.
/// Returns false when the reply does not start that way. noexcept.
bool dobot_reply_error_id(std::string_view reply, int& error_id) noexcept;

/// The meaning of an ErrorID of Dobot's TCP/IP protocol: 0 "no error", −1 "execution failed",
/// −2 "the robot is in alarm", −3 "emergency stop", −4 "powered off", −5 "a script is
/// running", −6 "the command does not match the robot's state", −7 "the script is paused",
/// −10000 "unknown command", −20000 "wrong number of parameters", −3000k "parameter k has the
/// wrong type", −4000k "parameter k is out of range", −5000k / −6000k the same for optional
/// parameter k; a positive ID is a controller alarm code.
std::string dobot_error_name(int error_id);

/// Formats `ServoJ(…)` for the firmware: joints [rad] converted to degrees with 6 decimals,
/// `t` [s], lookahead and gain (see the file comment for both dialects). Writes into `out`
/// (NUL-terminated) and returns the length, or 0 if it does not fit. noexcept.
std::size_t format_dobot_servoj(DobotFirmware firmware, const JointArray& q_rad, double t_s,
                                double lookahead, double gain, std::span<char> out) noexcept;

/// Settings of a DobotDriver.
struct DobotConfig {
  /// Controller address (Dobot's factory default for the wired port: 192.168.5.1).
  std::string host = "192.168.5.1";
  /// Firmware generation.
  DobotFirmware firmware = DobotFirmware::v3;
  /// Dashboard port (every command on V4).
  int dashboard_port = 29999;
  /// Motion port (V3 only).
  int motion_port = 30003;
  /// Real-time feedback port.
  int feedback_port = 30004;
  /// Setpoint rate [Hz]; 0 picks the default: 31.25 Hz on V3 (ServoJ t = 32 ms: Dobot
  /// recommends intervals of about 30 ms, t ≥ 20 ms, and 32 ms is four of the controller's 8 ms
  /// cycles, so every command lands in the same phase of the cycle), 125 Hz on V4 (t = 8 ms,
  /// one cycle). ServoJ's t is the period. docs/robots.md shows what a period that is not a
  /// whole number of cycles does.
  double command_rate_hz = 0.0;
  /// ServoJ lookahead, in [20, 100] (Dobot's default 50).
  double lookahead = 50.0;
  /// ServoJ gain, in [200, 1000] (Dobot's default 500).
  double gain = 500.0;
  /// How long to wait for a dashboard reply [s].
  double reply_timeout_s = 1.0;
  /// Most motion commands that may be unanswered at once before the controller counts as not
  /// keeping up (0: replies are not expected, no check).
  int max_unanswered = 12;
  /// Connect the feedback port only (settle record beside another client that moves the arm).
  bool monitor_only = false;
  /// The rate this config streams at [Hz] (command_rate_hz or its default).
  [[nodiscard]] double rate_hz() const noexcept;
  /// Throws InvalidArgument naming the field and its allowed range (ports, rate against the
  /// firmware's t range, lookahead, gain).
  void validate() const;
};

/// A Dobot CR driver.
std::unique_ptr<RobotDriver> make_dobot_driver(const DobotConfig& config);

}  // namespace settle::robot_io
