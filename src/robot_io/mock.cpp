// Mock Dobot CR and Universal Robots controllers (mock.hpp).

#include "settle/robot_io/mock.hpp"

#include <algorithm>
#include <atomic>
#include <cctype>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <deque>
#include <map>
#include <mutex>
#include <numbers>
#include <optional>
#include <sstream>
#include <thread>

#include "settle/error.hpp"
#include "settle/robot_io/motion.hpp"
#include "settle/robot_io/socket.hpp"
#include "text.hpp"

namespace settle::robot_io {
namespace {

constexpr double kDeg = std::numbers::pi / 180.0;

std::string lower(std::string_view s) {
  std::string out(s);
  for (char& c : out) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return out;
}

using detail::split_commas;
using detail::trim;

bool parse_double(std::string_view s, double& v) {
  const std::string t = trim(s);
  const auto [ptr, ec] = std::from_chars(t.data(), t.data() + t.size(), v);
  return !t.empty() && ec == std::errc() && ptr == t.data() + t.size() && std::isfinite(v);
}

// A client connection of a mock.
struct Client {
  Socket socket;
  ReceiveBuffer buffer{1 << 16};
};

// Accepts every pending connection of `listener` into `clients`.
void accept_all(Listener& listener, std::vector<Client>& clients) {
  while (true) {
    Socket s = listener.accept();
    if (!s.is_open()) return;
    clients.push_back(Client{std::move(s), ReceiveBuffer(1 << 16)});
  }
}

void drop_closed(std::vector<Client>& clients) {
  clients.erase(std::remove_if(clients.begin(), clients.end(),
                               [](const Client& c) { return !c.socket.is_open(); }),
                clients.end());
}

// Shared by both mocks: the report, the fault clock, the plant.
struct MockCore {
  explicit MockCore(const MockOptions& options) : faults(options.faults), plant(options.plant) {
    if (!plant) plant = std::make_shared<FollowerPlant>();
    target = options.start_q_rad;
    previous_target = target;
    plant->reset(target);
    out.q_rad = target;
  }
  MockFaults faults;
  std::shared_ptr<MockPlant> plant;
  PlantOutput out;
  JointArray target{};
  JointArray previous_target{};
  mutable std::mutex mutex;
  MockReport report;
  double motion_start_s = -1.0;  // monotonic time of the first motion command
  bool fault_active = false;

  // Seconds since the first motion command (negative before it).
  [[nodiscard]] double motion_time() const {
    return motion_start_s < 0.0 ? -1.0 : monotonic_s() - motion_start_s;
  }
  // True once the fault scheduled at `at_s` is due.
  [[nodiscard]] bool due(double at_s) const {
    return at_s >= 0.0 && motion_start_s >= 0.0 && motion_time() >= at_s;
  }
  JointArray last_command{};
  bool has_command = false;
  // A motion setpoint `q`, `dt_s` after the previous one as commanded.
  void on_motion_command(const JointArray& q, double dt_s) {
    if (motion_start_s < 0.0) motion_start_s = monotonic_s();
    const JointArray& from = has_command ? last_command : target;
    double speed = 0.0;
    for (std::size_t j = 0; j < kJointCount; ++j)
      speed = std::max(speed, std::abs(q[j] - from[j]) / dt_s);
    last_command = q;
    has_command = true;
    std::lock_guard lock(mutex);
    report.max_command_speed_rad_s = std::max(report.max_command_speed_rad_s, speed);
    ++report.motion_commands;
    if (fault_active) ++report.motion_commands_after_fault;
    report.last_motion_at_s = motion_time();
  }
  void mark_fault() {
    if (fault_active) return;
    fault_active = true;
    std::lock_guard lock(mutex);
    report.fault_at_s = motion_time();
  }
  void record_command(const std::string& c) {
    std::lock_guard lock(mutex);
    report.commands.push_back(c);
  }
  void on_stop() {
    std::lock_guard lock(mutex);
    ++report.stop_commands;
  }
  void step_plant(double dt, double unix_s) {
    double speed = 0.0;
    for (std::size_t j = 0; j < kJointCount; ++j)
      speed = std::max(speed, std::abs(target[j] - previous_target[j]) / dt);
    previous_target = target;
    plant->step(target, dt, unix_s, out);
    std::lock_guard lock(mutex);
    report.max_target_speed_rad_s = std::max(report.max_target_speed_rad_s, speed);
    report.final_target_rad = target;
  }
};

// A thread that runs `tick` every `period_s` until stopped.
class TickThread {
 public:
  template <typename F>
  void start(double period_s, F tick) {
    running_ = true;
    thread_ = std::thread([this, period_s, tick] {
      // A controller's cycle is real-time; below the streaming sender's priority (80).
      request_realtime(70);
      double start = monotonic_s();
      for (std::size_t k = 1; running_.load(); ++k) {
        Pacer(start, period_s).wait(k);
        tick();
        // Descheduled for more than 25 ticks (a loaded test machine): resume from now instead
        // of replaying the missed ticks in a burst, as a real-time loop drops overruns.
        const double behind = monotonic_s() - (start + static_cast<double>(k) * period_s);
        if (behind > 25.0 * period_s) start += std::floor(behind / period_s) * period_s;
      }
    });
  }
  void stop() {
    running_ = false;
    if (thread_.joinable()) thread_.join();
  }
  ~TickThread() { stop(); }

