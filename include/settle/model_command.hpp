#pragma once
/// \file model_command.hpp
/// Model-based commands: the setpoint sequence that makes the *link* of an elastic-joint arm
/// follow a planned path and come to rest at its target, computed from a fitted model of the
/// arm rather than by convolving the command with a shaper.
///
/// Method (flatness-based inversion of the elastic-joint dynamics; Spong 1987, "Modeling and
/// control of elastic joint robots", J. Dyn. Sys. Meas. Control 109(4):310, DOI
/// 10.1115/1.3143860; De Luca 1998, "Trajectory planning and control for robots with elastic
/// joints", in: Control Problems in Robotics and Automation, Springer, DOI
/// 10.1007/BFb0015077): the planned path is taken as the *link-side* reference q_d(t), made
/// smooth enough for the inversion (optional box smoothing or a shaper on it), then
/// 1. the joint torques that move the links along it: τ_d = M(q_d) q̈_d + c(q_d, q̇_d) + g(q_d)
///    (MuJoCo's recursive Newton–Euler on the model's links, payload merged);
/// 2. the spring torque u that delivers τ_d through the joint's spring–damper
///    τ = τ_s(φ) + β K_t(φ) φ̇ = u + β u̇: u solves β u̇ + u = τ_d (exactly, causally);
/// 3. the deflection through the model's nonlinear stiffness law, φ = τ_s⁻¹(u), and the motor
///    angle θ = q_d + φ: the gravity sag is compensated at rest, the dynamic deflection on the
///    way, each joint on the segment of its law that its torque puts it on;
/// 4. the controller: a position servo modelled as a critically damped second-order filter of
///    bandwidth ω_s is inverted, r = θ + 2θ̇/ω_s + θ̈/ω_s² (when the bandwidth is known), and
///    the setpoints are placed so that the controller's interpolation between them reproduces
///    r (linear interpolation: a −T²/12 r̈ correction of its smoothing; hold: sampled half a
///    period ahead).
/// The start is where the arm is: at rest at the first planned pose, links sagged under
/// gravity by the model's equilibrium; the reference blends from that sagged pose to the
/// planned path over the first move, so the first setpoint is the first planned pose.
///
/// Everything the generator reads is the model's: a Robot built from a fitted description
/// (PhysicsPoseModel::fitted_description()), never the twin it is scored on. docs/commands.md
/// has the measurements that chose the defaults.

#include <cstddef>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "settle/design.hpp"
#include "settle/physics_model.hpp"
#include "settle/robot.hpp"
#include "settle/servo.hpp"
#include "settle/shaper.hpp"
#include "settle/trajectory.hpp"

namespace settle {

/// What a robot controller does with a stream of joint setpoints: the part of it the model
/// command inverts.
struct ControllerModel {
  /// Setpoint rate [Hz], in (0, 10000].
  double command_rate_hz = 500.0;
  /// How the controller moves between setpoints.
  CommandInterpolation interpolation = CommandInterpolation::linear;
  /// Bandwidth of the motor's position servo [Hz] (a critically damped second-order lag),
  /// ≥ 0; 0: not inverted (the motor is taken to be the reference).
  double servo_bandwidth_hz = 0.0;

