// settle simulate: run a joint trajectory through the digital twin and log what the sensors see.

#include <memory>

#include "cli.hpp"
#include "settle/error.hpp"
#include "settle/io.hpp"
#include "settle/trajectory_io.hpp"
#include "settle/twin.hpp"

namespace settle::cli {
namespace {

struct SimulateArgs {
  std::string robot;
  double payload_kg = 0.0;
  std::string trajectory;
  std::string output;
  TwinConfig config;
  std::string interpolation = "linear";
  double settle_s = 2.0;
};

}  // namespace

void register_simulate(CLI::App& app) {
  auto args = std::make_shared<SimulateArgs>();
  auto* cmd = app.add_subcommand(
      "simulate",
      "Run a joint trajectory through the digital twin; log commands, encoders and the TCP "
      "accelerometer as CSV");
  add_robot_option(*cmd, args->robot, "")->required();
  add_payload_option(*cmd, args->payload_kg, "")->capture_default_str();
  cmd->add_option("--trajectory", args->trajectory,
                  "Trajectory CSV: header time_s,<joint>,... (one column per motor), radians; "
                  "sampled at the command rate through its quintic interpolant")
      ->required();
  cmd->add_option("-o,--output", args->output,
                  "Log CSV: time_s, <joint>_cmd..., <joint>... [rad], acc_x, acc_y, acc_z "
                  "[m/s^2] (default: stdout)");
  cmd->add_option("--accel-rate-hz", args->config.accelerometer.sample_rate_hz,
                  "Accelerometer sample rate [Hz] (also the log's row rate)")
      ->capture_default_str();
  cmd->add_option("--command-rate-hz", args->config.command_rate_hz,
                  "Controller setpoint rate [Hz]: 33 (ServoJ), 125, 500, 1000")
      ->capture_default_str();
  cmd->add_option("--interpolation", args->interpolation,
                  "Between setpoints: linear (ServoJ-like) or hold")
      ->check(CLI::IsMember({"linear", "hold"}))
      ->capture_default_str();
  cmd->add_option("--servo-bandwidth-hz", args->config.servo_bandwidth_hz,
                  "Bandwidth of the motor position servo [Hz]; 0 = ideal")
      ->capture_default_str();
  cmd->add_option("--seed", args->config.seed, "Seed of the accelerometer noise")
      ->check(non_negative_count())
      ->capture_default_str();
  cmd->add_option("--settle-s", args->settle_s,
                  "Seconds simulated after the last trajectory sample (the free decay)")
      ->capture_default_str();
  cmd->callback([args] {
    args->config.interpolation =
        args->interpolation == "hold" ? CommandInterpolation::hold : CommandInterpolation::linear;
    const Robot robot = load_robot(args->robot, args->payload_kg);
    const JointTrajectory trajectory = read_trajectory_csv(args->trajectory);
    const SimulationLog log =
        simulate(robot, args->config, trajectory, args->settle_s, args->trajectory);
    const std::vector<std::string>& names = trajectory.joint_names;

    std::vector<std::string> columns{"time_s"};
    std::vector<std::vector<double>> data{log.time_s};
    for (std::size_t j = 0; j < names.size(); ++j) {
      columns.push_back(names[j] + "_cmd");
      data.push_back(log.command_rad[j]);
    }
    for (std::size_t j = 0; j < names.size(); ++j) {
      columns.push_back(names[j]);
      data.push_back(log.encoder_rad[j]);
    }
    for (std::size_t a = 0; a < 3; ++a) {
      columns.push_back(std::string("acc_") + "xyz"[a]);
      data.push_back(log.acc_mps2[a]);
    }
    write_output(args->output, format_csv(columns, data));
  });
}

}  // namespace settle::cli