 private:
  std::atomic<bool> running_{false};
  std::thread thread_;
};

}  // namespace

void FollowerPlant::reset(const JointArray& q_rad) {
  q_ = q_rad;
}

void FollowerPlant::step(const JointArray& target_rad, double dt_s, double, PlantOutput& out) {
  for (std::size_t j = 0; j < kJointCount; ++j) {
    out.qd_rad_s[j] = (target_rad[j] - q_[j]) / dt_s;
    out.q_rad[j] = target_rad[j];
  }
  q_ = target_rad;
  out.acc_mps2 = {0.0, 0.0, 9.80665};
}

std::string MockReport::to_json() const {
  std::ostringstream s;
  s.precision(17);
  s << "{\"motion_commands\": " << motion_commands
    << ", \"motion_commands_after_fault\": " << motion_commands_after_fault
    << ", \"stop_commands\": " << stop_commands << ", \"programs\": " << programs
    << ", \"stream_gaps\": " << stream_gaps << ", \"fault_at_s\": " << fault_at_s
    << ", \"last_motion_at_s\": " << last_motion_at_s
    << ", \"max_target_speed_rad_s\": " << max_target_speed_rad_s
    << ", \"max_command_speed_rad_s\": " << max_command_speed_rad_s << ", \"final_target_rad\": [";
  for (std::size_t j = 0; j < kJointCount; ++j) s << (j ? ", " : "") << final_target_rad[j];
  s << "], \"commands\": [";
  for (std::size_t i = 0; i < commands.size(); ++i) {
    s << (i ? ", " : "") << '"';
    for (char c : commands[i]) {
      if (c == '"' || c == '\\') s << '\\';
      s << c;
    }
    s << '"';
  }
  s << "]}\n";
  return s.str();
}

// ---------------------------------------------------------------------------------------------
// Dobot

struct DobotMock::Impl {
  explicit Impl(Options o)
      : options(std::move(o)),
        core(options),
        dashboard(options.host, options.dashboard_port),
        feedback(options.host, options.feedback_port) {
    if (options.firmware == DobotFirmware::v3) motion = Listener(options.host, options.motion_port);
    mode = options.robot_mode;
    error_id = options.error_id;
    thread.start(0.008, [this] { tick(); });
  }

  Options options;
  MockCore core;
  Listener dashboard, motion, feedback;
  std::vector<Client> dashboard_clients, motion_clients, feedback_clients;
  int mode = 5;
  int error_id = 0;
  int speed_factor = 100;
  std::uint64_t ticks = 0;
  // ServoJ(q, t) commands form a queue of segments: segment i moves the target from the end
  // of segment i−1 to q_i in t, consumed in continuous time at the controller's cycle, so the
  // target is the commanded piecewise-linear path whatever the arrival phase of the commands.
  struct Segment {
    JointArray to{};
    double t_s = 0.0;
  };
  std::deque<Segment> queue;
  bool segment_active = false;
  int lead_ticks = 0;
  JointArray segment_from{}, segment_to{};
  double segment_s = 0.0, segment_elapsed_s = 0.0;
  int idle_ticks = 0;
  bool dropped = false;
  TickThread thread;

  std::string reply(int id, const std::string& values, const std::string& command) {
    return std::to_string(id) + ",{" + values + "}," + command + ";";
  }

