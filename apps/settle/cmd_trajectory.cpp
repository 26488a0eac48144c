// settle trajectory: plan a rest-to-rest move or a path with stops.

#include <charconv>
#include <cmath>
#include <memory>
#include <numbers>

#include "cli.hpp"
#include "settle/error.hpp"
#include "settle/io.hpp"
#include "settle/robot.hpp"
#include "trajectory_output.hpp"

namespace settle::cli {
namespace {

constexpr double kDeg = std::numbers::pi / 180.0;
// Command rates of real controllers lie well inside: ServoJ 33 Hz … EtherCAT 8 kHz.
constexpr double kMinRateHz = 1.0;
constexpr double kMaxRateHz = 100000.0;

struct TrajectoryArgs {
  std::string from_deg, to_deg;
  std::vector<std::string> via_deg;
  double dwell_s = 0.5;
  std::string profile = "scurve";
  std::string robot = "cr16";
  std::string max_velocity_deg_s, max_acceleration_deg_s2, max_jerk_deg_s3;
  std::string joint_names;
  double sample_rate_hz = 1000.0;
  std::string output;
  TrajectoryFormat format = TrajectoryFormat::csv;
  std::string program;
};

std::vector<std::string> split(const std::string& text) {
  std::vector<std::string> parts;
  std::size_t start = 0;
  while (true) {
    const std::size_t comma = text.find(',', start);
    parts.push_back(text.substr(start, comma == std::string::npos ? comma : comma - start));
    if (comma == std::string::npos) return parts;
    start = comma + 1;
  }
}

// "a,b,c" in degrees → radians; every entry a finite number.
std::vector<double> parse_degrees(const std::string& text, const std::string& option) {
  std::vector<double> out;
  for (const std::string& part : split(text)) {
    double v = 0.0;
    const auto [ptr, ec] = std::from_chars(part.data(), part.data() + part.size(), v);
    if (part.empty() || ec != std::errc() || ptr != part.data() + part.size() ||
        !std::isfinite(v)) {
      throw InvalidArgument(option + " " + text + ": '" + part +
                            "' is not a finite number (give one comma-separated value per joint)");
    }
    out.push_back(v * kDeg);
  }
  return out;
}

// One value for every joint, or one per joint.
void apply_limit(const std::string& text, const std::string& option, std::size_t joints,
                 std::vector<double>& limit) {
  if (text.empty()) return;
  std::vector<double> v = parse_degrees(text, option);
  if (v.size() == 1) v.assign(joints, v.front());
  if (v.size() != joints) {
    throw InvalidArgument(option + " has " + std::to_string(v.size()) + " values for " +
                          std::to_string(joints) + " joints: give one, or one per joint");
  }
  limit = v;
}

}  // namespace

void register_trajectory(CLI::App& app) {
  auto a = std::make_shared<TrajectoryArgs>();
  auto* cmd = app.add_subcommand(
      "trajectory",
      "Plan a rest-to-rest joint move (or a path with stops) and write it at a command rate.\n"
      "All joints follow one profile, a straight line in joint space, as fast as the per-joint\n"
      "limits allow. Multi-point form: repeat --via-deg for each intermediate stop, in order;\n"
      "the path rests --dwell-s at every one. The limits are the --robot's: each motor's speed\n"
      "(cr16, the default, 6 joints: 120 deg/s J1, J2 and 180 deg/s J3-J6), full speed in\n"
      "0.25 s, full acceleration in 0.05 s, positions within its joint ranges (cr16: +-360 deg,\n"
      "J3 +-160 deg); --max-velocity-deg-s and the like replace them.\n"
      "Example: settle trajectory --from-deg 0,0,0,0,0,0 --via-deg 30,10,0,0,0,0 --to-deg "
      "60,20,-30,0,0,0 -o path.csv");
  cmd->add_option("--from-deg", a->from_deg, "Start pose J1,J2,…,JN [deg]")->required();
  cmd->add_option("--to-deg", a->to_deg, "End pose J1,J2,…,JN [deg] (required without --program)");
  cmd->add_option(
      "--program", a->program,
      "A calibration program (settle calibrate --list-poses): from --from-deg through "
      "every row's pre-pose pre_q1_deg..pre_q6_deg (passed without resting) to its pose "
      "q1_deg..q6_deg (resting --dwell-s), ending at the last pose");
  cmd->add_option("--via-deg", a->via_deg,
                  "An intermediate stop J1,…,JN [deg]; repeat for several, in order");
  cmd->add_option("--dwell-s", a->dwell_s, "Rest at each intermediate stop [s]")
      ->capture_default_str();
  cmd->add_option("--profile", a->profile, "Velocity profile: trapezoid or scurve (jerk-limited)")
      ->capture_default_str();
  add_robot_option(*cmd, a->robot,
                   "the plan keeps its motion limits (poses of another joint count need "
                   "--max-velocity-deg-s and the like)")
      ->capture_default_str();
  cmd->add_option("--max-velocity-deg-s", a->max_velocity_deg_s,
                  "Speed limit [deg/s]: one value, or one per joint");
  cmd->add_option("--max-acceleration-deg-s2", a->max_acceleration_deg_s2,
                  "Acceleration limit [deg/s^2]: one value, or one per joint");
  cmd->add_option("--max-jerk-deg-s3", a->max_jerk_deg_s3,
                  "Jerk limit [deg/s^3] (scurve): one value, or one per joint");
  cmd->add_option("--joint-names", a->joint_names, "Column names J1,…,JN (default J1 … JN)");
  cmd->add_option("--sample-rate-hz", a->sample_rate_hz,
                  "Command rate of the output [Hz], 1 to 100000")
      ->capture_default_str();
  cmd->add_option("-o,--output", a->output, "Output file (default: stdout)");
  add_trajectory_format_option(*cmd, a->format);
  cmd->callback([a, cmd] {
    PathRequest r;
    r.profile = parse_profile(a->profile);
    if (r.profile == Profile::trapezoid && !a->max_jerk_deg_s3.empty()) {
      throw InvalidArgument(
          "--max-jerk-deg-s3 applies to --profile scurve; a trapezoid has no "
          "jerk limit");
    }
    if (a->via_deg.empty() && a->program.empty() && cmd->count("--dwell-s") > 0) {
      throw InvalidArgument(
          "--dwell-s is the rest at each --via-deg stop or --program pose; there is none");
    }
    if (!std::isfinite(a->sample_rate_hz) || a->sample_rate_hz < kMinRateHz ||
        a->sample_rate_hz > kMaxRateHz) {
      throw InvalidArgument("--sample-rate-hz " + format_number(a->sample_rate_hz) +
                            " must be in [" + format_number(kMinRateHz) + ", " +
                            format_number(kMaxRateHz) + "] Hz (a robot's command rate)");
    }
    r.waypoints_rad.push_back(parse_degrees(a->from_deg, "--from-deg"));
    for (const std::string& via : a->via_deg)
      r.waypoints_rad.push_back(parse_degrees(via, "--via-deg"));
    const std::size_t n = r.waypoints_rad.front().size();
    r.dwell_s = a->dwell_s;
    if (!a->program.empty()) {
      if (!a->to_deg.empty() || !a->via_deg.empty()) {
        throw InvalidArgument("--program gives the waypoints; drop --to-deg and --via-deg");
      }
      // Each row: its pre-pose (when the program has one and it differs), then its pose.
      const CsvTable table = read_csv(a->program);
      const bool has_pre = table.has("pre_q1_deg");
      std::vector<double> dwells;
      for (std::size_t row = 0; row < table.rows(); ++row) {
        std::vector<double> pose, pre;
        for (std::size_t j = 0; j < n; ++j) {
          pose.push_back(table.column("q" + std::to_string(j + 1) + "_deg")[row] * kDeg);
          if (has_pre)
            pre.push_back(table.column("pre_q" + std::to_string(j + 1) + "_deg")[row] * kDeg);
        }
        if (has_pre && pre != pose) {
          r.waypoints_rad.push_back(pre);
          dwells.push_back(0.0);
        }
        r.waypoints_rad.push_back(pose);
        dwells.push_back(a->dwell_s);
      }
      dwells.pop_back();  // the last pose ends the path
      r.dwells_s = dwells;
    } else {
      if (a->to_deg.empty())
        throw InvalidArgument("settle trajectory needs --to-deg (or --program)");
      r.waypoints_rad.push_back(parse_degrees(a->to_deg, "--to-deg"));
    }
    const Robot robot = load_robot(a->robot, 0.0);
    if (n == robot.motor_count()) {
      r.limits = motion_limits(robot);
    } else {
      if (cmd->count("--robot") > 0) {
        throw InvalidArgument("the poses have " + std::to_string(n) + " joints; --robot " +
                              a->robot + " has " + std::to_string(robot.motor_count()));
      }
      // Without --robot the robot is the default, the CR16.
      if (a->max_velocity_deg_s.empty() || a->max_acceleration_deg_s2.empty() ||
          (r.profile == Profile::scurve && a->max_jerk_deg_s3.empty())) {
        throw InvalidArgument("the default limits are the CR16's six joints; for " +
                              std::to_string(n) +
                              " joints give --max-velocity-deg-s, --max-acceleration-deg-s2" +
                              (r.profile == Profile::scurve ? " and --max-jerk-deg-s3" : ""));
      }
    }
    apply_limit(a->max_velocity_deg_s, "--max-velocity-deg-s", n, r.limits.velocity_rad_s);
    apply_limit(a->max_acceleration_deg_s2, "--max-acceleration-deg-s2", n,
                r.limits.acceleration_rad_s2);
    apply_limit(a->max_jerk_deg_s3, "--max-jerk-deg-s3", n, r.limits.jerk_rad_s3);
    if (!a->joint_names.empty()) r.joint_names = split(a->joint_names);
    const PlannedPath path = plan_path(r);
    write_output(a->output,
                 format_trajectory(resample(path.trajectory, a->sample_rate_hz), a->format));
  });
}

}  // namespace settle::cli
