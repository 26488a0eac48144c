// Universal Robots: RTDE, the servo program and the driver (ur.hpp).

#include "settle/robot_io/ur.hpp"

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <numbers>

#include "settle/error.hpp"
#include "settle/robot_io/socket.hpp"
#include "text.hpp"

namespace settle::robot_io {

void put_be16(std::uint8_t* p, std::uint16_t v) noexcept {
  p[0] = static_cast<std::uint8_t>(v >> 8);
  p[1] = static_cast<std::uint8_t>(v);
}
void put_be32(std::uint8_t* p, std::uint32_t v) noexcept {
  for (int i = 0; i < 4; ++i) p[i] = static_cast<std::uint8_t>(v >> (24 - 8 * i));
}
void put_be64(std::uint8_t* p, std::uint64_t v) noexcept {
  for (int i = 0; i < 8; ++i) p[i] = static_cast<std::uint8_t>(v >> (56 - 8 * i));
}
void put_be_double(std::uint8_t* p, double v) noexcept {
  put_be64(p, std::bit_cast<std::uint64_t>(v));
}
std::uint16_t get_be16(const std::uint8_t* p) noexcept {
  return static_cast<std::uint16_t>((p[0] << 8) | p[1]);
}
std::uint32_t get_be32(const std::uint8_t* p) noexcept {
  std::uint32_t v = 0;
  for (int i = 0; i < 4; ++i) v = (v << 8) | p[i];
  return v;
}
std::uint64_t get_be64(const std::uint8_t* p) noexcept {
  std::uint64_t v = 0;
  for (int i = 0; i < 8; ++i) v = (v << 8) | p[i];
  return v;
}
double get_be_double(const std::uint8_t* p) noexcept {
  return std::bit_cast<double>(get_be64(p));
}

std::string_view to_string(RtdeFieldType type) {
  switch (type) {
    case RtdeFieldType::boolean:
      return "BOOL";
    case RtdeFieldType::uint8:
      return "UINT8";
    case RtdeFieldType::uint32:
      return "UINT32";
    case RtdeFieldType::uint64:
      return "UINT64";
    case RtdeFieldType::int32:
      return "INT32";
    case RtdeFieldType::double_:
      return "DOUBLE";
    case RtdeFieldType::vector3d:
      return "VECTOR3D";
    case RtdeFieldType::vector6d:
      return "VECTOR6D";
  }
  return "?";
}

bool parse_rtde_field_type(std::string_view name, RtdeFieldType& type) noexcept {
  for (RtdeFieldType t : {RtdeFieldType::boolean, RtdeFieldType::uint8, RtdeFieldType::uint32,
                          RtdeFieldType::uint64, RtdeFieldType::int32, RtdeFieldType::double_,
                          RtdeFieldType::vector3d, RtdeFieldType::vector6d}) {
    if (name == to_string(t)) {
      type = t;
      return true;
    }
  }
  return false;
}

std::size_t rtde_field_size(RtdeFieldType type) noexcept {
  switch (type) {
    case RtdeFieldType::boolean:
    case RtdeFieldType::uint8:
      return 1;
    case RtdeFieldType::uint32:
    case RtdeFieldType::int32:
      return 4;
    case RtdeFieldType::uint64:
    case RtdeFieldType::double_:
      return 8;
    case RtdeFieldType::vector3d:
      return 24;
    case RtdeFieldType::vector6d:
      return 48;
  }
  return 0;
}

void append_rtde_package(std::vector<std::uint8_t>& out, RtdeType type,
                         std::span<const std::uint8_t> payload) {
  const std::size_t at = out.size();
  out.resize(at + kRtdeHeaderSize + payload.size());
  write_rtde_package(std::span(out).subspan(at), type, payload);
}

std::size_t write_rtde_package(std::span<std::uint8_t> out, RtdeType type,
                               std::span<const std::uint8_t> payload) noexcept {
  const std::size_t size = kRtdeHeaderSize + payload.size();
  if (size > out.size() || size > 0xFFFF) return 0;
  put_be16(out.data(), static_cast<std::uint16_t>(size));
  out[2] = static_cast<std::uint8_t>(type);
  if (!payload.empty()) std::memcpy(out.data() + kRtdeHeaderSize, payload.data(), payload.size());
  return size;
}

std::vector<std::size_t> RtdeRecipe::offsets() const {
  std::vector<std::size_t> out;
  std::size_t at = 0;
  for (RtdeFieldType t : types) {
    out.push_back(at);
    at += rtde_field_size(t);
  }
  return out;
}

std::size_t RtdeRecipe::data_size() const {
  std::size_t n = 0;
  for (RtdeFieldType t : types) n += rtde_field_size(t);
  return n;
}

int RtdeRecipe::index_of(std::string_view name) const {
  for (std::size_t i = 0; i < names.size(); ++i)
    if (names[i] == name) return static_cast<int>(i);
  return -1;
}

RtdeRecipe parse_rtde_setup_reply(std::span<const std::uint8_t> payload,
                                  const RtdeRecipe& requested, std::string_view what) {
  if (payload.empty()) {
    throw RobotError(FaultKind::protocol, std::string(what) + ": empty recipe setup reply");
  }
  const std::vector<std::string>& names = requested.names;
  if (requested.types.size() != names.size()) {
    throw InvalidArgument(std::string(what) + ": the requested recipe needs a type per field");
  }
  RtdeRecipe recipe;
  recipe.id = payload[0];
  recipe.names = names;
  const std::string text(reinterpret_cast<const char*>(payload.data()) + 1, payload.size() - 1);
  const std::vector<std::string> types = detail::split_commas(text);
  if (types.size() != names.size()) {
    throw RobotError(FaultKind::protocol, std::string(what) + ": the controller returned " +
                                              std::to_string(types.size()) + " types for " +
                                              std::to_string(names.size()) + " fields ('" + text +
                                              "')");
  }
  for (std::size_t i = 0; i < names.size(); ++i) {
    RtdeFieldType t{};
    if (types[i] == "NOT_FOUND") {
      throw RobotError(FaultKind::protocol,
                       std::string(what) + ": the controller does not know field '" + names[i] +
                           "' (NOT_FOUND): check the controller "
                           "version and the register range");
    }
    if (types[i] == "IN_USE") {
      throw RobotError(FaultKind::protocol, std::string(what) + ": field '" + names[i] +
                                                "' is IN_USE by another RTDE client or a fieldbus: "
                                                "choose other registers (--rtde-register-base)");
    }
    if (!parse_rtde_field_type(types[i], t)) {
      throw RobotError(FaultKind::protocol, std::string(what) + ": field '" + names[i] +
                                                "' has an unknown type '" + types[i] + "'");
    }
    if (t != requested.types[i]) {
      throw RobotError(FaultKind::protocol, std::string(what) + ": field '" + names[i] + "' is " +
                                                types[i] + ", settle reads it as " +
                                                std::string(to_string(requested.types[i])));
    }
    recipe.types.push_back(t);
  }
  return recipe;
}

RtdeFraming next_rtde_package(std::span<const std::uint8_t> bytes, RtdePackage& package) noexcept {
  if (bytes.size() < kRtdeHeaderSize) return RtdeFraming::incomplete;
  const std::uint16_t size = get_be16(bytes.data());
  if (size < kRtdeHeaderSize) return RtdeFraming::malformed;
  if (bytes.size() < size) return RtdeFraming::incomplete;
  package.type = static_cast<RtdeType>(bytes[2]);
  package.payload = bytes.subspan(kRtdeHeaderSize, size - kRtdeHeaderSize);
  package.size = size;
  return RtdeFraming::complete;
}

std::string_view rtde_text_message(std::span<const std::uint8_t> payload) noexcept {
  if (payload.empty()) return {};
  const std::size_t length = std::min<std::size_t>(payload[0], payload.size() - 1);
  return {reinterpret_cast<const char*>(payload.data()) + 1, length};
}

namespace {

// The types of ur_output_recipe()'s fields, in order.
constexpr std::array<RtdeFieldType, 9> kOutputTypes{
    RtdeFieldType::double_, RtdeFieldType::vector6d, RtdeFieldType::vector6d,
    RtdeFieldType::int32,   RtdeFieldType::int32,    RtdeFieldType::uint32,
    RtdeFieldType::double_, RtdeFieldType::vector3d, RtdeFieldType::int32};

}  // namespace

RtdeData decode_ur_output(std::uint8_t recipe_id, std::span<const std::uint8_t> payload,
                          RobotState& s) noexcept {
  if (payload.empty() || payload[0] != recipe_id) return RtdeData::other_recipe;
  std::size_t size = 0;
  for (RtdeFieldType t : kOutputTypes) size += rtde_field_size(t);
  if (payload.size() - 1 != size) return RtdeData::wrong_size;
  // Field i starts after the fields before it.
  std::array<const std::uint8_t*, kOutputTypes.size()> field{};
  const std::uint8_t* at = payload.data() + 1;
  for (std::size_t i = 0; i < field.size(); ++i) {
    field[i] = at;
    at += rtde_field_size(kOutputTypes[i]);
  }
  s.controller_time_s = get_be_double(field[0]);
  for (std::size_t j = 0; j < kJointCount; ++j) {
    s.target_q_rad[j] = get_be_double(field[1] + 8 * j);
    s.actual_q_rad[j] = get_be_double(field[2] + 8 * j);
  }
  s.robot_mode = static_cast<std::int32_t>(get_be32(field[3]));
  s.safety_mode = static_cast<std::int32_t>(get_be32(field[4]));
  s.program_state = static_cast<int>(get_be32(field[5]));
  s.speed_scaling = get_be_double(field[6]);
  for (std::size_t a = 0; a < 3; ++a) s.tool_acc[a] = get_be_double(field[7] + 8 * a);
  s.echo = static_cast<std::int32_t>(get_be32(field[8]));
  return RtdeData::decoded;
}

std::string_view to_string(UrSeries series) {
  return series == UrSeries::e_series ? "e" : "cb3";
}

UrSeries parse_ur_series(std::string_view name) {
  if (name == "e") return UrSeries::e_series;
  if (name == "cb3") return UrSeries::cb3;
  throw InvalidArgument("UR series '" + std::string(name) +
                        "' must be e (e-Series, 500 Hz) or cb3 (125 Hz)");
}

std::string ur_robot_mode_name(int mode) {
  const char* names[] = {"ROBOT_MODE_NO_CONTROLLER",  "ROBOT_MODE_DISCONNECTED",
                         "ROBOT_MODE_CONFIRM_SAFETY", "ROBOT_MODE_BOOTING",
                         "ROBOT_MODE_POWER_OFF",      "ROBOT_MODE_POWER_ON",
                         "ROBOT_MODE_IDLE",           "ROBOT_MODE_BACKDRIVE",
                         "ROBOT_MODE_RUNNING",        "ROBOT_MODE_UPDATING_FIRMWARE"};
  if (mode < -1 || mode > 8) return "unknown robot mode " + std::to_string(mode);
  return std::string(names[mode + 1]) + " (" + std::to_string(mode) + ")";
}

std::string ur_safety_mode_name(int mode) {
  const char* names[] = {"SAFETY_MODE_NORMAL",
                         "SAFETY_MODE_REDUCED",
                         "SAFETY_MODE_PROTECTIVE_STOP",
                         "SAFETY_MODE_RECOVERY",
                         "SAFETY_MODE_SAFEGUARD_STOP",
                         "SAFETY_MODE_SYSTEM_EMERGENCY_STOP",
                         "SAFETY_MODE_ROBOT_EMERGENCY_STOP",
                         "SAFETY_MODE_VIOLATION",
                         "SAFETY_MODE_FAULT",
                         "SAFETY_MODE_VALIDATE_JOINT_ID",
                         "SAFETY_MODE_UNDEFINED_SAFETY_MODE",
                         "SAFETY_MODE_AUTOMATIC_MODE_SAFEGUARD_STOP",
                         "SAFETY_MODE_SYSTEM_THREE_POSITION_ENABLING_STOP"};
  if (mode < 1 || mode > 13) return "unknown safety mode " + std::to_string(mode);
  return std::string(names[mode - 1]) + " (" + std::to_string(mode) + ")";
}

std::string ur_servo_program(const UrServoParams& p) {
  const int d = p.registers.double_base, c = p.registers.int_base;
  char head[1024];
  std::snprintf(head, sizeof head,
                "def settle_servo():\n"
                "  # settle: servoj to the joints streamed over RTDE (docs/robots.md)\n"
                "  settle_t = %.6f\n"
                "  settle_lookahead = %.6f\n"
                "  settle_gain = %.6f\n"
                "  settle_watchdog = %d\n"
                "  settle_decel = %.6f\n"
                "  settle_q_reg = %d\n"
                "  settle_int_reg = %d\n",
                p.period_s, p.lookahead_time_s, p.gain, p.watchdog_cycles,
                p.stop_deceleration_rad_s2, d, c);
  std::string s = head;
  s += "  textmsg(\"settle_servo: started\")\n"
       "  q = get_actual_joint_positions()\n"
       "  last = read_input_integer_register(settle_int_reg)\n"
       "  idle = 0\n"
       "  while True:\n"
       "    mode = read_input_integer_register(settle_int_reg + 1)\n"
       "    if mode == 2:\n"
       "      break\n"
       "    end\n"
       "    count = read_input_integer_register(settle_int_reg)\n"
       "    if mode == 1 and count != last:\n"
       "      q = [read_input_float_register(settle_q_reg), read_input_float_register(settle_q_reg "
       "+ 1), "
       "read_input_float_register(settle_q_reg + 2), read_input_float_register(settle_q_reg + 3), "
       "read_input_float_register(settle_q_reg + 4), read_input_float_register(settle_q_reg + 5)]\n"
       "      idle = 0\n"
       "    elif mode == 1:\n"
       "      idle = idle + 1\n"
       "      if idle > settle_watchdog:\n"
       "        textmsg(\"settle_servo: no new setpoint, stopping\")\n"
       "        break\n"
       "      end\n"
       "    end\n"
       "    last = count\n"
       "    write_output_integer_register(settle_int_reg, count)\n"
       "    servoj(q, 0, 0, settle_t, settle_lookahead, settle_gain)\n"
       "  end\n"
       "  stopj(settle_decel)\n"
       "  write_output_integer_register(settle_int_reg, -1)\n"
       "  textmsg(\"settle_servo: stopped\")\n"
       "end\n"
       "settle_servo()\n";
  return s;
}

double UrConfig::rate_hz() const noexcept {
  return series == UrSeries::e_series ? 500.0 : 125.0;
}

UrRegisters UrConfig::registers() const noexcept {
  const int base = register_base >= 0 ? register_base : (series == UrSeries::e_series ? 24 : 0);
  return {base, base};
}

void UrConfig::validate() const {
  for (auto [name, port] :
       {std::pair{"RTDE port", rtde_port}, std::pair{"script port", script_port},
        std::pair{"dashboard port", dashboard_port}}) {
    if (port < 1 || port > 65535) {
      throw InvalidArgument(std::string("UR ") + name + " " + std::to_string(port) +
                            " must be in [1, 65535]");
    }
  }
  if (!(lookahead_time_s >= 0.03 && lookahead_time_s <= 0.2)) {
    throw InvalidArgument("servoj lookahead_time " + format_number(lookahead_time_s) +
                          " s must be in [0.03, 0.2]");
  }
  if (!(gain >= 100.0 && gain <= 2000.0)) {
    throw InvalidArgument("servoj gain " + format_number(gain) + " must be in [100, 2000]");
  }
  const int top = series == UrSeries::e_series ? 47 : 23;
  const UrRegisters r = registers();
  if (r.double_base < 0 || r.double_base + 5 > top || r.int_base + 1 > top) {
    throw InvalidArgument("RTDE register base " + std::to_string(r.double_base) +
                          " leaves the registers 0.." + std::to_string(top) + " of " +
                          (series == UrSeries::e_series ? "an e-Series" : "a CB3") +
                          " controller (six doubles and two ints from the base)");
  }
  if (!(program_start_timeout_s > 0.0))
    throw InvalidArgument("UR program start timeout must be > 0 s");
  if (!(max_echo_lag_s > 0.0)) throw InvalidArgument("UR max echo lag must be > 0 s");
  if (!(watchdog_s > 0.0)) throw InvalidArgument("UR servo program watchdog must be > 0 s");
}

RtdeRecipe ur_output_recipe(const UrRegisters& r) {
  RtdeRecipe recipe;
  recipe.names = {"timestamp",
                  "target_q",
                  "actual_q",
                  "robot_mode",
                  "safety_mode",
                  "runtime_state",
                  "target_speed_fraction",
                  "actual_tool_accelerometer",
                  "output_int_register_" + std::to_string(r.int_base)};
  recipe.types.assign(kOutputTypes.begin(), kOutputTypes.end());
  return recipe;
}

RtdeRecipe ur_input_recipe(const UrRegisters& r) {
  RtdeRecipe recipe;
  for (int i = 0; i < 6; ++i) {
    recipe.names.push_back("input_double_register_" + std::to_string(r.double_base + i));
    recipe.types.push_back(RtdeFieldType::double_);
  }
  for (int i = 0; i < 2; ++i) {
    recipe.names.push_back("input_int_register_" + std::to_string(r.int_base + i));
    recipe.types.push_back(RtdeFieldType::int32);
  }
  return recipe;
}

namespace {

class UrDriver final : public RobotDriver {
 public:
  explicit UrDriver(const UrConfig& config) : config_(config) {
    config_.validate();
    registers_ = config_.registers();
    name_ = config_.series == UrSeries::e_series ? "ur-e" : "ur-cb3";
  }
  ~UrDriver() override { close(); }

