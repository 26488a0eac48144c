#pragma once
/// \file evaluation.hpp
/// Evaluation of shapers on the digital twin: rest-to-rest moves run unshaped and shaped, and
/// the residual vibration measured from the TCP accelerometer as the paper measured it (the
/// maximum residual acceleration after the motion ends), plus the times a user cares about.
///
/// Measurement. The residual is the magnitude of the 3-axis accelerometer vector after the
/// gravity/offset reading is removed: |a(t) − a_rest|, with a_rest the sensor's reading of a
/// twin at rest at the static equilibrium of the target pose (same sensor, averaged over
/// 0.1 s). The vector magnitude rather than a principal axis, because it does not depend on
/// a direction estimated from the very record being judged, and it cannot hide vibration in a
/// second mode on another axis. Before that the samples are averaged over blocks of
/// `block_s` (1 ms by default): the sensor's white noise would otherwise set a floor (≈ 0.15
/// m/s² for the paper's sensor at 26.7 kHz) close to the residual of a good shaper, while a
/// 1 ms average changes a 20 Hz mode by less than 0.1 %.
///
/// Windows. Let t_u be the end of the *unshaped* command (its last setpoint plus one command
/// period: the controller's ServoJ interpolation reaches it then) and t_s = t_u + shaper delay
/// the end of the shaped one. The peak residual is the maximum over t ≥ t_s (after the
/// commanded motion ends, the paper's measure; before t_s the shaped command is still
/// decelerating and the accelerometer sees that motion, not vibration). Times are counted
/// from t_u, so the shaper's delay counts against it: settle time is the time from t_u until
/// the residual stays below 10 % of the *unshaped* run's peak, and total time is from the
/// start of the move to settled.

#include <cstddef>
#include <cstdint>
#include <functional>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "settle/design.hpp"
#include "settle/model_command.hpp"
#include "settle/physics_model.hpp"
#include "settle/pose_model.hpp"
#include "settle/robot.hpp"
#include "settle/shaper.hpp"
#include "settle/trajectory.hpp"