  // Handles one command text ("Name(args)") from a dashboard (`is_dashboard`) or motion port.
  std::string handle(const std::string& text, bool is_dashboard) {
    const std::size_t open = text.find('(');
    const std::string name = lower(trim(text.substr(0, open)));
    const std::string args = text.substr(open + 1, text.size() - open - 2);
    const bool v3 = options.firmware == DobotFirmware::v3;
    if (name == "servoj") {
      if (is_dashboard && v3) return reply(-10000, "", text);  // V3: motion commands go to 30003
      return servoj(text, args);
    }
    if (!is_dashboard) return reply(-10000, "", text);
    core.record_command(text);
    if (name == "enablerobot") {
      if (mode == 9) return reply(-2, "", text);
      mode = 5;
      return reply(0, "", text);
    }
    if (name == "disablerobot") {
      mode = 4;
      return reply(0, "", text);
    }
    if (name == "clearerror") {
      if (mode == 9) mode = 5;
      error_id = 0;
      return reply(0, "", text);
    }
    if (name == "robotmode") return reply(0, std::to_string(mode), text);
    if (name == "speedfactor") {
      double v = 0;
      if (!parse_double(args, v)) return reply(-30001, "", text);
      if (v < 1 || v > 100) return reply(-40001, "", text);
      speed_factor = static_cast<int>(v);
      return reply(0, "", text);
    }
    if (name == "geterrorid") {
      return reply(
          0, "[[" + (error_id ? std::to_string(error_id) : std::string()) + "],[],[],[],[],[],[]]",
          text);
    }
    if ((v3 && name == "resetrobot") || (!v3 && name == "stop")) {
      core.on_stop();
      queue.clear();
      segment_active = false;
      return reply(0, "", text);
    }
    return reply(-10000, "", text);
  }

  std::string servoj(const std::string& text, const std::string& args) {
    std::string answer = parse_servoj(text, args);
    return answer;
  }

  // Counts a motion command that could not be parsed (it reached the controller all the same).
  void count_unparsed() {
    core.on_motion_command(core.has_command ? core.last_command : core.target, 1.0);
  }

  std::string parse_servoj(const std::string& text, const std::string& args) {
    const std::vector<std::string> parts = split_commas(args, /*trimmed=*/true);
    if (parts.size() < 6) {
      count_unparsed();
      return reply(-20000, "", text);
    }
    JointArray q{};
    for (std::size_t j = 0; j < 6; ++j) {
      double v = 0;
      if (!parse_double(parts[j], v)) {
        count_unparsed();
        return reply(-30001 - static_cast<int>(j), "", text);
      }
      q[j] = v * kDeg;
    }
    double t = 0.1;
    const char* ahead = options.firmware == DobotFirmware::v3 ? "lookahead_time" : "aheadtime";
    for (std::size_t i = 6; i < parts.size(); ++i) {
      const std::size_t eq = parts[i].find('=');
      const int k = static_cast<int>(i - 5);
      const std::string key = eq == std::string::npos ? "" : trim(parts[i].substr(0, eq));
      double v = 0;
      int error = 0;
      if (eq == std::string::npos || !parse_double(parts[i].substr(eq + 1), v)) {
        error = -50000 - k;
      } else if (key == "t") {
        const double t_min = options.firmware == DobotFirmware::v3 ? 0.02 : 0.004;
        if (v < t_min - 1e-9 || v > 3600.0) error = -60000 - k;
        t = v;
      } else if (key == ahead) {
        if (v < 20.0 || v > 100.0) error = -60000 - k;
      } else if (key == "gain") {
        if (v < 200.0 || v > 1000.0) error = -60000 - k;
      } else {
        error = -50000 - k;
      }
      if (error != 0) {
        count_unparsed();
        return reply(error, "", text);
      }
    }
    core.on_motion_command(q, t);
    if (core.due(core.faults.reject_motion_at_s)) {
      core.mark_fault();
      return reply(-40001, "", text);
    }
    if (mode == 9) return reply(-2, "", text);
    if (mode != 5 && mode != 7) return reply(-1, "", text);
    // From rest, the first segment starts one cycle late: the controller keeps one command in
    // hand, so a sender that is late by less than a cycle never starves it. (Not mid-motion:
    // there a late command only shifts the path by the lateness.)
    if (mode != 7 && !segment_active && queue.empty()) lead_ticks = 1;
    queue.push_back({q, t});
    mode = 7;
    idle_ticks = 0;
    return reply(0, "", text);
  }

  void serve(std::vector<Client>& clients, bool is_dashboard) {
    for (Client& c : clients) {
      if (!c.socket.is_open()) continue;
      if (c.buffer.fill(c.socket, 0.0) == -1) {
        c.socket.close();
        continue;
      }
      while (true) {
        const auto* begin = reinterpret_cast<const char*>(c.buffer.data());
        const void* close = std::memchr(begin, ')', c.buffer.size());
        if (close == nullptr) break;
        const std::size_t length = static_cast<const char*>(close) - begin + 1;
        std::string text = trim(std::string_view(begin, length));
        c.buffer.consume(length);
        if (text.find('(') == std::string::npos) continue;
        const std::string answer = handle(text, is_dashboard);
        if (c.socket.send_all(answer.data(), answer.size(), 0.05) != SendResult::ok)
          c.socket.close();
      }
    }
    drop_closed(clients);
  }

