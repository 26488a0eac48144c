#pragma once
/// \file ur.hpp
/// Universal Robots controllers: the RTDE protocol (Real-Time Data Exchange, port 30004) and a
/// small URScript servo program, and the driver that combines them.
///
/// Sources: Universal Robots, "Real-Time Data Exchange (RTDE) Guide" (docs.universal-robots.com,
/// communication protocol tutorials) and UR's RTDE_Python_Client_Library (rtde.py,
/// serialize.py); URScript: Universal Robots, "The URScript Programming Language" (servoj,
/// stopj, read_input_float_register, read_input_integer_register,
/// write_output_integer_register).
///
/// RTDE framing: every package is `uint16 size, uint8 type, payload`, big-endian, size
/// counting the 3 header bytes. Types: 'V' request protocol version (payload uint16 version;
/// reply uint8 accepted), 'v' get URControl version (reply 4 × uint32 major, minor, bugfix,
/// build), 'M' text message (v2: uint8 length, message, uint8 length, source, uint8 level),
/// 'O' control package setup outputs (v2: double frequency [Hz], then the comma-separated
/// field names; reply uint8 recipe id, then the comma-separated types, NOT_FOUND for an
/// unknown field), 'I' setup inputs (names; reply recipe id and types, IN_USE for a register
/// another client writes), 'S' start and 'P' pause (reply uint8 accepted), 'U' data package
/// (uint8 recipe id, then the recipe's fields in order).
///
/// Motion: settle uploads a URScript program (ur_servo_program()) over the secondary
/// interface (30002) that reads six double input registers, a counter and a mode register
/// every control cycle and servoj()s to the joints; it echoes the counter in an output
/// register, stops itself (stopj) when the counter stops changing for a few cycles (a lost
/// host) and when the mode register asks it to.

#include <array>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "settle/robot_io/driver.hpp"

