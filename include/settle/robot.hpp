#pragma once
/// \file robot.hpp
/// Robot descriptions (data/robots/: a MuJoCo MJCF file for the rigid links plus a JSON
/// parameter set for the elastic joints), kinematics, the mass matrix and the modal analysis
/// of the elastic model at a rest pose: the ground truth the identification, the pose model
/// and the twin are tested against.
///
/// Two sets of coordinates appear here. The *pose* (size motor_count()) is what the robot is
/// commanded: one angle per motor, on the motor side of the elastic joints. The *link
/// configuration* (size dof()) is one angle per hinge of the MJCF model, on the link side;
/// it differs from the pose by the elastic deflection, and the rig's ruler has hinges that no
/// motor drives (their spring pulls them back to 0).
///
/// motion_limits() turns a description's motor speeds and ranges into planning limits.

#include <array>
#include <cstddef>
#include <filesystem>
#include <memory>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include <Eigen/Dense>

#include "settle/error.hpp"
#include "settle/mode.hpp"
#include "settle/trajectory.hpp"

struct mjModel_;

namespace settle {

class RobotWorkspaces;

/// Standard gravity g0 [m/s²]: the twin's gravity and the accelerometer's "g".
inline constexpr double kStandardGravity = 9.80665;

/// How the controller moves between setpoints.
enum class CommandInterpolation {
  /// Linearly from the previous setpoint to the new one over one command period (ServoJ).
  linear,
  /// Jump to the new setpoint at the start of the period (zero-order hold).
  hold,
};

/// "linear" or "hold".
std::string_view to_string(CommandInterpolation interpolation);

/// Torsional stiffness law of an elastic joint.
enum class StiffnessLaw {
  /// τ = K₁ φ.
  linear,
  /// The harmonic-drive catalog's three-segment law: slope K₁ up to the torque T₁, K₂ up to T₂,
  /// K₃ beyond; odd in the deflection φ. The tangent stiffness, hence the frequency, depends on
  /// the static torque (gravity, so pose and payload).
  piecewise,
};

/// "linear" or "piecewise".
std::string_view to_string(StiffnessLaw law);

/// Spring torque of one elastic joint as a function of its deflection φ = θ_motor − θ_link
/// (for a hinge no motor drives, φ = −θ_link).
struct JointStiffness {
  /// The law; `linear` uses stiffness_nm_per_rad[0] only.
  StiffnessLaw law = StiffnessLaw::linear;
  /// Segment slopes K₁, K₂, K₃ [N·m/rad], each > 0 (linear: K₁).
  std::array<double, 3> stiffness_nm_per_rad{1e5, 1e5, 1e5};
  /// Torque thresholds T₁ < T₂ [N·m] where the slope changes (piecewise only), > 0.
  std::array<double, 2> threshold_nm{0.0, 0.0};

  /// Spring torque τ(φ) [N·m] for a deflection φ [rad]; odd, continuous, increasing.
  [[nodiscard]] double torque_nm(double deflection_rad) const noexcept;
  /// Tangent stiffness dτ/dφ [N·m/rad] at φ (at a breakpoint: the slope above it).
  [[nodiscard]] double tangent_nm_per_rad(double deflection_rad) const noexcept;
  /// Torque [N·m] and tangent [N·m/rad] at φ in one pass (the twin's inner loop).
  void evaluate(double deflection_rad, double& torque_nm,
                double& tangent_nm_per_rad) const noexcept;
  /// Stored energy ∫₀^φ τ dφ [J].
  [[nodiscard]] double energy_j(double deflection_rad) const noexcept;
  /// The deflection [rad] at which the spring carries `torque_nm` (inverse of torque_nm()).
  [[nodiscard]] double deflection_rad(double torque_nm) const noexcept;
  /// The largest slope [N·m/rad] (K₁ for linear, max K for piecewise).
  [[nodiscard]] double max_stiffness_nm_per_rad() const noexcept;
  /// Throws InvalidData naming `what` unless the slopes are finite and > 0 and, for piecewise,
  /// 0 < T₁ < T₂ finite.
  void validate(std::string_view what) const;