  void tick() {
    ++ticks;
    const double dt = 0.008;
    if (dropped) return;
    const MockFaults& f = core.faults;
    if (core.due(f.drop_connection_at_s)) {
      core.mark_fault();
      dropped = true;
      dashboard_clients.clear();
      motion_clients.clear();
      feedback_clients.clear();
      dashboard.close();
      motion.close();
      feedback.close();
      return;
    }
    accept_all(dashboard, dashboard_clients);
    accept_all(motion, motion_clients);
    accept_all(feedback, feedback_clients);
    if (f.silent) return;
    const bool slow = core.due(f.slow_reader_at_s);
    if (slow) core.mark_fault();
    const bool v3 = options.firmware == DobotFirmware::v3;
    if (!(slow && !v3)) serve(dashboard_clients, true);
    if (!slow) serve(motion_clients, false);
    if (core.due(f.protective_stop_at_s) && mode != 9) {
      core.mark_fault();
      mode = 9;
      error_id = 22;
      queue.clear();
      segment_active = false;
    }
    // The controller's target moves along the queued ServoJ segments.
    double budget = lead_ticks > 0 ? 0.0 : dt;
    if (lead_ticks > 0) --lead_ticks;
    while (budget > 1e-12) {
      if (!segment_active) {
        if (queue.empty()) break;
        segment_from = core.target;
        segment_to = queue.front().to;
        segment_s = queue.front().t_s;
        segment_elapsed_s = 0.0;
        queue.pop_front();
        segment_active = true;
      }
      const double used = std::min(budget, segment_s - segment_elapsed_s);
      segment_elapsed_s += used;
      budget -= used;
      const double w = std::min(1.0, segment_elapsed_s / segment_s);
      for (std::size_t j = 0; j < kJointCount; ++j)
        core.target[j] = segment_from[j] + w * (segment_to[j] - segment_from[j]);
      if (segment_elapsed_s >= segment_s - 1e-12) segment_active = false;
    }
    if (segment_active || !queue.empty()) {
      idle_ticks = 0;
    } else if (mode == 7 && ++idle_ticks > 3) {
      mode = 5;
    }
    const JointArray before = core.target;
    core.step_plant(dt, unix_time_s());
    if (core.due(f.stall_feedback_at_s)) {
      core.mark_fault();
      return;
    }
    DobotFeedback fb;
    fb.robot_mode = static_cast<std::uint64_t>(mode);
    fb.time_stamp_ms = ticks * 8;
    fb.test_value = f.bad_test_value ? 0xEFCDAB8967452301ull : kDobotTestValue;
    fb.speed_scaling = speed_factor;
    fb.tool_accelerometer = core.out.acc_mps2;
    for (std::size_t j = 0; j < kJointCount; ++j) {
      fb.q_target_deg[j] = before[j] / kDeg;
      fb.q_actual_deg[j] = core.out.q_rad[j] / kDeg;
      fb.qd_actual_deg_s[j] = core.out.qd_rad_s[j] / kDeg;
    }
    fb.enable_status = (mode == 5 || mode == 7) ? 1 : 0;
    fb.running_status = mode == 7 ? 1 : 0;
    fb.error_status = mode == 9 ? 1 : 0;
    std::array<std::uint8_t, kDobotPacketSize> packet{};
    encode_dobot_feedback(fb, packet);
    std::size_t size = kDobotPacketSize;
    if (core.due(f.short_packet_at_s) && !short_sent) {
      core.mark_fault();
      short_sent = true;
      size = kDobotPacketSize / 2;
    }
    for (Client& c : feedback_clients) {
      if (c.socket.send_all(packet.data(), size, 0.0) != SendResult::ok) c.socket.close();
    }
    drop_closed(feedback_clients);
  }
  bool short_sent = false;
};

DobotMock::DobotMock(Options options) : impl_(std::make_unique<Impl>(std::move(options))) {}
DobotMock::~DobotMock() {
  stop();
}
int DobotMock::dashboard_port() const noexcept {
  return impl_->dashboard.port();
}
int DobotMock::motion_port() const noexcept {
  return impl_->motion.port();
}
int DobotMock::feedback_port() const noexcept {
  return impl_->feedback.port();
}
DobotConfig DobotMock::client_config() const {
  DobotConfig c;
  c.host = impl_->options.host;
  c.firmware = impl_->options.firmware;
  c.dashboard_port = dashboard_port();
  c.motion_port = impl_->options.firmware == DobotFirmware::v3 ? motion_port() : 30003;
  c.feedback_port = feedback_port();
  return c;
}
MockReport DobotMock::report() const {
  std::lock_guard lock(impl_->core.mutex);
  return impl_->core.report;
}
void DobotMock::stop() {
  impl_->thread.stop();
}

// ---------------------------------------------------------------------------------------------
// Universal Robots

namespace {

// One RTDE client's session.
struct RtdeSession {
  Client client;
  bool version_ok = false;
  bool started = false;
  std::vector<std::string> outputs;
  std::vector<RtdeFieldType> output_types;
  double frequency_hz = 0.0;
  std::uint8_t output_id = 0;
  std::vector<std::string> inputs;
  std::vector<RtdeFieldType> input_types;
  std::uint8_t input_id = 0;
};

// The servo program's state, emulated line by line from ur_servo_program()'s text.
struct Program {
  bool running = false;
  double t_s = 0.002;
  int watchdog = 25;
  int q_reg = 24, int_reg = 24;
  std::int32_t last = 0;
  int idle = 0;
  JointArray q{};
};

bool output_type(const std::string& name, RtdeFieldType& type) {
  static const std::map<std::string, RtdeFieldType> fixed{
      {"timestamp", RtdeFieldType::double_},
      {"target_q", RtdeFieldType::vector6d},
      {"actual_q", RtdeFieldType::vector6d},
      {"actual_qd", RtdeFieldType::vector6d},
      {"robot_mode", RtdeFieldType::int32},
      {"safety_mode", RtdeFieldType::int32},
      {"runtime_state", RtdeFieldType::uint32},
      {"target_speed_fraction", RtdeFieldType::double_},
      {"speed_scaling", RtdeFieldType::double_},
      {"actual_tool_accelerometer", RtdeFieldType::vector3d}};
  const auto it = fixed.find(name);
  if (it != fixed.end()) {
    type = it->second;
    return true;
  }
  int index = 0;
  if (std::sscanf(name.c_str(), "output_int_register_%d", &index) == 1 && index >= 0 &&
      index <= 47) {
    type = RtdeFieldType::int32;
    return true;
  }
  if (std::sscanf(name.c_str(), "output_double_register_%d", &index) == 1 && index >= 0 &&
      index <= 47) {
    type = RtdeFieldType::double_;
    return true;
  }
  return false;
}

}  // namespace

struct UrMock::Impl {
  explicit Impl(Options o)
      : options(std::move(o)),
        core(options),
        rtde(options.host, options.rtde_port),
        script(options.host, options.script_port),
        dashboard(options.host, options.dashboard_port) {
    robot_mode = options.robot_mode;
    safety_mode = options.safety_mode;
    cycle_s = options.series == UrSeries::e_series ? 0.002 : 0.008;
    thread.start(cycle_s, [this] { tick(); });
  }

