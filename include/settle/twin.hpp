#pragma once
/// \file twin.hpp
/// The time-domain digital twin: a Robot (MuJoCo rigid links, settle's elastic joints) driven
/// through a position controller at a command rate, with an accelerometer at the TCP and
/// encoders on the motors. docs/twin.md says what is modelled and what is not.
///
/// Model. Each MJCF hinge carries the link; its spring–damper τ = τ_s(φ) + β K_t(φ) φ̇, with
/// φ = θ_motor − θ_link (φ = −θ_link for a hinge no motor drives), is the only torque acting on
/// it besides gravity. The motor angle θ_motor is kinematic: it follows the controller's
/// reference through the servo filter whatever the link does. One hinge per joint with an
/// ideal motor (rather than a second hinge per joint with rotor inertia and a simulated
/// servo loop) because the harmonic drive's ratio of ~100 makes the reflected rotor inertia
/// and the position loop stiff against the link: the link modes are then exactly the
/// clamped-motor modes of Robot::modes(), the ground truth the twin must reproduce, and the
/// state is half as large.
///
/// Controller. Setpoints arrive once per command period T. With CommandInterpolation::linear the
/// reference moves linearly from the previous setpoint to the new one over the period
/// (Dobot's ServoJ(t = T), UR's servoj): setpoint k is reached at (k + 1) T. With
/// CommandInterpolation::hold it jumps to the setpoint. The motor follows the reference through a
/// critically damped second-order servo filter of bandwidth servo_bandwidth_hz (0: the motor
/// is the reference).
///
/// Integration. Classic RK4 on (q, q̇, θ_motor, θ̇_motor); the step divides the command period
/// evenly and is at most max_step_s, smaller when the stiffest mode needs it (RK4's stability
/// bound on the linearisation at the start pose, with a 0.7 margin). MuJoCo's rigid-body terms
/// (CRB mass matrix, RNE bias forces: gravity, Coriolis, centrifugal) are evaluated exactly at
/// every step's end, where the sensors are read; at the three inner stages they are
/// extrapolated in time by the cubic through the last four step ends (TwinConfig::
/// rigid_terms_every_stage evaluates them at every stage instead). The springs, dampers,
/// friction, hysteresis and servo — the fast dynamics — are evaluated exactly at every stage.
/// The extrapolation error is O(h⁴) in the slowly varying rigid terms, so the scheme keeps
/// RK4's fourth order while it runs MuJoCo's pipeline once per step instead of four times.
/// Sensor values are interpolated to the sample instants by a causal cubic through the last
/// four steps.

#include <array>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <numbers>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "settle/robot.hpp"
#include "settle/trajectory.hpp"

namespace settle {

/// The TCP accelerometer: specific force (acceleration minus gravity, so +1 g up at rest) in
/// the sensor site's frame, sampled, with white noise, clipped to the range and quantised.
/// Defaults: the paper's sensor (Table 2: ±16 g, 0.488 mg/LSB, 26.667 kHz), an IIS3DWB-class
/// part.
struct AccelerometerConfig {
  /// Sample rate [Hz], in [1, 1e6].
  double sample_rate_hz = 26667.0;
  /// Full-scale range ±range [m/s²], > 0.
  double range_mps2 = 16.0 * kStandardGravity;
  /// Quantisation step (one LSB) [m/s²], ≥ 0 (0: no quantisation).
  double resolution_mps2 = 0.488e-3 * kStandardGravity;
  /// White-noise density [m/s²/√Hz], ≥ 0; the per-sample standard deviation is
  /// density·√(rate/2). Default 75 µg/√Hz (an assumption: IIS3DWB-class typical).
  double noise_density_mps2_per_sqrt_hz = 75e-6 * kStandardGravity;