  /// A C++ expression reproducing this value.
  [[nodiscard]] std::string to_string() const;
  friend bool operator==(const JointStiffness&, const JointStiffness&) = default;
};

/// One motor: a commanded joint of the robot. Its position limits are the `range` of the
/// MJCF hinge it drives.
struct MotorSpec {
  /// Name used in messages and as the default trajectory column ("J1", "motor").
  std::string name;
  /// Name of the MJCF hinge the motor drives through its elastic joint.
  std::string joint;
  /// Maximum joint speed [rad/s], > 0 (informational: planners use it; the twin does not).
  double max_speed_rad_s = 1.0;
  friend bool operator==(const MotorSpec&, const MotorSpec&) = default;
};

/// What a harmonic drive does beyond its stiffness law: friction in the output bearing,
/// hysteresis of the flexspline, and the limits of the motor behind it. The twin simulates
/// these (TwinConfig::drive_effects); no pose model fits them, which is the point: the twin a
/// fitted model is scored on must hold effects the model does not (docs/twin.md). Zero
/// means absent.
struct DriveEffects {
  /// Coulomb friction on the hinge [N·m], ≥ 0: −F_c tanh(q̇ / friction_speed).
  double coulomb_nm = 0.0;
  /// Speed below which the Coulomb term is smoothed [rad/s], > 0.
  double friction_speed_rad_s = 0.05;
  /// Viscous friction on the hinge [N·m·s/rad], ≥ 0.
  double viscous_nm_s_per_rad = 0.0;
  /// Hysteresis (Dahl 1976): a torque z in parallel with the spring, ż = σ (φ̇ − |φ̇| z / T_h),
  /// saturating at ±T_h = hysteresis_nm [N·m] (≥ 0); the zero-torque width of a saturated loop
  /// is 2 T_h / K₁ (the catalog's hysteresis loss).
  double hysteresis_nm = 0.0;
  /// σ of the hysteresis [N·m/rad], ≥ 0 (> 0 when hysteresis_nm > 0).
  double hysteresis_stiffness_nm_per_rad = 0.0;
  /// Peak torque the motor delivers at the output [N·m], ≥ 0 (0: unlimited); with
  /// rotor_inertia_kgm2 it bounds the motor's acceleration: |J_r θ̈ + τ_joint| ≤ peak.
  double motor_peak_torque_nm = 0.0;
  /// Rotor inertia reflected to the output [kg·m²], ≥ 0.
  double rotor_inertia_kgm2 = 0.0;
  /// Speed the motor saturates at [rad/s], ≥ 0 (0: unlimited).
  double motor_max_speed_rad_s = 0.0;