  Options options;
  MockCore core;
  Listener rtde, script, dashboard;
  std::vector<RtdeSession> sessions;
  std::vector<Client> script_clients, dashboard_clients;
  std::map<int, double> double_registers;
  std::map<int, std::int32_t> int_registers, output_int_registers;
  int robot_mode = 7, safety_mode = 1, runtime_state = 1;
  double cycle_s = 0.002;
  std::uint64_t cycles = 0;
  std::uint8_t next_recipe = 1;
  Program program;
  std::int32_t last_received_count = 0;
  bool dropped = false, short_sent = false;
  TickThread thread;

  void send(RtdeSession& s, RtdeType type, const std::vector<std::uint8_t>& payload) {
    std::vector<std::uint8_t> package;
    append_rtde_package(package, type, payload);
    if (s.client.socket.send_all(package.data(), package.size(), 0.05) != SendResult::ok)
      s.client.socket.close();
  }

  void handle(RtdeSession& s, RtdeType type, const std::uint8_t* p, std::size_t n) {
    switch (type) {
      case RtdeType::request_protocol_version: {
        const bool ok =
            n >= 2 && get_be16(p) == kRtdeProtocolVersion && !core.faults.refuse_protocol_version;
        s.version_ok = ok;
        send(s, type, {static_cast<std::uint8_t>(ok ? 1 : 0)});
        break;
      }
      case RtdeType::get_urcontrol_version: {
        std::vector<std::uint8_t> v(16);
        const bool e = options.series == UrSeries::e_series;
        put_be32(v.data(), e ? 5 : 3);
        put_be32(v.data() + 4, e ? 11 : 15);
        put_be32(v.data() + 8, 0);
        put_be32(v.data() + 12, 0);
        send(s, type, v);
        break;
      }
      case RtdeType::setup_outputs: {
        if (n < 8) return;
        s.frequency_hz = get_be_double(p);
        s.outputs = split_commas(std::string(reinterpret_cast<const char*>(p + 8), n - 8));
        s.output_types.clear();
        std::string types;
        bool all = true;
        for (const std::string& name : s.outputs) {
          RtdeFieldType t{};
          const bool known = output_type(name, t);
          all = all && known;
          if (known) s.output_types.push_back(t);
          types += (types.empty() ? "" : ",") + std::string(known ? to_string(t) : "NOT_FOUND");
        }
        s.output_id = all ? next_recipe++ : 0;
        std::vector<std::uint8_t> reply{s.output_id};
        reply.insert(reply.end(), types.begin(), types.end());
        send(s, type, reply);
        if (!all) s.outputs.clear();
        break;
      }
      case RtdeType::setup_inputs: {
        s.inputs = split_commas(std::string(reinterpret_cast<const char*>(p), n));
        s.input_types.clear();
        std::string types;
        for (const std::string& name : s.inputs) {
          int index = 0;
          std::string t = "NOT_FOUND";
          if (std::sscanf(name.c_str(), "input_double_register_%d", &index) == 1) {
            t = "DOUBLE";
            s.input_types.push_back(RtdeFieldType::double_);
          } else if (std::sscanf(name.c_str(), "input_int_register_%d", &index) == 1) {
            t = "INT32";
            s.input_types.push_back(RtdeFieldType::int32);
          }
          for (const RtdeSession& other : sessions) {
            if (&other != &s &&
                std::find(other.inputs.begin(), other.inputs.end(), name) != other.inputs.end()) {
              t = "IN_USE";
            }
          }
          types += (types.empty() ? "" : ",") + t;
        }
        s.input_id = next_recipe++;
        std::vector<std::uint8_t> reply{s.input_id};
        reply.insert(reply.end(), types.begin(), types.end());
        send(s, type, reply);
        break;
      }
      case RtdeType::start:
        s.started = s.version_ok && !s.outputs.empty();
        send(s, type, {static_cast<std::uint8_t>(s.started ? 1 : 0)});
        break;
      case RtdeType::pause:
        s.started = false;
        send(s, type, {1});
        break;
      case RtdeType::data_package: {
        if (n < 1 || p[0] != s.input_id || s.inputs.empty()) return;
        std::size_t at = 1;
        for (std::size_t i = 0; i < s.inputs.size() && i < s.input_types.size(); ++i) {
          int index = 0;
          if (s.input_types[i] == RtdeFieldType::double_ && at + 8 <= n &&
              std::sscanf(s.inputs[i].c_str(), "input_double_register_%d", &index) == 1) {
            double_registers[index] = get_be_double(p + at);
            at += 8;
          } else if (s.input_types[i] == RtdeFieldType::int32 && at + 4 <= n &&
                     std::sscanf(s.inputs[i].c_str(), "input_int_register_%d", &index) == 1) {
            int_registers[index] = static_cast<std::int32_t>(get_be32(p + at));
            at += 4;
          }
        }
        // A motion command received: a new counter in stream mode (the program's registers),
        // counted as it arrives, whichever control cycle reads it.
        const std::int32_t count = int_registers[program.int_reg];
        if (int_registers[program.int_reg + 1] == static_cast<std::int32_t>(UrServoMode::stream) &&
            count != last_received_count) {
          JointArray q{};
          for (int j = 0; j < 6; ++j)
            q[static_cast<std::size_t>(j)] = double_registers[program.q_reg + j];
          core.on_motion_command(q,
                                 program.t_s * std::max(1, std::abs(count - last_received_count)));
        }
        last_received_count = count;
        break;
      }
      default:
        break;
    }
  }

