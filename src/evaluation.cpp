#include "settle/evaluation.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <exception>
#include <limits>
#include <mutex>
#include <numbers>
#include <random>
#include <span>

#include "parallel.hpp"
#include "random_detail.hpp"
#include "settle/error.hpp"
#include "settle/physics_model.hpp"
#include "settle/twin.hpp"

namespace settle {
namespace {

constexpr double kDeg = std::numbers::pi / 180.0;

void require(bool ok, const std::string& message) {
  if (!ok) throw InvalidArgument(message);
}

// The planning limits: the options' own, or the robot's (motion_limits()).
// The move's limits: the options' or the robot's (motion_limits), slowed where the move would
// need more than 90 % of a motor's peak torque (torque_feasible_limits): a move the motors
// cannot make is no test of a command.
JointLimits limits_for(const Robot& robot, const MoveSpec& move, const MoveOptions& options) {
  return torque_feasible_limits(
      robot, move.from_rad, move.to_rad,
      options.limits.velocity_rad_s.empty() ? motion_limits(robot) : options.limits,
      options.profile);
}

TwinConfig twin_config(const MoveOptions& options, std::uint64_t seed) {
  TwinConfig c;
  c.command_rate_hz = options.command_rate_hz;
  c.accelerometer.sample_rate_hz = options.accel_rate_hz;
  c.seed = seed;
  return c;
}

// The accelerometer's reading at rest at the target pose's static equilibrium, averaged over
// 0.1 s: the gravity (and any mounting offset) the residual is measured against.
std::array<double, 3> rest_reading(const Robot& robot, const MoveOptions& options,
                                   std::span<const double> pose_rad) {
  Twin twin(robot, twin_config(options, options.seed ^ 0x9e3779b97f4a7c15ULL), pose_rad);
  std::array<double, 3> sum{0, 0, 0};
  std::size_t n = 0;
  const auto steps = static_cast<std::size_t>(std::ceil(0.1 * options.command_rate_hz));
  for (std::size_t k = 0; k < steps; ++k) {
    twin.step(pose_rad);
    const auto acc = twin.sample_acc_mps2();
    for (std::size_t i = 0; i + 2 < acc.size(); i += 3) {
      for (std::size_t a = 0; a < 3; ++a) sum[a] += acc[i + a];
      ++n;
    }
  }
  for (double& s : sum) s /= static_cast<double>(std::max<std::size_t>(n, 1));
  return sum;
}

}  // namespace

namespace {

std::string vec(const std::vector<double>& v) {
  std::string s = "{";
  for (std::size_t i = 0; i < v.size(); ++i) s += (i ? ", " : "") + format_number(v[i]);
  return s + "}";
}

template <class T>
std::string list_of(const std::vector<T>& items) {
  std::string s = "{";
  for (std::size_t i = 0; i < items.size(); ++i) s += (i ? ", " : "") + items[i].to_string();
  return s + "}";
}

const char* boolean(bool b) {
  return b ? "true" : "false";
}

}  // namespace

std::string MoveSpec::to_string() const {
  return "MoveSpec{" + vec(from_rad) + ", " + vec(to_rad) + ", " + format_number(payload_kg) + "}";
}

std::string MoveOptions::to_string() const {
  return "settle::MoveOptions{" + format_number(command_rate_hz) + ", " +
         format_number(accel_rate_hz) + ", " + format_number(block_s) + ", " +
         format_number(record_s) + ", " + format_number(settle_fraction) +
         ", settle::Profile::" + std::string(settle::to_string(profile)) + ", " +
         limits.to_string() + ", " + std::to_string(seed) + "u, " + boolean(keep_trace) + "}";
}

std::string MoveMetrics::to_string() const {
  return "settle::MoveMetrics{\"" + shaper + "\", " + format_number(peak_residual_mps2) + ", " +
         format_number(settle_time_s) + ", " + boolean(settled) + ", " +
         format_number(threshold_mps2) + ", " + format_number(delay_s) + ", " +
         format_number(move_time_s) + ", " + format_number(total_time_s) + ", " +
         format_number(flange_error_m) + ", " + vec(trace_time_s) + ", " + vec(trace_mps2) + "}";
}

std::string EvaluationCase::to_string() const {
  return "settle::EvaluationCase{" + move.to_string() + ", " + prediction.to_string() + ", " +
         truth.to_string() + ", " + list_of(shaped_modes) + ", " + list_of(runs) + "}";
}

std::string ShaperSummary::to_string() const {
  return "settle::ShaperSummary{\"" + shaper + "\", " + format_number(median_reduction) + ", " +
         format_number(p10_reduction) + ", " + format_number(median_delay_s) + ", " +
         format_number(median_settle_s) + ", " + std::to_string(unsettled) + "u, " +
         format_number(median_flange_error_m) + ", " + format_number(max_flange_error_m) + "}";
}

std::string CommandMethod::to_string() const {
  return "settle::CommandMethod{\"" + name + "\", " + options.to_string() + ", " +
         (shaper ? "settle::ShaperKind::" + std::string(settle::to_string(*shaper))
                 : std::string("std::nullopt")) +
         "}";
}

std::vector<CommandMethod> default_command_methods() {
  return {CommandMethod{"model", ModelCommandOptions{}, std::nullopt},
          CommandMethod{"model+zv", ModelCommandOptions{}, ShaperKind::zv}};
}

std::string EvaluationResult::to_string() const {
  std::string n = "{";
  for (std::size_t i = 0; i < names.size(); ++i) n += (i ? ", \"" : "\"") + names[i] + "\"";
  return "settle::EvaluationResult{" + list_of(cases) + ", " + n + "}, " + list_of(summary) + ", " +
         format_number(median_frequency_error) + "}";
}

void MoveOptions::validate() const {
  require(std::isfinite(command_rate_hz) && command_rate_hz > 0 && command_rate_hz <= 10000,
          "command rate " + format_number(command_rate_hz) + " Hz must be in (0, 10000]");
  require(std::isfinite(accel_rate_hz) && accel_rate_hz >= 200 && accel_rate_hz <= 1e6,
          "accelerometer rate " + format_number(accel_rate_hz) + " Hz must be in [200, 1e6]");
  require(std::isfinite(block_s) && block_s >= 0 && block_s <= 0.1,
          "block average " + format_number(block_s) + " s must be in [0, 0.1]");
  require(std::isfinite(record_s) && record_s > 0 && record_s <= 60,
          "record time " + format_number(record_s) + " s must be in (0, 60]");
  require(std::isfinite(settle_fraction) && settle_fraction > 0 && settle_fraction < 1,
          "settle fraction " + format_number(settle_fraction) + " must be in (0, 1)");
}

MoveMetrics run_move(const Robot& robot, const MoveSpec& move, const std::optional<Shaper>& shaper,
                     const MoveOptions& options, double threshold_mps2) {
  options.validate();
  robot.check_pose(move.from_rad, "move start pose");
  robot.check_pose(move.to_rad, "move target pose");
  if (shaper) shaper->validate();
  const JointTrajectory plan =
      plan_move(move.from_rad, move.to_rad, limits_for(robot, move, options), options.profile);
  const JointTrajectory command =
      shaper ? shape(plan, *shaper, ShapeOptions{options.command_rate_hz, false}).trajectory
             : resample(plan, options.command_rate_hz);
  return run_command(robot, move, command, shaper ? shaper->name : "none",
                     shaper ? shaper->duration_s() : 0.0, options, threshold_mps2);
}

MoveMetrics run_command(const Robot& robot, const MoveSpec& move, const JointTrajectory& command,
                        const std::string& name, double delay_s, const MoveOptions& options,
                        double threshold_mps2) {
  options.validate();
  robot.check_pose(move.from_rad, "move start pose");
  robot.check_pose(move.to_rad, "move target pose");
  require(std::abs(move.payload_kg - robot.payload().mass_kg) <= 1e-9,
          "move payload " + format_number(move.payload_kg) +
              " kg differs from the robot's payload " + format_number(robot.payload().mass_kg) +
              " kg");
  require(std::isfinite(threshold_mps2) && threshold_mps2 >= 0,
          "settle threshold " + format_number(threshold_mps2) + " m/s^2 must be finite and >= 0");
  require(std::isfinite(delay_s) && delay_s >= 0,
          "command delay " + format_number(delay_s) + " s must be finite and >= 0");
  require(command.joints() == robot.motor_count() && command.samples() >= 1,
          "command for the move has " + std::to_string(command.joints()) + " joints, the robot " +
              std::to_string(robot.motor_count()));

  const JointLimits limits = limits_for(robot, move, options);
  const JointTrajectory plan = plan_move(move.from_rad, move.to_rad, limits, options.profile);
  const JointTrajectory unshaped = resample(plan, options.command_rate_hz);
  const double period_s = 1.0 / options.command_rate_hz;
  // ServoJ reaches the last setpoint one period after it is sent.
  const double t_u = unshaped.end_time_s() + period_s;
  const double t_s = t_u + delay_s;
  require(delay_s < options.record_s, "record time " + format_number(options.record_s) +
                                          " s must exceed the command's delay " +
                                          format_number(delay_s) + " s");

  const double record_end_s = t_u + options.record_s;
  const double settle_s = std::max(record_end_s - command.end_time_s(), period_s);
  const SimulationLog log =
      simulate(robot, twin_config(options, options.seed), command, settle_s, "evaluation move");
  std::vector<double> final_pose(robot.motor_count());
  for (std::size_t j = 0; j < final_pose.size(); ++j)
    final_pose[j] = command.positions_rad[j].back();
  const std::array<double, 3> rest = rest_reading(robot, options, final_pose);
  // Block-average, then the magnitude of the deviation from the rest reading.
  const auto block = std::max<std::size_t>(
      1, static_cast<std::size_t>(std::llround(options.block_s * options.accel_rate_hz)));
  std::vector<double> t, r;
  t.reserve(log.rows() / block + 1);
  r.reserve(log.rows() / block + 1);
  for (std::size_t i = 0; i + block <= log.rows(); i += block) {
    double tm = 0, a[3] = {0, 0, 0};
    for (std::size_t k = i; k < i + block; ++k) {
      tm += log.time_s[k];
      for (std::size_t ax = 0; ax < 3; ++ax) a[ax] += log.acc_mps2[ax][k];
    }
    const double n = static_cast<double>(block);
    double m2 = 0;
    for (std::size_t ax = 0; ax < 3; ++ax) m2 += (a[ax] / n - rest[ax]) * (a[ax] / n - rest[ax]);
    t.push_back(tm / n);
    r.push_back(std::sqrt(m2));
  }

  MoveMetrics m;
  m.shaper = name;
  m.delay_s = delay_s;
  m.move_time_s = t_u - plan.start_time_s();
  // Static accuracy: the flange where the links came to rest against the rigid kinematics of
  // the target.
  {
    const Pose rest_pose = robot.tcp_pose(log.final_link_rad);
    const Pose target = robot.flange_pose(move.to_rad);
    m.flange_error_m = std::hypot(rest_pose.position_m[0] - target.position_m[0],
                                  rest_pose.position_m[1] - target.position_m[1],
                                  rest_pose.position_m[2] - target.position_m[2]);
  }
  for (std::size_t i = 0; i < t.size(); ++i) {
    if (t[i] >= t_s && t[i] <= record_end_s)
      m.peak_residual_mps2 = std::max(m.peak_residual_mps2, r[i]);
  }
  m.threshold_mps2 =
      threshold_mps2 > 0 ? threshold_mps2 : options.settle_fraction * m.peak_residual_mps2;
  // Settled at the first block after the last one above the threshold (from t_u on).
  std::size_t last_above = t.size();
  std::size_t last_in_record = 0;
  for (std::size_t i = 0; i < t.size(); ++i) {
    if (t[i] < t_u || t[i] > record_end_s) continue;
    last_in_record = i;
    if (r[i] > m.threshold_mps2) last_above = i;
  }
  if (last_above == t.size()) {
    m.settle_time_s = 0.0;
  } else if (last_above >= last_in_record) {
    m.settle_time_s = options.record_s;
    m.settled = false;
  } else {
    m.settle_time_s = std::max(0.0, t[last_above + 1] - t_u);
  }
  m.total_time_s = m.move_time_s + m.settle_time_s;
  if (options.keep_trace) {
    for (std::size_t i = 0; i < t.size(); ++i) {
      if (t[i] > record_end_s) break;
      m.trace_time_s.push_back(t[i] - t_u);
      m.trace_mps2.push_back(r[i]);
    }
  }
  return m;
}

std::vector<MoveMetrics> compare_shapers(const Robot& robot, const MoveSpec& move,
                                         const std::vector<Shaper>& shapers,
                                         const MoveOptions& options) {
  std::vector<MoveMetrics> out;
  out.push_back(run_move(robot, move, std::nullopt, options));
  const double threshold = out.front().threshold_mps2;
  for (const Shaper& s : shapers) out.push_back(run_move(robot, move, s, options, threshold));
  return out;
}

double reduction(const MoveMetrics& unshaped, const MoveMetrics& shaped) {
  if (!(unshaped.peak_residual_mps2 > 0)) return 0.0;
  return 1.0 - shaped.peak_residual_mps2 / unshaped.peak_residual_mps2;
}

const std::vector<std::string>& evaluation_shaper_names() {
  static const std::vector<std::string> names{"none", "zv", "zvd", "ei", "ei2", "ei3", "si"};
  return names;
}

std::vector<Shaper> evaluation_shapers(std::span<const ModePrediction> predictions,
                                       double command_rate_hz) {
  require(!predictions.empty(), "evaluation shapers: no predicted mode to design for");
  std::vector<Mode> modes;
  // Robust SI over the model's ±2σ band of each mode; never narrower than ±0.5 % in f and
  // ±0.001 in ζ. One relative half-width for all modes (the widest), one damping range.
  double band_fraction = 0.005, zeta_lo = 1.0, zeta_hi = 0.0;
  for (const ModePrediction& p : predictions) {
    const Mode mode = p.mode();
    mode.validate("predicted mode");
    modes.push_back(mode);
    band_fraction = std::max(band_fraction, 2.0 * p.frequency_std_hz / mode.frequency_hz);
    const double hz = std::max(2.0 * p.damping_std, 0.001);
    zeta_lo = std::min(zeta_lo, std::max(0.0, mode.damping_ratio - hz));
    zeta_hi = std::max(zeta_hi, std::min(0.5, mode.damping_ratio + hz));
  }
  std::vector<Shaper> out;
  for (ShaperKind kind :
       {ShaperKind::zv, ShaperKind::zvd, ShaperKind::ei, ShaperKind::ei2, ShaperKind::ei3}) {
    DesignRequest r;
    r.kind = kind;
    r.modes = modes;
    r.sample_rate_hz = command_rate_hz;
    out.push_back(design(r));
  }
  DesignRequest r;
  r.kind = ShaperKind::si;
  r.modes = modes;
  r.sample_rate_hz = command_rate_hz;
  // At most ±50 %: a wider band is no longer a design for these modes (and its LP grows).
  r.si_band_fraction = std::min(band_fraction, 0.5);
  r.damping_range = Range{zeta_lo, zeta_hi};
  out.push_back(design(r));
  return out;
}

MoveMetrics run_command_method(const Robot& robot, const PhysicsPoseModel& model,
                               const MoveSpec& move, const CommandMethod& method,
                               std::span<const ModePrediction> modes, const MoveOptions& options,
                               double threshold_mps2, double told_payload_kg,
                               std::optional<double> servo_bandwidth_hz) {
  const RobotDescription fitted = model.fitted_description();
  const Robot model_robot(fitted, default_payload(fitted, told_payload_kg));
  const JointTrajectory plan =
      plan_move(move.from_rad, move.to_rad, limits_for(robot, move, options), options.profile);
  ModelCommandOptions o = method.options;
  o.controller = controller_from(model.servo, options.command_rate_hz);
  if (servo_bandwidth_hz) o.controller.servo_bandwidth_hz = *servo_bandwidth_hz;
  if (method.shaper) {
    DesignRequest r;
    r.kind = *method.shaper;
    for (const ModePrediction& p : modes) r.modes.push_back(p.mode());
    r.sample_rate_hz = options.command_rate_hz;
    o.shaper = design(r);
  }
  const ModelCommand mc = model_command(model_robot, plan, o);
  return run_command(robot, move, mc.command, method.name, mc.delay_s, options, threshold_mps2);
}

void EvaluationOptions::validate() const {
  require(poses >= 1 && poses <= 100000,
          "number of poses " + std::to_string(poses) + " must be in [1, 100000]");
  require(std::isfinite(payload_min_kg) && std::isfinite(payload_max_kg) && payload_min_kg >= 0 &&
              payload_min_kg <= payload_max_kg,
          "payload range [" + format_number(payload_min_kg) + ", " + format_number(payload_max_kg) +
              "] kg must satisfy 0 <= min <= max");
  require(std::isfinite(min_flange_height_m),
          "minimum flange height " + format_number(min_flange_height_m) + " m must be finite");
  require(std::isfinite(max_flange_reach_m) && max_flange_reach_m > 0,
          "maximum flange reach " + format_number(max_flange_reach_m) + " m must be > 0");
  require(threads <= 1024, "threads " + std::to_string(threads) + " must be in [0, 1024]");
  require(modes >= 1 && modes <= 4,
          "number of shaped modes " + std::to_string(modes) + " must be in [1, 4]");
  require(std::isfinite(payload_error) && payload_error > -1 && payload_error <= 1,
          "payload error " + format_number(payload_error) + " must be in (-1, 1]");
  require(!servo_bandwidth_hz || (std::isfinite(*servo_bandwidth_hz) && *servo_bandwidth_hz >= 0),
          "servo bandwidth must be finite and >= 0");
  require(std::isfinite(stiffness_error) && stiffness_error > -0.5 && stiffness_error <= 0.5,
          "stiffness error " + format_number(stiffness_error) + " must be in (-0.5, 0.5]");
  for (const CommandMethod& c : commands) {
    require(!c.name.empty(), "a model command method needs a name");
    c.options.validate();
  }
  move.validate();
}

namespace {

// Throws InvalidData unless `resumed` are the first cases of `result`'s run: no more than it
// has, each with the move drawn at its place, the modes `predicted_modes` gives for it (the
// same model, payload error and mode count) and a run of every method of result.names.
template <class Predict>
void check_resumed_cases(const std::vector<EvaluationCase>& resumed, const EvaluationResult& result,
                         Predict predicted_modes) {
  const std::string where = "evaluation resume: ";
  if (resumed.size() > result.cases.size()) {
    throw InvalidData(where + std::to_string(resumed.size()) + " finished cases, more than the " +
                      std::to_string(result.cases.size()) + " poses of this run");
  }
  for (std::size_t i = 0; i < resumed.size(); ++i) {
    const EvaluationCase& c = resumed[i];
    const std::string which = "case " + std::to_string(i + 1);
    if (!(c.move == result.cases[i].move)) {
      throw InvalidData(where + which + " (payload " + format_number(c.move.payload_kg) +
                        " kg) is not the move this run draws at that place (payload " +
                        format_number(result.cases[i].move.payload_kg) +
                        " kg): the partial run was made with another seed, robot, model or "
                        "payload range");
    }
    if (!(c.shaped_modes == predicted_modes(c)) || c.shaped_modes.empty() ||
        !(c.prediction == c.shaped_modes.front())) {
      throw InvalidData(where + which +
                        " was shaped for other modes than this model predicts at its target: the "
                        "partial run was made with another model, mode count or payload error");
    }
    // The unshaped run, one per shaper (named as the shaper designed for the modes, "zv*zv"),
    // then the model commands by name.
    bool same = c.runs.size() == result.names.size() && c.runs.front().shaper == "none";
    for (std::size_t s = evaluation_shaper_names().size(); same && s < c.runs.size(); ++s)
      same = c.runs[s].shaper == result.names[s];
    if (!same) {
      std::string names;
      for (const MoveMetrics& m : c.runs) names += (names.empty() ? "" : ", ") + m.shaper;
      throw InvalidData(where + which + " ran " + (names.empty() ? "nothing" : names) +
                        ", not this run's methods (the partial run had other model commands)");
    }
  }
}

}  // namespace

EvaluationResult evaluate(std::string_view robot_name, const PoseModel& model,
                          const EvaluationOptions& options) {
  options.validate();
  const RobotDescription description = read_robot_description(robot_name);
  require(description.motors.size() == kPoseJointCount,
          "robot '" + std::string(robot_name) + "' has " +
              std::to_string(description.motors.size()) +
              " motors; the evaluation needs a six-axis arm");
  const Robot rigid(description, default_payload(description, 0.0));
  const TrainingRange& range = model.training_range();
  const double max_kg = std::min(options.payload_max_kg, description.payload.max_kg);
  require(options.payload_min_kg <= max_kg,
          "payload range starts at " + format_number(options.payload_min_kg) +
              " kg, above the robot's limit " + format_number(max_kg));

  // The model the commands and predictions use, with the robustness errors applied.
  const auto* physics = dynamic_cast<const PhysicsPoseModel*>(&model);
  std::optional<PhysicsPoseModel> perturbed;
  if (physics && options.stiffness_error != 0.0) {
    perturbed = *physics;
    for (PhysicsParameter& p : perturbed->parameters) {
      if (p.kind == PhysicsParameterKind::stiffness_scale) p.value *= 1.0 + options.stiffness_error;
    }
  }
  const PoseModel& model_view = perturbed ? static_cast<const PoseModel&>(*perturbed) : model;
  std::optional<RobotDescription> fitted;
  if (physics && !options.commands.empty())
    fitted = perturbed ? perturbed->fitted_description() : physics->fitted_description();

  // Draw every case up front, in order, so the result does not depend on the thread count.
  std::mt19937_64 rng(options.seed);
  auto unit = [](std::mt19937_64& g) { return detail::unit_interval(g()); };
  auto draw_pose = [&] {
    for (int attempt = 0; attempt < 1000; ++attempt) {
      std::vector<double> q(kPoseJointCount);
      for (std::size_t j = 0; j < kPoseJointCount; ++j) {
        const JointLimit& l = rigid.limits()[j];
        double lo = description.home_rad[j] - 90 * kDeg, hi = description.home_rad[j] + 90 * kDeg;
        if (range.inputs[j].varied) {
          lo = range.inputs[j].min;
          hi = range.inputs[j].max;
        }
        lo = std::max(lo, l.lower_rad);
        hi = std::min(hi, l.upper_rad);
        q[j] = lo + unit(rng) * (hi - lo);
      }
      const Pose p = rigid.flange_pose(q);
      if (p.position_m[2] >= options.min_flange_height_m &&
          std::hypot(p.position_m[0], p.position_m[1]) <= options.max_flange_reach_m)
        return q;
    }
    throw InvalidArgument("no pose inside the safety box (flange height >= " +
                          format_number(options.min_flange_height_m) + " m, reach <= " +
                          format_number(options.max_flange_reach_m) + " m) found in 1000 draws");
  };
  EvaluationResult result;
  result.cases.resize(options.poses);
  for (EvaluationCase& c : result.cases) {
    c.move.from_rad = draw_pose();
    c.move.to_rad = draw_pose();
    c.move.payload_kg = options.payload_min_kg + unit(rng) * (max_kg - options.payload_min_kg);
  }
  result.names = evaluation_shaper_names();
  if (fitted) {
    for (const CommandMethod& method : options.commands) result.names.push_back(method.name);
  }

  // The payload the model is told for a case, and the modes it predicts at the case's target.
  auto told_payload = [&](const EvaluationCase& c) {
    return std::min(c.move.payload_kg * (1.0 + options.payload_error), description.payload.max_kg);
  };
  auto predicted_modes = [&](const EvaluationCase& c) {
    JointPose target{};
    std::copy(c.move.to_rad.begin(), c.move.to_rad.end(), target.begin());
    return model_view.predict_modes(target, told_payload(c), options.modes);
  };
  check_resumed_cases(options.resume, result, predicted_modes);
  const std::size_t skip = options.resume.size();
  std::copy(options.resume.begin(), options.resume.end(), result.cases.begin());

  std::size_t done = skip;
  // Cases finished but not yet handed to on_case, which takes them in run order.
  std::vector<char> finished(result.cases.size(), 0);
  std::size_t next_emit = skip;
  std::mutex mutex;
  detail::parallel_for(
      result.cases.size() - skip, detail::thread_count(static_cast<unsigned>(options.threads)),
      [&](std::size_t k) {
        const std::size_t i = skip + k;
        EvaluationCase& c = result.cases[i];
        const Robot robot(description, default_payload(description, c.move.payload_kg));
        c.shaped_modes = predicted_modes(c);
        c.prediction = c.shaped_modes.front();
        c.truth = robot.modes(c.move.to_rad).modes.front().to_mode();
        MoveOptions mo = options.move;
        mo.seed = options.seed + 7919 * (i + 1);
        c.runs = compare_shapers(robot, c.move,
                                 evaluation_shapers(c.shaped_modes, mo.command_rate_hz), mo);
        if (fitted) {
          const PhysicsPoseModel& pm = perturbed ? *perturbed : *physics;
          for (const CommandMethod& method : options.commands) {
            c.runs.push_back(run_command_method(robot, pm, c.move, method, c.shaped_modes, mo,
                                                c.runs.front().threshold_mps2, told_payload(c),
                                                options.servo_bandwidth_hz));
          }
        }
        const std::lock_guard lock(mutex);
        ++done;
        finished[i] = 1;
        for (; next_emit < result.cases.size() && finished[next_emit]; ++next_emit) {
          if (options.on_case) options.on_case(next_emit, result.cases[next_emit]);
        }
        if (options.progress) options.progress(done, result.cases.size());
      });

  std::vector<double> ferr;
  for (const EvaluationCase& c : result.cases)
    ferr.push_back(std::abs(c.prediction.frequency_hz - c.truth.frequency_hz) /
                   c.truth.frequency_hz);
  result.median_frequency_error = percentile(ferr, 0.5);
  const auto& names = result.names;
  for (std::size_t s = 0; s < names.size(); ++s) {
    ShaperSummary sum;
    sum.shaper = names[s];
    std::vector<double> red, delay, settle, flange;
    for (const EvaluationCase& c : result.cases) {
      const MoveMetrics& m = c.runs[s];
      flange.push_back(m.flange_error_m);
      red.push_back(reduction(c.runs.front(), m));
      delay.push_back(m.delay_s);
      settle.push_back(m.settle_time_s);
      if (!m.settled) ++sum.unsettled;
    }
    sum.median_reduction = percentile(red, 0.5);
    sum.p10_reduction = percentile(red, 0.1);
    sum.median_delay_s = percentile(delay, 0.5);
    sum.median_settle_s = percentile(settle, 0.5);
    sum.median_flange_error_m = percentile(flange, 0.5);
    sum.max_flange_error_m = percentile(flange, 1.0);
    result.summary.push_back(sum);
  }
  return result;
}

}  // namespace settle
