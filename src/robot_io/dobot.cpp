// Dobot CR controllers: wire formats and the driver (dobot.hpp).

#include "settle/robot_io/dobot.hpp"

#include <algorithm>
#include <bit>
#include <cctype>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <numbers>
#include <sstream>

#include "settle/error.hpp"
#include "settle/robot_io/socket.hpp"
#include "text.hpp"

namespace settle::robot_io {
namespace {

constexpr double kDeg = std::numbers::pi / 180.0;

static_assert(std::endian::native == std::endian::little,
              "the Dobot feedback decoder assumes a little-endian host");

template <typename T>
void put(std::uint8_t* p, T value) noexcept {
  std::memcpy(p, &value, sizeof value);
}
template <typename T>
T get(const std::uint8_t* p) noexcept {
  T value;
  std::memcpy(&value, p, sizeof value);
  return value;
}

template <std::size_t N>
void put_doubles(std::uint8_t* p, const std::array<double, N>& v) noexcept {
  for (std::size_t i = 0; i < N; ++i) put(p + 8 * i, v[i]);
}
template <std::size_t N>
void get_doubles(const std::uint8_t* p, std::array<double, N>& v) noexcept {
  for (std::size_t i = 0; i < N; ++i) v[i] = get<double>(p + 8 * i);
}

using detail::trim;

}  // namespace

std::string_view to_string(DobotFirmware firmware) {
  return firmware == DobotFirmware::v3 ? "v3" : "v4";
}

DobotFirmware parse_dobot_firmware(std::string_view name) {
  if (name == "v3") return DobotFirmware::v3;
  if (name == "v4") return DobotFirmware::v4;
  throw InvalidArgument("Dobot firmware '" + std::string(name) + "' must be v3 or v4");
}

std::string dobot_mode_name(int mode) {
  const char* name = nullptr;
  switch (mode) {
    case 1:
      name = "ROBOT_MODE_INIT";
      break;
    case 2:
      name = "ROBOT_MODE_BRAKE_OPEN";
      break;
    case 4:
      name = "ROBOT_MODE_DISABLED";
      break;
    case 5:
      name = "ROBOT_MODE_ENABLE";
      break;
    case 6:
      name = "ROBOT_MODE_BACKDRIVE";
      break;
    case 7:
      name = "ROBOT_MODE_RUNNING";
      break;
    case 8:
      name = "ROBOT_MODE_RECORDING";
      break;
    case 9:
      name = "ROBOT_MODE_ERROR";
      break;
    case 10:
      name = "ROBOT_MODE_PAUSE";
      break;
    case 11:
      name = "ROBOT_MODE_JOG";
      break;
    default:
      return "unknown robot mode " + std::to_string(mode);
  }
  return std::string(name) + " (" + std::to_string(mode) + ")";
}

std::string DobotFeedback::to_string() const {
  std::ostringstream s;
  s.precision(17);
  auto list = [&s](const auto& v) { detail::write_list(s, v); };
  s << "DobotFeedback{" << message_size << ", " << robot_mode << ", " << time_stamp_ms << ", "
    << test_value << "ull, " << speed_scaling << ", ";
  list(tool_accelerometer);
  s << ", ";
  list(q_target_deg);
  s << ", ";
  list(qd_target_deg_s);
  s << ", ";
  list(q_actual_deg);
  s << ", ";
  list(qd_actual_deg_s);
  s << ", " << int(brake_status) << ", " << int(enable_status) << ", " << int(running_status)
    << ", " << int(error_status) << "}";
  return s.str();
}

void encode_dobot_feedback(const DobotFeedback& f,
                           std::span<std::uint8_t, kDobotPacketSize> packet) noexcept {
  std::uint8_t* p = packet.data();
  std::memset(p, 0, kDobotPacketSize);
  put(p + dobot_offset::message_size, f.message_size);
  put(p + dobot_offset::robot_mode, f.robot_mode);
  put(p + dobot_offset::time_stamp, f.time_stamp_ms);
  put(p + dobot_offset::test_value, f.test_value);
  put(p + dobot_offset::speed_scaling, f.speed_scaling);
  put_doubles(p + dobot_offset::tool_accelerometer, f.tool_accelerometer);
  put_doubles(p + dobot_offset::q_target, f.q_target_deg);
  put_doubles(p + dobot_offset::qd_target, f.qd_target_deg_s);
  put_doubles(p + dobot_offset::q_actual, f.q_actual_deg);
  put_doubles(p + dobot_offset::qd_actual, f.qd_actual_deg_s);
  p[dobot_offset::brake_status] = f.brake_status;
  p[dobot_offset::enable_status] = f.enable_status;
  p[dobot_offset::running_status] = f.running_status;
  p[dobot_offset::error_status] = f.error_status;
}

DobotFeedback decode_dobot_feedback(
    std::span<const std::uint8_t, kDobotPacketSize> packet) noexcept {
  const std::uint8_t* p = packet.data();
  DobotFeedback f;
  f.message_size = get<std::uint16_t>(p + dobot_offset::message_size);
  f.robot_mode = get<std::uint64_t>(p + dobot_offset::robot_mode);
  f.time_stamp_ms = get<std::uint64_t>(p + dobot_offset::time_stamp);
  f.test_value = get<std::uint64_t>(p + dobot_offset::test_value);
  f.speed_scaling = get<double>(p + dobot_offset::speed_scaling);
  get_doubles(p + dobot_offset::tool_accelerometer, f.tool_accelerometer);
  get_doubles(p + dobot_offset::q_target, f.q_target_deg);
  get_doubles(p + dobot_offset::qd_target, f.qd_target_deg_s);
  get_doubles(p + dobot_offset::q_actual, f.q_actual_deg);
  get_doubles(p + dobot_offset::qd_actual, f.qd_actual_deg_s);
  f.brake_status = p[dobot_offset::brake_status];
  f.enable_status = p[dobot_offset::enable_status];
  f.running_status = p[dobot_offset::running_status];
  f.error_status = p[dobot_offset::error_status];
  return f;
}

bool check_dobot_feedback(const DobotFeedback& f, Fault& fault) noexcept {
  if (f.message_size != kDobotPacketSize) {
    fault.set(FaultKind::malformed_packet,
              "Dobot feedback packet: message size field %u, expected %zu (a short or "
              "misaligned packet)",
              static_cast<unsigned>(f.message_size), kDobotPacketSize);
    return false;
  }
  if (f.test_value != kDobotTestValue) {
    fault.set(FaultKind::test_value,
              "Dobot feedback packet: TestValue 0x%016llX at byte 48, expected 0x%016llX (the "
              "stream is misaligned or in the wrong byte order)",
              static_cast<unsigned long long>(f.test_value),
              static_cast<unsigned long long>(kDobotTestValue));
    return false;
  }
  for (double v : f.q_actual_deg) {
    if (!std::isfinite(v)) {
      fault.set(FaultKind::malformed_packet, "Dobot feedback packet: a non-finite QActual");
      return false;
    }
  }
  return true;
}

DobotReply parse_dobot_reply(std::string_view text, std::string_view source) {
  const std::string t = trim(text);
  auto bad = [&](const char* why) {
    return RobotError(FaultKind::protocol, std::string(source) + ": reply '" + t + "' " + why +
                                               " (expected ErrorID,{values},Command(...);)");
  };
  const std::size_t comma = t.find(',');
  if (comma == std::string::npos) throw bad("has no comma after the ErrorID");
  DobotReply reply;
  // The streaming path's reader, so that both read every reply alike.
  if (!dobot_reply_error_id(t, reply.error_id)) {
    throw bad("does not start with an integer ErrorID and its comma");
  }
  const std::size_t open = t.find('{', comma);
  if (open == std::string::npos ||
      trim(std::string_view(t).substr(comma + 1, open - comma - 1)) != "") {
    throw bad("has no {values} after the ErrorID");
  }
  // Values may nest braces (GetErrorID returns {[[…]]}): find the matching close.
  int depth = 0;
  std::size_t close = std::string::npos;
  for (std::size_t i = open; i < t.size(); ++i) {
    if (t[i] == '{') ++depth;
    if (t[i] == '}' && --depth == 0) {
      close = i;
      break;
    }
  }
  if (close == std::string::npos) throw bad("has an unclosed {");
  reply.values = t.substr(open + 1, close - open - 1);
  std::string rest = trim(std::string_view(t).substr(close + 1));
  if (rest.empty() || rest.front() != ',') throw bad("has no command after the values");
  rest = trim(std::string_view(rest).substr(1));
  if (!rest.empty() && rest.back() == ';') rest.pop_back();
  if (rest.empty() || rest.back() != ')' || rest.find('(') == std::string::npos) {
    throw bad("does not echo the command");
  }
  reply.command = rest;
  return reply;
}

bool dobot_reply_error_id(std::string_view reply, int& error_id) noexcept {
  std::size_t i = 0;
  while (i < reply.size() && std::isspace(static_cast<unsigned char>(reply[i]))) ++i;
  const char* end = reply.data() + reply.size();
  const auto [ptr, ec] = std::from_chars(reply.data() + i, end, error_id);
  return ec == std::errc() && ptr < end && *ptr == ',';
}

std::string dobot_error_name(int id) {
  switch (id) {
    case 0:
      return "no error";
    case -1:
      return "execution failed";
    case -2:
      return "the robot is in alarm";
    case -3:
      return "emergency stop";
    case -4:
      return "the robot is powered off";
    case -5:
      return "a script is running";
    case -6:
      return "the command does not match the robot's state";
    case -7:
      return "the script is paused";
    case -8:
      return "authorization expired";
    case -10000:
      return "unknown command";
    case -20000:
      return "wrong number of parameters";
    default:
      break;
  }
  if (id > 0) return "controller alarm " + std::to_string(id);
  // In 64 bits: −INT_MIN does not fit an int.
  const long long code = -static_cast<long long>(id);
  const long long family = code / 10000, k = code % 10000;
  switch (family) {
    case 3:
      return "parameter " + std::to_string(k) + " has the wrong type";
    case 4:
      return "parameter " + std::to_string(k) + " is out of range";
    case 5:
      return "optional parameter " + std::to_string(k) + " has the wrong type";
    case 6:
      return "optional parameter " + std::to_string(k) + " is out of range";
    default:
      return "error " + std::to_string(id);
  }
}

std::size_t format_dobot_servoj(DobotFirmware firmware, const JointArray& q, double t_s,
                                double lookahead, double gain, std::span<char> out) noexcept {
  const char* key = firmware == DobotFirmware::v3 ? "lookahead_time" : "aheadtime";
  const int n = std::snprintf(out.data(), out.size(),
                              "ServoJ(%.6f,%.6f,%.6f,%.6f,%.6f,%.6f,t=%.6f,%s=%.6f,gain=%.6f)",
                              q[0] / kDeg, q[1] / kDeg, q[2] / kDeg, q[3] / kDeg, q[4] / kDeg,
                              q[5] / kDeg, t_s, key, lookahead, gain);
  if (n <= 0 || static_cast<std::size_t>(n) >= out.size()) return 0;
  return static_cast<std::size_t>(n);
}

double DobotConfig::rate_hz() const noexcept {
  if (command_rate_hz > 0.0) return command_rate_hz;
  return firmware == DobotFirmware::v3 ? 31.25 : 125.0;
}

void DobotConfig::validate() const {
  for (auto [name, port] :
       {std::pair{"dashboard port", dashboard_port}, std::pair{"motion port", motion_port},
        std::pair{"feedback port", feedback_port}}) {
    if (firmware == DobotFirmware::v4 && std::string_view(name) == "motion port") continue;
    if (port < 1 || port > 65535) {
      throw InvalidArgument(std::string("Dobot ") + name + " " + std::to_string(port) +
                            " must be in [1, 65535]");
    }
  }
  const double t_min = firmware == DobotFirmware::v3 ? 0.02 : 0.004;
  const double rate = rate_hz();
  if (!std::isfinite(rate) || 1.0 / rate < t_min - 1e-12 || 1.0 / rate > 3600.0) {
    throw InvalidArgument("Dobot command rate " + format_number(rate) +
                          " Hz: ServoJ's t = 1/rate " + "must be in [" + format_number(t_min) +
                          ", 3600] s on " + std::string(to_string(firmware)) +
                          " firmware (at most " + format_number(1.0 / t_min) + " Hz)");
  }
  if (!(lookahead >= 20.0 && lookahead <= 100.0)) {
    throw InvalidArgument("ServoJ lookahead " + format_number(lookahead) + " must be in [20, 100]");
  }
  if (!(gain >= 200.0 && gain <= 1000.0)) {
    throw InvalidArgument("ServoJ gain " + format_number(gain) + " must be in [200, 1000]");
  }
  if (!(reply_timeout_s > 0.0)) throw InvalidArgument("Dobot reply timeout must be > 0 s");
  if (max_unanswered < 0) throw InvalidArgument("Dobot max unanswered commands must be >= 0");
}

namespace {

// One command channel: the socket, its receive buffer, what it is for messages.
struct Channel {
  Socket socket;
  ReceiveBuffer buffer{1 << 14};
  std::string name;
  int port = 0;
};

class DobotDriver final : public RobotDriver {
 public:
  explicit DobotDriver(const DobotConfig& config) : config_(config) {
    config_.validate();
    name_ = config_.firmware == DobotFirmware::v3 ? "dobot-v3" : "dobot-v4";
    period_s_ = 1.0 / config_.rate_hz();
  }
  ~DobotDriver() override { close(); }