  void serve_rtde(bool read_inputs) {
    for (RtdeSession& s : sessions) {
      if (!s.client.socket.is_open()) continue;
      if (!read_inputs && s.started) continue;  // a slow reader: nothing is read any more
      if (s.client.buffer.fill(s.client.socket, 0.0) == -1) {
        s.client.socket.close();
        continue;
      }
      RtdePackage package;
      while (true) {
        const RtdeFraming framing =
            next_rtde_package({s.client.buffer.data(), s.client.buffer.size()}, package);
        if (framing == RtdeFraming::incomplete) break;
        if (framing == RtdeFraming::malformed) {
          s.client.socket.close();
          break;
        }
        const std::vector<std::uint8_t> body(package.payload.begin(), package.payload.end());
        const RtdeType type = package.type;
        s.client.buffer.consume(package.size);
        handle(s, type, body.data(), body.size());
      }
    }
    sessions.erase(std::remove_if(sessions.begin(), sessions.end(),
                                  [](const RtdeSession& s) { return !s.client.socket.is_open(); }),
                   sessions.end());
  }

  void serve_script() {
    for (Client& c : script_clients) {
      const long n = c.buffer.fill(c.socket, 0.0);
      if (n != -1) continue;
      // The sender closed: the program is complete.
      const std::string text(reinterpret_cast<const char*>(c.buffer.data()), c.buffer.size());
      c.socket.close();
      start_program(text);
    }
    drop_closed(script_clients);
  }

