// settle calibrate: the calibration dataset of the pose model, from the twin or a recorded log.

#include <charconv>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <initializer_list>
#include <iostream>
#include <memory>
#include <numbers>
#include <optional>

#include "cli.hpp"
#include "journal.hpp"
#include "settle/calibration.hpp"
#include "settle/error.hpp"
#include "settle/io.hpp"
#include "settle/version.hpp"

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
  bool resume = false;
  std::size_t chunk_poses = CalibrationOptions{}.chunk_poses;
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

// The journal (journal.hpp) of a run written to a file: the settings line, the CSV header, then
// each finished chunk's rows followed by its failure reasons, its servo fit and an end marker.
constexpr std::string_view kRunComment = "# settle calibrate run: ";
constexpr std::string_view kFailedComment = "# settle failed: ";
constexpr std::string_view kServoRunComment = "# settle servo-run: payload=";
constexpr std::string_view kChunkComment = "# settle chunk done: ";

// The journal's first line: every setting the stops depend on, so a resume with other settings
// is refused (the plan check in the library also compares every stop's pose and payload).
std::string run_line(const CalibrateArgs& a, const CalibrationOptions& o, std::size_t poses) {
  std::string payloads;
  for (double p : o.payloads_kg) payloads += (payloads.empty() ? "" : ",") + format_number(p);
  return std::string(kRunComment) + "robot=" + a.robot + " nominal=" + a.nominal +
         " grid=" + (a.poses.empty() ? a.grid : "poses:" + a.poses) +
         " poses=" + std::to_string(poses) + " payloads_kg=" + payloads +
         " seed=" + std::to_string(o.seed) +
         " command_rate_hz=" + format_number(o.command_rate_hz) +
         " accel_rate_hz=" + format_number(o.accel_rate_hz) +
         " settle_s=" + format_number(o.settle_s) +
         " excitation_deg=" + format_number(o.excitation_deg) +
         " chunk_poses=" + std::to_string(o.chunk_poses) + " settle=" + std::string(kVersion);
}

// The rows of `samples` as the dataset CSV has them, without the header.
std::string rows_of(const std::vector<CalibrationSample>& samples) {
  CalibrationDataset d;
  d.samples = samples;
  const std::string text = format_calibration_dataset(d);
  return text.substr(text.find('\n') + 1);
}

std::string chunk_text(const CalibrationChunkResult& c, std::size_t first_row, std::size_t total) {
  std::string text = rows_of(c.part.dataset.samples);
  for (std::size_t i = 0; i < c.part.reasons.size(); ++i) {
    if (!c.part.reasons[i].empty()) {
      text += std::string(kFailedComment) + std::to_string(first_row + i + 1) + " " +
              c.part.reasons[i] + "\n";
    }
  }
  if (c.servo) {
    text += std::string(kServoRunComment) + std::to_string(c.span.payload) + " " +
            c.servo->to_fields() + "\n";
  }
  return text + std::string(kChunkComment) + std::to_string(c.index + 1) + "/" +
         std::to_string(total) + "\n";
}

// What a journal holds up to its last finished chunk, and that prefix's length in bytes.
struct Resumed {
  CalibrationPartial partial;
  std::size_t bytes = 0;
  std::size_t chunks = 0;
};