  std::string_view name() const noexcept override { return name_; }
  double command_rate_hz() const noexcept override { return config_.rate_hz(); }
  double feedback_period_s() const noexcept override { return 0.008; }

  void connect(double timeout_s) override {
    fault_.clear();
    feedback_.name = "feedback port";
    feedback_.port = config_.feedback_port;
    feedback_.socket =
        Socket::connect(config_.host, config_.feedback_port, timeout_s, "Dobot feedback port");
    dashboard_.name = "dashboard port";
    dashboard_.port = config_.dashboard_port;
    if (!config_.monitor_only) {
      dashboard_.socket =
          Socket::connect(config_.host, config_.dashboard_port, timeout_s, "Dobot dashboard port");
    }
    if (config_.firmware == DobotFirmware::v3 && !config_.monitor_only) {
      motion_.name = "motion port";
      motion_.port = config_.motion_port;
      motion_.socket =
          Socket::connect(config_.host, config_.motion_port, timeout_s, "Dobot motion port");
    }
    const double end = monotonic_s() + timeout_s;
    while (state_.sequence == 0 && !fault_.is_set()) {
      const double left = end - monotonic_s();
      if (left <= 0.0) break;
      poll(left, nullptr);
    }
    if (fault_.is_set())
      throw RobotError(fault_.kind, where(feedback_) + ": " + std::string(fault_.message()));
    if (state_.sequence == 0) {
      throw RobotError(FaultKind::no_answer, where(feedback_) + ": no feedback packet within " +
                                                 format_number(timeout_s) +
                                                 " s (the controller sends one every 8 ms)");
    }
  }

