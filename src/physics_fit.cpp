// The fit of the physics pose model (physics_model.hpp) to a calibration dataset: the samples
// and the start, the global search of the mass scale, rounds of Levenberg–Marquardt descent
// with the stiffness segments held and the modes re-associated, and the final statistics.

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <exception>
#include <limits>
#include <map>
#include <span>

#include "parallel.hpp"
#include "physics_detail.hpp"
#include "settle/error.hpp"
#include "settle/physics_model.hpp"

namespace settle {

namespace {

using detail::kStep;
using detail::ModeTable;
using detail::Problem;
using detail::theta_of;
using detail::thread_count;
using Eigen::Index;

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

// The parameters fitted, in the order of θ: each joint's stiffness scale, then the mass scale
// and β when the options fit them (β starting at beta_start), each with the options' prior.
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

// The state of one fit: the problem, its data, the parameters θ (ln of each) with their prior
// centre θ₀, the modes at θ, and the Levenberg–Marquardt iterations spent on the main descent.
struct Fit {
  Problem problem;
  FitData data;
  Eigen::VectorXd theta0;
  Eigen::VectorXd theta;
  ModeTable table;
  std::size_t iterations = 0;
};

// Throws InvalidArgument unless `nominal` has the pose model's six motors and either a damping
// β to keep or the option to fit one.
void check_nominal(const RobotDescription& nominal, const PhysicsFitOptions& options) {
  if (nominal.motors.size() != kPoseJointCount) {
    throw InvalidArgument("physics pose model: robot '" + nominal.name + "' has " +
                          std::to_string(nominal.motors.size()) + " motors; the pose model needs " +
                          std::to_string(kPoseJointCount));
  }
  if (!options.fit_damping && !(nominal.damping_beta_s > 0.0)) {
    throw InvalidArgument("physics pose model: robot '" + nominal.name +
                          "' has damping_beta_s 0 s; fit the damping or give a beta > 0");
  }
}

// The identified samples of `dataset` as the fit's data: ln f and ln ζ of each (NaN for ζ = 0,
// which then has no damping residual), associated with the lowest mode, and one query of
// `problem` per sample (its pose, its payload's group; payloads are grouped by value in the
// order they first appear). Every pose is checked against `check`'s limits and every payload
// against the description's maximum (InvalidArgument naming the sample). Returns the number of
// samples with ζ > 0; throws NoResult without identified samples and InvalidArgument when the
// damping is to be fitted and none has ζ > 0.
std::size_t collect_samples(const CalibrationDataset& dataset, const RobotDescription& nominal,
                            const Robot& check, const PhysicsFitOptions& options, Problem& problem,
                            FitData& data) {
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
  return damping_samples;
}

// β's start when the description has none: the least-squares value at the nominal stiffness.
// ζ is proportional to β, so ln β is the mean over the `damping_samples` samples with ζ > 0 of
// ln ζ − ln ζ̂(β = 1), ζ̂ the lowest mode's damping of `problem`'s queries with β = 1.
double least_squares_beta(const Problem& problem, const FitData& data,
                          const RobotDescription& nominal, const PhysicsFitOptions& options,
                          std::size_t damping_samples) {
  PhysicsFitOptions no_damping = options;
  no_damping.fit_damping = false;
  RobotDescription unit_beta = nominal;
  unit_beta.damping_beta_s = 1.0;
  Problem unit = problem;
  unit.layout = parameter_layout(nominal, no_damping, 1.0);
  unit.nominal = &unit_beta;
  const ModeTable t = unit.evaluate({theta_of(unit.layout, true)}).front();
  if (t.error) std::rethrow_exception(t.error);
  double sum = 0.0;
  for (std::size_t i = 0; i < data.log_f.size(); ++i) {
    if (std::isfinite(data.log_z[i])) sum += data.log_z[i] - t.log_z[i * unit.modes];
  }
  return std::exp(sum / static_cast<double>(damping_samples));
}

// The fit's start: θ = θ₀, the nominal parameters, and their modes. Throws NoResult naming the
// dataset's sample whose query the nominal robot has no modal analysis at.
void start_at_nominal(Fit& fit, const CalibrationDataset& dataset,
                      const RobotDescription& nominal) {
  fit.theta0 = theta_of(fit.problem.layout, true);
  fit.theta = fit.theta0;
  fit.table = fit.problem.evaluate({fit.theta}).front();
  if (fit.table.error) {
    std::size_t sample = 0;
    for (std::size_t i = 0, q = 0; i < dataset.samples.size(); ++i) {
      if (dataset.samples[i].status != SampleStatus::identified) continue;
      if (q++ == fit.table.error_query) sample = i;
    }
    throw NoResult("physics pose model: the nominal robot '" + nominal.name +
                   "' has no modal analysis at sample " + std::to_string(sample) + ": " +
                   describe_error(fit.table.error));
  }
}

// Levenberg–Marquardt on (pb, fd) from th (tb its modes), with the prior centred on theta0,
// until a step no longer lowers the cost by `tolerance` (relative), predicted or actual, or
// `budget` iterations are used. Updates th and tb; returns the iterations used. Throws NoResult
// when a finite-difference step leaves a sample without a stable equilibrium.
std::size_t levenberg_marquardt(const Problem& pb, const FitData& fd, const Eigen::VectorXd& theta0,
                                Eigen::VectorXd& th, ModeTable& tb, double tolerance,
                                std::size_t budget) {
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
}

// The main descent: levenberg_marquardt on the whole fit at `tolerance`, counted against
// options.max_iterations; throws NoResult when it runs out.
void descend(Fit& fit, const PhysicsFitOptions& options, double tolerance) {
  const std::size_t budget = options.max_iterations - fit.iterations;
  const std::size_t used = levenberg_marquardt(fit.problem, fit.data, fit.theta0, fit.theta,
                                               fit.table, tolerance, budget + 1);
  if (used > budget) {
    throw NoResult("physics pose model: the fit did not converge in " +
                   std::to_string(options.max_iterations) +
                   " iterations; check the nominal description and the data");
  }
  fit.iterations += used;
}

// The mass scale, searched globally. Its gravity torques select each sample's segment of the
// stiffness laws, so every interval of mass scales between two threshold crossings has its own
// smooth optimum of the stiffness scales, and a local descent from a wrong mass ends in the
// optimum of a wrong interval (measured: from a ×1.25 start, 1.4 % from the true mass scale
// with a residual spread of 0.56 % on noise-free data). For a grid of mass scales, coarse to
// fine (±50 % in 10 % steps, then ±10 % in 2 %, ±2 % in 0.5 %), the stiffness scales and β are
// fitted by two Gauss–Newton steps on an evenly strided subset of at most kProfileSamples
// stops, and the best mass scale is kept: fit.theta and fit.table move there (their iterations
// do not count against options.max_iterations). Throws NoResult when the robot has no modal
// analysis at a sample there.
void search_mass_scale(Fit& fit, const PhysicsFitOptions& options) {
  const Problem& problem = fit.problem;
  const FitData& data = fit.data;
  const std::size_t n = data.log_f.size();
  const std::size_t p = problem.layout.size();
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
  Eigen::VectorXd best = fit.theta;
  {
    ModeTable tb = sub.evaluate({best}).front();
    if (!tb.error)
      levenberg_marquardt(sub, sub_data, fit.theta0, best, tb, 1e-6, kProfileStartIterations);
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
      levenberg_marquardt(sub, sub_data, fit.theta0, th, tb, 1e-6, kProfileSteps);
      const double c = residuals(sub_data, tb, sub.modes, th, fit.theta0, sub.layout).squaredNorm();
      if (c < best_cost) {
        best_cost = c;
        best = th;
      }
    }
  }
  fit.theta = best;
  fit.table = fit.problem.evaluate({fit.theta}).front();
  if (fit.table.error) {
    throw NoResult(
        "physics pose model: the mass-scale search ended where the robot has no "
        "modal analysis at a sample: " +
        describe_error(fit.table.error));
  }
}

// One round of the descent at the current association and weights. The mass scale moves
// samples across the stiffness laws' thresholds (their gravity torque scales with it), where
// the tangent stiffness and so ln f jump: the cost is a staircase in the mass scale, and a
// descent on it stalls on a ledge (measured: from ×1.25 and ×1.3 starts, stops at 0.5–3.5 %
// residual spread). So each pass holds every sample's segments where its equilibrium puts them
// at the current parameters, which makes the cost smooth, descends, re-reads the segments at the
// new parameters and repeats until they no longer change (at most kSegmentPasses passes, as the
// mode association one level down); a last descent on Robot::modes itself polishes. Leaves
// fit.theta and fit.table at the result; throws NoResult when the fitted robot has no modal
// analysis at a sample.
void descend_with_held_segments(Fit& fit, const PhysicsFitOptions& options) {
  Problem& problem = fit.problem;
  std::vector<std::uint8_t> held;
  for (std::size_t pass = 0; pass < kSegmentPasses; ++pass) {
    held = fit.table.segments;
    problem.hold = &held;
    fit.table = problem.evaluate({fit.theta}).front();
    if (fit.table.error) break;  // the held model has no modes here: polish on the real one
    descend(fit, options, options.tolerance);
    problem.hold = nullptr;
    fit.table = problem.evaluate({fit.theta}).front();
    if (fit.table.error) {
      throw NoResult("physics pose model: the fitted robot has no modal analysis at a sample: " +
                     describe_error(fit.table.error));
    }
    if (fit.table.segments == held) break;
  }
  problem.hold = nullptr;
  fit.table = problem.evaluate({fit.theta}).front();
  descend(fit, options, options.tolerance);
}

// Re-associates every sample with its nearest predicted mode, re-flags the outliers and
// re-weights by the residual spreads (dof-corrected with f_params frequency and z_params
// damping parameters) at fit.table. Returns true when none of the three changed the problem
// (the weights within 5 %).
bool reassociate(Fit& fit, std::size_t f_params, std::size_t z_params) {
  FitData& data = fit.data;
  const std::size_t modes = fit.problem.modes;
  const std::vector<std::size_t> mode = associate(data, fit.table, modes);
  const bool same_mode = mode == data.mode;
  data.mode = mode;
  const std::vector<double> in = inliers(fit.table.log_f, data, modes);
  const bool same_inliers = in == data.inlier;
  data.inlier = in;
  const auto [sf, sz] = spreads(data, fit.table, modes, f_params, z_params);
  const bool same_weights =
      std::abs(sf - data.s_f) <= 0.05 * data.s_f && std::abs(sz - data.s_z) <= 0.05 * data.s_z;
  data.s_f = std::max(sf, 1e-9);
  data.s_z = std::max(sz, 1e-9);
  return same_mode && same_weights && same_inliers;
}

// The fitted model at fit.theta with its final statistics at the final association and weights:
// the parameters' covariance (J^T J)^-1 of the weighted residuals with the central-difference
// Jacobian, their identifiability (a posterior std below options.identifiable_ratio of the
// prior's), the residual spreads, the outliers and the samples of higher modes, the condition
// number of the data rows alone, the training range and the servo of `dataset`. Throws
// NoResult when the fitted robot has no stable equilibrium near a sample.
PhysicsPoseModel fitted_model(Fit& fit, const CalibrationDataset& dataset,
                              const RobotDescription& nominal, std::string robot_source,
                              const PhysicsFitOptions& options, std::size_t f_params,
                              std::size_t z_params) {
  Problem& problem = fit.problem;
  FitData& data = fit.data;
  const std::size_t n = data.log_f.size();
  const std::size_t p = problem.layout.size();
  Eigen::MatrixXd d_log_f;
  Eigen::MatrixXd d_log_z;
  problem.mass_step = kStep;
  if (!problem.jacobian(fit.theta, fit.table, d_log_f, d_log_z, true)) {
    throw NoResult("physics pose model: the fitted robot has no stable equilibrium near a sample");
  }
  const auto [sf, sz] = spreads(data, fit.table, problem.modes, f_params, z_params);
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
    par.value = std::exp(fit.theta[jj]);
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
  model.iterations = fit.iterations;
  // An exactly zero singular value (a parameter no residual depends on) is reported as 1e16,
  // the reciprocal of the working precision.
  model.condition_number = sv[sv.size() - 1] > 1e-16 * sv[0] ? sv[0] / sv[sv.size() - 1] : 1e16;
  if (!(model.condition_number >= 1.0)) model.condition_number = 1.0;
  model.training =
      TrainingRange::of(dataset, options.min_joint_range_rad, options.min_payload_range_kg);
  model.servo = dataset.servo;
  return model;
}

}  // namespace

