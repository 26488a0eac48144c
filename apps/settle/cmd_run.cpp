// settle run: stream a shaped trajectory to a Dobot CR or Universal Robots controller.
// settle record: log a robot's feedback (and align an external accelerometer) for calibration.

#include <cmath>
#include <csignal>
#include <cstdio>
#include <iostream>
#include <memory>
#include <numbers>
#include <optional>

#include <nlohmann/json.hpp>

#include "cli.hpp"
#include "settle/error.hpp"
#include "settle/io.hpp"
#include "settle/model_io.hpp"
#include "settle/robot_io.hpp"
#include "settle/trajectory_io.hpp"
#include "settle/twin.hpp"

namespace settle::cli {
namespace {

namespace rio = settle::robot_io;
constexpr double kDeg = std::numbers::pi / 180.0;

// Ctrl-C: the streaming loop polls this flag every period and stops the motion cleanly.
std::atomic<bool> g_interrupt{false};
extern "C" void on_sigint(int) {
  g_interrupt.store(true);
}

// Installs the SIGINT/SIGTERM handler for the life of a command.
struct InterruptScope {
  struct sigaction old_int {
  }, old_term{};
  InterruptScope() {
    g_interrupt.store(false);
    struct sigaction action {};
    action.sa_handler = on_sigint;
    sigemptyset(&action.sa_mask);
    sigaction(SIGINT, &action, &old_int);
    sigaction(SIGTERM, &action, &old_term);
  }
  ~InterruptScope() {
    sigaction(SIGINT, &old_int, nullptr);
    sigaction(SIGTERM, &old_term, nullptr);
  }
};

// How to reach the controller (shared by run and record).
struct ConnectionArgs {
  std::string vendor;
  std::string host;
  std::string firmware = "v3";
  std::string ur_series = "e";
  std::optional<int> dashboard_port, motion_port, feedback_port, rtde_port, script_port;
  int register_base = -1;
  double rate_hz = 0.0;
  std::optional<double> lookahead, gain;
  double connect_timeout_s = 2.0;
};

void add_connection_options(CLI::App& cmd, ConnectionArgs& a) {
  cmd.add_option("--vendor", a.vendor,
                 "Controller: dobot (CR series, TCP/IP protocol) or ur (RTDE)")
      ->check(CLI::IsMember({"dobot", "ur"}))
      ->required();
  cmd.add_option("--host", a.host, "Controller address (IPv4 or name)")->required();
  cmd.add_option("--firmware", a.firmware,
                 "Dobot firmware: v3 (motion on 30003) or v4 (all on 29999)")
      ->capture_default_str();
  cmd.add_option("--ur-series", a.ur_series, "UR series: e (e-Series, 500 Hz) or cb3 (125 Hz)")
      ->capture_default_str();
  cmd.add_option("--dashboard-port", a.dashboard_port, "Dashboard port (default 29999)");
  cmd.add_option("--motion-port", a.motion_port, "Dobot V3 motion port (default 30003)");
  cmd.add_option("--feedback-port", a.feedback_port, "Dobot feedback port (default 30004)");
  cmd.add_option("--rtde-port", a.rtde_port, "UR RTDE port (default 30004)");
  cmd.add_option("--script-port", a.script_port,
                 "UR port the servo program is sent to (default 30002)");
  cmd.add_option("--rtde-register-base", a.register_base,
                 "UR: first RTDE register of the servo program (-1: 24 on e-Series, 0 on CB3)")
      ->capture_default_str();
  cmd.add_option("--connect-timeout-s", a.connect_timeout_s,
                 "Connection and first-feedback timeout [s]")
      ->capture_default_str();
}

std::unique_ptr<rio::RobotDriver> make_driver(const ConnectionArgs& a, bool monitor_only = false) {
  if (a.vendor == "dobot") {
    rio::DobotConfig c;
    c.monitor_only = monitor_only;
    c.host = a.host;
    c.firmware = rio::parse_dobot_firmware(a.firmware);
    if (a.dashboard_port) c.dashboard_port = *a.dashboard_port;
    if (a.motion_port) c.motion_port = *a.motion_port;
    if (a.feedback_port) c.feedback_port = *a.feedback_port;
    c.command_rate_hz = a.rate_hz;
    if (a.lookahead) c.lookahead = *a.lookahead;
    if (a.gain) c.gain = *a.gain;
    return rio::make_dobot_driver(c);
  }
  rio::UrConfig c;
  c.monitor_only = monitor_only;
  c.host = a.host;
  c.series = rio::parse_ur_series(a.ur_series);
  if (a.rtde_port) c.rtde_port = *a.rtde_port;
  if (a.script_port) c.script_port = *a.script_port;
  if (a.dashboard_port) c.dashboard_port = *a.dashboard_port;
  c.register_base = a.register_base;
  if (a.lookahead) c.lookahead_time_s = *a.lookahead;
  if (a.gain) c.gain = *a.gain;
  if (a.rate_hz > 0.0 && std::abs(a.rate_hz - c.rate_hz()) > 1e-9) {
    throw InvalidArgument("--rate-hz " + format_number(a.rate_hz) + ": a UR " + a.ur_series +
                          " controller is streamed at its control rate, " +
                          format_number(c.rate_hz()) + " Hz");
  }
  return rio::make_ur_driver(c);
}

std::vector<double> parse_deg_list(const std::string& text, const std::string& option) {
  std::vector<double> out;
  std::size_t start = 0;
  while (true) {
    const std::size_t comma = text.find(',', start);
    const std::string part = text.substr(start, comma == std::string::npos ? comma : comma - start);
    char* end = nullptr;
    const double v = std::strtod(part.c_str(), &end);
    if (part.empty() || end != part.c_str() + part.size() || !std::isfinite(v)) {
      throw InvalidArgument(option + " " + text + ": '" + part + "' is not a finite number");
    }
    out.push_back(v * kDeg);
    if (comma == std::string::npos) return out;
    start = comma + 1;
  }
}

struct RunArgs {
  ConnectionArgs connection;
  std::string trajectory;
  std::string to_deg;
  ShaperOptions shaper;
  std::string model;
  std::optional<double> payload_kg;
  std::string robot = "cr16";
  double speed_fraction = 1.0;
  double plan_speed_fraction = 0.5;
  double start_tolerance_deg = 0.1;
  double feedback_timeout_ms = 0.0;
  double settle_s = 1.0;
  bool dry_run = false;
  bool no_realtime = false;
  std::string log;
  Format format = Format::text;
};

// The trajectory to run: the file, or a move from the actual pose planned and shaped now.
rio::SetpointPlan make_plan(const RunArgs& a, const Robot& arm, const rio::JointArray& actual,
                            double rate, std::string& notes) {
  if (!a.trajectory.empty()) {
    bool resampled = false;
    rio::SetpointPlan plan =
        rio::plan_setpoints(read_trajectory_csv(a.trajectory), rate, a.trajectory, &resampled);
    if (resampled) {
      notes += "settle run: " + a.trajectory + " is not sampled at " + format_number(rate) +
               " Hz; its interpolant was resampled to the command rate (shape it with "
               "--sample-rate-hz " +
               format_number(rate) + " to design the shaper on this grid)\n";
    }
    return plan;
  }
  const std::vector<double> to = parse_deg_list(a.to_deg, "--to-deg");
  if (to.size() != rio::kJointCount)
    throw InvalidArgument("--to-deg needs 6 joint angles, got " + std::to_string(to.size()));
  const std::vector<double> from(actual.begin(), actual.end());
  const JointTrajectory move =
      resample(plan_move(from, to, motion_limits(arm, a.plan_speed_fraction)), rate);
  std::optional<Shaper> shaper;
  if (!a.model.empty()) {
    if (!a.payload_kg) throw InvalidArgument("--model needs --payload-kg");
    ShaperOptions options = a.shaper;
    if (options.shaper.empty()) options.shaper = "zvd";
    const PoseModelFile file = read_pose_model(a.model);
    JointPose pose{};
    for (std::size_t j = 0; j < rio::kJointCount; ++j) pose[j] = to[j];
    const ModePrediction p = file.model->predict(pose, *a.payload_kg);
    options.frequency_hz = p.frequency_hz;
    options.damping = format_number(p.damping_ratio);
    options.sample_rate_hz = rate;
    shaper = design(to_design_request(options));
    char line[200];
    std::snprintf(
        line, sizeof line,
        "settle run: predicted %.4f Hz, zeta %.5f at the target; %s on the %.4g Hz grid\n",
        p.frequency_hz, p.damping_ratio, options.shaper.c_str(), rate);
    notes += line;
  } else if (!a.shaper.shaper.empty()) {
    ShaperOptions options = a.shaper;
    options.sample_rate_hz = rate;
    shaper = design(to_design_request(options));
  }
  JointTrajectory commanded = move;
  if (shaper) {
    ShapeOptions o;
    o.sample_rate_hz = rate;
    commanded = shape(move, *shaper, o).trajectory;
  }
  return rio::plan_setpoints(commanded, rate, "the planned move");
}

std::string run_summary(const rio::RunReport& r, const rio::RobotDriver& d, std::size_t log_rows,
                        Format format) {
  const rio::JitterStats& j = r.jitter;
  if (format == Format::json) {
    nlohmann::ordered_json o;
    o["robot"] = std::string(d.name());
    o["command_rate_hz"] = d.command_rate_hz();
    o["dry_run"] = r.dry_run;
    o["completed"] = r.completed;
    o["setpoints"] = r.setpoints_planned;
    o["sent"] = r.setpoints_sent;
    o["stop_ramp_setpoints"] = r.stop_ramp_setpoints;
    o["stop_commands"] = r.stop_commands;
    o["fault"] = {{"kind", std::string(rio::to_string(r.fault.kind))},
                  {"message", std::string(r.fault.message())}};
    o["start_error_deg"] = r.start_error_rad / kDeg;
    o["max_tracking_error_deg"] = r.max_tracking_error_rad / kDeg;
    o["realtime"] = r.realtime;
    o["jitter"] = {{"periods", j.periods},
                   {"p50_ms", 1e3 * j.p50_s},
                   {"p99_ms", 1e3 * j.p99_s},
                   {"max_ms", 1e3 * j.max_s},
                   {"lateness_p99_ms", 1e3 * j.lateness_p99_s},
                   {"lateness_max_ms", 1e3 * j.lateness_max_s},
                   {"missed", j.missed}};
    o["log_rows"] = log_rows;
    return o.dump(2) + "\n";
  }
  char buf[600];
  if (r.dry_run) {
    std::snprintf(buf, sizeof buf,
                  "settle run (%s, dry run): connected, robot ready, %zu setpoints at %.4g Hz "
                  "within the limits, "
                  "start %.4f deg from the actual pose; nothing sent\n",
                  std::string(d.name()).c_str(), r.setpoints_planned, d.command_rate_hz(),
                  r.start_error_rad / kDeg);
    return buf;
  }
  std::snprintf(
      buf, sizeof buf,
      "settle run (%s): %s, %zu of %zu setpoints sent at %.4g Hz%s\n"
      "  sender period jitter: p50 %.3f ms, p99 %.3f ms, max %.3f ms over %zu periods, %zu missed "
      "(%s)\n  tracking: max |target - actual| %.4f deg; feedback log: %zu rows\n",
      std::string(d.name()).c_str(), r.completed ? "completed" : "STOPPED", r.setpoints_sent,
      r.setpoints_planned, d.command_rate_hz(),
      r.stop_ramp_setpoints
          ? (", then " + std::to_string(r.stop_ramp_setpoints) + " to decelerate").c_str()
          : "",
      1e3 * j.p50_s, 1e3 * j.p99_s, 1e3 * j.max_s, j.periods, j.missed,
      r.realtime ? "SCHED_FIFO" : "normal scheduling", r.max_tracking_error_rad / kDeg, log_rows);
  return buf;
}

void write_log(const std::string& path, const rio::FeedbackLog& log) {
  if (path.empty() || log.samples().empty()) return;
  const CsvTable t = rio::feedback_log_table(log.samples());
  write_output(path, format_csv(t.columns, t.data));
}

struct RecordArgs {
  ConnectionArgs connection;
  double duration_s = 0.0;
  std::string output;
  std::string from_log;
  std::string accel;
  std::string accel_time_column = "unix_time_s";
  std::string accel_columns = "acc_x,acc_y,acc_z";
  double accel_offset_s = 0.0;
  std::string accel_clock = "unix";
  double feedback_timeout_ms = 1000.0;
};

std::string align(const RecordArgs& a, const CsvTable& log) {
  rio::AccelAlignment alignment;
  alignment.time_column = a.accel_time_column;
  alignment.offset_s = a.accel_offset_s;
  alignment.log_clock = a.accel_clock == "log";
  std::vector<std::string> axes;
  std::size_t start = 0;
  while (true) {
    const std::size_t comma = a.accel_columns.find(',', start);
    axes.push_back(
        a.accel_columns.substr(start, comma == std::string::npos ? comma : comma - start));
    if (comma == std::string::npos) break;
    start = comma + 1;
  }
  if (axes.size() != 3)
    throw InvalidArgument("--accel-columns needs three names X,Y,Z, got '" + a.accel_columns + "'");
  for (std::size_t i = 0; i < 3; ++i) alignment.axes[i] = axes[i];
  const CsvTable aligned = rio::align_accelerometer(log, read_csv(a.accel), alignment);
  return format_csv(aligned.columns, aligned.data);
}

}  // namespace

void register_run(CLI::App& app) {
  auto a = std::make_shared<RunArgs>();
  auto* cmd = app.add_subcommand(
      "run",
      "Stream a trajectory to a robot: connect, read the actual pose, refuse unless the "
      "trajectory\n"
      "starts there (--start-tolerance-deg) and every setpoint is within the robot description's\n"
      "position, speed and acceleration limits, then send one setpoint per command period at\n"
      "absolute deadlines, logging the feedback. Stops cleanly on Ctrl-C, a lost connection, a\n"
      "feedback timeout, a robot error or a protective stop. docs/robots.md is the guide.\n"
      "Exit codes: 0 done, 2 bad usage, 3 bad input (trajectory outside the limits or away from\n"
      "the actual pose), 5 robot fault before any motion, 6 motion started and was stopped.");
  add_connection_options(*cmd, a->connection);
  cmd->add_option("trajectory", a->trajectory,
                  "Trajectory CSV (time_s + 6 joints [rad], e.g. settle shape's output)");
  cmd->add_option(
      "--to-deg", a->to_deg,
      "Instead of a file: plan a move from the actual pose to J1..J6 [deg], shaped by --shaper "
      "options or --model");
  add_shaper_options(*cmd, a->shaper, /*required_shaper=*/false);
  cmd->add_option("--model", a->model,
                  "Pose model JSON for --to-deg: shaper for the mode predicted at the target");
  add_payload_option(*cmd, a->payload_kg, "for --model");
  cmd->add_option("--plan-speed-fraction", a->plan_speed_fraction,
                  "--to-deg: fraction of each motor's speed the planned move uses")
      ->capture_default_str();
  add_robot_option(*cmd, a->robot, "every setpoint is checked against its limits")
      ->capture_default_str();
  cmd->add_option("--rate-hz", a->connection.rate_hz,
                  "Command rate [Hz] (default: Dobot v3 33.3, v4 125; UR 500 e-Series, 125 CB3)");
  cmd->add_option("--lookahead", a->connection.lookahead,
                  "ServoJ lookahead (Dobot, [20, 100], default 50) / servoj lookahead_time [s] "
                  "(UR, [0.03, 0.2], "
                  "default 0.1)");
  cmd->add_option("--gain", a->connection.gain,
                  "ServoJ gain (Dobot [200, 1000], default 500; UR [100, 2000], default 300)");
  cmd->add_option("--start-tolerance-deg", a->start_tolerance_deg,
                  "Largest distance of the first setpoint from the actual pose, per joint [deg]")
      ->capture_default_str();
  cmd->add_option(
         "--feedback-timeout-ms", a->feedback_timeout_ms,
         "Stop when no feedback arrives for this long [ms] (0: 12 feedback periods, >= 50 ms)")
      ->capture_default_str();
  cmd->add_option("--settle-s", a->settle_s,
                  "Hold the final setpoint and keep logging this long [s]")
      ->capture_default_str();
  cmd->add_flag("--dry-run", a->dry_run, "Connect, read the pose, run every check; send no motion");
  cmd->add_flag("--no-realtime", a->no_realtime,
                "Do not ask for SCHED_FIFO scheduling of the sender");
  cmd->add_option("--log", a->log, "Feedback log CSV (the format settle calibrate --log reads)");
  add_format_option(*cmd, a->format);
  cmd->callback([a] {
    if (a->trajectory.empty() == a->to_deg.empty()) {
      throw InvalidArgument("settle run needs a trajectory CSV or --to-deg (one of them)");
    }
    if (!a->trajectory.empty() && (!a->model.empty() || !a->shaper.shaper.empty())) {
      throw InvalidArgument(
          "--shaper and --model apply to --to-deg; shape a file with settle shape first");
    }
    if (!(a->start_tolerance_deg >= 0.0))
      throw InvalidArgument("--start-tolerance-deg must be >= 0");
    const RobotDescription description = read_robot_description(a->robot);
    if (description.motors.size() != rio::kJointCount) {
      throw InvalidArgument("--robot " + a->robot + " has " +
                            std::to_string(description.motors.size()) +
                            " motors; settle run drives six-axis arms");
    }
    const Robot arm(description, default_payload(description, a->payload_kg.value_or(0.0)));
    std::unique_ptr<rio::RobotDriver> driver = make_driver(a->connection);
    InterruptScope interrupt;
    driver->connect(a->connection.connect_timeout_s);
    driver->poll(0.05, nullptr);
    std::string notes;
    const rio::SetpointPlan plan =
        make_plan(*a, arm, driver->state().actual_q_rad, driver->command_rate_hz(), notes);
    std::cerr << notes;
    rio::RunOptions options;
    options.limits = motion_limits(arm, 1.0);
    options.start_tolerance_rad = a->start_tolerance_deg * kDeg;
    options.feedback_timeout_s = 1e-3 * a->feedback_timeout_ms;
    options.settle_s = a->settle_s;
    options.dry_run = a->dry_run;
    options.interrupt = &g_interrupt;
    options.realtime = !a->no_realtime;
    options.source = a->trajectory.empty() ? "the planned move" : a->trajectory;
    const double seconds = plan.duration_s() + a->settle_s + 2.0;
    rio::FeedbackLog log(static_cast<std::size_t>(seconds / driver->feedback_period_s() * 1.5) +
                         1024);
    const rio::RunReport report = rio::run_motion(*driver, plan, options, &log);
    driver->close();
    write_log(a->log, log);
    std::cout << run_summary(report, *driver, log.samples().size(), a->format);
    if (!report.completed) {
      throw rio::RobotError(report.fault.kind,
                            "motion stopped after " + std::to_string(report.setpoints_sent) +
                                " of " + std::to_string(report.setpoints_planned) +
                                " setpoints: " + std::string(report.fault.message()) +
                                (report.stop_commands ? " (stop command sent)" : ""),
                            true);
    }
  });
}

void register_record(CLI::App& app) {
  auto a = std::make_shared<RecordArgs>();
  auto* cmd = app.add_subcommand(
      "record",
      "Log a robot's feedback (joint targets, measured joints, the tool accelerometer) as the CSV\n"
      "settle calibrate --log reads, while another program (settle run, the pendant) moves it;\n"
      "until --duration-s or Ctrl-C. With --accel, an external accelerometer's CSV is aligned to\n"
      "the log by time (one row per accelerometer sample). --from-log aligns an existing log\n"
      "without connecting. Exit codes: 0 ok, 2 bad usage, 3 bad input, 5 robot fault.");
  add_connection_options(*cmd, a->connection);
  cmd->get_option("--vendor")->required(false);
  cmd->get_option("--host")->required(false);
  cmd->add_option("--duration-s", a->duration_s, "Stop after this long [s] (0: until Ctrl-C)")
      ->capture_default_str();
  cmd->add_option("-o,--output", a->output, "Log CSV (default: stdout)");
  cmd->add_option("--from-log", a->from_log,
                  "Align --accel to this recorded log instead of recording");
  cmd->add_option("--accel", a->accel,
                  "External accelerometer CSV: a time column and three axis columns");
  cmd->add_option("--accel-time-column", a->accel_time_column, "Its time column [s]")
      ->capture_default_str();
  cmd->add_option("--accel-columns", a->accel_columns, "Its axis columns X,Y,Z")
      ->capture_default_str();
  cmd->add_option("--accel-offset-s", a->accel_offset_s, "Added to its times [s]")
      ->capture_default_str();
  cmd->add_option(
         "--accel-clock", a->accel_clock,
         "Its clock: unix (Unix time, matched to the log's unix_time_s) or log (the log's time_s)")
      ->check(CLI::IsMember({"unix", "log"}))
      ->capture_default_str();
  cmd->add_option("--feedback-timeout-ms", a->feedback_timeout_ms,
                  "Fail when no feedback arrives for this long [ms]")
      ->capture_default_str();
  cmd->callback([a] {
    if (!a->from_log.empty()) {
      if (a->accel.empty()) throw InvalidArgument("--from-log needs --accel (the record to align)");
      write_output(a->output, align(*a, read_csv(a->from_log)));
      return;
    }
    if (a->connection.vendor.empty() || a->connection.host.empty()) {
      throw InvalidArgument("settle record needs --vendor and --host (or --from-log)");
    }
    if (!(a->duration_s >= 0.0)) throw InvalidArgument("--duration-s must be >= 0");
    std::unique_ptr<rio::RobotDriver> driver = make_driver(a->connection, /*monitor_only=*/true);
    InterruptScope interrupt;
    driver->connect(a->connection.connect_timeout_s);
    rio::FeedbackLog log(
        a->duration_s > 0
            ? static_cast<std::size_t>(a->duration_s / driver->feedback_period_s() * 1.2) + 64
            : 1 << 16);
    const rio::Fault fault = rio::record_feedback(*driver, a->duration_s, &g_interrupt,
                                                  1e-3 * a->feedback_timeout_ms, &log);
    driver->close();
    const CsvTable table = rio::feedback_log_table(log.samples());
    write_output(a->output,
                 a->accel.empty() ? format_csv(table.columns, table.data) : align(*a, table));
    std::fprintf(stderr, "settle record (%s): %zu feedback samples over %.2f s\n",
                 std::string(driver->name()).c_str(), log.samples().size(), table.data[0].back());
    if (fault.is_set())
      throw rio::RobotError(fault.kind, "recording ended: " + std::string(fault.message()));
  });
}

}  // namespace settle::cli