  std::string_view name() const noexcept override { return name_; }
  double command_rate_hz() const noexcept override { return config_.rate_hz(); }
  double feedback_period_s() const noexcept override { return 1.0 / config_.rate_hz(); }

  void connect(double timeout_s) override {
    fault_.clear();
    rtde_ = Socket::connect(config_.host, config_.rtde_port, timeout_s, "UR RTDE interface");
    timeout_s_ = timeout_s;
    std::uint8_t version[2];
    put_be16(version, kRtdeProtocolVersion);
    auto reply = exchange(RtdeType::request_protocol_version, version);
    if (reply.size() < 1 || reply[0] != 1) {
      throw RobotError(FaultKind::protocol, where() +
                                                ": the controller refused RTDE protocol version " +
                                                std::to_string(kRtdeProtocolVersion) +
                                                " (controllers from 3.5 / 5.0 speak it; upgrade "
                                                "the controller software)");
    }
    reply = exchange(RtdeType::get_urcontrol_version, {});
    if (reply.size() < 16)
      throw RobotError(FaultKind::malformed_packet, where() + ": short URControl version reply");
    const std::uint32_t major = get_be32(reply.data());
    version_ = std::to_string(major) + "." + std::to_string(get_be32(reply.data() + 4)) + "." +
               std::to_string(get_be32(reply.data() + 8)) + "." +
               std::to_string(get_be32(reply.data() + 12));
    if (config_.series == UrSeries::e_series && major < 5) {
      throw RobotError(FaultKind::protocol,
                       where() + ": URControl " + version_ +
                           " is a CB3 controller (125 Hz): use --ur-series cb3");
    }
    if (config_.series == UrSeries::cb3 && major >= 5) {
      throw RobotError(FaultKind::protocol,
                       where() + ": URControl " + version_ +
                           " is an e-Series controller (500 Hz): use --ur-series e");
    }
    std::vector<std::uint8_t> payload(8);
    put_be_double(payload.data(), config_.rate_hz());
    const RtdeRecipe outputs = ur_output_recipe(registers_);
    std::string joined;
    for (const std::string& n : outputs.names) joined += (joined.empty() ? "" : ",") + n;
    payload.insert(payload.end(), joined.begin(), joined.end());
    output_ = parse_rtde_setup_reply(exchange(RtdeType::setup_outputs, payload), outputs,
                                     where() + " output setup");
    output_size_ = output_.data_size();
    if (!config_.monitor_only) {
      const RtdeRecipe inputs = ur_input_recipe(registers_);
      joined.clear();
      for (const std::string& n : inputs.names) joined += (joined.empty() ? "" : ",") + n;
      input_ = parse_rtde_setup_reply(
          exchange(RtdeType::setup_inputs,
                   std::span(reinterpret_cast<const std::uint8_t*>(joined.data()), joined.size())),
          inputs, where() + " input setup");
    }
    reply = exchange(RtdeType::start, {});
    if (reply.empty() || reply[0] != 1)
      throw RobotError(FaultKind::protocol, where() + ": RTDE start refused");
    const double end = monotonic_s() + timeout_s;
    while (state_.sequence == 0 && !fault_.is_set()) {
      const double left = end - monotonic_s();
      if (left <= 0.0) break;
      poll(left, nullptr);
    }
    if (fault_.is_set()) throw RobotError(fault_.kind, std::string(fault_.message()));
    if (state_.sequence == 0) {
      throw RobotError(FaultKind::no_answer,
                       where() + ": no data package within " + format_number(timeout_s) + " s");
    }
  }

