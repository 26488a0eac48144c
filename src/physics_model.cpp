#include "settle/physics_model.hpp"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <exception>
#include <limits>
#include <map>
#include <numbers>
#include <optional>
#include <span>

#include "parallel.hpp"
#include "settle/error.hpp"

namespace settle {

namespace {

using Eigen::Index;

// Step of the finite-difference Jacobian in ln-parameters. The modal analysis is accurate to
// ~1e-12 in ln f (equilibrium to 1e-14 rad, gravity stiffness to ~1e-10 of itself, which is
// ~1 % of the joint stiffness), so a 1e-4 step gives slopes to ~1e-8 and a truncation error of
// ~1e-4 of the slope.
constexpr double kStep = 1e-4;
// Stops the mass-scale search fits (an evenly strided subset of the dataset).
constexpr std::size_t kProfileSamples = 60;
// Gauss–Newton steps of the stiffness scales and β at each mass scale of the search (warm
// started from the previous point; one step was not enough: 1 of 10 random starts ended at a
// 10 % residual spread).
constexpr std::size_t kProfileSteps = 2;
// Levenberg–Marquardt iterations of the other parameters at the nominal mass scale before it.
constexpr std::size_t kProfileStartIterations = 20;
// Bound on the hold-segments-and-descend passes of one fit round (they settle in 2–4).
constexpr std::size_t kSegmentPasses = 8;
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

// Runs f(0) … f(n − 1) over `threads` threads (the calling one included). f must not throw.
using detail::parallel_for;
using detail::thread_count;

// One query of the modal analysis: a pose at one of the distinct payloads.
struct Query {
  JointPose pose_rad{};
  std::size_t payload_group = 0;
};

// The modes of every query under one parameter vector: ln f and ln ζ of the lowest `modes`
// modes, query-major. `error` is set when the robot could not be built or a query has no
// stable equilibrium (the parameter vector is then infeasible).
struct ModeTable {
  std::exception_ptr error;
  std::size_t error_query = 0;
  std::vector<double> log_f;
  std::vector<double> log_z;
  // Segment (0, 1, 2) of each hinge's stiffness law at each query's equilibrium, query-major.
  std::vector<std::uint8_t> segments;
};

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

// The parameterised robot: the nominal description, the parameter layout, the payloads.
struct Problem {
  const RobotDescription* nominal = nullptr;
  std::vector<PhysicsParameter> layout;
  std::vector<double> payloads_kg;
  std::vector<Query> queries;
  std::size_t modes = 1;
  unsigned threads = 1;
  // Step of the mass scale's central difference (see jacobian()).
  double mass_step = kStep;
  // Segments held per query and hinge (ModeTable::segments' layout), or null: Robot::modes().
  const std::vector<std::uint8_t>* hold = nullptr;
  // Hinges of the robot (size of a query's segment block).
  std::size_t dof = 0;
  // Parameters held where they are (no Jacobian column); empty: none.
  std::vector<bool> fixed;

  bool is_fixed(std::size_t p) const { return !fixed.empty() && fixed[p]; }