  /// Per-sample noise standard deviation [m/s²].
  [[nodiscard]] double noise_std_mps2() const;
  /// Throws InvalidArgument naming the field and its allowed range.
  void validate() const;
  /// A C++ expression reproducing this value.
  [[nodiscard]] std::string to_string() const;
  friend bool operator==(const AccelerometerConfig&, const AccelerometerConfig&) = default;
};

/// Settings of a Twin.
struct TwinConfig {
  /// Setpoint rate of the controller [Hz], in [1, 10000]: 33 (ServoJ), 125, 500, 1000.
  double command_rate_hz = 500.0;
  /// How the reference moves between setpoints.
  CommandInterpolation interpolation = CommandInterpolation::linear;
  /// Bandwidth of the motor's position servo [Hz], ≥ 0; 0 makes the motor the reference.
  double servo_bandwidth_hz = 40.0;
  /// Largest RK4 step [s], in (0, 2e-3]. At 1 ms the accelerometer trace of a fast 0.6 s move
  /// with 4 kg differs from a 16× finer step's by at most a fifth of the default sensor's noise
  /// (bench/twin_step_study.cpp; docs/performance.md, "Digital twin").
  double max_step_s = 1e-3;
  /// The TCP accelerometer.
  AccelerometerConfig accelerometer;
  /// Motor encoder resolution [rad], ≥ 0 (0: exact). Default 2π/2²⁰ (a 20-bit encoder on the
  /// output side; an assumption).
  double encoder_resolution_rad = 2.0 * std::numbers::pi / 1048576.0;
  /// Seed of the accelerometer noise; the same seed gives the same samples.
  std::uint64_t seed = 1;
  /// Simulate the drives' friction, hysteresis and motor limits (ElasticJointSpec::drive) where
  /// the description has them. On by default: every score of a fitted model is taken on the
  /// twin with the effects the model does not describe.
  bool drive_effects = true;
  /// Evaluate MuJoCo's mass matrix and bias forces at every RK4 stage (the plain RK4 the
  /// default scheme is checked against; 2–3× slower) instead of extrapolating them at the
  /// inner stages.
  bool rigid_terms_every_stage = false;

  /// Throws InvalidArgument naming the field and its allowed range.
  void validate() const;
  /// A C++ expression reproducing this value.
  [[nodiscard]] std::string to_string() const;
  friend bool operator==(const TwinConfig&, const TwinConfig&) = default;
};

/// Outcome of one Twin::step().
enum class StepStatus {
  /// The setpoint was used as given.
  ok,
  /// The setpoint was outside the motor limits and was clamped to them.
  clamped,
  /// The setpoint had the wrong size or a non-finite entry; the previous one was held.
  rejected,
  /// The state became non-finite; the twin no longer advances.
  diverged,
};

/// "ok", "clamped", "rejected" or "diverged".
std::string_view to_string(StepStatus status);

/// The twin. Setup (the constructor) allocates; step() and every accessor are noexcept and
/// allocate nothing. Not thread-safe; one twin per thread.
class Twin {
 public:
  /// A twin at rest at the static equilibrium of `initial_pose_rad` (size
  /// robot.motor_count()). Throws InvalidArgument for a bad config or pose.
  Twin(const Robot& robot, const TwinConfig& config, std::span<const double> initial_pose_rad);
  ~Twin();
  Twin(Twin&&) noexcept;
  Twin& operator=(Twin&&) noexcept;
  Twin(const Twin&) = delete;
  Twin& operator=(const Twin&) = delete;

  /// Sends the setpoint [rad] (size motor_count()) for the next command period and advances
  /// the simulation by that period; the samples taken during it are then in samples().
  StepStatus step(std::span<const double> setpoint_rad) noexcept;

  /// Instants [s] of the samples of the last step (time 0 = construction), ascending.
  [[nodiscard]] std::span<const double> sample_time_s() const noexcept;
  /// Accelerometer samples of the last step [m/s²]: x, y, z of sample i at 3i, 3i+1, 3i+2.
  [[nodiscard]] std::span<const double> sample_acc_mps2() const noexcept;
  /// Encoder samples of the last step [rad]: motor j of sample i at i·motor_count() + j.
  [[nodiscard]] std::span<const double> sample_encoder_rad() const noexcept;