  void start_program(const std::string& text) {
    {
      std::lock_guard lock(core.mutex);
      ++core.report.programs;
      core.report.commands.push_back("program " + std::to_string(text.size()) + " bytes");
    }
    if (text.find("def settle_servo():") == std::string::npos ||
        text.find("\nend\n") == std::string::npos)
      return;
    if (robot_mode != 7 || (safety_mode != 1 && safety_mode != 2)) return;
    auto constant = [&](const char* name, double fallback) {
      const std::size_t at = text.find(std::string(name) + " = ");
      if (at == std::string::npos) return fallback;
      double v = fallback;
      std::sscanf(text.c_str() + at + std::strlen(name) + 3, "%lf", &v);
      return v;
    };
    program = Program{};
    program.running = true;
    program.t_s = constant("settle_t", 0.002);
    program.watchdog = static_cast<int>(constant("settle_watchdog", 25));
    program.q_reg = static_cast<int>(constant("settle_q_reg", 24));
    program.int_reg = static_cast<int>(constant("settle_int_reg", 24));
    program.q = core.out.q_rad;  // get_actual_joint_positions()
    program.last = int_registers[program.int_reg];
    runtime_state = static_cast<int>(UrRuntimeState::playing);
  }

  void end_program() {
    program.running = false;
    output_int_registers[program.int_reg] = -1;
    runtime_state = static_cast<int>(UrRuntimeState::stopped);
  }

  // One control cycle of the servo program (the loop body of ur_servo_program()).
  void run_program() {
    if (!program.running || runtime_state != static_cast<int>(UrRuntimeState::playing)) return;
    const std::int32_t mode = int_registers[program.int_reg + 1];
    if (mode == static_cast<std::int32_t>(UrServoMode::stop)) {
      core.on_stop();
      end_program();
      return;
    }
    const std::int32_t count = int_registers[program.int_reg];
    if (mode == 1 && count != program.last) {
      for (int j = 0; j < 6; ++j)
        program.q[static_cast<std::size_t>(j)] = double_registers[program.q_reg + j];
      program.idle = 0;
    } else if (mode == 1) {
      {
        std::lock_guard lock(core.mutex);
        ++core.report.stream_gaps;
      }
      if (++program.idle > program.watchdog) {
        end_program();
        return;
      }
    }
    program.last = count;
    output_int_registers[program.int_reg] = count;
    core.target = program.q;  // servoj(q, t = one control cycle)
  }

  void serve_dashboard() {
    for (Client& c : dashboard_clients) {
      if (c.buffer.fill(c.socket, 0.0) == -1) {
        c.socket.close();
        continue;
      }
      while (true) {
        const auto* begin = reinterpret_cast<const char*>(c.buffer.data());
        const void* nl = std::memchr(begin, '\n', c.buffer.size());
        if (nl == nullptr) break;
        const std::size_t length = static_cast<const char*>(nl) - begin + 1;
        const std::string line = trim(std::string_view(begin, length));
        c.buffer.consume(length);
        core.record_command(line);
        std::string answer;
        if (line == "stop") {
          core.on_stop();
          if (program.running) {
            end_program();
            answer = "Stopped\n";
          } else {
            answer = "Failed to execute: stop\n";
          }
        } else if (line == "robotmode") {
          answer = "Robotmode: " + ur_robot_mode_name(robot_mode) + "\n";
        } else if (line == "safetystatus") {
          answer = "Safetystatus: " + ur_safety_mode_name(safety_mode) + "\n";
        } else {
          answer = "could not understand: '" + line + "'\n";
        }
        if (c.socket.send_all(answer.data(), answer.size(), 0.05) != SendResult::ok)
          c.socket.close();
      }
    }
    drop_closed(dashboard_clients);
  }