namespace settle::robot_io {

/// RTDE package types.
enum class RtdeType : std::uint8_t {
  request_protocol_version = 'V',
  get_urcontrol_version = 'v',
  text_message = 'M',
  data_package = 'U',
  setup_outputs = 'O',
  setup_inputs = 'I',
  start = 'S',
  pause = 'P',
};

/// The RTDE protocol version settle speaks.
inline constexpr std::uint16_t kRtdeProtocolVersion = 2;
/// Size of an RTDE header [bytes].
inline constexpr std::size_t kRtdeHeaderSize = 3;

/// The RTDE field types settle uses.
enum class RtdeFieldType { boolean, uint8, uint32, uint64, int32, double_, vector3d, vector6d };

/// The RTDE name of a type ("DOUBLE", "VECTOR6D", …).
std::string_view to_string(RtdeFieldType type);
/// Parses an RTDE type name; false for NOT_FOUND, IN_USE or an unknown name.
bool parse_rtde_field_type(std::string_view name, RtdeFieldType& type) noexcept;
/// Bytes a field of the type takes in a data package.
std::size_t rtde_field_size(RtdeFieldType type) noexcept;

/// Appends a package (header and payload) to `out`.
void append_rtde_package(std::vector<std::uint8_t>& out, RtdeType type,
                         std::span<const std::uint8_t> payload);
/// Writes a package into `out` (noexcept, for the streaming path); returns its size or 0 when
/// it does not fit.
std::size_t write_rtde_package(std::span<std::uint8_t> out, RtdeType type,
                               std::span<const std::uint8_t> payload) noexcept;

/// Big-endian writers and readers (the RTDE byte order).
void put_be16(std::uint8_t* p, std::uint16_t v) noexcept;
void put_be32(std::uint8_t* p, std::uint32_t v) noexcept;
void put_be64(std::uint8_t* p, std::uint64_t v) noexcept;
void put_be_double(std::uint8_t* p, double v) noexcept;
std::uint16_t get_be16(const std::uint8_t* p) noexcept;
std::uint32_t get_be32(const std::uint8_t* p) noexcept;
std::uint64_t get_be64(const std::uint8_t* p) noexcept;
double get_be_double(const std::uint8_t* p) noexcept;

/// A recipe: field names with their types, as the controller confirmed them.
struct RtdeRecipe {
  /// Recipe id the controller assigned.
  std::uint8_t id = 0;
  /// Field names, in package order.
  std::vector<std::string> names;
  /// Field types, same order.
  std::vector<RtdeFieldType> types;
  /// Byte offset of each field in a data package's payload after the recipe id.
  [[nodiscard]] std::vector<std::size_t> offsets() const;
  /// Payload size of a data package after the recipe id [bytes].
  [[nodiscard]] std::size_t data_size() const;
  /// Index of a field by name, or −1.
  [[nodiscard]] int index_of(std::string_view name) const;
  friend bool operator==(const RtdeRecipe&, const RtdeRecipe&) = default;
};

/// Parses a setup reply payload (uint8 id, comma-separated types) for the `requested` recipe
/// (its names, and the types settle reads or writes them as): the recipe with the
/// controller's id. Throws RobotError(protocol) naming the field for NOT_FOUND, IN_USE, an
/// unknown type or one other than requested (a package laid out otherwise would be misread),
/// or a count that does not match.
RtdeRecipe parse_rtde_setup_reply(std::span<const std::uint8_t> payload,
                                  const RtdeRecipe& requested, std::string_view what);

/// How the front of a received RTDE byte stream frames (next_rtde_package()).
enum class RtdeFraming {
  /// A whole package is there.
  complete,
  /// More bytes are needed: fewer than the header, or than its size field counts.
  incomplete,
  /// A size field below the header's 3 bytes: the stream cannot be framed any further.
  malformed,
};

/// A package at the front of a byte stream.
struct RtdePackage {
  /// Its type byte (any value: readers skip the types they do not use).
  RtdeType type{};
  /// The bytes after the header.
  std::span<const std::uint8_t> payload;
  /// Header and payload: the bytes the package takes [bytes].
  std::size_t size = 0;
};

/// Frames the package at the front of `bytes`, setting `package` when it is complete. noexcept,
/// no allocation.
RtdeFraming next_rtde_package(std::span<const std::uint8_t> bytes, RtdePackage& package) noexcept;

/// The message of a text message's payload (v2: uint8 length, message, uint8 length, source,
/// uint8 level), cut where the payload ends; empty for an empty payload. noexcept.
std::string_view rtde_text_message(std::span<const std::uint8_t> payload) noexcept;

/// What decode_ur_output() made of a data package.
enum class RtdeData {
  /// The package's fields are in the state.
  decoded,
  /// Another recipe's package (its id is not the recipe's): nothing read.
  other_recipe,
  /// The recipe's id, but not its size: nothing read (a malformed package).
  wrong_size,
};

/// Reads a data package of the driver's output recipe (ur_output_recipe(), confirmed by
/// parse_rtde_setup_reply() under the id `recipe_id`) into the feedback fields of `state`:
/// controller time, target and actual joints, robot and safety mode, runtime state, speed
/// scaling, tool accelerometer and the servo program's echo (host times and sequence are the
/// driver's). `payload` is the package's payload, recipe id first. noexcept, no allocation.
RtdeData decode_ur_output(std::uint8_t recipe_id, std::span<const std::uint8_t> payload,
                          RobotState& state) noexcept;

/// Robot series: e-Series (and UR-Series) run the control loop and RTDE at 500 Hz, CB3 at
/// 125 Hz.
enum class UrSeries { e_series, cb3 };

/// "e" or "cb3".
std::string_view to_string(UrSeries series);
/// Parses "e" or "cb3"; throws InvalidArgument naming the value and both choices.
UrSeries parse_ur_series(std::string_view name);

/// UR robot_mode codes (RTDE robot_mode).
enum class UrRobotMode : int {
  no_controller = -1,
  disconnected = 0,
  confirm_safety = 1,
  booting = 2,
  power_off = 3,
  power_on = 4,
  idle = 5,
  backdrive = 6,
  running = 7,
  updating_firmware = 8,
};
/// UR safety_mode codes (RTDE safety_mode).
enum class UrSafetyMode : int {
  normal = 1,
  reduced = 2,
  protective_stop = 3,
  recovery = 4,
  safeguard_stop = 5,
  system_emergency_stop = 6,
  robot_emergency_stop = 7,
  violation = 8,
  fault = 9,
  validate_joint_id = 10,
  undefined = 11,
  automatic_mode_safeguard_stop = 12,
  system_three_position_enabling_stop = 13,
};
/// UR runtime_state codes (RTDE runtime_state).
enum class UrRuntimeState : int {
  stopping = 0,
  stopped = 1,
  playing = 2,
  pausing = 3,
  paused = 4,
  resuming = 5
};

/// "ROBOT_MODE_RUNNING (7)", "SAFETY_MODE_PROTECTIVE_STOP (3)", …
std::string ur_robot_mode_name(int mode);
std::string ur_safety_mode_name(int mode);

/// Register layout of the servo program: six double input registers q0…q5 from `double_base`,
/// the counter and the mode in int input registers `int_base` and `int_base + 1`, the echo in
/// int output register `int_base`.
struct UrRegisters {
  /// First double input register.
  int double_base = 24;
  /// First int input register (counter; the next one is the mode); also the echo's output
  /// register.
  int int_base = 24;
  friend bool operator==(const UrRegisters&, const UrRegisters&) = default;
};

/// Values of the mode register.
enum class UrServoMode : std::int32_t { hold = 0, stream = 1, stop = 2 };

/// Parameters of the servo program.
struct UrServoParams {
  /// servoj's t = the control period [s] (0.002 on e-Series, 0.008 on CB3).
  double period_s = 0.002;
  /// servoj lookahead_time [s], in [0.03, 0.2].
  double lookahead_time_s = 0.1;
  /// servoj gain, in [100, 2000].
  double gain = 300.0;
  /// Cycles without a new counter value in stream mode before the program stops itself.
  int watchdog_cycles = 25;
  /// stopj deceleration [rad/s²].
  double stop_deceleration_rad_s2 = 3.0;
  /// The registers.
  UrRegisters registers;
};

/// The URScript program text (a `def settle_servo(): … end` definition and the call),
/// documented line by line in docs/robots.md.
std::string ur_servo_program(const UrServoParams& params);

/// Settings of a UrDriver.
struct UrConfig {
  /// Controller address.
  std::string host = "192.168.1.10";
  /// Robot series (sets the rate: 500 Hz e-Series, 125 Hz CB3).
  UrSeries series = UrSeries::e_series;
  /// RTDE port.
  int rtde_port = 30004;
  /// Port the servo program is sent to (secondary interface; 30003 also accepts programs).
  int script_port = 30002;
  /// Dashboard server port (the backup stop: "stop").
  int dashboard_port = 29999;
  /// servoj lookahead_time [s], in [0.03, 0.2].
  double lookahead_time_s = 0.1;
  /// servoj gain, in [100, 2000].
  double gain = 300.0;
  /// First register of the layout; −1 picks 24 on e-Series (the range left to RTDE clients)
  /// and 0 on CB3 (which has registers 0–23 only).
  int register_base = -1;
  /// How long to wait for the servo program to start [s].
  double program_start_timeout_s = 3.0;
  /// Largest lag of the program's echo behind the counter sent when that feedback arrived
  /// [s] before the robot counts as not keeping up.
  double max_echo_lag_s = 0.1;
  /// The servo program stops itself when no new setpoint arrives for this long [s].
  double watchdog_s = 0.2;
  /// Set up the output recipe only, no inputs (settle record beside the client that moves the
  /// arm: RTDE gives each input register to one client).
  bool monitor_only = false;
  /// The rate this config streams at [Hz].
  [[nodiscard]] double rate_hz() const noexcept;
  /// The register layout in use.
  [[nodiscard]] UrRegisters registers() const noexcept;
  /// Throws InvalidArgument naming the field and its allowed range.
  void validate() const;
};

/// The output recipe the driver requests (id 0 until the controller assigns one): timestamp
/// DOUBLE, target_q and actual_q VECTOR6D, robot_mode and safety_mode INT32, runtime_state
/// UINT32, target_speed_fraction DOUBLE, actual_tool_accelerometer VECTOR3D and the servo
/// program's echo output_int_register_<int_base> INT32.
RtdeRecipe ur_output_recipe(const UrRegisters& registers);
/// The input recipe the driver requests: input_double_register_<double_base> … +5 DOUBLE (the
/// joints), input_int_register_<int_base> and <int_base + 1> INT32 (counter and mode).
RtdeRecipe ur_input_recipe(const UrRegisters& registers);

/// A Universal Robots driver.
std::unique_ptr<RobotDriver> make_ur_driver(const UrConfig& config);

}  // namespace settle::robot_io