PhysicsPoseModel fit_physics(const CalibrationDataset& dataset, const RobotDescription& nominal,
                             std::string robot_source, const PhysicsFitOptions& options) {
  options.validate();
  dataset.validate();
  check_nominal(nominal, options);
  // Loads the MJCF and checks the description (InvalidData for an inconsistent one).
  const Robot check(nominal, default_payload(nominal, 0.0));

  Fit fit;
  fit.problem.nominal = &nominal;
  fit.problem.threads = thread_count(options.threads);
  fit.problem.modes = std::min(options.associated_modes, check.dof());
  fit.problem.dof = check.dof();
  const std::size_t damping_samples =
      collect_samples(dataset, nominal, check, options, fit.problem, fit.data);
  const std::size_t n = fit.data.log_f.size();
  const double beta_start =
      nominal.damping_beta_s > 0.0
          ? nominal.damping_beta_s
          : least_squares_beta(fit.problem, fit.data, nominal, options, damping_samples);
  fit.problem.layout = parameter_layout(nominal, options, beta_start);
  const std::size_t f_params = frequency_parameter_count(fit.problem.layout);
  const std::size_t z_params = options.fit_damping ? 1 : 0;
  if (n <= f_params) {
    throw NoResult("too few samples for the physics model: " + std::to_string(n) +
                   " identified samples for " + std::to_string(f_params) +
                   " frequency parameters; the fit needs at least " + std::to_string(f_params + 1) +
                   " (one residual degree of freedom for the uncertainty)");
  }
  start_at_nominal(fit, dataset, nominal);
  if (options.fit_mass_scale) search_mass_scale(fit, options);
  // Rounds of descent and re-association; round 1 always continues (its association and
  // weights were assumptions).
  for (std::size_t round = 0; round < options.max_rounds; ++round) {
    descend_with_held_segments(fit, options);
    if (reassociate(fit, f_params, z_params) && round > 0) break;
  }
  return fitted_model(fit, dataset, nominal, std::move(robot_source), options, f_params, z_params);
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