  void append_output(std::vector<std::uint8_t>& out, const std::string& name, RtdeFieldType type) {
    std::uint8_t b[48]{};
    auto vec = [&](const auto& v) {
      for (std::size_t i = 0; i < v.size(); ++i) put_be_double(b + 8 * i, v[i]);
    };
    int index = 0;
    if (name == "timestamp")
      put_be_double(b, static_cast<double>(cycles) * cycle_s);
    else if (name == "target_q")
      vec(core.target);
    else if (name == "actual_q")
      vec(core.out.q_rad);
    else if (name == "actual_qd")
      vec(core.out.qd_rad_s);
    else if (name == "robot_mode")
      put_be32(b, static_cast<std::uint32_t>(robot_mode));
    else if (name == "safety_mode")
      put_be32(b, static_cast<std::uint32_t>(safety_mode));
    else if (name == "runtime_state")
      put_be32(b, static_cast<std::uint32_t>(runtime_state));
    else if (name == "target_speed_fraction")
      put_be_double(b, options.speed_fraction);
    else if (name == "speed_scaling")
      put_be_double(b, safety_mode == 3 ? 0.0 : 1.0);
    else if (name == "actual_tool_accelerometer")
      vec(core.out.acc_mps2);
    else if (std::sscanf(name.c_str(), "output_int_register_%d", &index) == 1)
      put_be32(b, static_cast<std::uint32_t>(output_int_registers[index]));
    out.insert(out.end(), b, b + rtde_field_size(type));
  }

  void tick() {
    ++cycles;
    if (dropped) return;
    const MockFaults& f = core.faults;
    if (core.due(f.drop_connection_at_s)) {
      core.mark_fault();
      dropped = true;
      sessions.clear();
      script_clients.clear();
      dashboard_clients.clear();
      rtde.close();
      script.close();
      dashboard.close();
      end_program();
      return;
    }
    while (true) {
      Socket s = rtde.accept();
      if (!s.is_open()) break;
      RtdeSession session;
      session.client.socket = std::move(s);
      sessions.push_back(std::move(session));
    }
    accept_all(script, script_clients);
    const std::size_t known = dashboard_clients.size();
    accept_all(dashboard, dashboard_clients);
    if (f.silent) return;
    for (std::size_t i = known; i < dashboard_clients.size(); ++i) {
      const char hello[] = "Connected: Universal Robots Dashboard Server\n";
      dashboard_clients[i].socket.send_all(hello, sizeof hello - 1, 0.05);
    }
    const bool slow = core.due(f.slow_reader_at_s);
    if (slow) core.mark_fault();
    serve_rtde(!slow);
    serve_script();
    serve_dashboard();
    if (core.due(f.protective_stop_at_s) && safety_mode != 3) {
      core.mark_fault();
      safety_mode = 3;
      if (program.running) runtime_state = static_cast<int>(UrRuntimeState::paused);
    }
    run_program();
    core.step_plant(cycle_s, unix_time_s());
    if (core.due(f.stall_feedback_at_s)) {
      core.mark_fault();
      return;
    }
    for (RtdeSession& s : sessions) {
      if (!s.started || s.frequency_hz <= 0.0) continue;
      const auto every = std::max<std::uint64_t>(
          1, static_cast<std::uint64_t>(std::llround(1.0 / (s.frequency_hz * cycle_s))));
      if (cycles % every != 0) continue;
      std::vector<std::uint8_t> payload{s.output_id};
      for (std::size_t i = 0; i < s.outputs.size(); ++i)
        append_output(payload, s.outputs[i], s.output_types[i]);
      if (core.due(f.short_packet_at_s) && !short_sent) {
        core.mark_fault();
        short_sent = true;
        payload.resize(payload.size() / 2);
      }
      std::vector<std::uint8_t> package;
      append_rtde_package(package, RtdeType::data_package, payload);
      if (s.client.socket.send_all(package.data(), package.size(), 0.0) != SendResult::ok)
        s.client.socket.close();
    }
  }
};

UrMock::UrMock(Options options) : impl_(std::make_unique<Impl>(std::move(options))) {}
UrMock::~UrMock() {
  stop();
}
int UrMock::rtde_port() const noexcept {
  return impl_->rtde.port();
}
int UrMock::script_port() const noexcept {
  return impl_->script.port();
}
int UrMock::dashboard_port() const noexcept {
  return impl_->dashboard.port();
}
UrConfig UrMock::client_config() const {
  UrConfig c;
  c.host = impl_->options.host;
  c.series = impl_->options.series;
  c.rtde_port = rtde_port();
  c.script_port = script_port();
  c.dashboard_port = dashboard_port();
  return c;
}
MockReport UrMock::report() const {
  std::lock_guard lock(impl_->core.mutex);
  return impl_->core.report;
}
void UrMock::stop() {
  impl_->thread.stop();
}

}  // namespace settle::robot_io