  int poll(double timeout_s, FeedbackSink* sink) noexcept override {
    if (!rtde_.is_open()) return 0;
    const long n = buffer_.fill(rtde_, timeout_s);
    if (n == -1) {
      fault_.set(FaultKind::connection_lost,
                 "UR RTDE interface %s:%d: the controller closed the connection",
                 config_.host.c_str(), config_.rtde_port);
      rtde_.close();
    } else if (n == -2) {
      fault_.set(FaultKind::malformed_packet,
                 "UR RTDE interface: a package larger than the receive buffer");
    }
    int count = 0;
    RtdePackage package;
    while (!fault_.is_set()) {
      const RtdeFraming framing = next_rtde_package({buffer_.data(), buffer_.size()}, package);
      if (framing == RtdeFraming::incomplete) break;
      if (framing == RtdeFraming::malformed) {
        fault_.set(FaultKind::malformed_packet,
                   "UR RTDE interface: a package with size field %u (< 3)",
                   static_cast<unsigned>(get_be16(buffer_.data())));
        break;
      }
      if (package.type == RtdeType::data_package) {
        decode_data(package.payload, sink, count);
      } else if (package.type == RtdeType::text_message) {
        remember_text(package.payload);
      }
      buffer_.consume(package.size);
    }
    return count;
  }

