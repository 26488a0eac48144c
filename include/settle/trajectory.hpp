#pragma once
/// \file trajectory.hpp
/// Joint-space trajectories and their offline shaping.
///
/// A JointTrajectory is a sampled motion of N joints with an interpolant: by default the C²
/// quintic Hermite polynomial that matches position, velocity and acceleration at both ends
/// of each interval (how ros2_control's joint_trajectory_controller interpolates points that
/// carry all three), or the C¹ cubic Hermite on position and velocity, which represents
/// motions whose acceleration steps (a trapezoidal profile) exactly. Before its first sample a
/// trajectory holds the first position at rest, after its last sample the last position.
/// Positions-only data gets its velocities and accelerations from the not-a-knot cubic spline
/// through the positions, which either interpolant then reproduces exactly, so the
/// interpolant and the derived values agree.
///
/// Planning: rest-to-rest moves and paths with stops under per-joint velocity, acceleration
/// and jerk limits, with trapezoidal or jerk-limited (S-curve, seven-phase) profiles. All
/// joints follow one normalised profile: the path is a straight line in joint space, every
/// joint starts, switches and stops at the same instants, and the profile is the fastest one
/// that keeps every joint within its limits. A planned trajectory holds a sample at every
/// switching instant, so its interpolant is the profile exactly; resample() puts it on a
/// command rate.
///
/// Shaping: the shaped motion is Σ_i A_i q(t − t_i), every term evaluated exactly at its
/// shifted time (no delay is rounded to a sample), at any output rate. With several shapers
/// (one per segment of a path) each segment's increment is shaped by its own shaper and the
/// results are superposed, so nothing jumps when the shaper changes.

#include <limits>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "settle/shaper.hpp"

namespace settle {

/// How a trajectory is interpolated between its samples.
enum class Interpolation {
  /// Quintic Hermite on position, velocity and acceleration: C², exact for any motion that is
  /// a polynomial of degree ≤ 5 between samples (an S-curve sampled at its switching instants).
  quintic,
  /// Cubic Hermite on position and velocity: C¹, exact for motion that is a polynomial of
  /// degree ≤ 3 between samples; the acceleration may step at a sample (a trapezoidal profile
  /// sampled at its switching instants). The interpolant does not read the stored
  /// accelerations; they are the ones just after each sample (just before, at the last).
  cubic
};

/// "quintic" or "cubic".
std::string_view to_string(Interpolation interpolation);

/// A sampled joint-space trajectory of N ≥ 1 joints at M ≥ 1 strictly increasing times.
/// Build it with make_trajectory(), which validates it and derives missing derivatives.
struct JointTrajectory {
  /// Joint names, N of them (the trajectory CSV's column names), each non-empty.
  std::vector<std::string> joint_names;
  /// Sample times [s], M of them, finite and strictly increasing; uniform or not.
  std::vector<double> time_s;
  /// positions_rad[j][k]: position of joint j at time_s[k] [rad]; N × M, finite.
  std::vector<std::vector<double>> positions_rad;
  /// velocities_rad_s[j][k] [rad/s]; N × M, finite.
  std::vector<std::vector<double>> velocities_rad_s;
  /// accelerations_rad_s2[j][k] [rad/s²]; N × M, finite.
  std::vector<std::vector<double>> accelerations_rad_s2;
  /// The interpolant between samples.
  Interpolation interpolation = Interpolation::quintic;