  int poll(double timeout_s, FeedbackSink* sink) noexcept override {
    int count = 0;
    drain_replies(dashboard_);
    if (config_.firmware == DobotFirmware::v3) drain_replies(motion_);
    if (!feedback_.socket.is_open()) return 0;
    const long n = feedback_.buffer.fill(feedback_.socket, timeout_s);
    if (n == -1) {
      fault_.set(FaultKind::connection_lost,
                 "Dobot feedback port %s:%d: the controller closed the connection",
                 config_.host.c_str(), config_.feedback_port);
      feedback_.socket.close();
    }
    while (feedback_.buffer.size() >= kDobotPacketSize && !fault_.is_set()) {
      const DobotFeedback f = decode_dobot_feedback(std::span<const std::uint8_t, kDobotPacketSize>(
          feedback_.buffer.data(), kDobotPacketSize));
      feedback_.buffer.consume(kDobotPacketSize);
      if (!check_dobot_feedback(f, fault_)) break;
      RobotState& s = state_;
      s.host_time_s = monotonic_s();
      s.unix_time_s = unix_time_s();
      s.controller_time_s = 1e-3 * static_cast<double>(f.time_stamp_ms);
      for (std::size_t j = 0; j < kJointCount; ++j) {
        s.target_q_rad[j] = f.q_target_deg[j] * kDeg;
        s.actual_q_rad[j] = f.q_actual_deg[j] * kDeg;
      }
      s.tool_acc = f.tool_accelerometer;
      s.robot_mode = static_cast<int>(f.robot_mode);
      s.safety_mode = f.error_status;
      s.program_state = f.running_status;
      s.speed_scaling = f.speed_scaling;
      s.echo = 0;
      ++s.sequence;
      ++count;
      if (sink) sink->on_feedback(s);
    }
    return count;
  }

