// settle shape: input-shape a joint trajectory CSV.

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <iostream>
#include <memory>
#include <optional>

#include "cli.hpp"
#include "settle/error.hpp"
#include "settle/identify.hpp"
#include "settle/io.hpp"
#include "settle/model_command.hpp"
#include "settle/model_io.hpp"
#include "settle/physics_model.hpp"
#include "settle/trajectory_io.hpp"
#include "trajectory_output.hpp"

namespace settle::cli {
namespace {

struct ShapeArgs {
  std::string input;
  std::string output;
  ShaperOptions shaper;
  bool centre_delay = false;
  bool quiet = false;
  TrajectoryFormat format = TrajectoryFormat::csv;
  std::string model;
  std::optional<double> payload_kg;
  std::string method = "shaper";
  std::optional<double> servo_bandwidth_hz;
  double smoothing_s = 0.01;
  bool allow_extrapolation = false;
};

// settle shape --method model: the setpoints from the inversion of the physics model.
void shape_with_model(const ShapeArgs& a, const CLI::App& cmd) {
  if (a.model.empty()) throw InvalidArgument("shape --method model needs --model PHYSICS.json");
  if (!a.payload_kg) throw InvalidArgument("shape --method model needs --payload-kg");
  if (a.shaper.frequency_hz || !a.shaper.modes.empty() || cmd.count("--damping") > 0 ||
      !a.shaper.band_hz.empty()) {
    throw InvalidArgument(
        "shape --method model predicts the modes itself; drop "
        "--frequency-hz/--mode/--damping/--band-hz");
  }
  if (a.centre_delay) throw InvalidArgument("--centre-delay has no meaning with --method model");
  if (a.allow_extrapolation) {
    throw InvalidArgument(
        "--allow-extrapolation applies to --method shaper; --method model refuses every pose "
        "and payload outside the model's calibrated range");
  }
  PhysicsCommandOptions po;
  if (a.shaper.sample_rate_hz > 0) po.command_rate_hz = a.shaper.sample_rate_hz;
  po.servo_bandwidth_hz = a.servo_bandwidth_hz;
  po.smoothing_s = a.smoothing_s;
  if (!a.shaper.shaper.empty()) po.shaper = parse_shaper_kind(a.shaper.shaper);
  po.vtol = a.shaper.vtol;
  po.plan_name = a.input == "-" ? "<stdin>" : a.input;
  check_model_command_request(*a.payload_kg, po);
  const PoseModelFile file = read_pose_model(a.model);
  const auto* physics = dynamic_cast<const PhysicsPoseModel*>(file.model.get());
  if (physics == nullptr) {
    throw InvalidData(a.model + ": a " + std::string(file.model->kind()) +
                      " model has no dynamics to invert; --method model needs a physics model "
                      "(settle fit --model physics)");
  }
  const JointTrajectory input = read_trajectory_csv(a.input);
  const PhysicsModelCommand run = model_command(*physics, input, *a.payload_kg, po);
  const ModelCommand& mc = run.result;
  const ModelCommandOptions& o = run.options;
  write_output(a.output, format_trajectory(mc.command, a.format));
  if (!a.quiet) {
    std::string log;
    char line[200];
    std::snprintf(line, sizeof line,
                  "settle shape: model command (%s, servo %.3g Hz inverted, smoothing %.3g s%s), "
                  "%zu setpoints at %.6g Hz, delay %.4f s\n",
                  physics->robot_source.c_str(), o.controller.servo_bandwidth_hz, o.smoothing_s,
                  o.shaper ? (", " + o.shaper->name + " on top").c_str() : "", mc.command.samples(),
                  o.controller.command_rate_hz, mc.delay_s);
    log += line;
    log += "  joint   static compensation [mrad]   peak velocity [rad/s]   peak accel [rad/s^2]\n";
    for (std::size_t j = 0; j < mc.command.joints(); ++j) {
      std::snprintf(line, sizeof line, "  %-6s %20.4f %24.4f %22.3f\n",
                    mc.command.joint_names[j].c_str(), 1e3 * mc.static_compensation_rad[j],
                    mc.peaks.velocity_rad_s[j], mc.peaks.acceleration_rad_s2[j]);
      log += line;
    }
    std::cerr << log;
  }
}

// One shaper per move: the moves end where the input comes to rest (find_stops on the input
// sampled at 1 kHz), and each move's shaper is designed for the mode the model predicts at its
// end pose, the pose whose vibration the shaper has to cancel.
std::vector<SegmentShaper> model_segments(const JointTrajectory& input, const PoseModel& model,
                                          double payload_kg, ShaperOptions options,
                                          std::string& log, bool allow_extrapolation) {
  if (input.joints() != kPoseJointCount) {
    throw InvalidArgument("shape --model: the trajectory has " + std::to_string(input.joints()) +
                          " joints; the pose model needs 6");
  }
  const JointTrajectory grid = resample(input, 1000.0);
  StopOptions stop_options;
  stop_options.min_rest_s = 0.0;
  const std::vector<Stop> stops = find_stops(grid.time_s, grid.positions_rad, stop_options);
  std::vector<std::size_t> ends;
  for (const Stop& s : stops) ends.push_back(s.index);
  if (ends.empty() || ends.back() + 1 < grid.samples()) {
    // Still moving at the end, or resting only after the last sample: the final pose ends it.
    bool moves_after = false;
    const std::size_t from = ends.empty() ? 0 : ends.back();
    for (std::size_t j = 0; j < grid.joints() && !moves_after; ++j) {
      moves_after = grid.positions_rad[j].back() != grid.positions_rad[j][from];
    }
    if (ends.empty() || moves_after) ends.push_back(grid.samples() - 1);
  }
  std::vector<SegmentShaper> segments;
  options.modes.clear();
  char line[240];
  for (std::size_t k = 0; k < ends.size(); ++k) {
    JointPose pose{};
    for (std::size_t j = 0; j < kPoseJointCount; ++j) pose[j] = grid.positions_rad[j][ends[k]];
    const ModePrediction p = model.predict(pose, payload_kg);
    if (!allow_extrapolation) {
      check_prediction(p, "shape --model: move " + std::to_string(k + 1) + " ends where");
    }
    options.frequency_hz = p.frequency_hz;
    options.damping = format_number(p.damping_ratio);
    if (options.shaper == "si") {
      // Robust over the prediction's 2-sigma band.
      options.band_hz =
          format_number(std::max(0.05 * p.frequency_hz, p.frequency_hz - 2 * p.frequency_std_hz)) +
          ":" + format_number(p.frequency_hz + 2 * p.frequency_std_hz);
    }
    const double start = k == 0 ? input.start_time_s() : grid.time_s[ends[k - 1]];
    segments.push_back({start, design(to_design_request(options))});
    std::snprintf(line, sizeof line,
                  "settle shape: segment %zu from %.4f s: predicted %.4f Hz (std %.4f), zeta "
                  "%.5f%s\n",
                  k + 1, start, p.frequency_hz, p.frequency_std_hz, p.damping_ratio,
                  p.extrapolated ? " (extrapolated)" : "");
    log += line;
  }
  return segments;
}

// A uniform input is a command stream: a mode at or above its Nyquist frequency cannot be
// represented by it, and shaping it there would be meaningless. (With --sample-rate-hz the
// design itself refuses such a mode, as `settle design` does.)
void check_input_rate(const JointTrajectory& t, const DesignRequest& request,
                      const std::string& source) {
  if (request.sample_rate_hz > 0.0 || t.samples() < 2 || !is_uniform(t)) return;
  const double spacing = (t.end_time_s() - t.start_time_s()) / static_cast<double>(t.samples() - 1);
  const double rate = 1.0 / spacing;
  for (const Mode& m : request.modes) {
    if (m.frequency_hz >= 0.5 * rate) {
      throw InvalidData(source + ": its samples are " + format_number(spacing) + " s apart (" +
                        format_number(rate) + " Hz), a command rate that cannot represent the " +
                        format_number(m.frequency_hz) + " Hz mode (Nyquist " +
                        format_number(0.5 * rate) + " Hz); give --sample-rate-hz above " +
                        format_number(2 * m.frequency_hz) + " to resample it");
    }
  }
}

std::string report(const ShapeResult& r, const Shaper& s) {
  char line[200];
  std::snprintf(line, sizeof line, "settle shape: %s, %zu impulses, duration %.6f s%s\n",
                s.name.c_str(), s.impulses.size(), s.duration_s(),
                r.within_unshaped_peaks ? "" : " (shaped peaks exceed the unshaped ones)");
  std::string out = line;
  out += "  joint         peak velocity [rad/s]    peak accel [rad/s^2]      peak jerk [rad/s^3]\n";
  out += "                unshaped -> shaped       unshaped -> shaped        unshaped -> shaped\n";
  for (std::size_t j = 0; j < r.trajectory.joints(); ++j) {
    std::snprintf(
        line, sizeof line, "  %-10s %10.4f -> %-10.4f %10.4f -> %-10.4f %11.3f -> %-11.3f\n",
        r.trajectory.joint_names[j].c_str(), r.unshaped.velocity_rad_s[j],
        r.shaped.velocity_rad_s[j], r.unshaped.acceleration_rad_s2[j],
        r.shaped.acceleration_rad_s2[j], r.unshaped.jerk_rad_s3[j], r.shaped.jerk_rad_s3[j]);
    out += line;
  }
  return out;
}

}  // namespace

void register_shape(CLI::App& app) {
  auto a = std::make_shared<ShapeArgs>();
  auto* cmd = app.add_subcommand(
      "shape",
      "Input-shape a joint trajectory: every joint becomes sum_i A_i q(t - t_i), evaluated\n"
      "exactly at the shifted times. IN.csv: header time_s,<joint>,… with times [s] strictly\n"
      "increasing (uniform or not) and positions [rad]; '-' reads stdin. The output keeps the\n"
      "column names, starts and ends exactly at the input's first and last positions, and is\n"
      "written atomically (nothing is left behind on failure). Without --sample-rate-hz the\n"
      "output keeps the input's times, extended by the shaper's duration; with it the input\n"
      "is resampled to that command rate and the shaper is designed on its grid. Peak speed,\n"
      "acceleration and jerk before and after go to stderr.");
  cmd->add_option("input", a->input, "Trajectory CSV to shape ('-' for stdin)")->required();
  cmd->add_option("-o,--output", a->output, "Output file (default: stdout)");
  add_shaper_options(*cmd, a->shaper, /*required_shaper=*/false);
  cmd->add_flag("--centre-delay", a->centre_delay,
                "Advance the shaped motion by the shaper's centroid (zero mean lag; offline use)");
  cmd->add_flag("-q,--quiet", a->quiet, "Do not print the peak report");
  add_trajectory_format_option(*cmd, a->format);
  cmd->add_option(
      "--model", a->model,
      "Pose model JSON (settle fit): one shaper per move, designed for the mode "
      "predicted at the move's end pose (needs --payload-kg; --shaper defaults to zvd)");
  add_payload_option(*cmd, a->payload_kg, "for --model");
  cmd->add_option("--method", a->method,
                  "shaper (convolve with a shaper) or model (invert the physics model's "
                  "elastic-joint dynamics: setpoints that bring the links to rest at the target, "
                  "gravity sag compensated; needs --model PHYSICS.json and --payload-kg; "
                  "--shaper adds a robust shaper on top; the command rate is --sample-rate-hz, "
                  "500 by default)")
      ->capture_default_str()
      ->check(CLI::IsMember({"shaper", "model"}));
  cmd->add_option("--servo-bandwidth-hz", a->servo_bandwidth_hz,
                  "--method model: servo bandwidth to invert [Hz] (default: the model's fitted)");
  cmd->add_option("--smoothing-s", a->smoothing_s,
                  "--method model: smoothing box of the reference [s]")
      ->capture_default_str();
  cmd->add_flag("--allow-extrapolation", a->allow_extrapolation,
                "With --model: shape even where the prediction's 1-std spread exceeds 25 % of "
                "its frequency (far outside the calibration) or was clamped");
  cmd->callback([a, cmd] {
    if (a->method == "model") return shape_with_model(*a, *cmd);
    if (a->servo_bandwidth_hz || cmd->count("--smoothing-s") > 0) {
      throw InvalidArgument(
          "--servo-bandwidth-hz and --smoothing-s are only used with --method model");
    }
    if (!a->model.empty()) {
      if (!a->payload_kg) throw InvalidArgument("shape --model needs --payload-kg");
      if (a->shaper.frequency_hz || !a->shaper.modes.empty() || cmd->count("--damping") > 0 ||
          !a->shaper.band_hz.empty()) {
        throw InvalidArgument(
            "shape --model designs for the predicted modes itself; drop "
            "--frequency-hz/--mode/--damping/--band-hz");
      }
      ShaperOptions options = a->shaper;
      if (options.shaper.empty()) options.shaper = "zvd";
      const PoseModelFile file = read_pose_model(a->model);
      const JointTrajectory input = read_trajectory_csv(a->input);
      std::string log;
      const std::vector<SegmentShaper> segments =
          model_segments(input, *file.model, *a->payload_kg, options, log, a->allow_extrapolation);
      ShapeOptions shape_options;
      shape_options.sample_rate_hz = options.sample_rate_hz;
      shape_options.centre_delay = a->centre_delay;
      const ShapeResult result = shape(input, segments, shape_options);
      write_output(a->output, format_trajectory(result.trajectory, a->format));
      if (!a->quiet) std::cerr << log << report(result, segments.front().shaper);
      return;
    }
    if (a->payload_kg) throw InvalidArgument("--payload-kg is only used with --model");
    if (a->allow_extrapolation)
      throw InvalidArgument("--allow-extrapolation is only used with --model");
    if (a->shaper.shaper.empty()) {
      throw InvalidArgument(
          "shape needs --shaper NAME and the mode to shape (--frequency-hz F --damping Z, or "
          "--mode F:Z)");
    }
    const DesignRequest request = to_design_request(a->shaper);
    const JointTrajectory input = read_trajectory_csv(a->input);
    check_input_rate(input, request, a->input == "-" ? "<stdin>" : a->input);
    const Shaper shaper = design(request);
    ShapeOptions options;
    options.sample_rate_hz = request.sample_rate_hz;
    options.centre_delay = a->centre_delay;
    const ShapeResult result = shape(input, shaper, options);
    write_output(a->output, format_trajectory(result.trajectory, a->format));
    if (!a->quiet) std::cerr << report(result, shaper);
  });
}

}  // namespace settle::cli
