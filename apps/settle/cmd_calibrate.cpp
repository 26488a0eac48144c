// settle calibrate: the calibration dataset of the pose model, from the twin or a recorded log.

#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <initializer_list>
#include <iostream>
#include <memory>
#include <numbers>

#include "cli.hpp"
#include "settle/calibration.hpp"
#include "settle/error.hpp"
#include "settle/io.hpp"

namespace settle::cli {
namespace {

constexpr double kDeg = std::numbers::pi / 180.0;

struct CalibrateArgs {
  std::string robot = "cr16";
  std::string log;
  std::string nominal;
  std::vector<double> payloads_kg;
  std::string grid = "paper";
  unsigned threads = 0;
  std::uint64_t seed = 1;
  double command_rate_hz = 1000.0;
  double accel_rate_hz = 26667.0;
  double settle_s = 1.5;
  double excitation_deg = 10.0;
  bool list_poses = false;
  std::string poses;
  std::string output;
};

std::string summary(const CalibrationReport& r, double seconds) {
  char line[200];
  std::snprintf(
      line, sizeof line, "settle calibrate: %zu stops, %zu identified, %zu failed (%.1f s)\n",
      r.dataset.samples.size(), r.dataset.identified_count(), r.dataset.failed_count(), seconds);
  std::string out = line;
  for (const auto& [reason, count] : r.failure_counts()) {
    std::snprintf(line, sizeof line, "  failed: %zu x %s\n", count, reason.c_str());
    out += line;
  }
  return out;
}

// A one-line bar, redrawn in place; only on a terminal so logs and pipes stay clean.
void draw_progress(std::size_t done, std::size_t total) {
  const int width = 40;
  const int filled = total ? static_cast<int>(width * done / total) : width;
  std::fprintf(stderr, "\r[%.*s%*s] %zu/%zu stops", filled,
               "########################################", width - filled, "", done, total);
  if (done == total) std::fputc('\n', stderr);
  std::fflush(stderr);
}

}  // namespace

void register_calibrate(CLI::App& app) {
  auto a = std::make_shared<CalibrateArgs>();
  auto* cmd = app.add_subcommand(
      "calibrate",
      "Build the pose model's calibration dataset: run a grid of rest poses on the twin as long\n"
      "motions with a stop at each pose (or read a recorded log with --log), find every stop,\n"
      "identify its free decay and write one row per stop (failed stops included, with\n"
      "identified = 0). The summary (stops, identified, failed by reason) goes to stderr.");
  cmd->add_option("--robot", a->robot, "Robot description (name or JSON path)")
      ->capture_default_str();
  cmd->add_option("--nominal", a->nominal,
                  "Description the plan is computed from (excitation strokes, limits), as on a "
                  "real arm: the nominal one you have, not the simulated twin's (default: "
                  "--robot)");
  cmd->add_option("--log", a->log,
                  "Recorded log CSV instead of the twin: time_s, q1_cmd..q6_cmd (or q1..q6 or "
                  "J1_cmd..J6_cmd) [rad], acc_x, acc_y, acc_z");
  cmd->add_option("--payload-kg", a->payloads_kg, "Payloads [kg], comma-separated (one with --log)")
      ->delimiter(',')
      ->required();
  cmd->add_option("--grid", a->grid, "Pose grid: paper (~2500 poses) or coarse (~160)")
      ->capture_default_str();
  cmd->add_option("--threads", a->threads, "Worker threads (0: all cores)")
      ->capture_default_str()
      ->check(non_negative_count());
  cmd->add_option("--seed", a->seed, "Seed of the accelerometer noise")
      ->capture_default_str()
      ->check(non_negative_count());
  cmd->add_option("--command-rate-hz", a->command_rate_hz, "Controller setpoint rate [Hz]")
      ->capture_default_str();
  cmd->add_option("--accel-rate-hz", a->accel_rate_hz, "Accelerometer sample rate [Hz]")
      ->capture_default_str();
  cmd->add_option("--settle-s", a->settle_s, "Rest after each stop [s]")->capture_default_str();
  cmd->add_option("--excitation-deg", a->excitation_deg,
                  "Approach each pose from one offset by this on axes 1-3 [deg] (0: none)")
      ->capture_default_str();
  cmd->add_flag("--list-poses", a->list_poses,
                "Write the planned grid instead of running it: q1_deg..q6_deg and the excitation "
                "pre-pose pre_q1_deg..pre_q6_deg each is approached from (the program for a real "
                "arm; record it and read it back with --log)");
  cmd->add_option("--poses", a->poses,
                  "Run these poses (CSV q1_deg..q6_deg, as --list-poses writes) instead of the "
                  "grid");
  cmd->add_option("-o,--output", a->output, "Dataset CSV (default: stdout)");
  cmd->callback([a, cmd] {
    const auto t0 = std::chrono::steady_clock::now();
    // Options of the twin run have no effect on a recorded log, nor the run's on a listing.
    auto refuse = [&](std::initializer_list<const char*> options, const std::string& why) {
      for (const char* o : options) {
        if (cmd->count(o) > 0) throw InvalidArgument(std::string(o) + " " + why);
      }
    };
    if (!a->log.empty()) {
      refuse({"--robot", "--nominal", "--grid", "--threads", "--seed", "--command-rate-hz",
              "--accel-rate-hz", "--settle-s", "--excitation-deg", "--list-poses", "--poses"},
             "applies to a run on the twin, not to a recorded --log");
    } else if (a->list_poses) {
      refuse({"--threads", "--seed", "--command-rate-hz", "--accel-rate-hz", "--settle-s"},
             "applies to a run on the twin; --list-poses only lists the poses");
      refuse({"--nominal"},
             "is the plan of a run on the twin; --list-poses plans from --robot (give the "
             "nominal description as --robot)");
    }
    CalibrationReport report;
    if (!a->log.empty()) {
      if (a->payloads_kg.size() != 1) {
        throw InvalidArgument("--log takes one --payload-kg, got " +
                              std::to_string(a->payloads_kg.size()));
      }
      report = calibration_report_from_log(read_csv(a->log), a->payloads_kg.front());
    } else {
      const RobotDescription robot = read_robot_description(a->robot);
      CalibrationOptions options;
      options.grid = parse_calibration_grid(a->grid);
      std::vector<std::vector<double>> poses;
      if (a->poses.empty()) {
        poses = plan_calibration_poses(robot, options.grid);
      } else {
        const CsvTable table = read_csv(a->poses);
        for (std::size_t r = 0; r < table.rows(); ++r) poses.emplace_back();
        for (std::size_t j = 0; j < robot.motors.size(); ++j) {
          const auto& column = table.column("q" + std::to_string(j + 1) + "_deg");
          for (std::size_t r = 0; r < table.rows(); ++r) poses[r].push_back(column[r] * kDeg);
        }
      }
      if (a->list_poses) {
        // The program to run on a real arm: each pose and the excitation pre-pose it is
        // approached from (passed without resting; rest --settle-s at the pose), as the twin
        // runs it, for the first payload given (the stroke aims at that payload's first mode).
        const double payload = a->payloads_kg.empty() ? 0.0 : a->payloads_kg.front();
        const Robot arm(robot, default_payload(robot, payload));
        const std::size_t n = robot.motors.size();
        std::vector<std::string> columns;
        std::vector<std::vector<double>> data(2 * n);
        // Degrees rounded to 1e-9 so grid angles print as 30, not 29.999999999999996.
        auto deg = [](double rad) { return std::round(rad / kDeg * 1e9) / 1e9; };
        for (std::size_t j = 0; j < n; ++j) columns.push_back("q" + std::to_string(j + 1) + "_deg");
        for (std::size_t j = 0; j < n; ++j)
          columns.push_back("pre_q" + std::to_string(j + 1) + "_deg");
        for (std::size_t i = 0; i < poses.size(); ++i) {
          const std::vector<double> pre =
              excitation_pose(arm, poses[i], i, a->excitation_deg, SafetyBox{});
          for (std::size_t j = 0; j < n; ++j) {
            data[j].push_back(deg(poses[i][j]));
            data[n + j].push_back(deg(pre[j]));
          }
        }
        write_output(a->output, format_csv(columns, data));
        return;
      }
      options.payloads_kg = a->payloads_kg;
      for (double p : options.payloads_kg) {
        if (!(p >= 0.0 && p <= robot.payload.max_kg)) {
          throw InvalidArgument("--payload-kg " + format_number(p) + " is outside [0, " +
                                format_number(robot.payload.max_kg) + "] kg of robot " +
                                robot.name);
        }
      }
      options.threads = a->threads;
      options.seed = a->seed;
      options.command_rate_hz = a->command_rate_hz;
      options.accel_rate_hz = a->accel_rate_hz;
      options.settle_s = a->settle_s;
      options.excitation_deg = a->excitation_deg;
      if (!a->nominal.empty()) options.planning = read_robot_description(a->nominal);
      if (isatty(STDERR_FILENO)) options.progress = draw_progress;
      report = run_calibration_on_twin(robot, poses, options);
    }
    write_output(a->output, format_calibration_dataset(report.dataset));
    const double seconds =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    std::cerr << summary(report, seconds);
  });
}

}  // namespace settle::cli
