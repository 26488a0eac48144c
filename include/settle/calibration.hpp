#pragma once
/// \file calibration.hpp
/// Calibration of the pose model (the paper's sec. 4.2.2): plan a grid of rest poses,
/// run them as long motions with a stop at each pose, find every stop in the log, identify
/// its free decay and return one CalibrationSample per stop. The same extraction runs on the
/// twin's log (calibrate_on_twin) and on a recorded log of a real arm (calibrate_from_log,
/// calibration_log.hpp, which needs no simulation).
/// Stops that cannot be identified are kept as failed samples with a reason, never dropped.

#include <array>
#include <cstddef>
#include <cstdint>
#include <functional>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "settle/calibration_log.hpp"
#include "settle/identify.hpp"
#include "settle/io.hpp"
#include "settle/pose_model.hpp"
#include "settle/robot.hpp"
#include "settle/twin.hpp"

namespace settle {

/// Size of the calibration grid.
enum class CalibrationGrid {
  /// The paper's grid: axis 2 at 7 positions (15° steps over 90°), axes 3 and 4 at 10
  /// positions, axis 5 at 5 positions (15° steps), box-filtered: ≈ 2500 poses.
  paper,
  /// A demo grid over the same ranges in 30° steps (axes 2–5 at 4, 5, 4, 3 positions): ≈ 160
  /// poses.
  coarse,
};

/// "paper" or "coarse".
std::string_view to_string(CalibrationGrid grid);

/// Parses "paper" or "coarse"; throws InvalidArgument naming the value and both names.
CalibrationGrid parse_calibration_grid(std::string_view name);

/// An axis-aligned Cartesian box in the robot's base frame the flange must stay inside, plus a
/// keep-out cylinder around the base axis (self-collision with the base and link 1).
struct SafetyBox {
  /// Lower corner [m].
  std::array<double, 3> min_m{-1.1, -1.1, 0.25};
  /// Upper corner [m].
  std::array<double, 3> max_m{1.1, 1.1, 1.6};
  /// Smallest distance of the flange from the base's z axis [m], ≥ 0.
  double min_radius_m = 0.3;
  /// True when `position_m` is inside the box and outside the keep-out cylinder.
  [[nodiscard]] bool contains(const std::array<double, 3>& position_m) const;
  /// A C++ expression reproducing this value.
  [[nodiscard]] std::string to_string() const;
  friend bool operator==(const SafetyBox&, const SafetyBox&) = default;
};

/// One simulated chunk of a calibration run: poses [begin, end) at payload index `payload`
/// (into CalibrationOptions::payloads_kg). Run order is every chunk of the first payload, then
/// of the next.
struct CalibrationChunkSpan {
  std::size_t payload = 0;
  std::size_t begin = 0;
  std::size_t end = 0;
  friend bool operator==(const CalibrationChunkSpan&, const CalibrationChunkSpan&) = default;
};

/// A finished chunk, as CalibrationOptions::on_chunk receives it.
struct CalibrationChunkResult {
  /// Index of the chunk in run order.
  std::size_t index = 0;
  /// Its payload and poses.
  CalibrationChunkSpan span;
  /// Its stops' samples and reasons, in run order.
  CalibrationReport part;
  /// The payload's servo-lag fit, on the payload's first chunk when fit_servo is set.
  std::optional<ServoEstimate> servo;
};

/// What an interrupted run measured, to continue it (CalibrationOptions::resume).
struct CalibrationPartial {
  /// The samples and reasons of the run's first chunks, in run order: a whole number of
  /// chunks (calibration_chunks()), their payloads and poses those of the plan.
  CalibrationReport report;
  /// Per payload index: the servo fit of that payload's first chunk, where it was measured.
  /// May be shorter than payloads_kg.
  std::vector<std::optional<ServoEstimate>> servo;
};

/// Settings of a calibration run on the twin.
struct CalibrationOptions {
  /// Grid planned by the CLI (calibrate_on_twin(robot, options) plans it).
  CalibrationGrid grid = CalibrationGrid::paper;
  /// Payloads [kg], each in [0, robot payload max]; one run per payload.
  std::vector<double> payloads_kg{0.0, 8.0, 16.0};
  /// Controller setpoint rate [Hz], in (0, 10000].
  double command_rate_hz = 1000.0;
  /// Accelerometer sample rate [Hz], in (0, 1e6].
  double accel_rate_hz = 26667.0;
  /// Rest after each stop [s], in [0.2, 60]: the free-decay window.
  double settle_s = 1.5;
  /// Seed of the accelerometer noise; chunk k of payload p uses seed + 1000 p + k.
  std::uint64_t seed = 1;
  /// Worker threads; 0 = std::thread::hardware_concurrency(). Results do not depend on it.
  unsigned threads = 0;
  /// Called after each chunk with (stops done, stops total), from worker threads but never
  /// concurrently. May be empty.
  std::function<void(std::size_t done, std::size_t total)> progress;
  /// Called with each finished chunk, in run order whatever the thread count (a chunk that
  /// finishes early waits for the ones before it), from worker threads but never concurrently:
  /// where a long run writes its results as it goes. An exception it throws ends the run with
  /// that exception. May be empty.
  std::function<void(const CalibrationChunkResult&)> on_chunk;
  /// An interrupted run to continue: its chunks are not run again, and the report holds them
  /// followed by the rest, bit-identical to a run that was never interrupted (each chunk has
  /// its own noise seed and starts from the pose before it). Throws InvalidData when it is not
  /// a whole number of chunks of this plan.
  std::optional<CalibrationPartial> resume;
  /// Fraction of each motor's maximum speed the moves use, in (0, 1]. The acceleration
  /// reaches that speed in 0.25 s and the jerk that acceleration in 0.05 s (motion_limits()),
  /// which excites the first mode at every stop.
  double speed_fraction = 0.5;
  /// Amplitude of the excitation stroke [deg], in [0, 30]. Every pose is approached from a
  /// pre-pose offset by this on axes 1, 2 and 3 (signs +, −, + on even stops and the opposite
  /// on odd ones; flipped, then halved, where the pre-pose would leave the limits or the box),
  /// passed without resting: the move that ends at each stop swings base, shoulder and elbow
  /// and so excites the arm's low modes whatever the grid's step was. A wrist-only step barely
  /// does (with 0, 23 % of the coarse grid's stops at 0 kg had no decaying mode and 19 % gave
  /// the second mode). 0: each pose is approached straight from the previous one.
  double excitation_deg = 10.0;
  /// The safety box the grid is planned in and the pre-poses must stay inside.
  SafetyBox box;
  /// Poses per simulated chunk (each chunk is one motion from the pose before it), ≥ 1. Fixed,
  /// so results do not depend on the thread count.
  std::size_t chunk_poses = 12;
  /// Identification of each stop.
  IdentifyOptions identify;
  /// The description the plan is computed from (the excitation strokes' direction, the
  /// planning limits), as it would be on a real arm: the nominal one the user has, never the
  /// simulated twin's own. Empty: the simulated robot's description (only right when that is
  /// what a user of the real arm would have).
  std::optional<RobotDescription> planning;
  /// Fit the controller's servo lag from the commanded and encoder angles of each payload's
  /// first chunk (estimate_servo(); CalibrationDataset::servo).
  bool fit_servo = true;
  /// Simulate the drives' friction, hysteresis and motor limits (TwinConfig::drive_effects).
  bool drive_effects = true;
  /// Throws InvalidArgument naming the first option out of range.
  void validate() const;
};

/// The chunks a run of `pose_count` poses at every payload of `options` is split into, in run
/// order (CalibrationOptions::chunk_poses poses each, the last of each payload shorter).
std::vector<CalibrationChunkSpan> calibration_chunks(std::size_t pose_count,
                                                     const CalibrationOptions& options);

/// The planned grid with the safety box used to filter it.
std::vector<std::vector<double>> plan_calibration_poses(const RobotDescription& robot,
                                                        CalibrationGrid grid, const SafetyBox& box);

/// Poses [rad] of the grid (axis 2 at 7 positions over 0–90°, axes 3, 4, 5 in 15°
/// steps over usable ranges, axes 1 and 6 fixed at the home pose, poses whose flange leaves
/// the default SafetyBox by forward kinematics dropped), in serpentine order so consecutive
/// poses differ in one axis by one step. paper ≈ 2500 poses; coarse ≈ 160. Throws
/// InvalidData for a robot that is not six-axis.
std::vector<std::vector<double>> plan_calibration_poses(const RobotDescription& robot,
                                                        CalibrationGrid grid);

/// The commanded motion of one chunk: a rest-to-rest S-curve path from `start_rad` through
/// every pose, each approached from its excitation pre-pose (excitation_pose()), resting
/// options.settle_s at each pose, sampled at options.command_rate_hz. `robot` is the planning
/// robot (the nominal description with the payload). Throws InvalidArgument for poses outside
/// the limits.
JointCommand calibration_command(const Robot& robot, std::span<const double> start_rad,
                                 std::span<const std::vector<double>> poses_rad,
                                 const CalibrationOptions& options);

/// The pre-pose stop `index` at `pose_rad` is approached from (CalibrationOptions::
/// excitation_deg): inside the limits and, by the rigid forward kinematics, inside `box`;
/// `pose_rad` itself when no offset of axes 1–3 down to an eighth of the amplitude fits.
std::vector<double> excitation_pose(const Robot& robot, std::span<const double> pose_rad,
                                    std::size_t index, double excitation_deg, const SafetyBox& box);

/// The twin settings of a calibration run with the given noise seed.
TwinConfig calibration_twin_config(const CalibrationOptions& options, std::uint64_t seed);

/// calibrate_on_twin with the reasons of failed stops.
CalibrationReport run_calibration_on_twin(const RobotDescription& robot,
                                          const std::vector<std::vector<double>>& poses_rad,
                                          const CalibrationOptions& options);

/// Plans options.grid and runs it (see the next overload).
CalibrationDataset calibrate_on_twin(const RobotDescription& robot,
                                     const CalibrationOptions& options);

/// Runs the poses on the twin as long motions with a stop at each pose (per payload, split in
/// chunks of options.chunk_poses over threads), identifies every stop and returns one sample
/// per stop, payloads in the order given; unidentified stops are kept with status failed.
/// Throws InvalidArgument for bad options, a payload out of range or a pose outside limits.
CalibrationDataset calibrate_on_twin(const RobotDescription& robot,
                                     const std::vector<std::vector<double>>& poses_rad,
                                     const CalibrationOptions& options);

}  // namespace settle