  const RobotState& state() const noexcept override { return state_; }

  void check_ready() override {
    const RobotState& s = state_;
    if (s.safety_mode == static_cast<int>(UrSafetyMode::protective_stop) ||
        s.safety_mode == static_cast<int>(UrSafetyMode::safeguard_stop) ||
        s.safety_mode == static_cast<int>(UrSafetyMode::automatic_mode_safeguard_stop)) {
      throw RobotError(FaultKind::protective_stop, where() + ": the robot is in " +
                                                       ur_safety_mode_name(s.safety_mode) +
                                                       "; clear the stop on the pendant first");
    }
    if (s.safety_mode == static_cast<int>(UrSafetyMode::system_emergency_stop) ||
        s.safety_mode == static_cast<int>(UrSafetyMode::robot_emergency_stop)) {
      throw RobotError(FaultKind::emergency_stop,
                       where() + ": the robot is in " + ur_safety_mode_name(s.safety_mode));
    }
    if (s.safety_mode != static_cast<int>(UrSafetyMode::normal) &&
        s.safety_mode != static_cast<int>(UrSafetyMode::reduced)) {
      throw RobotError(FaultKind::robot_error,
                       where() + ": the robot is in " + ur_safety_mode_name(s.safety_mode));
    }
    if (s.robot_mode != static_cast<int>(UrRobotMode::running)) {
      throw RobotError(FaultKind::not_ready,
                       where() + ": the robot is in " + ur_robot_mode_name(s.robot_mode) +
                           "; power it on and release the brakes (ROBOT_MODE_RUNNING (7))");
    }
    if (s.program_state == static_cast<int>(UrRuntimeState::playing)) {
      throw RobotError(FaultKind::not_ready,
                       where() + ": a program is already running; stop it first");
    }
    if (s.speed_scaling < 0.999) {
      throw RobotError(FaultKind::not_ready,
                       where() + ": the speed slider is at " +
                           format_number(100.0 * s.speed_scaling) +
                           " %; servoj motion would be time-scaled: set it to 100 %");
    }
  }

