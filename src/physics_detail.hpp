#pragma once
// Private pieces of the physics pose model shared by its prediction (physics_model.cpp) and its
// fit (physics_fit.cpp): the parameterised robot and the modal analyses of its queries. Not
// installed, not part of the API.

#include <Eigen/Dense>
#include <cstddef>
#include <cstdint>
#include <exception>
#include <vector>

#include "settle/physics_model.hpp"

namespace settle::detail {

// Step of the finite-difference Jacobian in ln-parameters. The modal analysis is accurate to
// ~1e-12 in ln f (equilibrium to 1e-14 rad, gravity stiffness to ~1e-10 of itself, which is
// ~1 % of the joint stiffness), so a 1e-4 step gives slopes to ~1e-8 and a truncation error of
// ~1e-4 of the slope.
inline constexpr double kStep = 1e-4;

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

  // The nominal description with the parameters exp(θ) applied.
  RobotDescription describe(const Eigen::VectorXd& theta) const;

  // The modal analyses of every query under each parameter vector, in parallel: first the
  // robots (one per vector and payload), then the queries.
  std::vector<ModeTable> evaluate(const std::vector<Eigen::VectorXd>& thetas) const;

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
                Eigen::MatrixXd& d_log_z, bool central = false) const;
};

// θ = ln of each parameter's nominal value (`nominal`) or fitted value.
Eigen::VectorXd theta_of(const std::vector<PhysicsParameter>& parameters, bool nominal);

}  // namespace settle::detail