  /// Throws InvalidArgument naming the field and its allowed range.
  void validate() const;
  /// A C++ expression reproducing this value.
  [[nodiscard]] std::string to_string() const;
  friend bool operator==(const ControllerModel&, const ControllerModel&) = default;
};

/// The controller at `command_rate_hz` with a fitted servo lag (servo.hpp) when there is one:
/// its bandwidth and interpolation; else no lag inverted, linear interpolation.
ControllerModel controller_from(const std::optional<ServoEstimate>& servo, double command_rate_hz);

/// Options of model_command().
struct ModelCommandOptions {
  /// The controller the setpoints go to.
  ControllerModel controller;
  /// Width of each smoothing box [s], applied `smoothing_boxes` times to the reference (a
  /// causal moving average: it delays the end of the motion by boxes × width). 0: no
  /// smoothing (a C² plan, such as settle's S-curve, needs none unless the servo is inverted,
  /// which needs a C³ reference). Negative: that many (absolute value) periods of the model's
  /// first mode at the target, e.g. −0.5 for half a period. 10 ms by default: enough for the
  /// servo inversion (docs/commands.md has the measurements).
  double smoothing_s = 0.01;
  /// Number of smoothing boxes, in [0, 4].
  std::size_t smoothing_boxes = 1;
  /// An optional shaper applied to the plan before the inversion (robustness against model
  /// error, at the cost of its duration).
  std::optional<Shaper> shaper;
  /// The links already rest at the plan's first pose (a previous model command compensated
  /// the sag there), rather than sagged below it at rest at the first pose: no sag is taken
  /// out on the first move, and the first setpoint is the compensated first pose.
  bool start_compensated = false;
  /// Internal time step of the inversion [s], in (0, 1e-3]; it divides the command period.
  double step_s = 2.5e-4;
  /// Limits the setpoints are checked against (velocity and acceleration per joint, position
  /// limits when given); empty velocity vector: only the robot's position limits are checked.
  JointLimits limits{{}, {}, {}, {}, {}};

  /// Throws InvalidArgument naming the field and its allowed range.
  void validate() const;
  /// A C++ expression reproducing this value.
  [[nodiscard]] std::string to_string() const;
  friend bool operator==(const ModelCommandOptions&, const ModelCommandOptions&) = default;
};

/// The result of model_command().
struct ModelCommand {
  /// The setpoints, one per command period from the plan's start, motor angles [rad], in the
  /// plan's joint names; its last sample holds the compensated final pose.
  JointTrajectory command;
  /// The link-side reference the setpoints make the model follow, on the same times.
  JointTrajectory link_reference;
  /// The setpoints' end minus the plan's end [s]: what the smoothing and shaper add.
  double delay_s = 0.0;
  /// The final setpoint [rad]: the target plus the model's static deflection there.
  std::vector<double> final_pose_rad;
  /// final_pose_rad minus the plan's final pose [rad] (the gravity sag compensated).
  std::vector<double> static_compensation_rad;
  /// Largest |velocity| [rad/s] and |acceleration| [rad/s²] of the setpoints per joint (finite
  /// differences on the command grid).
  MotionPeaks peaks;
  /// A C++ expression reproducing this value.
  [[nodiscard]] std::string to_string() const;
  friend bool operator==(const ModelCommand&, const ModelCommand&) = default;
};

/// The setpoints that make `model`'s links follow `plan` (motor-space, one column per motor,
/// taken as the link-side reference) and rest at its last pose. Throws InvalidArgument for
/// bad options or a plan whose joint count differs from the robot's motors; InvalidData
/// naming the joint, the time, the value and the limit when a setpoint leaves the position,
/// velocity or acceleration limits; NoResult when the model has no static equilibrium on
/// the path.
ModelCommand model_command(const Robot& model, const JointTrajectory& plan,
                           const ModelCommandOptions& options = {});

/// Options of model_command() on a physics pose model: what `settle shape --method model`
/// takes besides the model, the plan and the payload.
struct PhysicsCommandOptions {
  /// Setpoint rate of the controller [Hz] (ControllerModel::command_rate_hz).
  double command_rate_hz = 500.0;
  /// Servo bandwidth to invert [Hz]; unset: the model's fitted servo lag
  /// (PhysicsPoseModel::servo; without one no lag is inverted).
  std::optional<double> servo_bandwidth_hz;
  /// Width of the smoothing box of the reference [s] (ModelCommandOptions::smoothing_s).
  double smoothing_s = 0.01;
  /// A robust shaper on top: its kind, designed on the command grid for the model's two lowest
  /// predicted modes at the plan's final pose; unset: none.
  std::optional<ShaperKind> shaper;
  /// That shaper's vibration tolerance (ei, ei2, ei3 and si only); unset: the design default.
  std::optional<double> vtol;
  /// How the errors name the plan (the CLI gives its file name).
  std::string plan_name = "the plan";