  void prepare_motion(const JointArray& hold) override {
    counter_ = 1;  // the handshake value: the program echoes it once it runs
    if (!write_inputs(hold, UrServoMode::hold))
      throw RobotError(fault_.kind, std::string(fault_.message()));
    UrServoParams params;
    params.period_s = 1.0 / config_.rate_hz();
    params.lookahead_time_s = config_.lookahead_time_s;
    params.gain = config_.gain;
    params.registers = registers_;
    params.watchdog_cycles = static_cast<int>(std::ceil(config_.watchdog_s * config_.rate_hz()));
    const std::string program = ur_servo_program(params);
    {
      Socket script =
          Socket::connect(config_.host, config_.script_port, timeout_s_, "UR script port");
      if (script.send_all(program.data(), program.size(), timeout_s_) != SendResult::ok) {
        throw RobotError(FaultKind::connection_lost, "UR script port at " + config_.host + ":" +
                                                         std::to_string(config_.script_port) +
                                                         ": could not send the servo program");
      }
    }
    const double end = monotonic_s() + config_.program_start_timeout_s;
    while (monotonic_s() < end && !fault_.is_set()) {
      poll(0.01, nullptr);
      if (state_.program_state == static_cast<int>(UrRuntimeState::playing) &&
          state_.echo == counter_) {
        program_running_ = true;
        return;
      }
    }
    if (fault_.is_set()) throw RobotError(fault_.kind, std::string(fault_.message()));
    throw RobotError(
        FaultKind::program_stopped,
        where() + ": the servo program did not start within " +
            format_number(config_.program_start_timeout_s) + " s (runtime_state " +
            std::to_string(state_.program_state) + ", echo " + std::to_string(state_.echo) +
            (last_text_[0] ? std::string(", last message: ") + last_text_.data() : std::string()) +
            "); is the robot in remote control?");
  }