  /// True when any effect is present.
  [[nodiscard]] bool any() const;
  /// Throws InvalidData naming `what` and the field unless every value is finite and in range.
  void validate(std::string_view what) const;
  /// A C++ expression reproducing this value.
  [[nodiscard]] std::string to_string() const;
  friend bool operator==(const DriveEffects&, const DriveEffects&) = default;
};

/// One elastic hinge of the MJCF model.
struct ElasticJointSpec {
  /// Name of the MJCF hinge.
  std::string joint;
  /// Index into RobotDescription::motors of the motor on the other side of the spring, or −1
  /// for a passive hinge whose spring pulls it to 0 (the rig's ruler).
  int motor = -1;
  /// The spring law.
  JointStiffness stiffness;
  /// Friction, hysteresis and motor limits of the drive (the twin's; none by default).
  DriveEffects drive;
  friend bool operator==(const ElasticJointSpec&, const ElasticJointSpec&) = default;
};

/// Where and how a payload attaches.
struct PayloadSpec {
  /// MJCF body the payload is rigidly attached to (the flange's body).
  std::string body;
  /// Largest allowed payload mass [kg], ≥ 0.
  double max_kg = 0.0;
  /// Default centre of mass of a payload in the body frame [m].
  std::array<double, 3> com_m{0.0, 0.0, 0.0};
  /// Default radius of gyration of a payload about its centre of mass [m] (inertia m r² about
  /// each axis).
  double radius_of_gyration_m = 0.0;
  friend bool operator==(const PayloadSpec&, const PayloadSpec&) = default;
};

/// A robot description as read from data/robots/<name>.json (see docs/twin.md).
struct RobotDescription {
  /// Short name ("cr16", "rig").
  std::string name;
  /// One-line description.
  std::string title;
  /// Absolute path of the MJCF file with the rigid links (resolved against the JSON's folder).
  std::filesystem::path mjcf;
  /// MJCF site of the tool centre point: forward kinematics and modal TCP directions.
  std::string tcp_site;
  /// MJCF accelerometer sensor the twin samples (its site is the sensor frame).
  std::string accelerometer;
  /// Factor on every link mass and inertia of the MJCF (the unmodelled mass), > 0.
  double mass_scale = 1.0;
  /// Stiffness-proportional damping D = β K_t [s], ≥ 0: each joint's damping is β times its
  /// tangent stiffness, so mode k has ζ_k ≈ β ω_k / 2.
  double damping_beta_s = 0.0;
  /// Payload attachment and limits.
  PayloadSpec payload;
  /// A rest pose [rad], size motors.size(), within the limits: the default of `settle modes`.
  std::vector<double> home_rad;
  /// The motors, in command order.
  std::vector<MotorSpec> motors;
  /// One entry per MJCF hinge, in any order.
  std::vector<ElasticJointSpec> joints;
  /// Free text: where the numbers come from.
  std::string notes;
  friend bool operator==(const RobotDescription&, const RobotDescription&) = default;
};

/// `description` without its drives' friction, hysteresis and motor limits: the arm
/// TwinConfig::drive_effects = false simulates, whose small-amplitude modes have no σ.
[[nodiscard]] RobotDescription without_drive_effects(RobotDescription description);

/// The folder holding robots/, the first of: $SETTLE_DATA_DIR if set; the installed
/// `<prefix>/share/settle` found relative to the shared library or the executable holding this
/// code (so a moved prefix still works), or the Python package's settle/data; the source
/// tree's data/ when the code runs from the build tree it was built in; the data folder of the
/// install prefix it was configured for (a static library linked into a program outside the
/// prefix); else the source tree's data/.
std::filesystem::path data_dir();

/// Names of the robots in data_dir()/robots (the JSON files), sorted.
std::vector<std::string> robot_names();

/// Reads a description: `name_or_path` is a robot name looked up in data_dir()/robots, or a
/// path to a JSON file (anything containing '/' or ending in ".json"). Throws InvalidArgument
/// for an unknown name (listing the known ones), IoError for an unreadable file and
/// InvalidData for a malformed one.
RobotDescription read_robot_description(std::string_view name_or_path);

/// Parses the JSON text of a description as if read from `path` (its "mjcf" is relative to
/// the path's folder; the MJCF itself is not read). Throws InvalidData naming the path for
/// malformed JSON (or nesting deeper than 64 levels), a missing or mistyped key, or a value
/// outside its range: mass_scale in [1e-3, 1e3], damping_beta_s in [0, 1] s, payload max_kg
/// in [0, 1e4] kg, com_m within 10 m, radius_of_gyration_m in [0, 10] m, max_speed_deg_s in
/// [1e-3, 1e5] deg/s, stiffnesses in (0, 1e12] Nm/rad.
RobotDescription parse_robot_description(std::string_view json_text,
                                         const std::filesystem::path& path);

/// A payload rigidly attached to PayloadSpec::body.
struct Payload {
  /// Mass [kg], in [0, PayloadSpec::max_kg].
  double mass_kg = 0.0;
  /// Centre of mass in the body frame [m].
  std::array<double, 3> com_m{0.0, 0.0, 0.0};
  /// Principal moments of inertia about the centre of mass, along the body axes [kg·m²], ≥ 0.
  std::array<double, 3> inertia_kgm2{0.0, 0.0, 0.0};