  /// Number of joints N.
  [[nodiscard]] std::size_t joints() const { return joint_names.size(); }
  /// Number of samples M.
  [[nodiscard]] std::size_t samples() const { return time_s.size(); }
  /// First sample time [s] (0 for an empty trajectory).
  [[nodiscard]] double start_time_s() const { return time_s.empty() ? 0.0 : time_s.front(); }
  /// Last sample time [s] (0 for an empty trajectory).
  [[nodiscard]] double end_time_s() const { return time_s.empty() ? 0.0 : time_s.back(); }
  /// Throws InvalidArgument naming the offending joint, sample and value unless N ≥ 1, M ≥ 1,
  /// every array has the sizes above, every value is finite and the times strictly increase.
  void validate() const;
  /// A C++ expression reproducing this value.
  [[nodiscard]] std::string to_string() const;
  friend bool operator==(const JointTrajectory&, const JointTrajectory&) = default;
};

/// Builds and validates a trajectory. `positions_rad` is N × M (one vector per joint). With
/// `velocities_rad_s` and `accelerations_rad_s2` both empty, they are derived from the
/// not-a-knot cubic spline through the positions (M = 1: at rest; M = 2: the straight line;
/// M = 3: the parabola); otherwise both must be given, N × M. Throws InvalidArgument.
JointTrajectory make_trajectory(std::vector<std::string> joint_names, std::vector<double> time_s,
                                std::vector<std::vector<double>> positions_rad,
                                std::vector<std::vector<double>> velocities_rad_s = {},
                                std::vector<std::vector<double>> accelerations_rad_s2 = {},
                                Interpolation interpolation = Interpolation::quintic);

/// "J1", "J2", …, "JN".
std::vector<std::string> default_joint_names(std::size_t joints);

/// The state of every joint at one time: N values each.
struct JointState {
  /// Positions [rad].
  std::vector<double> position_rad;
  /// Velocities [rad/s].
  std::vector<double> velocity_rad_s;
  /// Accelerations [rad/s²].
  std::vector<double> acceleration_rad_s2;
  /// Jerks [rad/s³]; the interpolant's jerk may step at a sample, where the value after it
  /// is reported.
  std::vector<double> jerk_rad_s3;
  /// A C++ expression reproducing this value.
  [[nodiscard]] std::string to_string() const;
  friend bool operator==(const JointState&, const JointState&) = default;
};

/// The interpolant of `trajectory` at any finite time [s] (holding at rest outside the
/// samples). Throws InvalidArgument for a non-finite time or an invalid trajectory.
JointState evaluate(const JointTrajectory& trajectory, double time_s);

/// The trajectory's interpolant sampled at the given strictly increasing, finite times [s];
/// the result keeps the interpolation kind.
JointTrajectory resample(const JointTrajectory& trajectory, std::span<const double> time_s);

/// The trajectory's interpolant sampled at a command rate [Hz] (> 0, finite): times
/// t_0 + k / rate from the first sample until the first grid time at or after the last, which
/// therefore holds the final position exactly.
JointTrajectory resample(const JointTrajectory& trajectory, double sample_rate_hz);

/// True when the sample spacing is constant within 1e-9 relative (a trajectory of one or two
/// samples is uniform).
bool is_uniform(const JointTrajectory& trajectory);

/// Peak magnitudes of velocity, acceleration and jerk, one value per joint.
struct MotionPeaks {
  /// max |q̇| per joint [rad/s].
  std::vector<double> velocity_rad_s;
  /// max |q̈| per joint [rad/s²].
  std::vector<double> acceleration_rad_s2;
  /// max |q⃛| per joint [rad/s³]; steps of the acceleration at samples (a cubic-Hermite
  /// trajectory) are impulses of jerk and are not counted.
  std::vector<double> jerk_rad_s3;
  /// A C++ expression reproducing this value.
  [[nodiscard]] std::string to_string() const;
  friend bool operator==(const MotionPeaks&, const MotionPeaks&) = default;
};

/// The exact suprema of |velocity|, |acceleration| and |jerk| of the trajectory's interpolant
/// over all time (per interval, at the end points and at the real roots of the next
/// derivative). Throws InvalidArgument for an invalid trajectory.
MotionPeaks peaks(const JointTrajectory& trajectory);

/// Per-joint kinematic limits for planning. Every vector has one entry per joint.
struct JointLimits {
  /// Velocity limits [rad/s], > 0.
  std::vector<double> velocity_rad_s;
  /// Acceleration limits [rad/s²], > 0.
  std::vector<double> acceleration_rad_s2;
  /// Jerk limits [rad/s³], > 0; used by the S-curve profile only.
  std::vector<double> jerk_rad_s3;
  /// Lower position limits [rad]; empty = unlimited.
  std::vector<double> position_min_rad;
  /// Upper position limits [rad]; empty = unlimited.
  std::vector<double> position_max_rad;