  /// Simulated time [s] since construction.
  [[nodiscard]] double time_s() const noexcept;
  /// Command period [s].
  [[nodiscard]] double command_period_s() const noexcept;
  /// RK4 step [s].
  [[nodiscard]] double step_s() const noexcept;
  /// Number of motors.
  [[nodiscard]] std::size_t motor_count() const noexcept;
  /// Link angles [rad], size robot.dof().
  [[nodiscard]] std::span<const double> link_position_rad() const noexcept;
  /// Link speeds [rad/s], size robot.dof().
  [[nodiscard]] std::span<const double> link_velocity_rad_s() const noexcept;
  /// Motor angles [rad], size motor_count().
  [[nodiscard]] std::span<const double> motor_position_rad() const noexcept;
  /// Total mechanical energy of the links [J]: kinetic + gravitational + spring.
  [[nodiscard]] double energy_j() const noexcept;

  /// Overwrites the link state (setup-time: initial conditions for tests and experiments);
  /// the motors stay where they are. Throws InvalidArgument for wrong sizes or non-finite
  /// values.
  void set_link_state(std::span<const double> position_rad, std::span<const double> velocity_rad_s);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

/// A commanded joint trajectory, as read from a CSV file `time_s,<joint>,…` (radians). The
/// controller samples it at the command rate (linear interpolation, held beyond its ends).
struct JointCommand {
  /// Sample instants [s], finite and strictly increasing, at least one.
  std::vector<double> time_s;
  /// position_rad[j][i]: angle of motor j at time_s[i] [rad], within the motor limits.
  std::vector<std::vector<double>> position_rad;
  friend bool operator==(const JointCommand&, const JointCommand&) = default;
};

/// What simulate() records, one row per accelerometer sample.
struct SimulationLog {
  /// Sample instants [s] on the command's clock.
  std::vector<double> time_s;
  /// command_rad[j][i]: the setpoint of motor j in force at row i [rad].
  std::vector<std::vector<double>> command_rad;
  /// encoder_rad[j][i]: motor j's encoder at row i [rad].
  std::vector<std::vector<double>> encoder_rad;
  /// acc_mps2[a][i]: accelerometer axis a (x, y, z) at row i [m/s²].
  std::array<std::vector<double>, 3> acc_mps2;
  /// Link angles [rad] (size robot.dof()) at the end of the simulation: where the links came to
  /// rest (the flange's static accuracy is read from them).
  std::vector<double> final_link_rad;
  /// Number of rows.
  [[nodiscard]] std::size_t rows() const { return time_s.size(); }
  friend bool operator==(const SimulationLog&, const SimulationLog&) = default;
};

/// Runs a twin over a whole command and `settle_s` seconds after its last sample, starting at
/// rest at its first sample. Throws InvalidData for a command that does not fit the robot
/// (joint count, lengths, time order, limits; `source` names it in messages) and
/// InvalidArgument for a bad config or settle time, NoResult if the simulation diverges.
SimulationLog simulate(const Robot& robot, const TwinConfig& config, const JointCommand& command,
                       double settle_s, std::string_view source = "command");

/// simulate() for a planned or shaped JointTrajectory: its interpolant is sampled at the
/// command rate (resample()), so the controller receives the trajectory itself rather than
/// straight lines between sparse samples. Errors as above; a joint count that does not match
/// the robot is InvalidData naming `source`.
SimulationLog simulate(const Robot& robot, const TwinConfig& config,
                       const JointTrajectory& trajectory, double settle_s,
                       std::string_view source = "trajectory");

/// `limits` slowed, when it must be, so that the move from `from_rad` to `to_rad` planned with
/// them (plan_move with `profile`) needs at most `torque_fraction` of each motor's peak torque
/// (DriveEffects::motor_peak_torque_nm): velocity ÷ k, acceleration ÷ k², jerk ÷ k³ stretch the
/// move k times in time, which divides its dynamic torque |J_r q̈ + τ(q, q̇, q̈) − g(q)| by k²
/// (rigid-body inverse dynamics of `robot` at 500 Hz) while the gravity torque g(q) stays. k is
/// the smallest ≥ 1 that fits (unchanged limits when the move fits or no motor has a peak
/// torque). Throws InvalidData naming the joint when gravity alone needs more than the fraction
/// of the peak somewhere on the path (no duration fits), InvalidArgument unless the fraction is
/// in (0, 1].
JointLimits torque_feasible_limits(const Robot& robot, std::span<const double> from_rad,
                                   std::span<const double> to_rad, const JointLimits& limits,
                                   Profile profile, double torque_fraction = 0.9);

}  // namespace settle