  /// A C++ expression reproducing this value.
  [[nodiscard]] std::string to_string() const;
  friend bool operator==(const Payload&, const Payload&) = default;
};

/// A payload of `mass_kg` with the description's default centre of mass and radius of
/// gyration.
Payload default_payload(const RobotDescription& description, double mass_kg);

/// Position and orientation of a frame in the world (base) frame.
struct Pose {
  /// Origin [m].
  std::array<double, 3> position_m{0.0, 0.0, 0.0};
  /// Rotation matrix, row-major: columns are the frame's axes in world coordinates.
  std::array<double, 9> rotation{1, 0, 0, 0, 1, 0, 0, 0, 1};
  /// A C++ expression reproducing this value.
  [[nodiscard]] std::string to_string() const;
  friend bool operator==(const Pose&, const Pose&) = default;
};

/// Position limits and speed of one motor.
struct JointLimit {
  /// Lowest allowed angle [rad].
  double lower_rad = 0.0;
  /// Highest allowed angle [rad].
  double upper_rad = 0.0;
  /// Maximum speed [rad/s].
  double max_speed_rad_s = 0.0;
  /// A C++ expression reproducing this value.
  [[nodiscard]] std::string to_string() const;
  friend bool operator==(const JointLimit&, const JointLimit&) = default;
};

/// The static equilibrium of the elastic robot at a commanded pose: the links sag until the
/// springs carry gravity.
struct StaticState {
  /// The commanded pose [rad], size motor_count().
  std::vector<double> pose_rad;
  /// Link configuration [rad], size dof().
  std::vector<double> link_rad;
  /// Spring deflection φ per hinge [rad], size dof().
  std::vector<double> deflection_rad;
  /// Spring torque per hinge [N·m] (= the gravity torque), size dof().
  std::vector<double> torque_nm;
  /// Tangent stiffness per hinge at the deflection [N·m/rad], size dof().
  std::vector<double> tangent_nm_per_rad;
  friend bool operator==(const StaticState&, const StaticState&) = default;
};

/// One mode of the linearised elastic model.
struct ElasticMode {
  /// Undamped natural frequency f = ω/2π [Hz].
  double frequency_hz = 0.0;
  /// Modal damping ratio φᵀDφ / (2ω) with φ mass-normalised; ≥ 1 for an overdamped mode.
  double damping_ratio = 0.0;
  /// Direction of the TCP translation J(q*) φ, unit length, world frame, sign chosen so the
  /// largest component is positive; zero when the mode does not move the TCP.
  std::array<double, 3> tcp_direction{0.0, 0.0, 0.0};
  /// Mode shape φ in link coordinates, size dof(), scaled to a largest |component| of 1
  /// (positive).
  std::vector<double> joint_shape;

  /// ω [rad/s].
  [[nodiscard]] double omega_rad_s() const;
  /// The mode as a settle::Mode (throws InvalidArgument when overdamped).
  [[nodiscard]] Mode to_mode() const;
  /// A C++ expression reproducing this value.
  [[nodiscard]] std::string to_string() const;
  friend bool operator==(const ElasticMode&, const ElasticMode&) = default;
};

/// Result of Robot::modes().
struct ModalAnalysis {
  /// Static equilibrium the model was linearised at.
  StaticState rest;
  /// Modes, ascending in frequency, dof() of them.
  std::vector<ElasticMode> modes;
  friend bool operator==(const ModalAnalysis&, const ModalAnalysis&) = default;
};

/// A loaded robot: MJCF links with the mass scale and payload applied, elastic joints, limits.
/// Immutable and cheap to copy (the MuJoCo model is shared); every query is const and
/// thread-safe: each leases a MuJoCo workspace of its own from the robot's pool (one per
/// concurrent query, shared by copies, reset before each use), so repeated queries do not
/// allocate one.
class Robot {
 public:
  /// Loads the MJCF, checks it against the description (every hinge has a spring, the motors
  /// and sites exist, the home pose is inside the limits), applies the mass scale and merges
  /// the payload into its body. Throws InvalidArgument for a payload outside
  /// [0, payload.max_kg] or a negative inertia, InvalidData for an inconsistent description.
  Robot(RobotDescription description, const Payload& payload);