  bool send_setpoint(const JointArray& q) noexcept override {
    ++counter_;
    if (!write_inputs(q, UrServoMode::stream)) return false;
    ++sent_;
    // The lag when the latest feedback was produced: independent of how stale it is (a
    // feedback timeout is its own fault).
    const auto max_lag =
        static_cast<std::int64_t>(std::ceil(config_.max_echo_lag_s * config_.rate_hz()));
    if (counter_at_feedback_ > max_lag + 1 && counter_at_feedback_ - state_.echo > max_lag) {
      fault_.set(FaultKind::not_keeping_up,
                 "UR at %s: the servo program's echo (%lld) lags %lld setpoints behind: the "
                 "controller is not reading the inputs",
                 config_.host.c_str(), static_cast<long long>(state_.echo),
                 static_cast<long long>(counter_at_feedback_ - state_.echo));
      return false;
    }
    return true;
  }

  void stop_motion(bool clean) noexcept override {
    if (rtde_.is_open()) {
      if (write_inputs(last_q_, UrServoMode::stop)) ++stop_commands_;
      if (clean) {
        const double end = monotonic_s() + 0.5;
        while (monotonic_s() < end && rtde_.is_open() && state_.echo != -1) poll(0.01, nullptr);
      }
    }
    if (!clean) {
      // The dashboard's "stop" ends the program even when RTDE is gone or the program is paused.
      try {
        Socket dash =
            Socket::connect(config_.host, config_.dashboard_port, 0.5, "UR dashboard server");
        const char command[] = "stop\n";
        if (dash.send_all(command, sizeof command - 1, 0.2) == SendResult::ok) {
          ++stop_commands_;
          char reply[256];
          const double end = monotonic_s() + 0.3;
          while (monotonic_s() < end) {
            const long n = dash.receive(reply, sizeof reply, end - monotonic_s());
            if (n <= 0) break;
            if (std::memchr(reply, 'S', static_cast<std::size_t>(n)) != nullptr) break;
          }
        }
      } catch (...) {
      }
    }
    program_running_ = false;
  }