  RobotDescription describe(const Eigen::VectorXd& theta) const {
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

  // The modal analyses of every query under each parameter vector, in parallel: first the
  // robots (one per vector and payload), then the queries.
  std::vector<ModeTable> evaluate(const std::vector<Eigen::VectorXd>& thetas) const {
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
          table.segments[q * dof + h] =
              segment_of(robot.springs()[h].stiffness, a.rest.torque_nm[h]);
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

  // ∂(ln f, ln ζ)/∂θ of every query and mode: forward differences, except the mass scale's
  // (central, with the smaller one-sided slope where they disagree: the gravity torque it
  // scales can cross a stiffness threshold inside the step, where ln f jumps) and β's
  // (ζ = β φᵀK_tφ/2ω exactly, so ∂ln ζ/∂ln β = 1 and ∂ln f/∂ln β = 0). With `central`, the
  // stiffness scales get the mass scale's rule too: a fitted point often sits on a threshold
  // (the minimum of a staircase lies on a step's edge), and a stiffness step shifts the
  // equilibrium enough to cross it; the covariance and predictions use this. Column p of the
  // result is parameter p; rows are query-major, mode-minor. Returns false when a perturbed
  // vector is infeasible.
  bool jacobian(const Eigen::VectorXd& theta, const ModeTable& base, Eigen::MatrixXd& d_log_f,
                Eigen::MatrixXd& d_log_z, bool central = false) const {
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
};

std::vector<PhysicsParameter> parameter_layout(const RobotDescription& nominal,
                                               const PhysicsFitOptions& o, double beta_start) {
  std::vector<PhysicsParameter> layout;
  for (std::size_t j = 0; j < nominal.joints.size(); ++j) {
    PhysicsParameter p;
    p.kind = PhysicsParameterKind::stiffness_scale;
    p.name = "stiffness_scale." + nominal.joints[j].joint;
    p.joint = j;
    p.nominal = 1.0;
    p.prior_log_std = o.prior_log_std;
    layout.push_back(p);
  }
  if (o.fit_mass_scale) {
    layout.push_back({PhysicsParameterKind::mass_scale, "mass_scale", 0, nominal.mass_scale,
                      nominal.mass_scale, 0.0, o.prior_log_std, true});
  }
  if (o.fit_damping) {
    layout.push_back({PhysicsParameterKind::damping_beta, "damping_beta_s", 0, beta_start,
                      beta_start, 0.0, o.prior_log_std, true});
  }
  return layout;
}

Eigen::VectorXd theta_of(const std::vector<PhysicsParameter>& parameters, bool nominal) {
  Eigen::VectorXd theta(static_cast<Index>(parameters.size()));
  for (std::size_t p = 0; p < parameters.size(); ++p) {
    theta[static_cast<Index>(p)] = std::log(nominal ? parameters[p].nominal : parameters[p].value);
  }
  return theta;
}

std::size_t frequency_parameter_count(const std::vector<PhysicsParameter>& layout) {
  return static_cast<std::size_t>(std::count_if(
      layout.begin(), layout.end(),
      [](const PhysicsParameter& p) { return p.kind != PhysicsParameterKind::damping_beta; }));
}

std::string describe_error(const std::exception_ptr& e) {
  try {
    std::rethrow_exception(e);
  } catch (const std::exception& x) {
    return x.what();
  } catch (...) {
    return "unknown error";
  }
}

// The fit's data: identified samples, their targets and the current association and weights.
struct FitData {
  std::vector<double> log_f;      // measured ln f per identified sample
  std::vector<double> log_z;      // measured ln ζ, or NaN when ζ = 0 (no damping residual)
  std::vector<std::size_t> mode;  // associated mode per sample
  double s_f = 0.01;              // residual spread of ln f used as weight
  double s_z = 0.1;               // residual spread of ln ζ used as weight
  std::vector<double> inlier;     // 1 or 0 per sample (empty: all count)
  [[nodiscard]] double w(std::size_t i) const { return inlier.empty() ? 1.0 : inlier[i]; }
};

// A sample whose frequency residual exceeds this many robust spreads (1.4826 × the median
// absolute residual) is an outlier: a stop the calibration identified at a mode the model does
// not associate (a wrist mode, a drift artefact of the drives' friction and hysteresis). It
// is left out of the fit, counted and reported, never silently dropped from the dataset.
constexpr double kOutlierSpreads = 4.0;

// Inlier flags at the association: |r| ≤ kOutlierSpreads × the robust spread of ln f.
std::vector<double> inliers(const std::vector<double>& log_f_model, const FitData& data,
                            std::size_t modes) {
  const std::size_t n = data.log_f.size();
  std::vector<double> r(n), a(n);
  for (std::size_t i = 0; i < n; ++i) {
    r[i] = log_f_model[i * modes + data.mode[i]] - data.log_f[i];
    a[i] = std::abs(r[i]);
  }
  std::nth_element(a.begin(), a.begin() + static_cast<std::ptrdiff_t>(n / 2), a.end());
  const double robust = std::max(1.4826 * a[n / 2], 1e-3);
  std::vector<double> out(n);
  for (std::size_t i = 0; i < n; ++i) out[i] = std::abs(r[i]) <= kOutlierSpreads * robust ? 1 : 0;
  return out;
}

// Residual vector: frequency residuals, damping residuals (0 where ζ = 0), prior residuals.
Eigen::VectorXd residuals(const FitData& data, const ModeTable& table, std::size_t modes,
                          const Eigen::VectorXd& theta, const Eigen::VectorXd& theta0,
                          const std::vector<PhysicsParameter>& layout) {
  const std::size_t n = data.log_f.size();
  const std::size_t p = layout.size();
  Eigen::VectorXd r(static_cast<Index>(2 * n + p));
  for (std::size_t i = 0; i < n; ++i) {
    const std::size_t k = i * modes + data.mode[i];
    r[static_cast<Index>(i)] = data.w(i) * (table.log_f[k] - data.log_f[i]) / data.s_f;
    r[static_cast<Index>(n + i)] = std::isfinite(data.log_z[i])
                                       ? data.w(i) * (table.log_z[k] - data.log_z[i]) / data.s_z
                                       : 0.0;
  }
  for (std::size_t j = 0; j < p; ++j) {
    const auto jj = static_cast<Index>(j);
    r[static_cast<Index>(2 * n + j)] = (theta[jj] - theta0[jj]) / layout[j].prior_log_std;
  }
  return r;
}

Eigen::MatrixXd residual_jacobian(const FitData& data, std::size_t modes,
                                  const Eigen::MatrixXd& d_log_f, const Eigen::MatrixXd& d_log_z,
                                  const std::vector<PhysicsParameter>& layout) {
  const std::size_t n = data.log_f.size();
  const std::size_t p = layout.size();
  Eigen::MatrixXd J = Eigen::MatrixXd::Zero(static_cast<Index>(2 * n + p), static_cast<Index>(p));
  for (std::size_t i = 0; i < n; ++i) {
    const auto k = static_cast<Index>(i * modes + data.mode[i]);
    J.row(static_cast<Index>(i)) = data.w(i) * d_log_f.row(k) / data.s_f;
    if (std::isfinite(data.log_z[i]))
      J.row(static_cast<Index>(n + i)) = data.w(i) * d_log_z.row(k) / data.s_z;
  }
  for (std::size_t j = 0; j < p; ++j) {
    J(static_cast<Index>(2 * n + j), static_cast<Index>(j)) = 1.0 / layout[j].prior_log_std;
  }
  return J;
}

// Nearest of the lowest `modes` predicted modes in ln f, per sample.
std::vector<std::size_t> associate(const FitData& data, const ModeTable& table, std::size_t modes) {
  std::vector<std::size_t> mode(data.log_f.size(), 0);
  for (std::size_t i = 0; i < data.log_f.size(); ++i) {
    double best = std::numeric_limits<double>::infinity();
    for (std::size_t k = 0; k < modes; ++k) {
      const double e = std::abs(table.log_f[i * modes + k] - data.log_f[i]);
      if (e < best) {
        best = e;
        mode[i] = k;
      }
    }
  }
  return mode;
}

// Residual spreads of ln f and ln ζ at the association (dof-corrected).
std::pair<double, double> spreads(const FitData& data, const ModeTable& table, std::size_t modes,
                                  std::size_t f_params, std::size_t z_params) {
  double sf = 0.0;
  double sz = 0.0;
  std::size_t nz = 0;
  double n = 0.0;
  for (std::size_t i = 0; i < data.log_f.size(); ++i) {
    if (data.w(i) == 0.0) continue;
    const std::size_t k = i * modes + data.mode[i];
    sf += std::pow(table.log_f[k] - data.log_f[i], 2);
    n += 1.0;
    if (std::isfinite(data.log_z[i])) {
      sz += std::pow(table.log_z[k] - data.log_z[i], 2);
      ++nz;
    }
  }
  const double f_dof = std::max(1.0, n - static_cast<double>(f_params));
  const double z_dof = std::max(1.0, static_cast<double>(nz) - static_cast<double>(z_params));
  return {std::sqrt(sf / f_dof), nz > 0 ? std::sqrt(sz / z_dof) : 0.0};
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

// ---------------------------------------------------------------------------------------------
// The fit

PhysicsPoseModel fit_physics(const CalibrationDataset& dataset, const RobotDescription& nominal,
                             std::string robot_source, const PhysicsFitOptions& options) {
  options.validate();
  dataset.validate();
  if (nominal.motors.size() != kPoseJointCount) {
    throw InvalidArgument("physics pose model: robot '" + nominal.name + "' has " +
                          std::to_string(nominal.motors.size()) + " motors; the pose model needs " +
                          std::to_string(kPoseJointCount));
  }
  const bool beta_known = nominal.damping_beta_s > 0.0;
  if (!options.fit_damping && !beta_known) {
    throw InvalidArgument("physics pose model: robot '" + nominal.name +
                          "' has damping_beta_s 0 s; fit the damping or give a beta > 0");
  }
  // Loads the MJCF and checks the description (InvalidData for an inconsistent one).
  const Robot check(nominal, default_payload(nominal, 0.0));

  Problem problem;
  problem.nominal = &nominal;
  problem.threads = thread_count(options.threads);
  problem.modes = std::min(options.associated_modes, check.dof());
  problem.dof = check.dof();
  FitData data;
  std::map<double, std::size_t> groups;
  std::size_t damping_samples = 0;
  for (std::size_t i = 0; i < dataset.samples.size(); ++i) {
    const CalibrationSample& s = dataset.samples[i];
    if (s.status != SampleStatus::identified) continue;
    const std::string what = "sample " + std::to_string(i);
    if (s.payload_kg > nominal.payload.max_kg) {
      throw InvalidArgument(what + ": payload " + format_number(s.payload_kg) +
                            " kg is above robot '" + nominal.name + "''s maximum " +
                            format_number(nominal.payload.max_kg) + " kg");
    }
    check.check_pose(std::span<const double>(s.pose_rad.data(), s.pose_rad.size()), what + " pose");
    const auto [it, added] = groups.emplace(s.payload_kg, groups.size());
    if (added) problem.payloads_kg.push_back(s.payload_kg);
    problem.queries.push_back({s.pose_rad, it->second});
    data.log_f.push_back(std::log(s.frequency_hz));
    data.log_z.push_back(s.damping_ratio > 0.0 ? std::log(s.damping_ratio)
                                               : std::numeric_limits<double>::quiet_NaN());
    damping_samples += s.damping_ratio > 0.0 ? 1 : 0;
  }
  const std::size_t n = data.log_f.size();
  if (n == 0) {
    throw NoResult("no identified samples to fit the physics model to (" +
                   std::to_string(dataset.failed_count()) + " failed)");
  }
  if (options.fit_damping && damping_samples == 0) {
    throw InvalidArgument(
        "physics pose model: no identified sample has a damping ratio > 0 to "
        "fit damping_beta_s to");
  }
  data.mode.assign(n, 0);

  // β's start: the nominal one or, when the description has none, the least-squares value at
  // the nominal stiffness (ζ is proportional to β, so ln β is the mean of ln ζ − ln ζ̂(β = 1)).
  double beta_start = nominal.damping_beta_s;
  if (!beta_known) {
    PhysicsFitOptions no_damping = options;
    no_damping.fit_damping = false;
    problem.layout = parameter_layout(nominal, no_damping, 1.0);
    RobotDescription unit_beta = nominal;
    unit_beta.damping_beta_s = 1.0;
    Problem unit = problem;
    unit.nominal = &unit_beta;
    const ModeTable t = unit.evaluate({theta_of(problem.layout, true)}).front();
    if (t.error) std::rethrow_exception(t.error);
    double sum = 0.0;
    for (std::size_t i = 0; i < n; ++i) {
      if (std::isfinite(data.log_z[i])) sum += data.log_z[i] - t.log_z[i * problem.modes];
    }
    beta_start = std::exp(sum / static_cast<double>(damping_samples));
  }
  problem.layout = parameter_layout(nominal, options, beta_start);
  const std::size_t p = problem.layout.size();
  const std::size_t f_params = frequency_parameter_count(problem.layout);
  if (n <= f_params) {
    throw NoResult("too few samples for the physics model: " + std::to_string(n) +
                   " identified samples for " + std::to_string(f_params) +
                   " frequency parameters; the fit needs at least " + std::to_string(f_params + 1) +
                   " (one residual degree of freedom for the uncertainty)");
  }
  const Eigen::VectorXd theta0 = theta_of(problem.layout, true);
  Eigen::VectorXd theta = theta0;
  ModeTable table = problem.evaluate({theta}).front();
  if (table.error) {
    std::size_t sample = 0;
    for (std::size_t i = 0, q = 0; i < dataset.samples.size(); ++i) {
      if (dataset.samples[i].status != SampleStatus::identified) continue;
      if (q++ == table.error_query) sample = i;
    }
    throw NoResult("physics pose model: the nominal robot '" + nominal.name +
                   "' has no modal analysis at sample " + std::to_string(sample) + ": " +
                   describe_error(table.error));
  }

  std::size_t iterations = 0;
  Eigen::MatrixXd d_log_f;
  Eigen::MatrixXd d_log_z;
  const std::size_t z_params = options.fit_damping ? 1 : 0;
  // Levenberg–Marquardt on (pb, fd) from th (tb its modes) until a step no longer lowers the
  // cost by `tolerance` (relative), predicted or actual, or `budget` iterations are used.
  // Returns the iterations used.
  auto lm = [&](const Problem& pb, const FitData& fd, Eigen::VectorXd& th, ModeTable& tb,
                double tolerance, std::size_t budget) {
    Eigen::VectorXd r = residuals(fd, tb, pb.modes, th, theta0, pb.layout);
    double cost = r.squaredNorm();
    double lambda = 1e-3;
    std::size_t used = 0;
    Eigen::MatrixXd df;
    Eigen::MatrixXd dz;
    for (bool converged = false; !converged && used < budget;) {
      ++used;
      if (!pb.jacobian(th, tb, df, dz)) {
        throw NoResult("physics pose model: a parameter step of " +
                       format_number(std::max(kStep, pb.mass_step)) +
                       " leaves the robot without a stable equilibrium at a sample");
      }
      const Eigen::MatrixXd J = residual_jacobian(fd, pb.modes, df, dz, pb.layout);
      Eigen::MatrixXd A = J.transpose() * J;
      const Eigen::VectorXd g = J.transpose() * r;
      for (std::size_t j = 0; j < pb.layout.size(); ++j) {
        if (pb.is_fixed(j)) A(static_cast<Index>(j), static_cast<Index>(j)) = 1.0;
      }
      for (bool accepted = false; !accepted;) {
        Eigen::MatrixXd damped = A;
        damped.diagonal() += lambda * A.diagonal();
        Eigen::VectorXd step = damped.ldlt().solve(-g);
        for (std::size_t j = 0; j < pb.layout.size(); ++j) {
          if (pb.is_fixed(j)) step[static_cast<Index>(j)] = 0.0;
        }
        // The decrease the linearised model promises; below the tolerance there is nothing
        // left to gain at this resolution.
        const double predicted = -(2.0 * g.dot(step) + step.dot(A * step));
        if (predicted <= tolerance * cost) {
          converged = true;
          break;
        }
        const Eigen::VectorXd trial = th + step;
        const ModeTable t = pb.evaluate({trial}).front();
        const Eigen::VectorXd rt =
            t.error ? Eigen::VectorXd() : residuals(fd, t, pb.modes, trial, theta0, pb.layout);
        const double trial_cost =
            t.error ? std::numeric_limits<double>::infinity() : rt.squaredNorm();
        if (trial_cost < cost) {
          converged = (cost - trial_cost) <= tolerance * cost;
          th = trial;
          tb = t;
          r = rt;
          cost = trial_cost;
          lambda = std::max(lambda * 0.3, 1e-9);
          accepted = true;
        } else {
          // Too long a step (or one into an infeasible region): shorten it. A step 1e6 times
          // shorter than Gauss–Newton's that still does not help means a minimum at this
          // resolution (the cost is piecewise smooth, see jacobian()).
          lambda *= 10;
          if (lambda > 1e6) converged = accepted = true;
        }
      }
    }
    return used;
  };
  // The main descent: counts against options.max_iterations and fails when it runs out.
  auto descend = [&](double tolerance) {
    const std::size_t budget = options.max_iterations - iterations;
    const std::size_t used = lm(problem, data, theta, table, tolerance, budget + 1);
    if (used > budget) {
      throw NoResult("physics pose model: the fit did not converge in " +
                     std::to_string(options.max_iterations) +
                     " iterations; check the nominal description and the data");
    }
    iterations += used;
  };
  // The mass scale is searched globally first. Its gravity torques select each sample's
  // segment of the stiffness laws, so every interval of mass scales between two threshold
  // crossings has its own smooth optimum of the stiffness scales, and a local descent from a
  // wrong mass ends in the optimum of a wrong interval (measured: from a ×1.25 start, 1.4 %
  // from the true mass scale with a residual spread of 0.56 % on noise-free data). For a
  // grid of mass scales, coarse to fine (±50 % in 10 % steps, then ±10 % in 2 %, ±2 % in
  // 0.5 %), the stiffness scales and β are fitted by two Gauss–Newton steps on an evenly
  // strided subset of at most kProfileSamples stops, and the best mass scale is kept.
  if (options.fit_mass_scale) {
    const auto pm = static_cast<Index>(p - (options.fit_damping ? 2 : 1));
    Problem sub = problem;
    sub.fixed.assign(p, false);
    sub.fixed[static_cast<std::size_t>(pm)] = true;
    FitData sub_data;
    sub.queries.clear();
    const std::size_t stride = (n + kProfileSamples - 1) / kProfileSamples;
    for (std::size_t i = 0; i < n; i += stride) {
      sub.queries.push_back(problem.queries[i]);
      sub_data.log_f.push_back(data.log_f[i]);
      sub_data.log_z.push_back(data.log_z[i]);
    }
    sub_data.mode.assign(sub.queries.size(), 0);
    // The other parameters first converge at the nominal mass scale, so each point of the
    // search starts near its own optimum (from a far start, two steps were not enough).
    Eigen::VectorXd best = theta;
    {
      ModeTable tb = sub.evaluate({best}).front();
      if (!tb.error) lm(sub, sub_data, best, tb, 1e-6, kProfileStartIterations);
    }
    double best_cost = std::numeric_limits<double>::infinity();
    for (const auto& [half_width, step] : {std::pair{0.5, 0.1}, {0.1, 0.02}, {0.02, 0.005}}) {
      const double centre = best[pm];
      Eigen::VectorXd th = best;
      const auto count = static_cast<int>(std::lround(half_width / step));
      for (int k = -count; k <= count; ++k) {
        th[pm] = centre + k * step;
        ModeTable tb = sub.evaluate({th}).front();
        if (tb.error) continue;
        lm(sub, sub_data, th, tb, 1e-6, kProfileSteps);
        const double c = residuals(sub_data, tb, sub.modes, th, theta0, sub.layout).squaredNorm();
        if (c < best_cost) {
          best_cost = c;
          best = th;
        }
      }
    }
    theta = best;
    table = problem.evaluate({theta}).front();
    if (table.error) {
      throw NoResult(
          "physics pose model: the mass-scale search ended where the robot has no "
          "modal analysis at a sample: " +
          describe_error(table.error));
    }
  }
  // The mass scale moves samples across the stiffness laws' thresholds (their gravity torque
  // scales with it), where the tangent stiffness and so ln f jump: the cost is a staircase in
  // the mass scale, and a descent on it stalls on a ledge (measured: from ×1.25 and ×1.3 starts,
  // stops at 0.5–3.5 % residual spread). So each fit holds every sample's segments where its
  // equilibrium puts them at the current parameters, which makes the cost smooth, descends,
  // re-reads the segments at the new parameters and repeats until they no longer change (as
  // the mode association, one level down); a last descent on Robot::modes itself polishes.
  auto fit_segments = [&] {
    std::vector<std::uint8_t> held;
    for (std::size_t pass = 0; pass < kSegmentPasses; ++pass) {
      held = table.segments;
      problem.hold = &held;
      table = problem.evaluate({theta}).front();
      if (table.error) break;  // the held model has no modes here: polish on the real one
      descend(options.tolerance);
      problem.hold = nullptr;
      table = problem.evaluate({theta}).front();
      if (table.error) {
        throw NoResult("physics pose model: the fitted robot has no modal analysis at a sample: " +
                       describe_error(table.error));
      }
      if (table.segments == held) break;
    }
    problem.hold = nullptr;
    table = problem.evaluate({theta}).front();
    descend(options.tolerance);
  };
  for (std::size_t round = 0; round < options.max_rounds; ++round) {
    fit_segments();
    // Re-associate and re-weight; stop when neither changes the problem (round 1 always
    // continues: its association and weights were assumptions).
    const std::vector<std::size_t> mode = associate(data, table, problem.modes);
    const bool same_mode = mode == data.mode;
    data.mode = mode;
    const std::vector<double> in = inliers(table.log_f, data, problem.modes);
    const bool same_inliers = in == data.inlier;
    data.inlier = in;
    const auto [sf, sz] = spreads(data, table, problem.modes, f_params, z_params);
    const bool same_weights =
        std::abs(sf - data.s_f) <= 0.05 * data.s_f && std::abs(sz - data.s_z) <= 0.05 * data.s_z;
    data.s_f = std::max(sf, 1e-9);
    data.s_z = std::max(sz, 1e-9);
    if (round > 0 && same_mode && same_weights && same_inliers) break;
  }

  // Final statistics at the final association and weights.
  problem.mass_step = kStep;
  if (!problem.jacobian(theta, table, d_log_f, d_log_z, true)) {
    throw NoResult("physics pose model: the fitted robot has no stable equilibrium near a sample");
  }
  const auto [sf, sz] = spreads(data, table, problem.modes, f_params, z_params);
  data.s_f = std::max(sf, 1e-9);
  data.s_z = std::max(sz, 1e-9);
  const Eigen::MatrixXd J =
      residual_jacobian(data, problem.modes, d_log_f, d_log_z, problem.layout);
  Eigen::MatrixXd C =
      (J.transpose() * J)
          .ldlt()
          .solve(Eigen::MatrixXd::Identity(static_cast<Index>(p), static_cast<Index>(p)));
  C = 0.5 * (C + C.transpose()).eval();
  // Conditioning of what the data alone determine (the prior rows would hide a degeneracy).
  const Eigen::JacobiSVD<Eigen::MatrixXd> svd(J.topRows(static_cast<Index>(2 * n)));
  const auto& sv = svd.singularValues();

  PhysicsPoseModel model;
  model.nominal = nominal;
  model.robot_source = std::move(robot_source);
  model.parameters = problem.layout;
  for (std::size_t j = 0; j < p; ++j) {
    PhysicsParameter& par = model.parameters[j];
    const auto jj = static_cast<Index>(j);
    par.value = std::exp(theta[jj]);
    par.log_std = std::sqrt(std::max(C(jj, jj), 0.0));
    par.identifiable = par.log_std < options.identifiable_ratio * par.prior_log_std;
  }
  model.covariance.assign(p * p, 0.0);
  for (std::size_t i = 0; i < p; ++i) {
    for (std::size_t k = 0; k < p; ++k) {
      model.covariance[i * p + k] = C(static_cast<Index>(i), static_cast<Index>(k));
    }
  }
  model.frequency_log_std = sf;
  model.damping_log_std = sz;
  const auto outliers =
      static_cast<std::size_t>(std::count(data.inlier.begin(), data.inlier.end(), 0.0));
  model.outlier_samples = outliers;
  model.residual_dof = std::max<std::size_t>(1, n - outliers - std::min(n - outliers, f_params));
  model.higher_mode_samples = static_cast<std::size_t>(
      std::count_if(data.mode.begin(), data.mode.end(), [](std::size_t k) { return k > 0; }));
  model.iterations = iterations;
  // An exactly zero singular value (a parameter no residual depends on) is reported as 1e16,
  // the reciprocal of the working precision.
  model.condition_number = sv[sv.size() - 1] > 1e-16 * sv[0] ? sv[0] / sv[sv.size() - 1] : 1e16;
  if (!(model.condition_number >= 1.0)) model.condition_number = 1.0;
  model.training =
      TrainingRange::of(dataset, options.min_joint_range_rad, options.min_payload_range_kg);
  model.servo = dataset.servo;
  return model;
}

PoseModelFitter physics_fitter(RobotDescription nominal, std::string robot_source,
                               const PhysicsFitOptions& options) {
  options.validate();
  return [nominal = std::move(nominal), robot_source = std::move(robot_source),
          options](const CalibrationDataset& dataset) -> std::unique_ptr<PoseModel> {
    return std::make_unique<PhysicsPoseModel>(fit_physics(dataset, nominal, robot_source, options));
  };
}

}  // namespace settle