  /// The description the robot was built from.
  [[nodiscard]] const RobotDescription& description() const { return description_; }
  /// The payload.
  [[nodiscard]] const Payload& payload() const { return payload_; }
  /// Number of motors (size of a pose).
  [[nodiscard]] std::size_t motor_count() const { return description_.motors.size(); }
  /// Number of MJCF hinges (size of a link configuration).
  [[nodiscard]] std::size_t dof() const { return spring_of_dof_.size(); }
  /// Position limits and speed per motor, size motor_count().
  [[nodiscard]] const std::vector<JointLimit>& limits() const { return limits_; }
  /// Spring of each hinge, indexed by MuJoCo dof, size dof().
  [[nodiscard]] const std::vector<ElasticJointSpec>& springs() const { return spring_of_dof_; }
  /// The hinge (MuJoCo dof) each motor drives, size motor_count().
  [[nodiscard]] const std::vector<int>& motor_dofs() const { return motor_dof_; }

  /// Throws InvalidArgument naming `what` unless `pose_rad` has motor_count() finite entries
  /// inside the limits.
  void check_pose(std::span<const double> pose_rad, std::string_view what = "pose") const;
  /// The link configuration of a rigid robot at `pose_rad` (motor hinges at the motor angle,
  /// passive hinges at 0), size dof().
  [[nodiscard]] std::vector<double> rigid_configuration(std::span<const double> pose_rad) const;

  /// Pose of the TCP site at a link configuration (size dof()).
  [[nodiscard]] Pose tcp_pose(std::span<const double> link_rad) const;
  /// Pose of the TCP of the rigid robot at a commanded pose (size motor_count()): the forward
  /// kinematics a safety box is checked with. Validates the pose.
  [[nodiscard]] Pose flange_pose(std::span<const double> pose_rad) const;
  /// TCP translation Jacobian [m/rad], 3 × dof(), world frame.
  [[nodiscard]] Eigen::MatrixXd tcp_jacobian(std::span<const double> link_rad) const;
  /// Joint-space mass matrix M(q) [kg·m²], dof() × dof() (MuJoCo's mj_fullM).
  [[nodiscard]] Eigen::MatrixXd mass_matrix(std::span<const double> link_rad) const;
  /// Generalised gravity force g(q) [N·m], size dof(): the torque that holds the links still.
  [[nodiscard]] Eigen::VectorXd gravity_torque(std::span<const double> link_rad) const;
  /// Gravity stiffness ∂g/∂q [N·m/rad], dof() × dof(), symmetric (central differences of
  /// gravity_torque, step 1e-6 rad).
  [[nodiscard]] Eigen::MatrixXd gravity_stiffness(std::span<const double> link_rad) const;
  /// Gravitational potential energy Σ −m gᵀx [J] at a link configuration.
  [[nodiscard]] double gravity_energy_j(std::span<const double> link_rad) const;