  const RobotState& state() const noexcept override { return state_; }

  void check_ready() override {
    const int mode = state_.robot_mode;
    if (mode == static_cast<int>(DobotMode::error) || state_.safety_mode != 0) {
      std::string alarm;
      try {
        alarm = ", GetErrorID() = {" + request("GetErrorID()").values + "}";
      } catch (const RobotError&) {
      }
      throw RobotError(FaultKind::robot_error,
                       "Dobot at " + config_.host + ": the robot is in alarm (" +
                           dobot_mode_name(mode) + alarm +
                           "); clear the cause, then ClearError() and EnableRobot()");
    }
    if (mode != static_cast<int>(DobotMode::enabled)) {
      std::string hint = mode == static_cast<int>(DobotMode::disabled)
                             ? "enable it (EnableRobot() on the dashboard port, or the pendant)"
                             : "it must be enabled and idle (ROBOT_MODE_ENABLE (5))";
      throw RobotError(FaultKind::not_ready, "Dobot at " + config_.host + ": the robot is in " +
                                                 dobot_mode_name(mode) + "; " + hint);
    }
  }

  void prepare_motion(const JointArray&) override {
    const DobotReply r = request("SpeedFactor(100)");
    if (r.error_id != 0) {
      throw RobotError(FaultKind::command_rejected,
                       "Dobot at " + config_.host + ": SpeedFactor(100) answered ErrorID " +
                           std::to_string(r.error_id) + " (" + dobot_error_name(r.error_id) + ")");
    }
    sent_ = answered_ = 0;
  }