  const Fault& fault() const noexcept override { return fault_; }

  bool check_state_fault() noexcept override {
    const int sm = state_.safety_mode;
    if (sm == 3 || sm == 5 || sm == 12 || sm == 13) {
      fault_.set(FaultKind::protective_stop, "UR at %s: %s during the motion", config_.host.c_str(),
                 sm == 3 ? "protective stop (SAFETY_MODE_PROTECTIVE_STOP)" : "safeguard stop");
      return true;
    }
    if (sm == 6 || sm == 7) {
      fault_.set(FaultKind::emergency_stop, "UR at %s: emergency stop (safety mode %d)",
                 config_.host.c_str(), sm);
      return true;
    }
    if (sm != 1 && sm != 2) {
      fault_.set(FaultKind::robot_error, "UR at %s: safety mode %d during the motion",
                 config_.host.c_str(), sm);
      return true;
    }
    if (state_.robot_mode != static_cast<int>(UrRobotMode::running)) {
      fault_.set(FaultKind::not_ready, "UR at %s: robot mode %d during the motion",
                 config_.host.c_str(), state_.robot_mode);
      return true;
    }
    if (program_running_ && state_.program_state != static_cast<int>(UrRuntimeState::playing)) {
      fault_.set(FaultKind::program_stopped,
                 "UR at %s: the servo program stopped (runtime state %d)%s%s", config_.host.c_str(),
                 state_.program_state, last_text_[0] ? ": " : "", last_text_.data());
      return true;
    }
    return false;
  }

  int stop_commands_sent() const noexcept override { return stop_commands_; }

  void close() noexcept override { rtde_.close(); }

 private:
  std::string where() const {
    return "UR RTDE interface at " + config_.host + ":" + std::to_string(config_.rtde_port);
  }

