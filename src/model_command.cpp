#include "settle/model_command.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <sstream>

#include "settle/error.hpp"

namespace settle {
namespace {

void require(bool ok, const std::string& message) {
  if (!ok) throw InvalidArgument(message);
}

std::string short_num(double v) {
  std::ostringstream s;
  s.precision(4);
  s << v;
  return s.str();
}

std::string vec(const std::vector<double>& v) {
  std::string s = "{";
  for (std::size_t i = 0; i < v.size(); ++i) s += (i ? ", " : "") + format_number(v[i]);
  return s + "}";
}

// C³ smoothstep: 0 → 1 on [0, 1] with zero first to third derivatives at both ends.
double smoothstep7(double x) {
  if (x <= 0) return 0.0;
  if (x >= 1) return 1.0;
  const double x4 = x * x * x * x;
  return x4 * (35.0 + x * (-84.0 + x * (70.0 - 20.0 * x)));
}

// Causal moving average over `width` samples along each row (values before the first sample
// are the first sample: the reference is at rest there).
void box_smooth(Eigen::MatrixXd& x, std::size_t width) {
  if (width <= 1) return;
  const Eigen::Index n = x.cols();
  const auto w = static_cast<Eigen::Index>(width);
  for (Eigen::Index r = 0; r < x.rows(); ++r) {
    const Eigen::VectorXd row = x.row(r).transpose();
    double sum = row(0) * static_cast<double>(w);
    for (Eigen::Index i = 0; i < n; ++i) {
      sum += row(i) - row(std::max<Eigen::Index>(i - w, 0));
      x(r, i) = sum / static_cast<double>(w);
    }
  }
}

// Central differences along rows (one-sided copies at the ends, where the padded reference is
// at rest).
Eigen::MatrixXd derivative(const Eigen::MatrixXd& x, double h) {
  Eigen::MatrixXd d = Eigen::MatrixXd::Zero(x.rows(), x.cols());
  for (Eigen::Index i = 1; i + 1 < x.cols(); ++i)
    d.col(i) = (x.col(i + 1) - x.col(i - 1)) / (2 * h);
  return d;
}

Eigen::MatrixXd second_derivative(const Eigen::MatrixXd& x, double h) {
  Eigen::MatrixXd d = Eigen::MatrixXd::Zero(x.rows(), x.cols());
  for (Eigen::Index i = 1; i + 1 < x.cols(); ++i)
    d.col(i) = (x.col(i + 1) - 2.0 * x.col(i) + x.col(i - 1)) / (h * h);
  return d;
}

}  // namespace

void ControllerModel::validate() const {
  require(
      std::isfinite(command_rate_hz) && command_rate_hz > 0 && command_rate_hz <= 10000,
      "controller command rate " + format_number(command_rate_hz) + " Hz must be in (0, 10000]");
  require(std::isfinite(servo_bandwidth_hz) && servo_bandwidth_hz >= 0 && servo_bandwidth_hz <= 1e4,
          "controller servo bandwidth " + format_number(servo_bandwidth_hz) +
              " Hz must be in [0, 1e4]");
}

std::string ControllerModel::to_string() const {
  return "settle::ControllerModel{" + format_number(command_rate_hz) +
         ", settle::CommandInterpolation::" + std::string(settle::to_string(interpolation)) + ", " +
         format_number(servo_bandwidth_hz) + "}";
}

ControllerModel controller_from(const std::optional<ServoEstimate>& servo, double command_rate_hz) {
  ControllerModel c;
  c.command_rate_hz = command_rate_hz;
  if (servo) {
    c.servo_bandwidth_hz = servo->bandwidth_hz;
    c.interpolation =
        servo->linear_interpolation ? CommandInterpolation::linear : CommandInterpolation::hold;
  }
  return c;
}

void ModelCommandOptions::validate() const {
  controller.validate();
  require(std::isfinite(smoothing_s) && std::abs(smoothing_s) <= 10,
          "model command smoothing " + format_number(smoothing_s) +
              " must be in [-10, 10] (seconds, or first-mode periods when negative)");
  require(smoothing_boxes <= 4, "model command smoothing boxes " + std::to_string(smoothing_boxes) +
                                    " must be in [0, 4]");
  require(std::isfinite(step_s) && step_s > 0 && step_s <= 1e-3,
          "model command step " + format_number(step_s) + " s must be in (0, 1e-3]");
  if (shaper) shaper->validate();
  if (!limits.velocity_rad_s.empty()) limits.validate(limits.velocity_rad_s.size());
}

std::string ModelCommandOptions::to_string() const {
  return "settle::ModelCommandOptions{" + controller.to_string() + ", " +
         format_number(smoothing_s) + ", " + std::to_string(smoothing_boxes) + "u, " +
         (shaper ? shaper->to_string() : std::string("std::nullopt")) + ", " +
         (start_compensated ? "true" : "false") + ", " + format_number(step_s) + ", " +
         limits.to_string() + "}";
}

std::string ModelCommand::to_string() const {
  return "settle::ModelCommand{" + command.to_string() + ", " + link_reference.to_string() + ", " +
         format_number(delay_s) + ", " + vec(final_pose_rad) + ", " + vec(static_compensation_rad) +
         ", " + peaks.to_string() + "}";
}

ModelCommand model_command(const Robot& model, const JointTrajectory& plan_in,
                           const ModelCommandOptions& options) {
  options.validate();
  plan_in.validate();
  const std::size_t nm = model.motor_count();
  const std::size_t nv = model.dof();
  const std::string who = "model command for robot '" + model.description().name + "'";
  require(plan_in.joints() == nm, who + ": the trajectory has " + std::to_string(plan_in.joints()) +
                                      " joints, the robot " + std::to_string(nm) + " motors");
  std::size_t passive = 0;
  for (const ElasticJointSpec& s : model.springs()) passive += s.motor < 0 ? 1 : 0;
  require(passive == 0, who + ": needs every hinge driven by a motor; " + std::to_string(passive) +
                            " hinges are passive");
  if (!options.limits.velocity_rad_s.empty()) options.limits.validate(nm);
  for (std::size_t k = 0; k < plan_in.samples(); ++k) {
    std::vector<double> pose(nm);
    for (std::size_t j = 0; j < nm; ++j) pose[j] = plan_in.positions_rad[j][k];
    model.check_pose(pose, "trajectory sample " + std::to_string(k) +
                               " at t = " + short_num(plan_in.time_s[k]) + " s");
  }

  const double T = 1.0 / options.controller.command_rate_hz;
  const auto sub = static_cast<std::size_t>(std::max(1.0, std::ceil(T / options.step_s - 1e-9)));
  const double h = T / static_cast<double>(sub);

  const JointTrajectory plan =
      options.shaper ? shape(plan_in, *options.shaper, ShapeOptions{1.0 / h, false}).trajectory
                     : plan_in;
  const double t0 = plan_in.start_time_s();
  std::vector<double> first(nm), last(nm);
  for (std::size_t j = 0; j < nm; ++j) {
    first[j] = plan.positions_rad[j].front();
    last[j] = plan.positions_rad[j].back();
  }

  // The smoothing width: seconds, or periods of the model's first mode at the target.
  double width_s = options.smoothing_s;
  if (width_s < 0) {
    const ModalAnalysis modal = model.modes(last);
    width_s = -width_s / modal.modes.front().frequency_hz;
  }
  const std::size_t boxes = width_s > 0 ? options.smoothing_boxes : 0;
  const std::size_t box =
      boxes > 0 ? std::max<std::size_t>(1, static_cast<std::size_t>(std::llround(width_s / h))) : 0;
  const double smoothing_total_s = static_cast<double>(boxes * box) * h;
  const double beta = model.description().damping_beta_s;

  // Fine grid: four periods of rest before the start, the plan, the smoothing, the damping
  // filter's tail (30 β) and four periods after.
  const std::size_t pad = 4 * sub;
  const double span_s = plan.end_time_s() - t0 + smoothing_total_s + 30.0 * beta + 4.0 * T;
  const std::size_t periods = static_cast<std::size_t>(std::ceil(span_s / T)) + 1;
  const std::size_t n = pad + periods * sub + pad + 1;
  require(n <= 20'000'000, who + ": the trajectory spans " + short_num(span_s) +
                               " s, too long for one command (at most " +
                               short_num(20'000'000 * h) + " s at this step)");
  std::vector<double> times(n);
  for (std::size_t i = 0; i < n; ++i)
    times[i] = t0 + (static_cast<double>(i) - static_cast<double>(pad)) * h;
  const JointTrajectory fine = resample(plan, times);

  // Where the arm is: at rest at the first pose, links sagged by the model's equilibrium.
  const StaticState start = model.equilibrium(first);
  // The first move: from the first sample that leaves the start to the first stop after it.
  std::size_t ia = n, ib = n - 1;
  for (std::size_t i = 0; i < n && ia == n; ++i) {
    for (std::size_t j = 0; j < nm; ++j) {
      if (std::abs(fine.positions_rad[j][i] - first[j]) > 1e-12) ia = i;
    }
  }
  if (ia == n) {
    ia = pad;  // no motion planned: settle the sag onto the pose over 0.2 s
    ib = std::min(n - 1, pad + static_cast<std::size_t>(std::ceil(0.2 / h)));
  } else {
    for (std::size_t i = ia + 1; i < n; ++i) {
      bool rest = true;
      for (std::size_t j = 0; j < nm && rest; ++j) {
        rest = std::abs(fine.velocities_rad_s[j][i]) < 1e-9 &&
               std::abs(fine.accelerations_rad_s2[j][i]) < 1e-9;
      }
      if (rest) {
        ib = i;
        break;
      }
    }
  }
  const auto ni = static_cast<Eigen::Index>(n);
  const auto nvi = static_cast<Eigen::Index>(nv);
  Eigen::MatrixXd q(nvi, ni);
  for (std::size_t j = 0; j < nm; ++j) {
    const auto dof = static_cast<std::size_t>(model.motor_dofs()[j]);
    const double offset = options.start_compensated ? 0.0 : start.link_rad[dof] - first[j];
    for (std::size_t i = 0; i < n; ++i) {
      const double lambda =
          ib > ia
              ? smoothstep7(static_cast<double>(i - std::min(i, ia)) / static_cast<double>(ib - ia))
              : (i >= ia ? 1.0 : 0.0);
      q(static_cast<Eigen::Index>(dof), static_cast<Eigen::Index>(i)) =
          fine.positions_rad[j][i] + (1.0 - lambda) * offset;
    }
  }
  for (std::size_t b = 0; b < boxes; ++b) box_smooth(q, box);

  // 1. Joint torques along the reference.
  const Eigen::MatrixXd qd = derivative(q, h);
  Eigen::MatrixXd tau = model.inverse_dynamics(q, qd, second_derivative(q, h));
  // The drives' friction, where the model's description has it (DriveEffects), is torque the
  // springs must deliver too.
  for (Eigen::Index d = 0; d < nvi; ++d) {
    const DriveEffects& e = model.springs()[static_cast<std::size_t>(d)].drive;
    if (e.coulomb_nm <= 0 && e.viscous_nm_s_per_rad <= 0) continue;
    for (Eigen::Index i = 0; i < ni; ++i) {
      tau(d, i) += e.coulomb_nm * std::tanh(qd(d, i) / e.friction_speed_rad_s) +
                   e.viscous_nm_s_per_rad * qd(d, i);
    }
  }
  // 2. Spring torque through the damper, β u̇ + u = τ − z (exact for a right side linear over
  // each step), and 3. the deflection through the stiffness law, φ = τ_s⁻¹(u). z is the
  // drive's hysteresis torque when the model's description has one (DriveEffects; Dahl's
  // model, integrated along the deflection it is found with; 0 at the start), else 0.
  Eigen::MatrixXd phi(nvi, ni);
  const double alpha = beta > 0 ? std::exp(-h / beta) : 0.0;
  for (Eigen::Index d = 0; d < nvi; ++d) {
    const ElasticJointSpec& spring = model.springs()[static_cast<std::size_t>(d)];
    const DriveEffects& drive = spring.drive;
    const bool hysteresis = drive.hysteresis_nm > 0;
    double z = 0.0, u = tau(d, 0), rhs_prev = tau(d, 0);
    phi(d, 0) = spring.stiffness.deflection_rad(u);
    for (Eigen::Index i = 1; i < ni; ++i) {
      if (hysteresis) {
        const double rate = (phi(d, i - 1) - (i > 1 ? phi(d, i - 2) : phi(d, 0))) / h;
        z += h * drive.hysteresis_stiffness_nm_per_rad *
             (rate - std::abs(rate) * z / drive.hysteresis_nm);
      }
      const double rhs = tau(d, i) - z;
      const double slope = (rhs - rhs_prev) / h;
      u = rhs - beta * slope + alpha * (u - rhs_prev + beta * slope);
      rhs_prev = rhs;
      phi(d, i) = spring.stiffness.deflection_rad(u);
    }
  }
  // The motors' torque, where the description gives their peak: J_r θ̈_m + τ must fit.
  const Eigen::MatrixXd motor_acc = second_derivative(q + phi, h);
  for (std::size_t j = 0; j < nm; ++j) {
    const auto d = static_cast<Eigen::Index>(model.motor_dofs()[j]);
    const DriveEffects& e = model.springs()[static_cast<std::size_t>(d)].drive;
    if (e.motor_peak_torque_nm <= 0) continue;
    for (Eigen::Index i = 1; i + 1 < ni; ++i) {
      const double torque = e.rotor_inertia_kgm2 * motor_acc(d, i) + tau(d, i);
      if (std::abs(torque) > e.motor_peak_torque_nm) {
        throw InvalidData(
            who + ": joint " + plan_in.joint_names[j] + " needs " + short_num(torque) +
            " N*m of motor torque at t = " + short_num(times[static_cast<std::size_t>(i)]) +
            " s, over its motor's peak " + short_num(e.motor_peak_torque_nm) +
            " N*m (the model's description); plan the move slower");
      }
    }
  }
  Eigen::MatrixXd theta(static_cast<Eigen::Index>(nm), static_cast<Eigen::Index>(periods + 2));
  Eigen::MatrixXd link(static_cast<Eigen::Index>(nm), static_cast<Eigen::Index>(periods + 2));
  for (std::size_t j = 0; j < nm; ++j) {
    const auto dof = static_cast<Eigen::Index>(model.motor_dofs()[j]);
    for (std::size_t k = 0; k < periods + 2; ++k) {
      // Command sample k is at fine index pad + k·sub; one period before the start is k = −1,
      // stored at column 0 (the servo inversion's differences need it).
      const auto i = static_cast<Eigen::Index>(pad + k * sub - sub);
      const auto jj = static_cast<Eigen::Index>(j), kk = static_cast<Eigen::Index>(k);
      theta(jj, kk) = q(dof, i) + phi(dof, i);
      link(jj, kk) = q(dof, i);
    }
  }
  // 4. The controller: servo lag inverted, interpolation compensated. Column c = k + 1.
  const Eigen::Index cols = theta.cols();
  Eigen::MatrixXd r = theta;
  const double ws = 2.0 * std::numbers::pi * options.controller.servo_bandwidth_hz;
  if (ws > 0) {
    for (Eigen::Index c = 1; c + 1 < cols; ++c) {
      const Eigen::VectorXd d1 = (theta.col(c + 1) - theta.col(c - 1)) / (2 * T);
      const Eigen::VectorXd d2 =
          (theta.col(c + 1) - 2.0 * theta.col(c) + theta.col(c - 1)) / (T * T);
      r.col(c) = theta.col(c) + (2.0 / ws) * d1 + d2 / (ws * ws);
    }
  }
  Eigen::MatrixXd s = r;
  for (Eigen::Index c = 1; c + 1 < cols; ++c) {
    if (options.controller.interpolation == CommandInterpolation::linear) {
      s.col(c) = r.col(c) - (r.col(c + 1) - 2.0 * r.col(c) + r.col(c - 1)) / 12.0;
    } else {
      s.col(c) = 0.5 * (r.col(c) + r.col(c + 1));
    }
  }
  // The last setpoint that still moves (nanoradian), then one more holding the final pose.
  const Eigen::VectorXd final_pose = s.col(cols - 2);
  Eigen::Index last_move = 1;
  for (Eigen::Index c = 1; c + 1 < cols; ++c) {
    if ((s.col(c) - final_pose).cwiseAbs().maxCoeff() > 1e-9) last_move = c;
  }
  const Eigen::Index end_col = std::min(last_move + 1, cols - 2);

  ModelCommand out;
  std::vector<double> cmd_times;
  std::vector<std::vector<double>> cmd(nm), ref(nm);
  for (Eigen::Index c = 1; c <= end_col; ++c) {
    cmd_times.push_back(t0 + static_cast<double>(c - 1) * T);
    for (std::size_t j = 0; j < nm; ++j) {
      const auto jj = static_cast<Eigen::Index>(j);
      cmd[j].push_back(c == end_col ? final_pose(jj) : s(jj, c));
      ref[j].push_back(link(jj, c));
    }
  }
  // The start is the arm's pose exactly (the model's equilibrium reproduces it to round-off).
  if (!options.start_compensated) {
    for (std::size_t j = 0; j < nm; ++j) cmd[j].front() = first[j];
  }

  // Limits: position (the robot's), velocity and acceleration (the options').
  out.peaks.velocity_rad_s.assign(nm, 0.0);
  out.peaks.acceleration_rad_s2.assign(nm, 0.0);
  out.peaks.jerk_rad_s3.assign(nm, 0.0);
  const std::vector<JointLimit>& lim = model.limits();
  for (std::size_t j = 0; j < nm; ++j) {
    const std::string joint = plan_in.joint_names[j];
    const std::vector<double>& x = cmd[j];
    for (std::size_t k = 0; k < x.size(); ++k) {
      const double t = cmd_times[k];
      if (x[k] < lim[j].lower_rad || x[k] > lim[j].upper_rad) {
        throw InvalidData(who + ": joint " + joint + " needs " + short_num(x[k]) + " rad at t = " +
                          short_num(t) + " s, outside its limits [" + short_num(lim[j].lower_rad) +
                          ", " + short_num(lim[j].upper_rad) + "] rad");
      }
      if (k > 0) {
        const double v = (x[k] - x[k - 1]) / T;
        out.peaks.velocity_rad_s[j] = std::max(out.peaks.velocity_rad_s[j], std::abs(v));
      }
      if (k > 0 && k + 1 < x.size()) {
        const double a = (x[k + 1] - 2.0 * x[k] + x[k - 1]) / (T * T);
        out.peaks.acceleration_rad_s2[j] = std::max(out.peaks.acceleration_rad_s2[j], std::abs(a));
      }
    }
    if (!options.limits.velocity_rad_s.empty()) {
      const double vmax = options.limits.velocity_rad_s[j];
      const double amax = options.limits.acceleration_rad_s2[j];
      if (out.peaks.velocity_rad_s[j] > vmax * (1 + 1e-9)) {
        throw InvalidData(who + ": joint " + joint + " needs " +
                          short_num(out.peaks.velocity_rad_s[j]) + " rad/s, above its limit " +
                          short_num(vmax) + " rad/s; plan the move slower or widen the smoothing");
      }
      if (out.peaks.acceleration_rad_s2[j] > amax * (1 + 1e-9)) {
        throw InvalidData(who + ": joint " + joint + " needs " +
                          short_num(out.peaks.acceleration_rad_s2[j]) +
                          " rad/s^2, above its limit " + short_num(amax) +
                          " rad/s^2; plan the move slower or widen the smoothing");
      }
    }
  }

  out.command = make_trajectory(plan_in.joint_names, cmd_times, cmd);
  out.link_reference = make_trajectory(plan_in.joint_names, cmd_times, ref);
  out.delay_s = std::max(0.0, cmd_times.back() - T - plan_in.end_time_s());
  for (std::size_t j = 0; j < nm; ++j) {
    out.final_pose_rad.push_back(cmd[j].back());
    out.static_compensation_rad.push_back(cmd[j].back() - plan_in.positions_rad[j].back());
  }
  return out;
}

void PhysicsCommandOptions::validate() const {
  if (vtol) {
    if (!shaper) {
      throw InvalidArgument(
          "--vtol sets the tolerance of the --shaper put on top of the model "
          "command; give --shaper (ei, ei2, ei3 or si) or drop it");
    }
    const ShaperKind k = *shaper;
    if (k != ShaperKind::ei && k != ShaperKind::ei2 && k != ShaperKind::ei3 &&
        k != ShaperKind::si) {
      throw InvalidArgument("--vtol applies to ei, ei2, ei3 and si; " +
                            std::string(settle::to_string(k)) + " has no tolerance to set");
    }
  }
}

std::string PhysicsCommandOptions::to_string() const {
  auto optional = [](const std::optional<double>& v) {
    return v ? format_number(*v) : std::string("std::nullopt");
  };
  return "settle::PhysicsCommandOptions{" + format_number(command_rate_hz) + ", " +
         optional(servo_bandwidth_hz) + ", " + format_number(smoothing_s) + ", " +
         (shaper ? "settle::ShaperKind::" + std::string(settle::to_string(*shaper))
                 : std::string("std::nullopt")) +
         ", " + optional(vtol) + ", \"" + plan_name + "\"}";
}

std::string PhysicsModelCommand::to_string() const {
  return "settle::PhysicsModelCommand{" + result.to_string() + ", " + options.to_string() + "}";
}

void check_model_command_request(double payload_kg, const PhysicsCommandOptions& options) {
  options.validate();
  if (!std::isfinite(payload_kg) || payload_kg < 0.0) {
    throw InvalidArgument("--payload-kg " + format_number(payload_kg) +
                          " must be a finite mass >= 0 [kg]");
  }
}

PhysicsModelCommand model_command(const PhysicsPoseModel& model, const JointTrajectory& plan,
                                  double payload_kg, const PhysicsCommandOptions& options) {
  check_model_command_request(payload_kg, options);
  if (plan.joints() != kPoseJointCount) {
    throw InvalidData(options.plan_name + ": the trajectory has " + std::to_string(plan.joints()) +
                      " joints; the physics model's robot has 6");
  }
  // The model is trusted where it was calibrated: every pose of the plan and the payload must
  // lie inside the training range of the inputs the calibration varied.
  const TrainingRange& range = model.training_range();
  auto outside = [&](std::size_t input_index, double value, const std::string& what) {
    const InputRange& r = range.inputs[input_index];
    if (!r.varied) return;
    const double slack = 1e-6 * std::max(1.0, std::abs(r.max - r.min));
    if (value < r.min - slack || value > r.max + slack) {
      throw InvalidData(what + " " + format_number(value) + " is outside the model's calibrated " +
                        "range [" + format_number(r.min) + ", " + format_number(r.max) + "]");
    }
  };
  outside(kPoseJointCount, payload_kg, "--payload-kg");
  for (std::size_t k = 0; k < plan.samples(); ++k) {
    for (std::size_t j = 0; j < kPoseJointCount; ++j) {
      outside(j, plan.positions_rad[j][k],
              options.plan_name + " sample " + std::to_string(k + 1) + " joint " +
                  plan.joint_names[j] + " [rad]");
    }
  }
  const RobotDescription fitted = model.fitted_description();
  const Robot robot(fitted, default_payload(fitted, payload_kg));
  PhysicsModelCommand out;
  ModelCommandOptions& o = out.options;
  o.controller = controller_from(model.servo, options.command_rate_hz);
  if (options.servo_bandwidth_hz) o.controller.servo_bandwidth_hz = *options.servo_bandwidth_hz;
  o.smoothing_s = options.smoothing_s;
  if (options.shaper) {
    // A robust shaper on top, for the modes the model predicts at the final pose.
    JointPose pose{};
    for (std::size_t j = 0; j < kPoseJointCount; ++j) pose[j] = plan.positions_rad[j].back();
    DesignRequest r;
    r.kind = *options.shaper;
    if (options.vtol) r.vtol = *options.vtol;
    for (const ModePrediction& p : model.predict_modes(pose, payload_kg, 2))
      r.modes.push_back(p.mode());
    r.sample_rate_hz = o.controller.command_rate_hz;
    o.shaper = design(r);
  }
  // Velocity limits: the description's motor speeds.
  o.limits.velocity_rad_s.clear();
  for (const JointLimit& l : robot.limits()) {
    o.limits.velocity_rad_s.push_back(l.max_speed_rad_s);
    o.limits.acceleration_rad_s2.push_back(1e9);
    o.limits.jerk_rad_s3.push_back(1e12);
  }
  out.result = model_command(robot, plan, o);
  return out;
}

ModelCommandStream::ModelCommandStream(const Robot& model, ModelCommandOptions options,
                                       std::span<const double> start_rad)
    : model_(model), options_(std::move(options)) {
  options_.validate();
  model_.check_pose(start_rad, "model command stream start pose");
  planned_end_.assign(start_rad.begin(), start_rad.end());
  last_ = planned_end_;
}

void ModelCommandStream::push(const JointTrajectory& plan) {
  plan.validate();
  require(plan.joints() == model_.motor_count(),
          "model command stream: the segment has " + std::to_string(plan.joints()) +
              " joints, the robot " + std::to_string(model_.motor_count()) + " motors");
  for (std::size_t j = 0; j < plan.joints(); ++j) {
    require(std::abs(plan.positions_rad[j].front() - planned_end_[j]) <= 1e-9,
            "model command stream: segment starts with joint " + plan.joint_names[j] + " at " +
                format_number(plan.positions_rad[j].front()) + " rad, the previous one ended at " +
                format_number(planned_end_[j]) + " rad");
  }
  // After a segment the links rest at its planned end, the sag compensated.
  ModelCommandOptions o = options_;
  o.start_compensated = pushed_;
  const ModelCommand mc = model_command(model_, plan, o);
  pushed_ = true;
  // Compact what was handed out, then append (setup time: allocation is allowed here).
  queue_.erase(queue_.begin(), queue_.begin() + static_cast<std::ptrdiff_t>(next_));
  next_ = 0;
  const std::size_t nm = model_.motor_count();
  for (std::size_t k = 0; k < mc.command.samples(); ++k) {
    for (std::size_t j = 0; j < nm; ++j) queue_.push_back(mc.command.positions_rad[j][k]);
  }
  for (std::size_t j = 0; j < nm; ++j) planned_end_[j] = plan.positions_rad[j].back();
}

bool ModelCommandStream::step(std::span<double> out) noexcept {
  const std::size_t nm = last_.size();
  if (out.size() < nm) return false;
  const bool fresh = next_ + nm <= queue_.size();
  if (fresh) {
    for (std::size_t j = 0; j < nm; ++j) last_[j] = queue_[next_ + j];
    next_ += nm;
  }
  for (std::size_t j = 0; j < nm; ++j) out[j] = last_[j];
  return fresh;
}

std::size_t ModelCommandStream::pending() const noexcept {
  return last_.empty() ? 0 : (queue_.size() - next_) / last_.size();
}

}  // namespace settle
