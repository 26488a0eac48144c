// settle modes: the modal analysis of a robot description at a rest pose.

#include <cstdio>
#include <memory>
#include <nlohmann/json.hpp>
#include <numbers>

#include "cli.hpp"
#include "settle/error.hpp"
#include "settle/robot.hpp"

namespace settle::cli {
namespace {

constexpr double kDeg = std::numbers::pi / 180.0;

struct ModesArgs {
  std::string robot;
  double payload_kg = 0.0;
  std::vector<double> pose_deg;
  Format format = Format::text;
};

std::string modes_json(const Robot& robot, const ModalAnalysis& a) {
  nlohmann::ordered_json j;
  j["robot"] = robot.description().name;
  j["payload_kg"] = robot.payload().mass_kg;
  j["pose_deg"] = nlohmann::ordered_json::array();
  for (double q : a.rest.pose_rad) j["pose_deg"].push_back(q / kDeg);
  j["link_deg"] = nlohmann::ordered_json::array();
  for (double q : a.rest.link_rad) j["link_deg"].push_back(q / kDeg);
  j["modes"] = nlohmann::ordered_json::array();
  for (const ElasticMode& m : a.modes) {
    j["modes"].push_back({{"frequency_hz", m.frequency_hz},
                          {"omega_rad_s", m.omega_rad_s()},
                          {"damping_ratio", m.damping_ratio},
                          {"tcp_direction", m.tcp_direction},
                          {"joint_shape", m.joint_shape}});
  }
  return j.dump(2) + "\n";
}

std::string modes_text(const Robot& robot, const ModalAnalysis& a) {
  char line[160];
  std::string out =
      "robot    " + robot.description().name + ": " + robot.description().title + "\n";
  std::snprintf(line, sizeof line, "payload  %.3f kg\npose     ", robot.payload().mass_kg);
  out += line;
  for (std::size_t i = 0; i < a.rest.pose_rad.size(); ++i) {
    std::snprintf(line, sizeof line, "%s%.3f", i ? ", " : "", a.rest.pose_rad[i] / kDeg);
    out += line;
  }
  out +=
      " deg (commanded)\n\n  #     f [Hz]  omega [rad/s]      zeta   TCP direction (world x, y, "
      "z)\n";
  for (std::size_t k = 0; k < a.modes.size(); ++k) {
    const ElasticMode& m = a.modes[k];
    std::snprintf(line, sizeof line, "%3zu  %9.4f  %13.3f  %8.5f   (%+.3f, %+.3f, %+.3f)\n", k + 1,
                  m.frequency_hz, m.omega_rad_s(), m.damping_ratio, m.tcp_direction[0],
                  m.tcp_direction[1], m.tcp_direction[2]);
    out += line;
  }
  return out;
}

}  // namespace

void register_modes(CLI::App& app) {
  auto args = std::make_shared<ModesArgs>();
  auto* cmd = app.add_subcommand(
      "modes", "Vibration modes of a robot's elastic model at a rest pose (the twin's truth)");
  add_robot_option(*cmd, args->robot, "")->required();
  add_payload_option(*cmd, args->payload_kg, "")->capture_default_str();
  add_pose_option(*cmd, args->pose_deg, "default: the description's home pose")
      ->allow_extra_args(false);
  add_format_option(*cmd, args->format);
  cmd->callback([args] {
    const Robot robot = load_robot(args->robot, args->payload_kg);
    std::vector<double> pose = robot.description().home_rad;
    if (!args->pose_deg.empty()) {
      pose.clear();
      for (double deg : args->pose_deg) pose.push_back(deg * kDeg);
    }
    robot.check_pose(pose, "--pose-deg");
    const ModalAnalysis a = robot.modes(pose);
    write_output("", args->format == Format::json ? modes_json(robot, a) : modes_text(robot, a));
  });
}

}  // namespace settle::cli