  /// Throws InvalidArgument unless every vector has `joints` entries (the position limits may
  /// be empty), the rate limits are finite and > 0 and min < max.
  void validate(std::size_t joints) const;
  /// A C++ expression reproducing this value.
  [[nodiscard]] std::string to_string() const;
  friend bool operator==(const JointLimits&, const JointLimits&) = default;
};

/// The shape of a point-to-point velocity profile.
enum class Profile {
  /// Bang-coast-bang acceleration: velocity and acceleration limited, acceleration steps.
  trapezoid,
  /// Seven-phase jerk-limited profile: velocity, acceleration and jerk limited.
  scurve
};

/// "trapezoid" or "scurve".
std::string_view to_string(Profile profile);
/// Parses "trapezoid" or "scurve"; throws InvalidArgument listing both otherwise.
Profile parse_profile(std::string_view name);

/// A rest-to-rest path through waypoints, stopping at each.
struct PathRequest {
  /// Waypoints [rad], W ≥ 2, each with N entries: the path starts at the first, stops at
  /// every intermediate one for dwell_s, and ends at the last.
  std::vector<std::vector<double>> waypoints_rad;
  /// Per-joint limits (N entries each); a robot's are motion_limits() of its description
  /// (robot.hpp).
  JointLimits limits;
  /// Velocity profile of every move.
  Profile profile = Profile::scurve;
  /// Time spent at rest at each intermediate waypoint [s], finite, ≥ 0.
  double dwell_s = 0.0;
  /// Per intermediate waypoint rest [s] (W − 2 entries, each finite, ≥ 0), overriding dwell_s
  /// when not empty: a path may pass through a waypoint without resting (0) and rest at the
  /// next (calibration approaches each stop from an excitation pre-pose).
  std::vector<double> dwells_s;
  /// Time the path starts [s], finite.
  double start_time_s = 0.0;
  /// Joint names (N of them); empty means J1 … JN.
  std::vector<std::string> joint_names;