  /// Throws InvalidArgument for a vtol without a shaper or on a shaper without a tolerance
  /// (the messages of model_command()); the rate, bandwidth and smoothing are checked as
  /// ModelCommandOptions.
  void validate() const;
  /// A C++ expression reproducing this value.
  [[nodiscard]] std::string to_string() const;
  friend bool operator==(const PhysicsCommandOptions&, const PhysicsCommandOptions&) = default;
};

/// The result of model_command() on a physics pose model.
struct PhysicsModelCommand {
  /// The setpoints and their figures.
  ModelCommand result;
  /// What they were generated with: the controller (command rate, interpolation and servo
  /// bandwidth inverted), the smoothing, the shaper on top and the velocity limits.
  ModelCommandOptions options;
  /// A C++ expression reproducing this value.
  [[nodiscard]] std::string to_string() const;
  friend bool operator==(const PhysicsModelCommand&, const PhysicsModelCommand&) = default;
};

/// The checks of model_command() on a physics model that need neither the model nor the plan:
/// options.validate() and the payload (InvalidArgument "--payload-kg P must be a finite mass
/// >= 0 [kg]"). model_command() runs them first; the CLI runs them before it reads any file.
void check_model_command_request(double payload_kg, const PhysicsCommandOptions& options);

/// The model command of `plan` (6 joints, taken as the link-side reference) for `model` with
/// `payload_kg` [kg], as `settle shape --method model` generates it: the robot is the model's
/// fitted description with default_payload(payload_kg), the controller is controller_from()
/// the model's servo fit at `options.command_rate_hz` (its bandwidth replaced by
/// `options.servo_bandwidth_hz` when given), the setpoints are checked against the robot's
/// motor speeds, and the optional shaper on top is designed for the model's two lowest
/// predicted modes at the plan's final pose. The model is trusted only where it was
/// calibrated. Throws InvalidArgument "--payload-kg P must be a finite mass >= 0 [kg]",
/// "--vtol sets the tolerance of the --shaper put on top of the model command; give --shaper
/// (ei, ei2, ei3 or si) or drop it" (vtol without a shaper) and "--vtol applies to ei, ei2,
/// ei3 and si; K has no tolerance to set"; InvalidData "<plan_name>: the trajectory has N
/// joints; the physics model's robot has 6", "--payload-kg P is outside the model's
/// calibrated range [LO, HI]" and "<plan_name> sample K joint J [rad] Q is outside the
/// model's calibrated range [LO, HI]" (K from 1, for every input the calibration varied);
/// and what design() and model_command() throw.
PhysicsModelCommand model_command(const PhysicsPoseModel& model, const JointTrajectory& plan,
                                  double payload_kg, const PhysicsCommandOptions& options = {});

/// The model command in a control loop: each planned segment is inverted when it is queued
/// (setup: allocates, may throw as model_command()), and step() hands out one setpoint per
/// command period, noexcept and allocation-free, holding the last one when the queue runs dry.
/// A segment starts where the previous one's plan ended; the first is run from rest with the
/// links sagged, the later ones with the links at their planned start (start_compensated), so
/// the setpoints continue from the compensated pose the previous segment ended on.
class ModelCommandStream {
 public:
  /// A stream for `model` (copied) with `options`, at rest at `start_rad` (the first setpoint
  /// until a segment is queued). Throws InvalidArgument for bad options or a bad pose.
  ModelCommandStream(const Robot& model, ModelCommandOptions options,
                     std::span<const double> start_rad);
  /// Inverts `plan` (starting at the previous segment's final planned pose, within 1e-9 rad)
  /// and queues its setpoints. Throws as model_command() and InvalidArgument for a plan that
  /// does not start there.
  void push(const JointTrajectory& plan);
  /// Writes the next setpoint [rad] into `out` (motor_count() entries) and advances; returns
  /// false when the queue is empty (the last setpoint is written again).
  bool step(std::span<double> out) noexcept;
  /// Setpoints queued and not yet handed out.
  [[nodiscard]] std::size_t pending() const noexcept;

 private:
  Robot model_;
  ModelCommandOptions options_;
  std::vector<double> planned_end_;  // the last planned pose (link side)
  std::vector<double> queue_;        // setpoints, motor_count() per period
  std::size_t next_ = 0;             // index of the next setpoint in queue_
  std::vector<double> last_;         // the last setpoint handed out
  bool pushed_ = false;              // a segment was queued (the sag is compensated after it)
};

}  // namespace settle