  /// Static equilibrium at a commanded pose: spring torques balance gravity. Throws
  /// InvalidArgument for a bad pose, NoResult when the fixed-point iteration does not converge
  /// (gravity stronger than the springs).
  [[nodiscard]] StaticState equilibrium(std::span<const double> pose_rad) const;
  /// equilibrium(), with "no equilibrium" as an empty Outcome and its message instead of
  /// NoResult (InvalidArgument for a bad pose still throws).
  [[nodiscard]] Outcome<StaticState> try_equilibrium(std::span<const double> pose_rad) const;
  /// Small-amplitude stiffness K_eff = K_t + K_h + ∂g/∂q at a static state [N·m/rad],
  /// dof() × dof(): the springs' tangents, plus, for a drive with hysteresis, its Dahl slope σ
  /// (DriveEffects::hysteresis_stiffness_nm_per_rad), the stiffness a vibration much smaller
  /// than T_h / σ sees on average.
  [[nodiscard]] Eigen::MatrixXd effective_stiffness(const StaticState& rest) const;
  /// Damping matrix D = β K_t at a static state [N·m·s/rad], dof() × dof(), diagonal.
  [[nodiscard]] Eigen::MatrixXd damping_matrix(const StaticState& rest) const;
  /// Joint torques [N·m] that give the links the accelerations `qdd` at configuration `q`
  /// and speeds `qd` (each dof() × samples, one column per sample): M(q) q̈ + c(q, q̇) + g(q),
  /// MuJoCo's recursive Newton–Euler. Throws InvalidArgument for wrong sizes.
  [[nodiscard]] Eigen::MatrixXd inverse_dynamics(const Eigen::MatrixXd& q,
                                                 const Eigen::MatrixXd& qd,
                                                 const Eigen::MatrixXd& qdd) const;
  /// Small-amplitude modes at the rest pose reached when `pose_rad` is commanded (the
  /// residual vibration after a stop; with the drives' hysteresis σ, effective_stiffness()):
  /// K_eff φ = ω² M(q*) φ, the
  /// damping ratio from D, the TCP direction J(q*) φ; ascending. Throws InvalidArgument for a
  /// bad pose, NoResult for an unstable equilibrium.
  [[nodiscard]] ModalAnalysis modes(std::span<const double> pose_rad) const;
  /// modes(), with "no modes" (no equilibrium, an unstable one, an eigenproblem that does not
  /// converge) as an empty Outcome and its message instead of NoResult.
  [[nodiscard]] Outcome<ModalAnalysis> try_modes(std::span<const double> pose_rad) const;

  /// The MuJoCo model (scaled, payload merged, constraints disabled). Owned by the robot.
  [[nodiscard]] const mjModel_* model() const { return model_.get(); }
  /// MuJoCo id of the accelerometer sensor and its site.
  [[nodiscard]] int accelerometer_sensor() const { return accelerometer_; }
  /// MuJoCo id of the TCP site.
  [[nodiscard]] int tcp_site() const { return tcp_site_; }

 private:
  RobotDescription description_;
  Payload payload_;
  std::shared_ptr<const mjModel_> model_;
  // The MuJoCo workspaces of the queries, reused (src/robot.cpp).
  std::shared_ptr<RobotWorkspaces> workspaces_;
  std::vector<ElasticJointSpec> spring_of_dof_;
  std::vector<int> motor_dof_;
  std::vector<JointLimit> limits_;
  int tcp_site_ = -1;
  int accelerometer_ = -1;
};

/// Convenience: read_robot_description(name_or_path) with default_payload(payload_kg).
Robot load_robot(std::string_view name_or_path, double payload_kg);

/// Planning limits for moves of `robot`: each motor's maximum speed times `speed_fraction`,
/// reached in 0.25 s, that acceleration in 0.05 s, and the motor's position limits. The
/// acceleration and jerk are settle's choice, not a vendor's: the 0.05 s jerk phase leaves the
/// S-curve's own spectral null at 20 Hz, above the 7–13 Hz first modes of a loaded CR16-class
/// arm, so the profile alone does not hide the vibration a shaper has to remove. For cr16 at
/// fraction 1 (speeds from Dobot's CR16 data sheet): 120 °/s for J1/J2 and 180 °/s for J3–J6,
/// 480 and 720 °/s², 9600 and 14400 °/s³, positions ±360° except J3 ±160°. The limits of
/// settle trajectory, of the evaluation's moves (fraction 1), the calibration's and the demo's.
/// Throws InvalidArgument unless speed_fraction is in (0, 1].
JointLimits motion_limits(const Robot& robot, double speed_fraction = 1.0);

}  // namespace settle