  /// A C++ expression reproducing this value.
  [[nodiscard]] std::string to_string() const;
  friend bool operator==(const PathRequest&, const PathRequest&) = default;
};

/// A planned path: the sampled trajectory and when each move starts and ends.
struct PlannedPath {
  /// One sample at every instant where a profile switches (departures, phase changes,
  /// arrivals) with the profile's exact position, velocity and acceleration, so that its
  /// interpolant (quintic for the S-curve, cubic for the trapezoid) is the planned motion
  /// itself; the last sample is the final arrival and holds the last waypoint exactly. Use
  /// resample() for a command rate.
  JointTrajectory trajectory;
  /// When move m (waypoint m → m + 1) starts [s]; W − 1 entries.
  std::vector<double> departure_times_s;
  /// When move m reaches waypoint m + 1 and comes to rest [s]; W − 1 entries.
  std::vector<double> arrival_times_s;
  /// A C++ expression reproducing this value.
  [[nodiscard]] std::string to_string() const;
  friend bool operator==(const PlannedPath&, const PlannedPath&) = default;
};

/// Plans a path (see PathRequest). A move between equal waypoints takes no time. Throws
/// InvalidArgument for bad sizes, non-finite values, bad limits or a waypoint outside the
/// position limits.
PlannedPath plan_path(const PathRequest& request);

/// One rest-to-rest move from `from_rad` to `to_rad` (N entries each) under `limits`: the
/// trajectory of plan_path() with two waypoints.
JointTrajectory plan_move(std::span<const double> from_rad, std::span<const double> to_rad,
                          const JointLimits& limits, Profile profile = Profile::scurve);

/// Options of offline shaping.
struct ShapeOptions {
  /// Output sample rate [Hz]: 0 keeps the input's sample times, extended before the first
  /// (at the first spacing) and after the last (at the last spacing) until the whole shaped
  /// motion is covered; > 0 samples at t_start + k / rate, where t_start is the input's first
  /// time (moved earlier by the centring, if any). Either way the last output sample is at or
  /// after the end of the shaped motion and holds the final position exactly.
  double sample_rate_hz = 0.0;
  /// Advance every shaper by its centroid Σ A_i t_i so the shaped motion has zero mean lag
  /// behind the input (for offline use: the output then starts before the input).
  bool centre_delay = false;
  /// A C++ expression reproducing this value.
  [[nodiscard]] std::string to_string() const;
  friend bool operator==(const ShapeOptions&, const ShapeOptions&) = default;
};

/// One shaper for one segment of a path.
struct SegmentShaper {
  /// Time the segment starts [s]: the segment shapes the motion between its start and the
  /// next segment's start. The first segment also shapes everything before its start and the
  /// last everything after. Start times are finite and strictly increasing.
  double start_time_s = 0.0;
  /// The segment's shaper; usually designed for the mode at the pose where the segment stops.
  Shaper shaper;
  /// A C++ expression reproducing this value.
  [[nodiscard]] std::string to_string() const;
  friend bool operator==(const SegmentShaper&, const SegmentShaper&) = default;
};

/// The result of offline shaping.
struct ShapeResult {
  /// The shaped trajectory: same joint names and interpolation, exact shaped positions,
  /// velocities and accelerations at the output times.
  JointTrajectory trajectory;
  /// Exact peaks of the input's interpolant (see peaks()).
  MotionPeaks unshaped;
  /// Peaks of the shaped velocity, acceleration and jerk over the output samples, each
  /// evaluated exactly as Σ A_i q^(n)(t − t_i).
  MotionPeaks shaped;
  /// True when every shaped peak is within the unshaped one (1e-9 relative). Always true for
  /// one positive shaper (each shaped value is a convex combination of unshaped ones);
  /// negative amplitudes, or segments whose shaped motions overlap, can break it.
  bool within_unshaped_peaks = true;
  /// A C++ expression reproducing this value.
  [[nodiscard]] std::string to_string() const;
  friend bool operator==(const ShapeResult&, const ShapeResult&) = default;
};

/// Shapes every joint of `trajectory` with `shaper`: y(t) = Σ_i A_i q(t − t_i), evaluated as
/// q(t − t_n) + Σ_i A_i (q(t − t_i) − q(t − t_n)) so that the shaped motion starts from the
/// first and ends on the last input position exactly. Throws InvalidArgument for an invalid
/// trajectory, shaper or options, or an output of more than 1e8 values.
ShapeResult shape(const JointTrajectory& trajectory, const Shaper& shaper,
                  const ShapeOptions& options = {});

/// Shapes each segment's increment with its own shaper and superposes them:
/// y(t) = q(t₀) + Σ_s Σ_i A_{s,i} Δ_s(t − t_{s,i}), Δ_s(τ) = q(clamp(τ, b_s, b_{s+1})) − q(b_s).
/// Every term is continuous, so nothing jumps at a switch; the increments sum to the whole
/// motion, so the final position is exact. When each stop lasts at least the duration of the
/// shaper of the move that ends there, the shaped moves do not overlap and, for positive
/// shapers, the shaped command never steps further between samples than the unshaped one;
/// shorter stops let a long shaper's tail overlap the next move, whose steps then add.
/// Throws InvalidArgument as shape() does, and for no segments or start times that do not
/// strictly increase.
ShapeResult shape(const JointTrajectory& trajectory, std::span<const SegmentShaper> segments,
                  const ShapeOptions& options = {});

}  // namespace settle
