// The physics pose model (physics_model.hpp): its value types, the parameterised robot's modal
// analyses, and the model's predictions with their uncertainty. The fit is physics_fit.cpp.

#include "settle/physics_model.hpp"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <exception>
#include <numbers>
#include <optional>
#include <span>

#include "parallel.hpp"
#include "physics_detail.hpp"
#include "settle/error.hpp"

namespace settle {

namespace {

using detail::ModeTable;
using detail::Problem;
using detail::Query;
using detail::theta_of;
using Eigen::Index;

// Damping ratios at or above this are clamped (an overdamped high mode is no Mode).
constexpr double kMaxDamping = 0.99;

std::string boolean(bool b) {
  return b ? "true" : "false";
}

std::string quote(std::string_view s) {
  std::string out = "\"";
  for (char c : s) {
    if (c == '"' || c == '\\') out += '\\';
    out += c;
  }
  return out + "\"";
}

std::string numbers(const std::vector<double>& values) {
  std::string s = "{";
  for (std::size_t i = 0; i < values.size(); ++i) s += (i ? ", " : "") + format_number(values[i]);
  return s + "}";
}

// The segment of a law a spring torque falls in, as JointStiffness::evaluate() picks it.
std::uint8_t segment_of(const JointStiffness& s, double torque_nm) {
  if (s.law == StiffnessLaw::linear) return 0;
  const double a = std::abs(torque_nm);
  return a < s.threshold_nm[0] ? 0 : a < s.threshold_nm[1] ? 1 : 2;
}

// Robot::modes() with each hinge's tangent stiffness taken from a given segment of its law
// instead of the one its equilibrium torque falls in (the same when they agree): with the
// segments held, ln f is smooth in every parameter (see fit_physics). Writes the lowest
// `count` (ln f, ln ζ) and the equilibrium's own segments.
void held_modes(const Robot& robot, const JointPose& q, const std::uint8_t* hold, std::size_t count,
                double* log_f, double* log_z, std::uint8_t* natural) {
  StaticState rest = robot.equilibrium(std::span<const double>(q.data(), q.size()));
  const auto& springs = robot.springs();
  for (std::size_t i = 0; i < springs.size(); ++i) {
    const JointStiffness& law = springs[i].stiffness;
    natural[i] = segment_of(law, rest.torque_nm[i]);
    rest.tangent_nm_per_rad[i] =
        law.stiffness_nm_per_rad[law.law == StiffnessLaw::linear ? 0 : hold[i]];
  }
  const Eigen::MatrixXd M = robot.mass_matrix(rest.link_rad);
  const Eigen::MatrixXd K = robot.effective_stiffness(rest);
  const Eigen::MatrixXd D = robot.damping_matrix(rest);
  const Eigen::GeneralizedSelfAdjointEigenSolver<Eigen::MatrixXd> eig(K, M);
  if (eig.info() != Eigen::Success || !(eig.eigenvalues()[0] > 0.0)) {
    throw NoResult("robot '" + robot.description().name +
                   "': no stable modes with the held stiffness segments");
  }
  const auto n = eig.eigenvalues().size();
  for (std::size_t k = 0; k < count; ++k) {
    const Index c = std::min(static_cast<Index>(k), n - 1);
    const double w = std::sqrt(eig.eigenvalues()[c]);
    const Eigen::VectorXd phi = eig.eigenvectors().col(c);
    log_f[k] = std::log(w / (2 * std::numbers::pi));
    log_z[k] = std::log(phi.dot(D * phi) / (2 * w));
  }
}

void check_prediction_inputs(const PhysicsPoseModel& m, const JointPose& pose_rad,
                             double payload_kg) {
  for (std::size_t j = 0; j < kPoseJointCount; ++j) {
    if (!std::isfinite(pose_rad[j])) {
      throw InvalidArgument("physics pose model: joint " + std::to_string(j + 1) + " angle " +
                            format_number(pose_rad[j]) + " rad must be finite");
    }
  }
  const double max_kg = m.nominal.payload.max_kg;
  if (!std::isfinite(payload_kg) || payload_kg < 0.0 || payload_kg > max_kg) {
    throw InvalidArgument("physics pose model: payload " + format_number(payload_kg) +
                          " kg must be in [0, " + format_number(max_kg) + "] kg (robot '" +
                          m.nominal.name + "')");
  }
}

// Distance outside the training box in half-widths over the varied inputs (0 inside).
double extrapolation_distance(const TrainingRange& t, const PoseInputs& x) {
  if (t.contains(x)) return 0.0;
  double d = 0.0;
  for (std::size_t j = 0; j < kPoseInputCount; ++j) {
    const InputRange& in = t.inputs[j];
    if (!in.varied) continue;
    const double half = 0.5 * (in.max - in.min);
    const double u = (x[j] - 0.5 * (in.min + in.max)) / half;
    d = std::max(d, std::abs(u) - 1.0);
  }
  return d;
}

}  // namespace

namespace detail {

RobotDescription Problem::describe(const Eigen::VectorXd& theta) const {
  RobotDescription d = *nominal;
  for (std::size_t p = 0; p < layout.size(); ++p) {
    const double v = std::exp(theta[static_cast<Index>(p)]);
    switch (layout[p].kind) {
      case PhysicsParameterKind::stiffness_scale:
        for (std::size_t k = 0; k < 3; ++k) {
          d.joints[layout[p].joint].stiffness.stiffness_nm_per_rad[k] =
              nominal->joints[layout[p].joint].stiffness.stiffness_nm_per_rad[k] * v;
        }
        break;
      case PhysicsParameterKind::mass_scale:
        d.mass_scale = v;
        break;
      case PhysicsParameterKind::damping_beta:
        d.damping_beta_s = v;
        break;
    }
  }
  return d;
}

std::vector<ModeTable> Problem::evaluate(const std::vector<Eigen::VectorXd>& thetas) const {
  const std::size_t t_count = thetas.size();
  const std::size_t g_count = payloads_kg.size();
  const std::size_t q_count = queries.size();
  std::vector<ModeTable> tables(t_count);
  std::vector<std::optional<Robot>> robots(t_count * g_count);
  std::vector<std::exception_ptr> build_errors(t_count * g_count);
  parallel_for(t_count * g_count, threads, [&](std::size_t i) {
    try {
      const RobotDescription d = describe(thetas[i / g_count]);
      const Payload payload = default_payload(d, payloads_kg[i % g_count]);
      robots[i].emplace(d, payload);
    } catch (...) {
      build_errors[i] = std::current_exception();
    }
  });
  for (std::size_t t = 0; t < t_count; ++t) {
    tables[t].log_f.assign(q_count * modes, 0.0);
    tables[t].log_z.assign(q_count * modes, 0.0);
    tables[t].segments.assign(q_count * dof, 0);
    for (std::size_t g = 0; g < g_count && !tables[t].error; ++g) {
      tables[t].error = build_errors[t * g_count + g];
    }
  }
  std::vector<std::exception_ptr> query_errors(t_count * q_count);
  parallel_for(t_count * q_count, threads, [&](std::size_t i) {
    const std::size_t t = i / q_count;
    const std::size_t q = i % q_count;
    if (tables[t].error) return;
    try {
      const Query& query = queries[q];
      const Robot& robot = *robots[t * g_count + query.payload_group];
      ModeTable& table = tables[t];
      if (hold != nullptr) {
        held_modes(robot, query.pose_rad, hold->data() + q * dof, modes,
                   table.log_f.data() + q * modes, table.log_z.data() + q * modes,
                   table.segments.data() + q * dof);
        return;
      }
      const ModalAnalysis a =
          robot.modes(std::span<const double>(query.pose_rad.data(), query.pose_rad.size()));
      for (std::size_t k = 0; k < modes; ++k) {
        const ElasticMode& m = a.modes[std::min(k, a.modes.size() - 1)];
        table.log_f[q * modes + k] = std::log(m.frequency_hz);
        // ζ = 0 only with β = 0; ln 0 = −∞ is kept out of every sum by the callers.
        table.log_z[q * modes + k] = std::log(m.damping_ratio);
      }
      for (std::size_t h = 0; h < dof && h < a.rest.torque_nm.size(); ++h) {
        table.segments[q * dof + h] = segment_of(robot.springs()[h].stiffness, a.rest.torque_nm[h]);
      }
    } catch (...) {
      query_errors[i] = std::current_exception();
    }
  });
  for (std::size_t t = 0; t < t_count; ++t) {
    for (std::size_t q = 0; q < q_count && !tables[t].error; ++q) {
      if (query_errors[t * q_count + q]) {
        tables[t].error = query_errors[t * q_count + q];
        tables[t].error_query = q;
      }
    }
  }
  return tables;
}

bool Problem::jacobian(const Eigen::VectorXd& theta, const ModeTable& base,
                       Eigen::MatrixXd& d_log_f, Eigen::MatrixXd& d_log_z, bool central) const {
  std::vector<Eigen::VectorXd> thetas;
  std::vector<std::pair<std::size_t, int>> which;  // parameter, direction (+1 or −1)
  for (std::size_t p = 0; p < layout.size(); ++p) {
    if (layout[p].kind == PhysicsParameterKind::damping_beta || is_fixed(p)) continue;
    for (int dir : {+1, -1}) {
      if (dir < 0 && !central && layout[p].kind != PhysicsParameterKind::mass_scale) continue;
      Eigen::VectorXd t = theta;
      t[static_cast<Index>(p)] +=
          dir * (layout[p].kind == PhysicsParameterKind::mass_scale ? mass_step : kStep);
      thetas.push_back(t);
      which.emplace_back(p, dir);
    }
  }
  const std::vector<ModeTable> tables = evaluate(thetas);
  for (const ModeTable& t : tables) {
    if (t.error) return false;
  }
  const auto rows = static_cast<Index>(queries.size() * modes);
  const auto cols = static_cast<Index>(layout.size());
  d_log_f = Eigen::MatrixXd::Zero(rows, cols);
  d_log_z = Eigen::MatrixXd::Zero(rows, cols);
  for (std::size_t p = 0; p < layout.size(); ++p) {
    const auto c = static_cast<Index>(p);
    if (is_fixed(p)) continue;
    if (layout[p].kind == PhysicsParameterKind::damping_beta) {
      d_log_z.col(c).setOnes();
      continue;
    }
    const ModeTable* plus = nullptr;
    const ModeTable* minus = nullptr;
    for (std::size_t i = 0; i < which.size(); ++i) {
      if (which[i].first != p) continue;
      (which[i].second > 0 ? plus : minus) = &tables[i];
    }
    for (Index r = 0; r < rows; ++r) {
      const auto ru = static_cast<std::size_t>(r);
      const double h = layout[p].kind == PhysicsParameterKind::mass_scale ? mass_step : kStep;
      auto slope = [&](const std::vector<double>& b, const std::vector<double>* up,
                       const std::vector<double>* down) {
        const double forward = ((*up)[ru] - b[ru]) / h;
        if (down == nullptr) return forward;
        const double backward = (b[ru] - (*down)[ru]) / h;
        // One-sided slopes within 10 % of each other: smooth, take the central difference.
        if (std::abs(forward - backward) <= 0.1 * std::max(std::abs(forward), std::abs(backward)))
          return 0.5 * (forward + backward);
        return std::abs(forward) < std::abs(backward) ? forward : backward;
      };
      d_log_f(r, c) = slope(base.log_f, &plus->log_f, minus ? &minus->log_f : nullptr);
      const bool finite_z = std::isfinite(base.log_z[ru]) && std::isfinite(plus->log_z[ru]) &&
                            (minus == nullptr || std::isfinite(minus->log_z[ru]));
      d_log_z(r, c) =
          finite_z ? slope(base.log_z, &plus->log_z, minus ? &minus->log_z : nullptr) : 0.0;
    }
  }
  return true;
}

Eigen::VectorXd theta_of(const std::vector<PhysicsParameter>& parameters, bool nominal) {
  Eigen::VectorXd theta(static_cast<Index>(parameters.size()));
  for (std::size_t p = 0; p < parameters.size(); ++p) {
    theta[static_cast<Index>(p)] = std::log(nominal ? parameters[p].nominal : parameters[p].value);
  }
  return theta;
}

}  // namespace detail

// ---------------------------------------------------------------------------------------------
// Value types

std::string_view to_string(PhysicsParameterKind kind) {
  switch (kind) {
    case PhysicsParameterKind::stiffness_scale:
      return "stiffness_scale";
    case PhysicsParameterKind::mass_scale:
      return "mass_scale";
    case PhysicsParameterKind::damping_beta:
      return "damping_beta";
  }
  return "?";
}

PhysicsParameterKind parse_physics_parameter_kind(std::string_view name) {
  for (auto k : {PhysicsParameterKind::stiffness_scale, PhysicsParameterKind::mass_scale,
                 PhysicsParameterKind::damping_beta}) {
    if (name == to_string(k)) return k;
  }
  throw InvalidArgument("physics parameter kind '" + std::string(name) +
                        "' is not known (known: stiffness_scale, mass_scale, damping_beta)");
}

std::string PhysicsParameter::to_string() const {
  return "PhysicsParameter{PhysicsParameterKind::" + std::string(settle::to_string(kind)) + ", " +
         quote(name) + ", " + std::to_string(joint) + ", " + format_number(nominal) + ", " +
         format_number(value) + ", " + format_number(log_std) + ", " +
         format_number(prior_log_std) + ", " + boolean(identifiable) + "}";
}

void PhysicsFitOptions::validate() const {
  auto bad = [](const std::string& what) { throw InvalidArgument("physics fit options: " + what); };
  if (!(prior_log_std > 0.0) || !std::isfinite(prior_log_std)) {
    bad("prior_log_std " + format_number(prior_log_std) + " must be finite and > 0");
  }
  if (associated_modes < 1 || associated_modes > 6) {
    bad("associated_modes " + std::to_string(associated_modes) + " must be in [1, 6]");
  }
  if (max_iterations < 1) bad("max_iterations must be >= 1");
  if (max_rounds < 1) bad("max_rounds must be >= 1");
  if (!(tolerance > 0.0 && tolerance < 0.1)) {
    bad("tolerance " + format_number(tolerance) + " must be in (0, 0.1)");
  }
  if (!(identifiable_ratio > 0.0 && identifiable_ratio < 1.0)) {
    bad("identifiable_ratio " + format_number(identifiable_ratio) + " must be in (0, 1)");
  }
  if (!(min_joint_range_rad >= 0.0) || !std::isfinite(min_joint_range_rad)) {
    bad("min_joint_range_rad " + format_number(min_joint_range_rad) + " must be finite and >= 0");
  }
  if (!(min_payload_range_kg >= 0.0) || !std::isfinite(min_payload_range_kg)) {
    bad("min_payload_range_kg " + format_number(min_payload_range_kg) + " must be finite and >= 0");
  }
}

std::string PhysicsFitOptions::to_string() const {
  return "PhysicsFitOptions{" + boolean(fit_mass_scale) + ", " + boolean(fit_damping) + ", " +
         format_number(prior_log_std) + ", " + std::to_string(associated_modes) + ", " +
         std::to_string(max_iterations) + ", " + std::to_string(max_rounds) + ", " +
         format_number(tolerance) + ", " + format_number(identifiable_ratio) + ", " +
         format_number(min_joint_range_rad) + ", " + format_number(min_payload_range_kg) + ", " +
         std::to_string(threads) + "}";
}

// ---------------------------------------------------------------------------------------------
// The model

std::unique_ptr<PoseModel> PhysicsPoseModel::clone() const {
  return std::make_unique<PhysicsPoseModel>(*this);
}

RobotDescription PhysicsPoseModel::fitted_description() const {
  Problem problem;
  problem.nominal = &nominal;
  problem.layout = parameters;
  return problem.describe(theta_of(parameters, false));
}

std::vector<std::string> PhysicsPoseModel::unidentifiable_parameters() const {
  std::vector<std::string> names;
  for (const PhysicsParameter& p : parameters) {
    if (!p.identifiable) names.push_back(p.name);
  }
  return names;
}

ModePrediction PhysicsPoseModel::predict(const JointPose& pose_rad, double payload_kg) const {
  return predict_modes(pose_rad, payload_kg, 1).front();
}

std::vector<ModePrediction> PhysicsPoseModel::predict_modes(const JointPose& pose_rad,
                                                            double payload_kg,
                                                            std::size_t count) const {
  check_prediction_inputs(*this, pose_rad, payload_kg);
  if (count == 0) throw InvalidArgument("physics pose model: mode count must be >= 1, not 0");
  Problem problem;
  problem.nominal = &nominal;
  problem.layout = parameters;
  problem.payloads_kg = {payload_kg};
  problem.queries = {Query{pose_rad, 0}};
  problem.threads = 1;
  const Eigen::VectorXd theta = theta_of(parameters, false);
  // The fitted robot checks the pose against its limits with a message naming the joint.
  const RobotDescription fitted = problem.describe(theta);
  const Robot robot(fitted, default_payload(fitted, payload_kg));
  robot.check_pose(std::span<const double>(pose_rad.data(), pose_rad.size()),
                   "physics pose model: pose");
  problem.modes = std::min(count, robot.dof());
  problem.dof = robot.dof();
  const ModeTable base = problem.evaluate({theta}).front();
  if (base.error) std::rethrow_exception(base.error);

  Eigen::MatrixXd d_log_f;
  Eigen::MatrixXd d_log_z;
  const bool have_slopes = problem.jacobian(theta, base, d_log_f, d_log_z, true);
  const auto p = static_cast<Index>(parameters.size());
  const Eigen::Map<const Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>>
      cov(covariance.data(), p, p);
  PoseInputs x{};
  std::copy(pose_rad.begin(), pose_rad.end(), x.begin());
  x[kPoseJointCount] = payload_kg;
  const bool extrapolated = !training.contains(x);
  const double widen = std::pow(1.0 + extrapolation_distance(training, x), 2);

  std::vector<ModePrediction> out;
  for (std::size_t k = 0; k < problem.modes; ++k) {
    const auto r = static_cast<Index>(k);
    // A perturbed robot without equilibrium leaves only the residual spread (the query is then
    // at the edge of stability, where the modal analysis itself is the larger question).
    const double var_f = frequency_log_std * frequency_log_std * widen +
                         (have_slopes ? d_log_f.row(r) * cov * d_log_f.row(r).transpose() : 0.0);
    const double var_z = damping_log_std * damping_log_std * widen +
                         (have_slopes ? d_log_z.row(r) * cov * d_log_z.row(r).transpose() : 0.0);
    ModePrediction m;
    m.frequency_hz = std::exp(base.log_f[k]);
    m.frequency_std_hz = m.frequency_hz * std::sqrt(std::max(var_f, 0.0));
    m.damping_ratio = std::exp(base.log_z[k]);
    m.damping_std = m.damping_ratio * std::sqrt(std::max(var_z, 0.0));
    m.extrapolated = extrapolated;
    if (!(m.damping_ratio < kMaxDamping)) {
      m.damping_std = std::max(m.damping_std, m.damping_ratio - kMaxDamping);
      m.damping_ratio = kMaxDamping;
      m.clamped = true;
    }
    out.push_back(m);
  }
  return out;
}

void PhysicsPoseModel::validate() const {
  auto bad = [](const std::string& what) { throw InvalidArgument("physics pose model: " + what); };
  if (nominal.motors.size() != kPoseJointCount) {
    bad("robot '" + nominal.name + "' has " + std::to_string(nominal.motors.size()) +
        " motors; the pose model needs " + std::to_string(kPoseJointCount));
  }
  if (training.samples == 0) bad("it was trained on 0 samples");
  for (std::size_t j = 0; j < kPoseInputCount; ++j) {
    const InputRange& in = training.inputs[j];
    if (!std::isfinite(in.min) || !std::isfinite(in.max) || in.min > in.max) {
      bad("training range of " + std::string(pose_input_names()[j]) + " [" + format_number(in.min) +
          ", " + format_number(in.max) + "] must be finite with min <= max");
    }
  }
  std::vector<std::string> seen;
  for (const PhysicsParameter& p : parameters) {
    std::string expected;
    switch (p.kind) {
      case PhysicsParameterKind::stiffness_scale:
        if (p.joint >= nominal.joints.size()) {
          bad("parameter " + p.name + " names joint " + std::to_string(p.joint) + " of " +
              std::to_string(nominal.joints.size()));
        }
        expected = "stiffness_scale." + nominal.joints[p.joint].joint;
        break;
      case PhysicsParameterKind::mass_scale:
        expected = "mass_scale";
        break;
      case PhysicsParameterKind::damping_beta:
        expected = "damping_beta_s";
        break;
    }
    if (p.name != expected) bad("parameter '" + p.name + "' should be named '" + expected + "'");
    if (std::find(seen.begin(), seen.end(), p.name) != seen.end()) {
      bad("parameter " + p.name + " appears twice");
    }
    seen.push_back(p.name);
    for (double v : {p.nominal, p.value, p.prior_log_std}) {
      if (!std::isfinite(v) || v <= 0.0) {
        bad("parameter " + p.name + ": nominal, value and prior std must be finite and > 0");
      }
    }
    if (!std::isfinite(p.log_std) || p.log_std < 0.0) {
      bad("parameter " + p.name + ": std " + format_number(p.log_std) + " must be finite and >= 0");
    }
  }
  const std::size_t n = parameters.size();
  if (covariance.size() != n * n) {
    bad("covariance has " + std::to_string(covariance.size()) + " entries, expected " +
        std::to_string(n * n) + " (" + std::to_string(n) + " parameters)");
  }
  for (std::size_t i = 0; i < n; ++i) {
    if (!(covariance[i * n + i] >= 0.0)) bad("covariance diagonal must be >= 0");
    for (std::size_t k = 0; k < n; ++k) {
      if (!std::isfinite(covariance[i * n + k])) bad("covariance must be finite");
      if (covariance[i * n + k] != covariance[k * n + i]) bad("covariance must be symmetric");
    }
  }
  for (double s : {frequency_log_std, damping_log_std}) {
    if (!std::isfinite(s) || s < 0.0) bad("residual spreads must be finite and >= 0");
  }
  if (residual_dof == 0) bad("residual degrees of freedom must be >= 1");
  if (!(condition_number >= 1.0) || !std::isfinite(condition_number)) {
    bad("condition number " + format_number(condition_number) + " must be finite and >= 1");
  }
}

std::string PhysicsPoseModel::to_string() const {
  std::string params = "{";
  for (std::size_t i = 0; i < parameters.size(); ++i) {
    params += (i ? ", " : "") + parameters[i].to_string();
  }
  params += "}";
  return "PhysicsPoseModel{read_robot_description(" + quote(robot_source) + "), " +
         quote(robot_source) + ", " + params + ", " + numbers(covariance) + ", " +
         format_number(frequency_log_std) + ", " + format_number(damping_log_std) + ", " +
         std::to_string(residual_dof) + ", " + std::to_string(higher_mode_samples) + ", " +
         std::to_string(iterations) + ", " + format_number(condition_number) + ", " +
         training.to_string() + "}";
}

bool operator==(const PhysicsPoseModel& a, const PhysicsPoseModel& b) {
  return a.nominal == b.nominal && a.robot_source == b.robot_source &&
         a.parameters == b.parameters && a.covariance == b.covariance &&
         a.frequency_log_std == b.frequency_log_std && a.damping_log_std == b.damping_log_std &&
         a.residual_dof == b.residual_dof && a.higher_mode_samples == b.higher_mode_samples &&
         a.outlier_samples == b.outlier_samples && a.iterations == b.iterations &&
         a.condition_number == b.condition_number && a.training == b.training && a.servo == b.servo;
}

}  // namespace settle
