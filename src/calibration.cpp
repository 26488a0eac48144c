// Calibration of the pose model: grid planning, twin runs, stop extraction (calibration.hpp).

#include "settle/calibration.hpp"

#include <algorithm>
#include <cmath>
#include <exception>
#include <mutex>
#include <numbers>

#include "parallel.hpp"
#include "settle/error.hpp"
#include "settle/trajectory.hpp"

namespace settle {
namespace {

constexpr double kDeg = std::numbers::pi / 180.0;
// One axis of the grid: `count` angles from `start_deg` in steps of `step_deg`.
struct AxisGrid {
  double start_deg;
  double step_deg;
  int count;
};

// Axis 2 over 0–90° (7 positions in the paper), axes 3 and 4 over 135° spans (10 positions
// each, the paper's count), axis 5 over 0–60° (5 positions). The ranges contain the paper's
// Table 3 and 5 points (θ2 0–90°, θ3, θ4 0–60°, θ5 0–30°), so that its model and ours are
// compared where both were calibrated. 7·10·10·5 = 3500 before the safety box.
std::array<AxisGrid, 4> axes_of(CalibrationGrid grid) {
  if (grid == CalibrationGrid::paper) {
    return {AxisGrid{0, 15, 7}, AxisGrid{-45, 15, 10}, AxisGrid{-60, 15, 10}, AxisGrid{0, 15, 5}};
  }
  return {AxisGrid{0, 30, 4}, AxisGrid{-30, 30, 5}, AxisGrid{-30, 30, 4}, AxisGrid{0, 30, 3}};
}

}  // namespace

std::string_view to_string(CalibrationGrid grid) {
  return grid == CalibrationGrid::paper ? "paper" : "coarse";
}

CalibrationGrid parse_calibration_grid(std::string_view name) {
  if (name == "paper") return CalibrationGrid::paper;
  if (name == "coarse") return CalibrationGrid::coarse;
  throw InvalidArgument("calibration grid '" + std::string(name) +
                        "' is not known; use 'paper' or 'coarse'");
}

bool SafetyBox::contains(const std::array<double, 3>& p) const {
  for (int a = 0; a < 3; ++a) {
    if (!(p[a] >= min_m[a] && p[a] <= max_m[a])) return false;
  }
  return std::hypot(p[0], p[1]) >= min_radius_m;
}

std::string SafetyBox::to_string() const {
  return "settle::SafetyBox{{" + format_number(min_m[0]) + ", " + format_number(min_m[1]) + ", " +
         format_number(min_m[2]) + "}, {" + format_number(max_m[0]) + ", " +
         format_number(max_m[1]) + ", " + format_number(max_m[2]) + "}, " +
         format_number(min_radius_m) + "}";
}

void CalibrationOptions::validate() const {
  auto in = [](double v, double lo, double hi) { return std::isfinite(v) && v > lo && v <= hi; };
  if (payloads_kg.empty()) throw InvalidArgument("calibration: payloads_kg is empty");
  for (double p : payloads_kg) {
    if (!std::isfinite(p) || p < 0.0) {
      throw InvalidArgument("calibration: payload " + format_number(p) +
                            " kg must be finite and >= 0");
    }
  }
  if (!in(command_rate_hz, 0.0, 10000.0)) {
    throw InvalidArgument("calibration: command_rate_hz " + format_number(command_rate_hz) +
                          " must be in (0, 10000]");
  }
  if (!in(accel_rate_hz, 0.0, 1e6)) {
    throw InvalidArgument("calibration: accel_rate_hz " + format_number(accel_rate_hz) +
                          " must be in (0, 1e6]");
  }
  if (!(std::isfinite(settle_s) && settle_s >= 0.2 && settle_s <= 60.0)) {
    throw InvalidArgument("calibration: settle_s " + format_number(settle_s) +
                          " must be in [0.2, 60]");
  }
  if (!in(speed_fraction, 0.0, 1.0)) {
    throw InvalidArgument("calibration: speed_fraction " + format_number(speed_fraction) +
                          " must be in (0, 1]");
  }
  if (!(std::isfinite(excitation_deg) && excitation_deg >= 0.0 && excitation_deg <= 30.0)) {
    throw InvalidArgument("calibration: excitation_deg " + format_number(excitation_deg) +
                          " must be in [0, 30]");
  }
  if (chunk_poses == 0) throw InvalidArgument("calibration: chunk_poses must be >= 1");
  identify.validate();
}

std::vector<std::vector<double>> plan_calibration_poses(const RobotDescription& robot,
                                                        CalibrationGrid grid,
                                                        const SafetyBox& box) {
  if (robot.motors.size() != kPoseJointCount) {
    throw InvalidData("calibration grid: robot '" + robot.name + "' has " +
                      std::to_string(robot.motors.size()) + " motors; the grid needs 6");
  }
  const Robot rigid(robot, default_payload(robot, 0.0));
  const auto& limits = rigid.limits();
  const auto ax = axes_of(grid);
  std::vector<std::vector<double>> poses;
  std::vector<double> q = robot.home_rad;
  // Serpentine order: each inner axis runs forward, then backward on the next outer step, so
  // consecutive poses differ by one step of one axis (short moves, like the paper's traversal).
  int dir3 = 1, dir4 = 1, dir5 = 1;
  for (int i2 = 0; i2 < ax[0].count; ++i2) {
    for (int k3 = 0; k3 < ax[1].count; ++k3) {
      const int i3 = dir3 > 0 ? k3 : ax[1].count - 1 - k3;
      for (int k4 = 0; k4 < ax[2].count; ++k4) {
        const int i4 = dir4 > 0 ? k4 : ax[2].count - 1 - k4;
        for (int k5 = 0; k5 < ax[3].count; ++k5) {
          const int i5 = dir5 > 0 ? k5 : ax[3].count - 1 - k5;
          q[1] = (ax[0].start_deg + ax[0].step_deg * i2) * kDeg;
          q[2] = (ax[1].start_deg + ax[1].step_deg * i3) * kDeg;
          q[3] = (ax[2].start_deg + ax[2].step_deg * i4) * kDeg;
          q[4] = (ax[3].start_deg + ax[3].step_deg * i5) * kDeg;
          bool inside = true;
          for (std::size_t j = 0; j < q.size(); ++j) {
            inside = inside && q[j] >= limits[j].lower_rad && q[j] <= limits[j].upper_rad;
          }
          if (inside && box.contains(rigid.flange_pose(q).position_m)) poses.push_back(q);
        }
        dir5 = -dir5;
      }
      dir4 = -dir4;
    }
    dir3 = -dir3;
  }
  return poses;
}

std::vector<std::vector<double>> plan_calibration_poses(const RobotDescription& robot,
                                                        CalibrationGrid grid) {
  return plan_calibration_poses(robot, grid, SafetyBox{});
}

std::vector<double> excitation_pose(const Robot& robot, std::span<const double> pose_rad,
                                    std::size_t index, double excitation_deg,
                                    const SafetyBox& box) {
  robot.check_pose(pose_rad, "calibration pose");
  std::vector<double> pre(pose_rad.begin(), pose_rad.end());
  if (excitation_deg <= 0.0 || pre.size() < 3) return pre;
  // The stroke's direction over axes 1–3 is the first mode's participation: a stop after the
  // motor accelerations s drives mode k with φ_kᵀ M s (φ mass-normalised), so s ∝ the motor
  // components of M φ₁ excites the first mode most per degree of stroke. A fixed pattern
  // misses it at many poses (with (+, −, +) 9 % of the coarse grid's stops gave mode 2 or 3).
  std::array<double, 3> direction{1.0, -1.0, 1.0};
  // An unstable equilibrium has no modes to aim at; the fixed pattern still excites the arm.
  if (const Outcome<ModalAnalysis> found = robot.try_modes(pose_rad); found.ok()) {
    const ModalAnalysis& modal = *found.value;
    const Eigen::MatrixXd m = robot.mass_matrix(modal.rest.link_rad);
    const std::vector<double>& shape = modal.modes.front().joint_shape;
    const Eigen::VectorXd participation =
        m *
        Eigen::Map<const Eigen::VectorXd>(shape.data(), static_cast<Eigen::Index>(shape.size()));
    double largest = 0.0;
    for (std::size_t j = 0; j < 3; ++j) {
      direction[j] = participation(robot.motor_dofs()[j]);
      largest = std::max(largest, std::abs(direction[j]));
    }
    if (largest > 0.0) {
      for (double& d : direction) d /= largest;
    } else {
      direction = {1.0, -1.0, 1.0};
    }
  }
  const double sign = index % 2 == 0 ? 1.0 : -1.0;
  for (double amplitude = excitation_deg * kDeg; amplitude >= excitation_deg * kDeg / 8;
       amplitude /= 2) {
    for (double s : {sign, -sign}) {
      bool inside = true;
      for (std::size_t j = 0; j < 3; ++j) {
        pre[j] = pose_rad[j] + s * direction[j] * amplitude;
        inside = inside && pre[j] >= robot.limits()[j].lower_rad &&
                 pre[j] <= robot.limits()[j].upper_rad;
      }
      if (inside && box.contains(robot.flange_pose(pre).position_m)) return pre;
    }
  }
  return {pose_rad.begin(), pose_rad.end()};
}

JointCommand calibration_command(const Robot& robot, std::span<const double> start_rad,
                                 std::span<const std::vector<double>> poses_rad,
                                 const CalibrationOptions& options) {
  PathRequest request;
  request.waypoints_rad.emplace_back(start_rad.begin(), start_rad.end());
  robot.check_pose(start_rad, "calibration start pose");
  for (std::size_t i = 0; i < poses_rad.size(); ++i) {
    robot.check_pose(poses_rad[i], "calibration pose " + std::to_string(i));
    std::vector<double> pre =
        excitation_pose(robot, poses_rad[i], i, options.excitation_deg, options.box);
    if (pre != poses_rad[i]) {
      request.waypoints_rad.push_back(std::move(pre));
      request.dwells_s.push_back(0.0);
    }
    request.waypoints_rad.push_back(poses_rad[i]);
    request.dwells_s.push_back(options.settle_s);
  }
  request.dwells_s.pop_back();  // the last pose ends the path
  request.limits = motion_limits(robot, options.speed_fraction);
  // S-curve, not trapezoid: the trapezoid's acceleration steps excite amplitudes at which the
  // harmonic drives' stiffness segments shift the frequency (coarse grid: median error against
  // the linear modes 0.9 % instead of 0.06 %).
  request.profile = Profile::scurve;
  const PlannedPath path = plan_path(request);
  const JointTrajectory sampled = resample(path.trajectory, options.command_rate_hz);
  return JointCommand{sampled.time_s, sampled.positions_rad};
}

TwinConfig calibration_twin_config(const CalibrationOptions& options, std::uint64_t seed) {
  TwinConfig config;
  config.command_rate_hz = options.command_rate_hz;
  config.accelerometer.sample_rate_hz = options.accel_rate_hz;
  config.seed = seed;
  config.drive_effects = options.drive_effects;
  return config;
}

namespace {

// One estimate from several runs: the median bandwidth, its std the larger of the runs' own
// and their spread.
std::optional<ServoEstimate> combine_servo(const std::vector<std::optional<ServoEstimate>>& runs) {
  std::vector<ServoEstimate> e;
  for (const auto& r : runs) {
    if (r) e.push_back(*r);
  }
  if (e.empty()) return std::nullopt;
  std::sort(e.begin(), e.end(), [](const ServoEstimate& a, const ServoEstimate& b) {
    return a.bandwidth_hz < b.bandwidth_hz;
  });
  ServoEstimate out = e[e.size() / 2];
  std::size_t samples = 0;
  for (const ServoEstimate& x : e) {
    out.bandwidth_std_hz = std::max(out.bandwidth_std_hz, x.bandwidth_std_hz);
    samples += x.samples;
  }
  out.bandwidth_std_hz =
      std::max(out.bandwidth_std_hz, 0.5 * (e.back().bandwidth_hz - e.front().bandwidth_hz));
  out.samples = samples;
  return out;
}

}  // namespace

std::vector<CalibrationChunkSpan> calibration_chunks(std::size_t pose_count,
                                                     const CalibrationOptions& options) {
  if (options.chunk_poses == 0) throw InvalidArgument("calibration: chunk_poses must be >= 1");
  std::vector<CalibrationChunkSpan> chunks;
  for (std::size_t p = 0; p < options.payloads_kg.size(); ++p) {
    for (std::size_t b = 0; b < pose_count; b += options.chunk_poses) {
      chunks.push_back({p, b, std::min(pose_count, b + options.chunk_poses)});
    }
  }
  return chunks;
}

namespace {

// The number of leading chunks `partial` holds; throws InvalidData when it is not a whole
// number of them or its stops are not the plan's.
std::size_t resumed_chunks(const CalibrationPartial& partial,
                           const std::vector<CalibrationChunkSpan>& chunks,
                           const std::vector<std::vector<double>>& poses_rad,
                           const CalibrationOptions& options) {
  const auto& samples = partial.report.dataset.samples;
  if (partial.report.reasons.size() != samples.size()) {
    throw InvalidData("calibration resume: " + std::to_string(samples.size()) + " samples but " +
                      std::to_string(partial.report.reasons.size()) + " reasons");
  }
  std::size_t rows = 0, done = 0;
  for (; done < chunks.size() && rows < samples.size(); ++done) {
    const CalibrationChunkSpan& k = chunks[done];
    if (rows + (k.end - k.begin) > samples.size()) {
      throw InvalidData("calibration resume: " + std::to_string(samples.size()) +
                        " stops are not a whole number of chunks (this chunk ends at stop " +
                        std::to_string(rows + k.end - k.begin) + ")");
    }
    for (std::size_t i = k.begin; i < k.end; ++i, ++rows) {
      const CalibrationSample& s = samples[rows];
      bool same = s.payload_kg == options.payloads_kg[k.payload];
      for (std::size_t j = 0; same && j < s.pose_rad.size(); ++j) {
        same = j < poses_rad[i].size() && s.pose_rad[j] == poses_rad[i][j];
      }
      if (!same) {
        throw InvalidData(
            "calibration resume: stop " + std::to_string(rows + 1) + " (payload " +
            format_number(s.payload_kg) + " kg) is not the plan's stop at that place (pose " +
            std::to_string(i + 1) + ", payload " + format_number(options.payloads_kg[k.payload]) +
            " kg): the partial run was made with another grid, poses or payloads");
      }
    }
  }
  if (rows < samples.size()) {
    throw InvalidData("calibration resume: " + std::to_string(samples.size()) +
                      " stops, more than the plan's " + std::to_string(rows));
  }
  return done;
}

}  // namespace

CalibrationReport run_calibration_on_twin(const RobotDescription& robot,
                                          const std::vector<std::vector<double>>& poses_rad,
                                          const CalibrationOptions& options) {
  options.validate();
  if (poses_rad.empty()) throw InvalidArgument("calibration: no poses to run");
  std::vector<Robot> robots, planners;
  const RobotDescription& plan_from = options.planning ? *options.planning : robot;
  for (double p : options.payloads_kg) {
    robots.emplace_back(robot, default_payload(robot, p));
    planners.emplace_back(plan_from, default_payload(plan_from, p));
  }
  std::vector<std::optional<ServoEstimate>> servo(robots.size());
  for (std::size_t i = 0; i < poses_rad.size(); ++i) {
    robots.front().check_pose(poses_rad[i], "calibration pose " + std::to_string(i));
  }
  const std::vector<CalibrationChunkSpan> chunks = calibration_chunks(poses_rad.size(), options);
  std::vector<CalibrationReport> results(chunks.size());
  std::size_t skip = 0;
  if (options.resume) {
    skip = resumed_chunks(*options.resume, chunks, poses_rad, options);
    for (std::size_t p = 0; p < servo.size() && p < options.resume->servo.size(); ++p) {
      servo[p] = options.resume->servo[p];
    }
  }
  const std::size_t total = poses_rad.size() * robots.size();
  std::size_t done = options.resume ? options.resume->report.dataset.samples.size() : 0;
  // Chunks finished but not yet handed to on_chunk, which takes them in run order.
  std::vector<char> finished(chunks.size(), 0);
  std::size_t next_emit = skip;
  std::mutex mutex;
  const std::size_t todo = chunks.size() - skip;
  detail::parallel_for(todo, detail::thread_count(options.threads), [&](std::size_t i) {
    const std::size_t c = skip + i;
    const CalibrationChunkSpan& k = chunks[c];
    const Robot& r = robots[k.payload];
    // The first chunk starts from its second pose (a neighbour inside the box), so that its
    // first stop too ends a move; the others from the pose before them.
    std::vector<double> start = k.begin > 0            ? poses_rad[k.begin - 1]
                                : poses_rad.size() > 1 ? poses_rad[1]
                                                       : poses_rad[0];
    if (poses_rad.size() == 1) {
      start[1] += start[1] - 15 * kDeg >= r.limits()[1].lower_rad ? -15 * kDeg : 15 * kDeg;
    }
    const std::span<const std::vector<double>> span(poses_rad.data() + k.begin, k.end - k.begin);
    const JointCommand command = calibration_command(planners[k.payload], start, span, options);
    const std::uint64_t seed = options.seed + 1000 * k.payload + k.begin / options.chunk_poses;
    const SimulationLog log = simulate(r, calibration_twin_config(options, seed), command,
                                       options.settle_s, "calibration motion");
    results[c] = extract_calibration(log.time_s, log.command_rad, log.acc_mps2,
                                     options.payloads_kg[k.payload], options.identify);
    if (options.fit_servo && k.begin == 0) {
      servo[k.payload] = estimate_servo(log.time_s, log.command_rad, log.encoder_rad).value;
    }
    const std::lock_guard lock(mutex);
    done += k.end - k.begin;
    finished[c] = 1;
    for (; next_emit < chunks.size() && finished[next_emit]; ++next_emit) {
      if (!options.on_chunk) continue;
      const CalibrationChunkSpan& e = chunks[next_emit];
      const bool first = options.fit_servo && e.begin == 0;
      options.on_chunk({next_emit, e, results[next_emit],
                        first ? servo[e.payload] : std::optional<ServoEstimate>{}});
    }
    if (options.progress) options.progress(done, total);
  });
  CalibrationReport all;
  if (options.resume) all = options.resume->report;
  for (std::size_t c = skip; c < results.size(); ++c) {
    CalibrationReport& r = results[c];
    all.dataset.samples.insert(all.dataset.samples.end(), r.dataset.samples.begin(),
                               r.dataset.samples.end());
    all.reasons.insert(all.reasons.end(), r.reasons.begin(), r.reasons.end());
  }
  all.dataset.servo = combine_servo(servo);
  return all;
}

CalibrationDataset calibrate_on_twin(const RobotDescription& robot,
                                     const std::vector<std::vector<double>>& poses_rad,
                                     const CalibrationOptions& options) {
  return run_calibration_on_twin(robot, poses_rad, options).dataset;
}

CalibrationDataset calibrate_on_twin(const RobotDescription& robot,
                                     const CalibrationOptions& options) {
  return calibrate_on_twin(robot, plan_calibration_poses(robot, options.grid, options.box),
                           options);
}

}  // namespace settle