  bool send_setpoint(const JointArray& q) noexcept override {
    Channel& c = config_.firmware == DobotFirmware::v3 ? motion_ : dashboard_;
    std::array<char, 256> text{};
    std::size_t n =
        format_dobot_servoj(config_.firmware, q, period_s_, config_.lookahead, config_.gain, text);
    if (n == 0) {
      fault_.set(FaultKind::protocol, "ServoJ command does not fit its buffer");
      return false;
    }
    const SendResult r = c.socket.send_all(text.data(), n, 0.0);
    if (r == SendResult::closed) {
      fault_.set(FaultKind::connection_lost, "Dobot %s %s:%d: the connection is closed",
                 c.name.c_str(), config_.host.c_str(), c.port);
      return false;
    }
    if (r == SendResult::would_block) {
      fault_.set(FaultKind::not_keeping_up,
                 "Dobot %s %s:%d: the controller is not reading motion commands (send buffer full)",
                 c.name.c_str(), config_.host.c_str(), c.port);
      return false;
    }
    ++sent_;
    drain_replies(c);
    if (config_.max_unanswered > 0 &&
        sent_ - answered_ > static_cast<std::uint64_t>(config_.max_unanswered)) {
      fault_.set(FaultKind::not_keeping_up,
                 "Dobot %s %s:%d: %llu ServoJ commands unanswered (more than %d): the controller "
                 "is not keeping up",
                 c.name.c_str(), config_.host.c_str(), c.port,
                 static_cast<unsigned long long>(sent_ - answered_), config_.max_unanswered);
      return false;
    }
    return !fault_.is_set();
  }

  void stop_motion(bool clean) noexcept override {
    if (clean) return;  // the last ServoJ holds its target; nothing to undo
    const char* command = config_.firmware == DobotFirmware::v3 ? "ResetRobot()" : "Stop()";
    try {
      if (!dashboard_.socket.is_open()) {
        dashboard_.socket =
            Socket::connect(config_.host, config_.dashboard_port, 0.5, "Dobot dashboard port");
        dashboard_.buffer.clear();
      }
      if (dashboard_.socket.send_all(command, std::strlen(command), 0.2) == SendResult::ok) {
        ++stop_commands_;
        // Wait briefly for the answer so that the stop is not lost in a close.
        const double end = monotonic_s() + 0.2;
        while (monotonic_s() < end) {
          const long n = dashboard_.buffer.fill(dashboard_.socket, end - monotonic_s());
          if (n < 0) break;
          if (std::memchr(dashboard_.buffer.data(), ';', dashboard_.buffer.size()) != nullptr) {
            const std::string_view all(reinterpret_cast<const char*>(dashboard_.buffer.data()),
                                       dashboard_.buffer.size());
            if (all.find(command) != std::string_view::npos) break;
          }
        }
      }
    } catch (...) {
    }
  }

  const Fault& fault() const noexcept override { return fault_; }

  bool check_state_fault() noexcept override {
    const int mode = state_.robot_mode;
    if (mode == static_cast<int>(DobotMode::error) || state_.safety_mode != 0) {
      fault_.set(FaultKind::robot_error,
                 "Dobot at %s: the robot went into alarm (robot mode %d, error status %d) during "
                 "the motion",
                 config_.host.c_str(), mode, state_.safety_mode);
      return true;
    }
    if (mode != static_cast<int>(DobotMode::enabled) &&
        mode != static_cast<int>(DobotMode::running)) {
      fault_.set(FaultKind::not_ready,
                 "Dobot at %s: the robot left the enabled state (robot mode %d)",
                 config_.host.c_str(), mode);
      return true;
    }
    return false;
  }

  int stop_commands_sent() const noexcept override { return stop_commands_; }