namespace settle {

/// One rest-to-rest move of a robot with a payload.
struct MoveSpec {
  /// Start pose [rad], size motor_count(), within the limits.
  std::vector<double> from_rad;
  /// Target pose [rad], size motor_count(), within the limits.
  std::vector<double> to_rad;
  /// Payload [kg], in [0, the robot's max].
  double payload_kg = 0.0;
  /// A C++ expression reproducing this value.
  [[nodiscard]] std::string to_string() const;
  friend bool operator==(const MoveSpec&, const MoveSpec&) = default;
};

/// How a move is run and measured.
struct MoveOptions {
  /// Controller command rate [Hz], in (0, 10000]; shapers are put on this grid.
  double command_rate_hz = 500.0;
  /// Accelerometer sample rate [Hz] of the twin, in [200, 1e6] (the noise density is kept, so
  /// the per-sample noise follows the rate).
  double accel_rate_hz = 2000.0;
  /// Block-average length before the measurement [s], ≥ 0 (0: raw samples). 5 ms: with 1 ms
  /// blocks the paper's sensor noise alone peaks near 0.06 m/s² over a 4 s record, 3 % of a
  /// typical unshaped peak, which would cap every method's measured reduction near 97 %; a
  /// 5 ms average lowers that floor to ≈ 0.02 m/s² and changes a 20 Hz mode by 1.6 %.
  double block_s = 5e-3;
  /// Recording time after the end of the unshaped command [s], in (0, 60].
  double record_s = 5.0;
  /// Settled means below this fraction of the unshaped peak, in (0, 1).
  double settle_fraction = 0.1;
  /// Velocity profile of the planned move.
  Profile profile = Profile::scurve;
  /// Planning limits; empty vectors: the robot's, motion_limits() (max speed, full speed in
  /// 0.25 s, full acceleration in 0.05 s).
  JointLimits limits{{}, {}, {}, {}, {}};
  /// Seed of the accelerometer noise.
  std::uint64_t seed = 1;
  /// Keep the residual trace in the metrics (for plots).
  bool keep_trace = true;
  /// Throws InvalidArgument naming the field and its allowed range.
  void validate() const;
  /// A C++ expression reproducing this value.
  [[nodiscard]] std::string to_string() const;
  friend bool operator==(const MoveOptions&, const MoveOptions&) = default;
};

/// What one run of a move measured.
struct MoveMetrics {
  /// Shaper name ("none" for the unshaped run).
  std::string shaper = "none";
  /// Maximum residual |a − a_rest| after the commanded motion ends [m/s²].
  double peak_residual_mps2 = 0.0;
  /// Time from the end of the unshaped command until the residual stays below the settle
  /// threshold [s]; record_s when it never did (then `settled` is false).
  double settle_time_s = 0.0;
  /// False when the residual was still above the threshold at the end of the record.
  bool settled = true;
  /// The threshold used [m/s²] (settle_fraction × the unshaped peak).
  double threshold_mps2 = 0.0;
  /// The shaper's delay (duration of its impulse sequence) [s]; 0 unshaped.
  double delay_s = 0.0;
  /// Duration of the unshaped command, start to t_u [s].
  double move_time_s = 0.0;
  /// Start of the move to settled: move_time_s + settle_time_s [s].
  double total_time_s = 0.0;
  /// Distance of the flange, where the links came to rest at the end of the record, from the
  /// rigid forward kinematics of the target pose [m]: the static accuracy (gravity sag).
  double flange_error_m = 0.0;
  /// Residual trace: times [s] from t_u (negative before it) and |a − a_rest| [m/s²], from
  /// the start of the move to the end of the record (empty unless keep_trace).
  std::vector<double> trace_time_s;
  /// See trace_time_s.
  std::vector<double> trace_mps2;
  /// A C++ expression reproducing this value.
  [[nodiscard]] std::string to_string() const;
  friend bool operator==(const MoveMetrics&, const MoveMetrics&) = default;
};

/// Runs `move` on the twin of `robot` (whose payload must equal move.payload_kg), shaped by
/// `shaper` if given (offline shaping of the command on the command-rate grid), and measures
/// it. `threshold_mps2` > 0 is the settle threshold (from the unshaped run); 0 uses
/// settle_fraction × this run's own peak. Throws InvalidArgument for bad poses or options,
/// NoResult if the simulation diverges.
MoveMetrics run_move(const Robot& robot, const MoveSpec& move, const std::optional<Shaper>& shaper,
                     const MoveOptions& options = {}, double threshold_mps2 = 0.0);

/// Runs a given command for `move` (e.g. a model_command()) on the twin and measures it as
/// run_move() does; `name` labels it and `delay_s` is how much later than the unshaped command
/// its motion ends (the peak is taken after that). The rest reading is taken at the command's
/// last setpoint. Throws as run_move() and InvalidArgument for a command whose joint count
/// differs from the robot's.
MoveMetrics run_command(const Robot& robot, const MoveSpec& move, const JointTrajectory& command,
                        const std::string& name, double delay_s, const MoveOptions& options = {},
                        double threshold_mps2 = 0.0);

/// Runs a move unshaped and with each shaper; the first entry is the unshaped run, the
/// thresholds of the others are settle_fraction of its peak.
std::vector<MoveMetrics> compare_shapers(const Robot& robot, const MoveSpec& move,
                                         const std::vector<Shaper>& shapers,
                                         const MoveOptions& options = {});

/// Reduction of the peak residual of `shaped` relative to `unshaped`: 1 − peak/peak₀.
double reduction(const MoveMetrics& unshaped, const MoveMetrics& shaped);

/// Shaper names evaluate() runs, in order: "none", "zv", "zvd", "ei", "ei2", "ei3", "si".
const std::vector<std::string>& evaluation_shaper_names();

/// The shapers evaluate() designs for predicted modes (one or more, e.g. predict_modes()):
/// ZV, ZVD, EI, EI2 and EI3 (vtol 5 %) at the predicted modes (the convolution of one per mode;
/// the two- and three-hump EI for the harmonic drives' amplitude-dependent frequency,
/// docs/results.md),
/// and one SI
/// (vtol 5 %) covering f ± 2σ_f around every mode and ζ ± 2σ_ζ over all of them (half-widths
/// at least 0.5 % of f and 0.001 of ζ, so the band is never empty; at most 50 % of f), all on
/// the command-rate
/// grid. Throws InvalidArgument for no predictions or an invalid mode.
std::vector<Shaper> evaluation_shapers(std::span<const ModePrediction> predictions,
                                       double command_rate_hz);

/// A model-based command evaluate() runs beside the shapers (model_command() on the physics
/// model's fitted robot).
struct CommandMethod {
  /// Column name ("model", "model+zv").
  std::string name;
  /// Generator options; controller.command_rate_hz is replaced by the move's command rate.
  ModelCommandOptions options;
  /// A shaper designed for the model's predicted modes at the target, applied to the plan
  /// before the inversion (robustness against model error); none when empty.
  std::optional<ShaperKind> shaper;
  /// A C++ expression reproducing this value.
  [[nodiscard]] std::string to_string() const;
  friend bool operator==(const CommandMethod&, const CommandMethod&) = default;
};

/// The model commands evaluate() runs by default: "model" (the inversion of the fitted
/// elastic-joint model, docs/commands.md) and "model+zv" (the same on a ZV-shaped plan: half a
/// period more delay, robustness against model error).
std::vector<CommandMethod> default_command_methods();

/// Runs one model-command method for `move` on the twin of `robot`: the command generated from
/// `model` (its fitted description with `told_payload_kg`, its servo estimate unless
/// `servo_bandwidth_hz` overrides it), with the method's shaper designed for `modes` on the
/// move's command grid, planned with the move's limits, and measured as run_command() does.
MoveMetrics run_command_method(const Robot& robot, const PhysicsPoseModel& model,
                               const MoveSpec& move, const CommandMethod& method,
                               std::span<const ModePrediction> modes, const MoveOptions& options,
                               double threshold_mps2, double told_payload_kg,
                               std::optional<double> servo_bandwidth_hz = std::nullopt);

/// One random case of evaluate().
struct EvaluationCase {
  /// The move.
  MoveSpec move;
  /// The model's prediction of the first mode at the target pose.
  ModePrediction prediction;
  /// The twin's modal truth at the target pose (first mode).
  Mode truth;
  /// The predicted modes the shapers were designed for, the first being `prediction`.
  std::vector<ModePrediction> shaped_modes;
  /// One entry per EvaluationResult::names, "none" first.
  std::vector<MoveMetrics> runs;
  /// A C++ expression reproducing this value.
  [[nodiscard]] std::string to_string() const;
  friend bool operator==(const EvaluationCase&, const EvaluationCase&) = default;
};

/// Options of evaluate().
struct EvaluationOptions {
  /// Number of random moves, in [1, 100000].
  std::size_t poses = 30;
  /// Seed of the poses, payloads and noise.
  std::uint64_t seed = 1;
  /// Payloads are uniform in [payload_min_kg, payload_max_kg] (clipped to the robot's max).
  double payload_min_kg = 0.0;
  /// See payload_min_kg.
  double payload_max_kg = 16.0;
  /// Lowest allowed height of the flange above the base [m] (the safety box's floor).
  double min_flange_height_m = 0.2;
  /// Largest allowed horizontal reach of the flange [m] (the safety box's walls).
  double max_flange_reach_m = 1.0;
  /// Number of modes the shapers cancel, in [1, 4]: the lowest `modes` of the model's
  /// predict_modes() at the target (a model describing one mode gives that one). 2 by
  /// default: the arm's second mode lies at 1.1–2× the first, within reach of its
  /// excitation, and a first-mode shaper passes it untouched.
  std::size_t modes = 2;
  /// Model commands run beside the shapers when the model is a physics model (a quadratic
  /// model has no dynamics to invert; then none run).
  std::vector<CommandMethod> commands = default_command_methods();
  /// The servo bandwidth the model commands invert [Hz]; empty: the physics model's fitted
  /// one (PhysicsPoseModel::servo), none if it has none.
  std::optional<double> servo_bandwidth_hz;
  /// Robustness: the payload the model is told is the true one × (1 + payload_error), for the
  /// predictions the shapers are designed from and for the model commands alike; in (−1, 1].
  double payload_error = 0.0;
  /// Robustness: every joint stiffness of a physics model × (1 + stiffness_error) (model
  /// commands and predictions); in (−0.5, 0.5].
  double stiffness_error = 0.0;
  /// How each move is run.
  MoveOptions move;
  /// Worker threads; 0: std::thread::hardware_concurrency().
  std::size_t threads = 0;
  /// Called after each finished case with (done, total); from worker threads, serialised.
  std::function<void(std::size_t, std::size_t)> progress;
  /// Called with each finished case and its index in EvaluationResult::cases, in run order
  /// whatever the thread count (a case that finishes early waits for the ones before it), from
  /// worker threads but never concurrently: where a long run writes its results as it goes. An
  /// exception it throws ends the run with that exception. May be empty.
  std::function<void(std::size_t index, const EvaluationCase& finished)> on_case;
  /// The first cases of an interrupted run with these options, to continue it: they are not
  /// run again, and the result holds them followed by the rest, identical to a run that was
  /// never interrupted (the moves are drawn up front and each case has its own noise seed).
  /// evaluate() throws InvalidData when there are more than `poses`, or a case's move,
  /// predicted modes or methods are not the ones this run has at its place.
  std::vector<EvaluationCase> resume;
  /// Throws InvalidArgument naming the field and its allowed range.
  void validate() const;
};

/// Summary of one shaper over the cases.
struct ShaperSummary {
  /// Shaper name.
  std::string shaper;
  /// Median and 10th percentile of reduction() over the cases (0 for "none").
  double median_reduction = 0.0;
  /// See median_reduction.
  double p10_reduction = 0.0;
  /// Median delay [s].
  double median_delay_s = 0.0;
  /// Median settle time [s] (unsettled runs count as record_s).
  double median_settle_s = 0.0;
  /// Runs that did not settle within the record.
  std::size_t unsettled = 0;
  /// Median and largest flange error at rest [m] (MoveMetrics::flange_error_m).
  double median_flange_error_m = 0.0;
  /// See median_flange_error_m.
  double max_flange_error_m = 0.0;
  /// A C++ expression reproducing this value.
  [[nodiscard]] std::string to_string() const;
  friend bool operator==(const ShaperSummary&, const ShaperSummary&) = default;
};

/// Result of evaluate().
struct EvaluationResult {
  /// The cases, in seed order.
  std::vector<EvaluationCase> cases;
  /// The runs of every case, in order: evaluation_shaper_names(), then the model commands.
  std::vector<std::string> names;
  /// One per name.
  std::vector<ShaperSummary> summary;
  /// Median relative frequency error of the model at the targets, |f̂ − f| / f.
  double median_frequency_error = 0.0;
  /// A C++ expression reproducing this value.
  [[nodiscard]] std::string to_string() const;
  friend bool operator==(const EvaluationResult&, const EvaluationResult&) = default;
};

/// Random moves between poses drawn uniformly within the model's training range for the
/// inputs it varied (elsewhere within ±90° of the home pose, inside the limits), kept inside
/// the safety box (flange height and reach), with uniform random payloads; each run
/// unshaped and with evaluation_shapers() of the model's prediction at the target pose, in
/// parallel over `threads`. Throws InvalidArgument for bad options, a robot that is not
/// six-axis, or when no pose inside the box is found in 1000 draws.
EvaluationResult evaluate(std::string_view robot_name, const PoseModel& model,
                          const EvaluationOptions& options = {});

}  // namespace settle