Resumed read_journal(const std::string& text, const std::string& source,
                     const std::string& expected_run_line) {
  Resumed r;
  std::size_t pos = 0, line_number = 0;
  bool have_run_line = false;
  std::vector<std::pair<std::size_t, std::string>> failed;
  while (pos < text.size()) {
    const std::size_t end = text.find('\n', pos);
    if (end == std::string::npos) break;  // a line cut by the interruption
    const std::string_view line(text.data() + pos, end - pos);
    ++line_number;
    pos = end + 1;
    if (line.starts_with(kRunComment)) {
      if (line != expected_run_line) throw settings_differ(source, line, expected_run_line);
      have_run_line = true;
    } else if (line.starts_with(kFailedComment)) {
      const std::string_view rest = line.substr(kFailedComment.size());
      const std::size_t space = rest.find(' ');
      std::size_t row = 0;
      const auto [p, ec] = std::from_chars(rest.data(), rest.data() + space, row);
      if (space == std::string_view::npos || ec != std::errc() || row == 0) {
        throw InvalidData(source + " line " + std::to_string(line_number) +
                          ": malformed failure line");
      }
      failed.emplace_back(row - 1, std::string(rest.substr(space + 1)));
    } else if (line.starts_with(kServoRunComment)) {
      const std::string_view rest = line.substr(kServoRunComment.size());
      const std::size_t space = rest.find(' ');
      std::size_t payload = 0;
      const auto [p, ec] = std::from_chars(rest.data(), rest.data() + space, payload);
      if (space == std::string_view::npos || ec != std::errc() || payload > 1000) {
        throw InvalidData(source + " line " + std::to_string(line_number) +
                          ": malformed servo line");
      }
      if (r.partial.servo.size() <= payload) r.partial.servo.resize(payload + 1);
      r.partial.servo[payload] = ServoEstimate::from_fields(rest.substr(space + 1), source);
    } else if (line.starts_with(kChunkComment)) {
      r.bytes = pos;
      ++r.chunks;
    }
  }
  if (!have_run_line) {
    throw InvalidData(source + " is not a settle calibrate journal (no '" +
                      std::string(kRunComment.substr(2)) + "' line)");
  }
  if (r.chunks > 0) {
    r.partial.report.dataset = parse_calibration_dataset(text.substr(0, r.bytes), source);
  }
  const std::size_t rows = r.partial.report.dataset.samples.size();
  r.partial.report.reasons.assign(rows, "");
  for (auto& [row, reason] : failed) {
    if (row < rows) r.partial.report.reasons[row] = reason;
  }
  // Servo fits of chunks after the last finished one are dropped with them.
  if (r.chunks == 0) r.partial.servo.clear();
  return r;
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
  add_robot_option(*cmd, a->robot, "the twin a calibration run simulates")->capture_default_str();
  cmd->add_option("--nominal", a->nominal,
                  "Description the plan is computed from (excitation strokes, limits), as on a "
                  "real arm: the nominal one you have, not the simulated twin's (default: "
                  "--robot)");
  cmd->add_option("--log", a->log,
                  "Recorded log CSV instead of the twin: time_s, q1_cmd..q6_cmd (or q1..q6 or "
                  "J1_cmd..J6_cmd) [rad], acc_x, acc_y, acc_z");
  add_payload_option(*cmd, a->payloads_kg, "comma-separated, one run each (one with --log)")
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
  cmd->add_option("-o,--output", a->output,
                  "Dataset CSV (default: stdout). A run on the twin journals its finished stops "
                  "in OUTPUT.partial as it goes, written atomically to OUTPUT at the end");
  cmd->add_option("--chunk-poses", a->chunk_poses,
                  "Poses per simulated motion, each started at rest at the pose before it: the "
                  "unit of parallel work and of the journal (the stops depend on it, not on "
                  "--threads)")
      ->capture_default_str()
      ->check(CLI::Range(std::size_t{1}, std::size_t{100000}));
  cmd->add_flag("--resume", a->resume,
                "Continue the interrupted run journaled in OUTPUT.partial (same options): "
                "its finished stops are kept, the rest are run");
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
              "--accel-rate-hz", "--settle-s", "--excitation-deg", "--list-poses", "--poses",
              "--resume", "--chunk-poses"},
             "applies to a run on the twin, not to a recorded --log");
    } else if (a->list_poses) {
      refuse({"--threads", "--seed", "--command-rate-hz", "--accel-rate-hz", "--settle-s",
              "--resume", "--chunk-poses"},
             "applies to a run on the twin; --list-poses only lists the poses");
      refuse({"--nominal"},
             "is the plan of a run on the twin; --list-poses plans from --robot (give the "
             "nominal description as --robot)");
    }
    CalibrationReport report;
    // A twin run written to a file journals its chunks (see Journal) until the output is out.
    std::optional<Journal> journal;
    std::size_t first_row = 0, chunk_count = 0;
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
      options.chunk_poses = a->chunk_poses;
      if (!a->nominal.empty()) options.planning = read_robot_description(a->nominal);
      std::size_t resumed_rows = 0;
      if (const auto jpath = journal_path(a->output, a->resume)) {
        const std::string line = run_line(*a, options, poses.size());
        chunk_count = calibration_chunks(poses.size(), options).size();
        std::size_t keep = 0;
        if (const auto text = interrupted_run(*jpath, a->resume, "settle calibrate", "stop")) {
          Resumed r = read_journal(*text, jpath->string(), line);
          if (r.chunks > 0) keep = r.bytes;
          resumed_rows = r.partial.report.dataset.samples.size();
          std::cerr << "settle calibrate: resuming " << jpath->string() << ": " << r.chunks
                    << " of " << chunk_count << " chunks (" << resumed_rows << " stops) done\n";
          if (r.chunks > 0) options.resume = std::move(r.partial);
        }
        journal.emplace(*jpath, keep, line + "\n" + format_calibration_dataset({}));
        first_row = resumed_rows;
        options.on_chunk = [&](const CalibrationChunkResult& c) {
          journal->append(chunk_text(c, first_row, chunk_count));
          first_row += c.part.dataset.samples.size();
        };
      }
      options.progress = stderr_progress("settle calibrate", "stops", resumed_rows);
      report = run_calibration_on_twin(robot, poses, options);
    }
    write_output(a->output, format_calibration_dataset(report.dataset));
    if (journal) journal->remove();  // the output is complete: the journal has served
    const double seconds =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    std::cerr << summary(report, seconds);
  });
}

}  // namespace settle::cli