  void close() noexcept override {
    feedback_.socket.close();
    dashboard_.socket.close();
    motion_.socket.close();
  }

 private:
  std::string where(const Channel& c) const {
    return "Dobot " + c.name + " at " + config_.host + ":" + std::to_string(c.port);
  }

  // Parses every complete reply waiting on `c`: counts answers, surfaces non-zero ErrorIDs.
  void drain_replies(Channel& c) noexcept {
    if (!c.socket.is_open()) return;
    const long n = c.buffer.fill(c.socket, 0.0);
    if (n == -1) {
      fault_.set(FaultKind::connection_lost, "Dobot %s %s:%d: the controller closed the connection",
                 c.name.c_str(), config_.host.c_str(), c.port);
      c.socket.close();
    }
    while (true) {
      const auto* begin = reinterpret_cast<const char*>(c.buffer.data());
      const void* semicolon = std::memchr(begin, ';', c.buffer.size());
      if (semicolon == nullptr) break;
      const std::size_t length = static_cast<const char*>(semicolon) - begin + 1;
      int id = 0;
      if (!dobot_reply_error_id({begin, length}, id)) {
        fault_.set(FaultKind::protocol,
                   "Dobot %s %s:%d: a reply that does not start with an ErrorID: '%.*s'",
                   c.name.c_str(), config_.host.c_str(), c.port,
                   static_cast<int>(std::min<std::size_t>(length, 80)), begin);
      } else {
        ++answered_;
        if (id != 0) {
          const std::string_view reply(begin, length);
          const std::size_t cmd = reply.find("},");
          const std::string_view echoed =
              cmd == std::string_view::npos ? reply : reply.substr(cmd + 2);
          fault_.set(FaultKind::command_rejected, "Dobot %s %s:%d: ErrorID %d (%s) for %.*s",
                     c.name.c_str(), config_.host.c_str(), c.port, id,
                     id == -2                      ? "the robot is in alarm"
                     : id == -1                    ? "execution failed"
                     : id <= -40000 && id > -50000 ? "a parameter is out of range"
                                                   : "rejected",
                     static_cast<int>(std::min<std::size_t>(echoed.size(), 120)), echoed.data());
        }
      }
      c.buffer.consume(length);
    }
  }

  // A dashboard command and its reply (setup only: allocates, throws).
  DobotReply request(const std::string& command) {
    if (!dashboard_.socket.is_open()) {
      throw RobotError(FaultKind::connection_lost, where(dashboard_) + ": not connected");
    }
    drain_replies(dashboard_);
    if (dashboard_.socket.send_all(command.data(), command.size(), config_.reply_timeout_s) !=
        SendResult::ok) {
      throw RobotError(FaultKind::connection_lost, where(dashboard_) + ": cannot send " + command);
    }
    const double end = monotonic_s() + config_.reply_timeout_s;
    std::string text;
    while (true) {
      const auto* begin = reinterpret_cast<const char*>(dashboard_.buffer.data());
      const void* semicolon = std::memchr(begin, ';', dashboard_.buffer.size());
      if (semicolon != nullptr) {
        const std::size_t length = static_cast<const char*>(semicolon) - begin + 1;
        text.assign(begin, length);
        dashboard_.buffer.consume(length);
        const DobotReply reply = parse_dobot_reply(text, where(dashboard_));
        if (reply.command.find(command.substr(0, command.find('('))) != std::string::npos)
          return reply;
        continue;  // a late answer to an earlier command
      }
      const double left = end - monotonic_s();
      if (left <= 0.0) {
        throw RobotError(FaultKind::no_answer, where(dashboard_) + ": no reply to " + command +
                                                   " within " +
                                                   format_number(config_.reply_timeout_s) + " s");
      }
      if (dashboard_.buffer.fill(dashboard_.socket, left) == -1) {
        throw RobotError(FaultKind::connection_lost,
                         where(dashboard_) + ": closed while waiting for the reply to " + command);
      }
    }
  }

  DobotConfig config_;
  std::string name_;
  double period_s_ = 0.03;
  Channel feedback_{Socket(), ReceiveBuffer(1 << 16), "", 0};
  Channel dashboard_, motion_;
  RobotState state_;
  Fault fault_;
  std::uint64_t sent_ = 0, answered_ = 0;
  int stop_commands_ = 0;
};

}  // namespace

std::unique_ptr<RobotDriver> make_dobot_driver(const DobotConfig& config) {
  return std::make_unique<DobotDriver>(config);
}

}  // namespace settle::robot_io