  // Sends a control package and waits for the reply of the same type (setup only).
  std::vector<std::uint8_t> exchange(RtdeType type, std::span<const std::uint8_t> payload) {
    std::vector<std::uint8_t> request;
    append_rtde_package(request, type, payload);
    if (rtde_.send_all(request.data(), request.size(), timeout_s_) != SendResult::ok) {
      throw RobotError(FaultKind::connection_lost, where() + ": could not send the '" +
                                                       std::string(1, static_cast<char>(type)) +
                                                       "' request");
    }
    const double end = monotonic_s() + timeout_s_;
    RtdePackage package;
    while (true) {
      while (true) {
        const RtdeFraming framing = next_rtde_package({buffer_.data(), buffer_.size()}, package);
        if (framing == RtdeFraming::incomplete) break;
        if (framing == RtdeFraming::malformed) {
          throw RobotError(
              FaultKind::malformed_packet,
              where() + ": a package with size field " + std::to_string(get_be16(buffer_.data())));
        }
        const RtdeType got = package.type;
        std::vector<std::uint8_t> body(package.payload.begin(), package.payload.end());
        buffer_.consume(package.size);
        if (got == type) return body;
        if (got == RtdeType::text_message) remember_text(body);
      }
      const double left = end - monotonic_s();
      if (left <= 0.0) {
        throw RobotError(FaultKind::no_answer, where() + ": no answer to the '" +
                                                   std::string(1, static_cast<char>(type)) +
                                                   "' request within " + format_number(timeout_s_) +
                                                   " s");
      }
      if (buffer_.fill(rtde_, left) == -1) {
        throw RobotError(FaultKind::connection_lost,
                         where() + ": the controller closed the connection during the handshake");
      }
    }
  }

  void remember_text(std::span<const std::uint8_t> payload) noexcept {
    if (payload.empty()) return;
    const std::string_view text = rtde_text_message(payload);
    const std::size_t n = std::min(text.size(), last_text_.size() - 1);
    std::memcpy(last_text_.data(), text.data(), n);
    last_text_[n] = '\0';
  }

  void decode_data(std::span<const std::uint8_t> payload, FeedbackSink* sink, int& count) noexcept {
    RobotState& s = state_;
    const RtdeData result = decode_ur_output(output_.id, payload, s);
    if (result == RtdeData::other_recipe) return;
    if (result == RtdeData::wrong_size) {
      fault_.set(FaultKind::malformed_packet,
                 "UR RTDE interface %s:%d: a data package of %zu bytes for a recipe of %zu",
                 config_.host.c_str(), config_.rtde_port, payload.size() - 1, output_size_);
      return;
    }
    s.host_time_s = monotonic_s();
    s.unix_time_s = unix_time_s();
    counter_at_feedback_ = counter_;
    ++s.sequence;
    ++count;
    if (sink) sink->on_feedback(s);
  }

  bool write_inputs(const JointArray& q, UrServoMode mode) noexcept {
    std::array<std::uint8_t, 1 + 6 * 8 + 2 * 4> payload{};
    payload[0] = input_.id;
    for (std::size_t j = 0; j < kJointCount; ++j) put_be_double(payload.data() + 1 + 8 * j, q[j]);
    put_be32(payload.data() + 49, static_cast<std::uint32_t>(static_cast<std::int32_t>(counter_)));
    put_be32(payload.data() + 53, static_cast<std::uint32_t>(static_cast<std::int32_t>(mode)));
    std::array<std::uint8_t, 64> package{};
    const std::size_t n = write_rtde_package(package, RtdeType::data_package, payload);
    const SendResult r = rtde_.send_all(package.data(), n, 0.0);
    if (r == SendResult::closed) {
      fault_.set(FaultKind::connection_lost, "UR RTDE interface %s:%d: the connection is closed",
                 config_.host.c_str(), config_.rtde_port);
      return false;
    }
    if (r == SendResult::would_block) {
      fault_.set(FaultKind::not_keeping_up,
                 "UR RTDE interface %s:%d: the controller is not reading (send buffer full)",
                 config_.host.c_str(), config_.rtde_port);
      return false;
    }
    last_q_ = q;
    return true;
  }

  UrConfig config_;
  UrRegisters registers_;
  std::string name_;
  std::string version_;
  double timeout_s_ = 2.0;
  Socket rtde_;
  ReceiveBuffer buffer_{1 << 16};
  RtdeRecipe output_, input_;
  std::size_t output_size_ = 0;
  RobotState state_;
  Fault fault_;
  std::int64_t counter_ = 0;
  std::int64_t counter_at_feedback_ = 0;
  std::uint64_t sent_ = 0;
  JointArray last_q_{};
  bool program_running_ = false;
  int stop_commands_ = 0;
  std::array<char, 128> last_text_{};
};

}  // namespace

std::unique_ptr<RobotDriver> make_ur_driver(const UrConfig& config) {
  return std::make_unique<UrDriver>(config);
}

}  // namespace settle::robot_io
