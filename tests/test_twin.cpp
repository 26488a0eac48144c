// settle::twin: the time-domain twin against the modal truth of settle::robot (a simulated
// move, identified, must reproduce it), against physics (energy without damping, the
// accelerometer as the second derivative of the sensor's position), and its real-time and
// sensor contracts.

#include <gtest/gtest.h>
#include <mujoco/mujoco.h>

#include <Eigen/Dense>
#include <atomic>
#include <cmath>
#include <complex>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <new>
#include <numbers>

#include "counting_allocator.hpp"
#include "settle/error.hpp"
#include "settle/identify.hpp"
#include "settle/io.hpp"
#include "settle/twin.hpp"
#include "test_support.hpp"

using namespace settle;

namespace {

constexpr double kDeg = std::numbers::pi / 180.0;

using settle::test::deg;

TwinConfig quiet_config(double command_rate_hz, double accel_rate_hz) {
  TwinConfig c;
  c.command_rate_hz = command_rate_hz;
  c.accelerometer.sample_rate_hz = accel_rate_hz;
  c.accelerometer.noise_density_mps2_per_sqrt_hz = 0;
  c.accelerometer.resolution_mps2 = 0;
  c.encoder_resolution_rad = 0;
  // These tests check the twin against its own linearisation and energy: no drive effects
  // (TwinDrive.* below tests those).
  c.drive_effects = false;
  return c;
}

// A minimum-jerk point-to-point move from `a` to `b` taking `duration_s`, sampled at `rate_hz`.
JointCommand move(const std::vector<double>& a, const std::vector<double>& b, double duration_s,
                  double rate_hz) {
  JointCommand c;
  c.position_rad.assign(a.size(), {});
  const int n = static_cast<int>(std::round(duration_s * rate_hz));
  for (int i = 0; i <= n; ++i) {
    const double s = static_cast<double>(i) / n;
    const double w = s * s * s * (10 - 15 * s + 6 * s * s);
    c.time_s.push_back(i / rate_hz);
    for (std::size_t j = 0; j < a.size(); ++j)
      c.position_rad[j].push_back(a[j] + w * (b[j] - a[j]));
  }
  return c;
}

// ---- an independent free-decay fit --------------------------------------------------------------
// Written before settle::identify existed and kept as a second, independent estimator: the
// acceptance checks below run both.

struct Pole {
  double omega_rad_s = 0;
  double damping_ratio = 0;
  double amplitude = 0;
};

// Matrix pencil (Hua & Sarkar 1990): the signal's shift invariance gives the poles z_k as the
// eigenvalues of pinv(V₁) V₂, V the dominant right singular vectors of the Hankel matrix;
// amplitudes from a least-squares Vandermonde fit. Returns the oscillatory poles.
std::vector<Pole> matrix_pencil(const std::vector<double>& y, double rate_hz, int order) {
  const auto n = static_cast<Eigen::Index>(y.size());
  const Eigen::Index l = n / 3;
  Eigen::MatrixXd Y(n - l, l + 1);
  for (Eigen::Index i = 0; i < n - l; ++i) {
    for (Eigen::Index j = 0; j <= l; ++j) Y(i, j) = y[static_cast<std::size_t>(i + j)];
  }
  const Eigen::BDCSVD<Eigen::MatrixXd> svd(Y, Eigen::ComputeThinV);
  const Eigen::MatrixXd V = svd.matrixV().leftCols(order);
  const Eigen::MatrixXd V1 = V.topRows(l), V2 = V.bottomRows(l);
  const Eigen::MatrixXd P = V1.completeOrthogonalDecomposition().solve(V2);
  const Eigen::VectorXcd z = Eigen::EigenSolver<Eigen::MatrixXd>(P).eigenvalues();
  Eigen::MatrixXcd Z(n, order);
  for (Eigen::Index i = 0; i < n; ++i) {
    for (Eigen::Index k = 0; k < order; ++k) Z(i, k) = std::pow(z[k], static_cast<double>(i));
  }
  const Eigen::VectorXcd yc =
      Eigen::Map<const Eigen::VectorXd>(y.data(), n).cast<std::complex<double>>();
  const Eigen::VectorXcd c = Z.colPivHouseholderQr().solve(yc);
  std::vector<Pole> poles;
  for (Eigen::Index k = 0; k < order; ++k) {
    const std::complex<double> s = std::log(z[k]) * rate_hz;
    if (s.imag() <= 0) continue;
    poles.push_back({std::abs(s), -s.real() / std::abs(s), 2 * std::abs(c[k])});
  }
  return poles;
}

// Identifies the dominant mode of the accelerometer signal after `from_s`: projected on
// `direction` (sensor frame), block-averaged to about 25 samples per period of `guess_hz`
// (an FIR filter: it leaves the poles alone), mean removed, matrix pencil.
Pole identify_dominant(const SimulationLog& log, const Eigen::Vector3d& direction, double from_s,
                       double guess_hz, double accel_rate_hz) {
  const auto factor =
      static_cast<std::size_t>(std::max(1.0, std::floor(accel_rate_hz / (25 * guess_hz))));
  std::vector<double> y;
  double sum = 0;
  std::size_t count = 0;
  for (std::size_t i = 0; i < log.rows(); ++i) {
    if (log.time_s[i] < from_s) continue;
    sum += direction.x() * log.acc_mps2[0][i] + direction.y() * log.acc_mps2[1][i] +
           direction.z() * log.acc_mps2[2][i];
    if (++count == factor) {
      y.push_back(sum / static_cast<double>(factor));
      sum = 0;
      count = 0;
    }
  }
  double mean = 0;
  for (double v : y) mean += v / static_cast<double>(y.size());
  for (double& v : y) v -= mean;
  const auto poles = matrix_pencil(y, accel_rate_hz / static_cast<double>(factor), 12);
  Pole best;
  for (const Pole& p : poles) {
    if (p.damping_ratio > 0 && p.damping_ratio < 0.3 && p.amplitude > best.amplitude) best = p;
  }
  return best;
}

// The first mode's TCP direction in the accelerometer's frame at the rest pose.
Eigen::Vector3d sensor_direction(const Robot& robot, const ModalAnalysis& a, std::size_t k) {
  const Pose p = robot.tcp_pose(a.rest.link_rad);
  const Eigen::Matrix3d R =
      Eigen::Map<const Eigen::Matrix<double, 3, 3, Eigen::RowMajor>>(p.rotation.data());
  return R.transpose() * Eigen::Vector3d(a.modes[k].tcp_direction.data());
}

// The identified mode of settle::identify (all three axes, projected on the direction of largest
// motion) nearest in frequency to `truth_hz`.
IdentifiedMode settle_identify(const SimulationLog& log, double from_s, double truth_hz) {
  IdentifyOptions options;
  options.start_s = from_s;
  const std::vector<std::vector<double>> axes(log.acc_mps2.begin(), log.acc_mps2.end());
  const IdentifyResult r = identify_principal(log.time_s, axes, options);
  IdentifiedMode best;
  for (const IdentifiedMode& m : r.modes) {
    if (std::abs(m.frequency_hz - truth_hz) < std::abs(best.frequency_hz - truth_hz)) best = m;
  }
  return best;
}

}  // namespace

// ---- the modal truth, reproduced in the time domain ------------------------------------------

TEST(TwinIdentified, Cr16MoveReproducesTheModalAnalysis) {
  // 16 kg, a 0.6 s J2/J3 move at 500 Hz to a pose whose joint torques sit well inside the
  // segments of the piecewise stiffness law, then 2 s of free decay with the paper's sensor
  // (noise, quantisation). The identified dominant mode must match the modal analysis at the
  // end pose within 2 % in frequency and 25 % in damping (the acceptance).
  // Without the drives' friction and hysteresis, whose energy loss the modal damping does not
  // hold (DriveEffectsStiffenTheStopAsTheModalAnalysisSays below has them).
  const RobotDescription d = without_drive_effects(read_robot_description("cr16"));
  const Robot robot(d, default_payload(d, 16));
  const std::vector<double> end = deg({0, -30, 90, 0, 120, 0});
  const JointCommand cmd = move(deg({0, -45, 70, 0, 120, 0}), end, 0.6, 500);
  TwinConfig config;
  config.seed = test::seed();
  const SimulationLog log = simulate(robot, config, cmd, 2.0);
  const ModalAnalysis truth = robot.modes(end);
  const Pole p =
      identify_dominant(log, sensor_direction(robot, truth, 0), 0.6 + 0.3,
                        truth.modes[0].frequency_hz, config.accelerometer.sample_rate_hz);
  const double w = truth.modes[0].omega_rad_s(), z = truth.modes[0].damping_ratio;
  EXPECT_NEAR(p.omega_rad_s, w, 0.02 * w) << "identified zeta " << p.damping_ratio;
  EXPECT_NEAR(p.damping_ratio, z, 0.25 * z) << "identified omega " << p.omega_rad_s;
  // The same record through settle::identify, as `settle identify` would see it.
  const IdentifiedMode m = settle_identify(log, 0.6 + 0.3, truth.modes[0].frequency_hz);
  RecordProperty("truth_omega_rad_s", std::to_string(w));
  RecordProperty("truth_zeta", std::to_string(z));
  RecordProperty("pencil_omega_rad_s", std::to_string(p.omega_rad_s));
  RecordProperty("pencil_zeta", std::to_string(p.damping_ratio));
  RecordProperty("identify_omega_rad_s", std::to_string(m.frequency_hz * 2 * std::numbers::pi));
  RecordProperty("identify_zeta", std::to_string(m.damping_ratio));
  EXPECT_NEAR(m.frequency_hz, truth.modes[0].frequency_hz, 0.02 * truth.modes[0].frequency_hz);
  EXPECT_NEAR(m.damping_ratio, z, 0.25 * z) << m.to_string();
}

// A cycloidal 0.8 s move of the CR16 with 8 kg, recorded at 3 kHz, identified as `settle
// identify` sees a bare record: no start given, the move's acceleration 30 times the residual
// vibration. The decay's start must be found after the move, and the first mode's damping is
// then the modal one (docs/identification.md: a window starting inside the move read
// ζ 0.0036–0.0049 against 0.0113), for the harmonic-drive twin and the linear-joint one.
TEST(TwinIdentified, CycloidalStopWithoutAStartGivesTheModalDamping) {
  const std::vector<double> from = deg({0, 10, 20, 0, 10, 0}), to = deg({25, 45, 40, 20, 30, 15});
  JointCommand cmd;
  cmd.position_rad.assign(6, {});
  for (int i = 0; i <= 800; ++i) {
    const double t = i / 1000.0,
                 s = t / 0.8 - std::sin(2 * std::numbers::pi * t / 0.8) / (2 * std::numbers::pi);
    cmd.time_s.push_back(t);
    for (std::size_t j = 0; j < 6; ++j)
      cmd.position_rad[j].push_back(from[j] + s * (to[j] - from[j]));
  }
  for (const char* name : {"cr16", "cr16-linear"}) {
    // Without the drives' friction and hysteresis, whose energy loss the modal damping does not
    // hold.
    const RobotDescription d = without_drive_effects(read_robot_description(name));
    const Robot robot(d, default_payload(d, 8));
    TwinConfig config;
    config.seed = test::seed();
    config.accelerometer.sample_rate_hz = 3000;
    const SimulationLog log = simulate(robot, config, cmd, 2.0);
    const ModalAnalysis truth = robot.modes(to);
    const std::vector<std::vector<double>> axes(log.acc_mps2.begin(), log.acc_mps2.end());
    const IdentifyResult r = identify_principal(log.time_s, axes);
    ASSERT_TRUE(r.ok()) << name << ": " << r.message;
    // After the move, or within its last 1 % (8 ms), where the cycloid's acceleration has
    // fallen below 6 % of its peak: seeds 2 and 3 start 2.3 ms early.
    EXPECT_GE(r.segment.start_s, 0.792) << name;
    EXPECT_LT(r.segment.start_s, 0.9) << name;  // but not long after
    const IdentifiedMode* m = nullptr;
    for (const IdentifiedMode& c : r.modes)
      if (!m || std::abs(c.frequency_hz - truth.modes[0].frequency_hz) <
                    std::abs(m->frequency_hz - truth.modes[0].frequency_hz))
        m = &c;
    ASSERT_NE(m, nullptr) << name;
    EXPECT_NEAR(m->frequency_hz, truth.modes[0].frequency_hz, 0.005 * truth.modes[0].frequency_hz)
        << name;
    EXPECT_NEAR(m->damping_ratio, truth.modes[0].damping_ratio, 0.1 * truth.modes[0].damping_ratio)
        << name << ": " << m->to_string();
  }
}

TEST(TwinIdentified, DriveEffectsStiffenTheStopAsTheModalAnalysisSays) {
  // The same move on the twin with the drives' friction and hysteresis on (the default): the
  // residual vibration is small against T_h / σ, so it sees the springs' tangents plus the
  // hysteresis slope σ, as Robot::modes() has it; the modes without σ are several percent low.
  const RobotDescription d = read_robot_description("cr16");
  const Robot robot(d, default_payload(d, 16));
  const RobotDescription bare = without_drive_effects(d);
  const Robot without_sigma(bare, default_payload(bare, 16));
  const std::vector<double> end = deg({0, -30, 90, 0, 120, 0});
  const JointCommand cmd = move(deg({0, -45, 70, 0, 120, 0}), end, 0.6, 500);
  TwinConfig config;
  config.seed = test::seed();
  ASSERT_TRUE(config.drive_effects);
  const SimulationLog log = simulate(robot, config, cmd, 2.0);
  const double truth = robot.modes(end).modes[0].frequency_hz;
  const double low = without_sigma.modes(end).modes[0].frequency_hz;
  const IdentifiedMode m = settle_identify(log, 0.6 + 0.3, truth);
  RecordProperty("truth_hz", std::to_string(truth));
  RecordProperty("without_sigma_hz", std::to_string(low));
  RecordProperty("identified_hz", std::to_string(m.frequency_hz));
  EXPECT_GT(truth, low * 1.02);
  EXPECT_NEAR(m.frequency_hz, truth, 0.01 * truth) << m.to_string();
}

TEST(TwinIdentified, RigSwingReproducesThePapersMode) {
  const Robot rig = load_robot("rig", 0);
  const JointCommand cmd = move({0.0}, {30 * kDeg}, 0.3, 500);
  TwinConfig config;
  config.seed = test::seed();
  const SimulationLog log = simulate(rig, config, cmd, 4.0);
  const ModalAnalysis truth = rig.modes(std::vector<double>{30 * kDeg});
  const Pole p =
      identify_dominant(log, sensor_direction(rig, truth, 0), 0.3 + 0.5,
                        truth.modes[0].frequency_hz, config.accelerometer.sample_rate_hz);
  EXPECT_NEAR(p.omega_rad_s, 17.872, 0.02 * 17.872) << "identified zeta " << p.damping_ratio;
  EXPECT_NEAR(p.damping_ratio, 0.0089, 0.25 * 0.0089) << "identified omega " << p.omega_rad_s;
  const IdentifiedMode m = settle_identify(log, 0.3 + 0.5, truth.modes[0].frequency_hz);
  RecordProperty("pencil_omega_rad_s", std::to_string(p.omega_rad_s));
  RecordProperty("pencil_zeta", std::to_string(p.damping_ratio));
  RecordProperty("identify_omega_rad_s", std::to_string(m.frequency_hz * 2 * std::numbers::pi));
  RecordProperty("identify_zeta", std::to_string(m.damping_ratio));
  EXPECT_NEAR(m.frequency_hz, 17.872 / (2 * std::numbers::pi), 0.02 * 2.8444);
  EXPECT_NEAR(m.damping_ratio, 0.0089, 0.25 * 0.0089) << m.to_string();
}

// ---- physics ---------------------------------------------------------------------------------

namespace {

// Energy drift over 1 s of free vibration without damping, motors held, at a given RK4 step;
// `linear` replaces the piecewise stiffness law by its stiffest segment.
double energy_drift(double max_step_s, bool linear, double* vibration_energy,
                    bool every_stage = false) {
  RobotDescription d = read_robot_description("cr16");
  d.damping_beta_s = 0;
  if (linear) {
    for (auto& j : d.joints) {
      const double k = j.stiffness.max_stiffness_nm_per_rad();
      j.stiffness = JointStiffness{StiffnessLaw::linear, {k, k, k}, {0, 0}};
    }
  }
  const Robot robot(d, default_payload(d, 16));
  TwinConfig c = quiet_config(1000, 1000);
  c.servo_bandwidth_hz = 0;
  c.max_step_s = max_step_s;
  c.rigid_terms_every_stage = every_stage;
  const std::vector<double> pose = deg({0, -30, 90, 0, 120, 0});
  Twin twin(robot, c, pose);
  const double e_rest = twin.energy_j();
  std::vector<double> q(twin.link_position_rad().begin(), twin.link_position_rad().end());
  // Deflect every joint by 1–3 mrad (with the piecewise law, J1 and J6 cross their first
  // threshold).
  const double kick[] = {1e-3, 2e-3, -3e-3, 1e-3, 2e-3, -1e-3};
  for (std::size_t i = 0; i < 6; ++i) q[i] += kick[i];
  twin.set_link_state(q, std::vector<double>(6, 0.0));
  const double e0 = twin.energy_j();
  *vibration_energy = e0 - e_rest;
  double drift = 0;
  for (int k = 0; k < 1000; ++k) {
    twin.step(pose);
    drift = std::max(drift, std::abs(twin.energy_j() - e0));
  }
  return drift;
}

}  // namespace

TEST(TwinPhysics, EnergyIsConservedWithoutDamping) {
  // Free vibration with all damping off and the motors held: the energy is constant up to the
  // integrator's error. With linear springs RK4's energy error is of order h⁵ (a 4× smaller
  // step: ~1000× less drift; measured 2.0e-3 J -> 2.1e-6 J of 0.58 J); the piecewise law's
  // kinks cost some order, but the drift still falls far faster than the step.
  double e_vib = 0, e_vib_fine = 0;
  const double drift = energy_drift(5e-4, true, &e_vib);
  const double drift_fine = energy_drift(1.25e-4, true, &e_vib_fine);
  EXPECT_GT(e_vib, 0.1);  // joules stored in the springs: a real vibration
  EXPECT_LT(drift, 1e-2 * e_vib);
  EXPECT_LT(drift_fine, 1e-5 * e_vib);
  EXPECT_LT(drift_fine, drift / 500) << drift << " -> " << drift_fine;
  const double drift_pw = energy_drift(5e-4, false, &e_vib);
  const double drift_pw_fine = energy_drift(1.25e-4, false, &e_vib_fine);
  EXPECT_LT(drift_pw, 1e-2 * e_vib);
  EXPECT_LT(drift_pw_fine, drift_pw / 10) << drift_pw << " -> " << drift_pw_fine;
  // Plain RK4 (rigid-body terms at every stage), which the default scheme must not fall
  // behind by more than its own error.
  const double drift_plain = energy_drift(5e-4, true, &e_vib, true);
  const double drift_plain_fine = energy_drift(1.25e-4, true, &e_vib_fine, true);
  std::printf("energy drift, linear springs: %.3g -> %.3g J (plain RK4 %.3g -> %.3g J) of %.3g J\n",
              drift, drift_fine, drift_plain, drift_plain_fine, e_vib);
  EXPECT_LT(drift, 2 * drift_plain);
  EXPECT_LT(drift_fine, 2 * drift_plain_fine);
}

TEST(TwinPhysics, ExtrapolatedRigidTermsMatchPlainRk4) {
  // The default scheme evaluates MuJoCo's mass matrix and bias forces once per step and
  // extrapolates them to the inner RK4 stages; plain RK4 evaluates them at every stage. On a
  // fast 16 kg move with the catalog's piecewise law and the drive effects on, the two
  // accelerometer traces agree to a small fraction of the signal, and the difference shrinks
  // at fourth order with the step (measured: 1.1e-6 of the peak at 0.5 ms, 5.4e-9 at 0.125 ms:
  // far below RK4's own error, see the energy drift above).
  const RobotDescription d = read_robot_description("cr16");
  const Robot robot(d, default_payload(d, 16));
  const std::vector<double> a = deg({0, 0, 90, 0, 90, 0}), b = deg({30, -20, 70, 20, 60, 30});
  const JointCommand cmd = move(a, b, 0.6, 1000);
  auto trace = [&](bool every_stage, double step_s) {
    TwinConfig c = quiet_config(1000, 2000);
    c.drive_effects = true;
    c.max_step_s = step_s;
    c.rigid_terms_every_stage = every_stage;
    return simulate(robot, c, cmd, 0.4).acc_mps2;
  };
  auto difference = [&](double step_s) {
    const auto x = trace(false, step_s), y = trace(true, step_s);
    double diff = 0, peak = 0;
    for (std::size_t ax = 0; ax < 3; ++ax) {
      for (std::size_t i = 0; i < x[ax].size(); ++i) {
        diff = std::max(diff, std::abs(x[ax][i] - y[ax][i]));
        peak = std::max(peak, std::abs(y[ax][i] - y[ax][0]));
      }
    }
    return diff / peak;
  };
  const double coarse = difference(5e-4), fine = difference(1.25e-4);
  std::printf("extrapolated vs plain RK4: %.3g of the peak at 0.5 ms, %.3g at 0.125 ms\n", coarse,
              fine);
  EXPECT_LT(coarse, 1e-5);
  EXPECT_LT(fine, coarse / 50);
}

TEST(TwinPhysics, AccelerometerIsTheSecondDerivativeOfTheSensorPosition) {
  // Specific force f = Rᵀ(p̈ − g): p from the forward kinematics of the twin's link angles,
  // p̈ by the fourth-order central difference at 10 kHz (error (ωT)⁴/90 < 1e-5 even for the
  // ~1500 rad/s wrist modes the 0.2 s move excites). The linear stiffness law: at the
  // piecewise law's kinks the jerk jumps and no difference formula is accurate.
  RobotDescription d = read_robot_description("cr16");
  for (auto& j : d.joints) {
    const double k = j.stiffness.stiffness_nm_per_rad[2];
    j.stiffness = JointStiffness{StiffnessLaw::linear, {k, k, k}, {0, 0}};
  }
  const Robot robot(d, default_payload(d, 8));
  const double rate = 10000;
  Twin twin(robot, quiet_config(rate, rate), deg({0, 0, 90, 0, 90, 0}));
  const JointCommand cmd =
      move(deg({0, 0, 90, 0, 90, 0}), deg({20, -10, 80, 10, 80, 10}), 0.2, rate);
  std::vector<Eigen::Vector3d> pos;
  std::vector<Eigen::Matrix3d> rot;
  std::vector<Eigen::Vector3d> acc;
  std::vector<double> setpoint(6);
  for (std::size_t i = 0; i < cmd.time_s.size(); ++i) {
    for (std::size_t j = 0; j < 6; ++j) setpoint[j] = cmd.position_rad[j][i];
    ASSERT_EQ(twin.step(setpoint), StepStatus::ok);
    ASSERT_EQ(twin.sample_time_s().size(), 1u);
    const auto a = twin.sample_acc_mps2();
    acc.emplace_back(a[0], a[1], a[2]);
    const Pose p = robot.tcp_pose(twin.link_position_rad());
    pos.emplace_back(p.position_m[0], p.position_m[1], p.position_m[2]);
    rot.push_back(
        Eigen::Map<const Eigen::Matrix<double, 3, 3, Eigen::RowMajor>>(p.rotation.data()));
  }
  double worst = 0, scale = 0;
  for (std::size_t k = 2; k + 2 < pos.size(); ++k) {
    const Eigen::Vector3d a =
        (-pos[k + 2] + 16 * pos[k + 1] - 30 * pos[k] + 16 * pos[k - 1] - pos[k - 2]) * rate * rate /
        12;
    const Eigen::Vector3d f = rot[k].transpose() * (a + Eigen::Vector3d(0, 0, kStandardGravity));
    worst = std::max(worst, (f - acc[k]).norm());
    scale = std::max(scale, a.norm());
  }
  EXPECT_GT(scale, 1.0);  // the move accelerates the TCP by more than 1 m/s²
  EXPECT_LT(worst, 1e-4 * scale) << "worst " << worst << " of " << scale;
}

TEST(TwinPhysics, RestsAtTheStaticEquilibrium) {
  const Robot robot = load_robot("cr16", 16);
  const std::vector<double> pose = deg({0, -90, 0, 0, 90, 0});
  Twin twin(robot, quiet_config(500, 1000), pose);
  const StaticState rest = robot.equilibrium(pose);
  for (int k = 0; k < 250; ++k) twin.step(pose);
  for (std::size_t i = 0; i < 6; ++i)
    EXPECT_NEAR(twin.link_position_rad()[i], rest.link_rad[i], 1e-12);
  // At rest the accelerometer reads +1 g along the world's up axis, seen in the sensor frame.
  const Pose p = robot.tcp_pose(rest.link_rad);
  const auto a = twin.sample_acc_mps2();
  for (int i = 0; i < 3; ++i)
    EXPECT_NEAR(a[static_cast<std::size_t>(i)], p.rotation[6 + i] * kStandardGravity, 1e-9);
}

// ---- controller -------------------------------------------------------------------------------

TEST(TwinController, ServoJInterpolationReachesEachSetpointAtThePeriodEnd) {
  const Robot rig = load_robot("rig", 0);
  TwinConfig c = quiet_config(33, 1000);
  c.servo_bandwidth_hz = 0;
  Twin twin(rig, c, std::vector<double>{0.0});
  EXPECT_NEAR(twin.command_period_s() / twin.step_s(),
              std::round(twin.command_period_s() / twin.step_s()), 1e-9);
  EXPECT_LE(twin.step_s(), 5e-4);
  twin.step(std::vector<double>{0.1});
  EXPECT_NEAR(twin.motor_position_rad()[0], 0.1, 1e-15);
  // Half-way through the next period the encoder reads half-way (linear interpolation).
  twin.step(std::vector<double>{0.3});
  const auto t = twin.sample_time_s();
  const auto e = twin.sample_encoder_rad();
  for (std::size_t i = 0; i < t.size(); ++i) {
    const double alpha = (t[i] - twin.command_period_s()) / twin.command_period_s();
    EXPECT_NEAR(e[i], 0.1 + 0.2 * alpha, 1e-9);
  }
  // Hold: the motor jumps; with a servo it lags and settles.
  c.interpolation = CommandInterpolation::hold;
  Twin held(rig, c, std::vector<double>{0.0});
  held.step(std::vector<double>{0.2});
  EXPECT_EQ(held.sample_encoder_rad()[0], 0.2);
  c.servo_bandwidth_hz = 20;
  Twin servo(rig, c, std::vector<double>{0.0});
  servo.step(std::vector<double>{0.2});
  EXPECT_LT(servo.motor_position_rad()[0], 0.2);
  for (int k = 0; k < 33; ++k) servo.step(std::vector<double>{0.2});
  EXPECT_NEAR(servo.motor_position_rad()[0], 0.2, 1e-6);
}

TEST(TwinController, StatusReportsClampedAndRejectedSetpoints) {
  const Robot robot = load_robot("cr16", 0);
  Twin twin(robot, quiet_config(500, 1000), std::vector<double>(6, 0.0));
  EXPECT_EQ(twin.step(std::vector<double>(6, 0.0)), StepStatus::ok);
  EXPECT_EQ(twin.step(deg({0, 0, 0, 0, 0, 0.5})), StepStatus::ok);
  EXPECT_EQ(twin.step(deg({0, 0, 170, 0, 0, 0})), StepStatus::clamped);
  EXPECT_EQ(twin.step(std::vector<double>(5, 0.0)), StepStatus::rejected);
  EXPECT_EQ(twin.step(deg({0, 0, NAN, 0, 0, 0})), StepStatus::rejected);
  EXPECT_EQ(to_string(StepStatus::clamped), "clamped");
}

TEST(TwinController, StepSizeFollowsTheStiffestMode) {
  // With 16 kg every mode is slow enough for the 1 ms cap; unloaded, the wrist roll's
  // torsion (link 6 alone on a 2e4 Nm/rad spring) needs a smaller step.
  const std::vector<double> home = deg({0, 0, 90, 0, 90, 0});
  Twin loaded(load_robot("cr16", 16), quiet_config(500, 1000), home);
  EXPECT_DOUBLE_EQ(loaded.step_s(), TwinConfig{}.max_step_s);
  EXPECT_DOUBLE_EQ(loaded.step_s(), 1e-3);
  Twin empty(load_robot("cr16", 0), quiet_config(500, 1000), home);
  EXPECT_LT(empty.step_s(), 5e-4);
}

// ---- sensors ----------------------------------------------------------------------------------

TEST(TwinSensors, NoiseQuantisationAndClippingFollowTheConfig) {
  const Robot robot = load_robot("cr16", 0);
  TwinConfig c;  // the paper's sensor: ±16 g, 0.488 mg/LSB, 26.667 kHz
  c.seed = test::seed();
  const std::vector<double> pose(6, 0.0);  // upright, the flange facing −y
  // At rest the sensor reads +1 g along the world's up axis: R's third row in sensor axes.
  const Pose p = robot.tcp_pose(robot.equilibrium(pose).link_rad);
  const Eigen::Vector3d up(p.rotation[6], p.rotation[7], p.rotation[8]);
  Eigen::Index axis = 0;
  up.cwiseAbs().maxCoeff(&axis);
  Twin twin(robot, c, pose);
  std::vector<std::vector<double>> samples(3);
  for (int k = 0; k < 100; ++k) {
    twin.step(pose);
    const auto a = twin.sample_acc_mps2();
    for (std::size_t i = 0; i < a.size(); ++i) {
      const double codes = a[i] / c.accelerometer.resolution_mps2;
      ASSERT_NEAR(codes, std::round(codes), 1e-6);
      samples[i % 3].push_back(a[i]);
    }
  }
  EXPECT_NEAR(static_cast<double>(samples[0].size()), 0.2 * 26667, 2);
  // Noise σ = density √(rate/2) plus the quantisation's LSB²/12.
  const double sigma = std::sqrt(std::pow(c.accelerometer.noise_std_mps2(), 2) +
                                 std::pow(c.accelerometer.resolution_mps2, 2) / 12);
  for (std::size_t a = 0; a < 3; ++a) {
    const auto& z = samples[a];
    const auto n = static_cast<double>(z.size());
    double mean = 0, var = 0;
    for (double v : z) mean += v / n;
    for (double v : z) var += (v - mean) * (v - mean) / (n - 1);
    EXPECT_NEAR(mean, up[static_cast<Eigen::Index>(a)] * kStandardGravity,
                5 * sigma / std::sqrt(n));
    EXPECT_NEAR(std::sqrt(var), sigma, 0.05 * sigma);
  }
  // A ±0.5 g range clips the 1 g axis at its full scale.
  c.accelerometer.range_mps2 = 0.5 * kStandardGravity;
  c.accelerometer.noise_density_mps2_per_sqrt_hz = 0;
  Twin clipped(robot, c, pose);
  clipped.step(pose);
  const double full = std::floor(c.accelerometer.range_mps2 / c.accelerometer.resolution_mps2) *
                      c.accelerometer.resolution_mps2;
  EXPECT_DOUBLE_EQ(clipped.sample_acc_mps2()[static_cast<std::size_t>(axis)],
                   std::copysign(full, up[axis]));
}

TEST(TwinSensors, SameSeedSameLog) {
  const Robot rig = load_robot("rig", 0);
  const JointCommand cmd = move({0.0}, {0.2}, 0.2, 125);
  TwinConfig c;
  c.command_rate_hz = 125;
  c.seed = test::seed();
  const SimulationLog a = simulate(rig, c, cmd, 0.1);
  const SimulationLog b = simulate(rig, c, cmd, 0.1);
  EXPECT_EQ(a, b);
  c.seed += 1;
  const SimulationLog other = simulate(rig, c, cmd, 0.1);
  EXPECT_NE(a.acc_mps2, other.acc_mps2);
  EXPECT_EQ(a.encoder_rad, other.encoder_rad);  // the noise is the accelerometer's only
}

// ---- real time ---------------------------------------------------------------------------------

namespace {
std::atomic<long> g_mujoco_allocations{0};
void* mujoco_counted_malloc(std::size_t n) {
  g_mujoco_allocations.fetch_add(1);
  return std::malloc(n);
}
}  // namespace

// Every path of step() allocates nothing: in-limit setpoints, clamped ones, rejected ones
// (wrong size, non-finite) and, once the state has diverged, the refusal to advance.
TEST(TwinRealTime, StepAllocatesNothing) {
  test::start_counting_allocations();
  const long made = test::allocate_one_of_each();
  ASSERT_EQ(test::stop_counting_allocations(), made) << "the allocation counter misses some";

  const Robot robot = load_robot("cr16", 16);
  Twin twin(robot, TwinConfig{}, deg({0, 0, 90, 0, 90, 0}));
  std::vector<double> setpoint = deg({0, 0, 90, 0, 90, 0});
  const std::vector<double> beyond = deg({0, 0, 170, 0, 90, 0}), short_one(5, 0.0);
  std::vector<double> not_finite = setpoint;
  not_finite[2] = std::nan("");
  auto* const previous = mju_user_malloc;
  mju_user_malloc = mujoco_counted_malloc;
  g_mujoco_allocations = 0;
  int seen[4] = {};
  double sink = 0;
  test::start_counting_allocations();
  for (int k = 0; k < 200; ++k) {
    setpoint[1] = 0.1 * std::sin(0.01 * k);
    const std::span<const double> command = k % 10 == 3   ? std::span<const double>(beyond)
                                            : k % 10 == 5 ? std::span<const double>(short_one)
                                            : k % 10 == 7 ? std::span<const double>(not_finite)
                                                          : std::span<const double>(setpoint);
    const StepStatus status = twin.step(command);
    ++seen[static_cast<int>(status)];
    sink += twin.sample_acc_mps2()[0] + twin.energy_j() + twin.time_s();
  }
  EXPECT_EQ(test::stop_counting_allocations(), 0);
  mju_user_malloc = previous;
  EXPECT_EQ(g_mujoco_allocations.load(), 0);
  EXPECT_TRUE(std::isfinite(sink));
  EXPECT_EQ(seen[static_cast<int>(StepStatus::ok)], 140);
  EXPECT_EQ(seen[static_cast<int>(StepStatus::clamped)], 20);
  EXPECT_EQ(seen[static_cast<int>(StepStatus::rejected)], 40);

  // Diverging takes a rig whose motor may go anywhere (range ±1e300 rad): a setpoint of 1e300
  // rad overflows the spring torque. The step that diverges and every one after it.
  const auto dir = std::filesystem::temp_directory_path() /
                   ("settle_twin_diverge_" + std::to_string(test::seed()));
  std::filesystem::create_directories(dir);
  std::string xml = read_text_file(data_dir() / "robots" / "rig.xml");
  const std::string range = "range=\"-3.141592653589793 3.141592653589793\"";
  ASSERT_NE(xml.find(range), std::string::npos);
  xml.replace(xml.find(range), range.size(), "range=\"-1e300 1e300\"");
  write_file_atomic(dir / "rig.xml", xml);
  std::filesystem::copy_file(data_dir() / "robots" / "rig.json", dir / "rig.json",
                             std::filesystem::copy_options::overwrite_existing);
  const Robot loose(read_robot_description((dir / "rig.json").string()), Payload{});
  Twin runaway(loose, TwinConfig{}, std::vector<double>{0.0});
  const std::vector<double> far{1e300};
  mju_user_malloc = mujoco_counted_malloc;
  g_mujoco_allocations = 0;
  int diverged = 0;
  test::start_counting_allocations();
  for (int k = 0; k < 20; ++k) diverged += runaway.step(far) == StepStatus::diverged;
  EXPECT_EQ(test::stop_counting_allocations(), 0);
  mju_user_malloc = previous;
  EXPECT_EQ(g_mujoco_allocations.load(), 0);
  EXPECT_EQ(diverged, 20);
  std::filesystem::remove_all(dir);
}

// ---- simulate() and bad input ------------------------------------------------------------------

TEST(TwinSimulate, LogCoversTheCommandAndTheSettleTime) {
  const Robot rig = load_robot("rig", 0);
  JointCommand cmd = move({0.0}, {0.3}, 0.5, 100);
  for (double& t : cmd.time_s) t += 10;  // any clock
  TwinConfig c;
  c.command_rate_hz = 125;
  c.accelerometer.sample_rate_hz = 2000;
  const SimulationLog log = simulate(rig, c, cmd, 1.0);
  EXPECT_NEAR(log.time_s.front(), 10 + 1 / 2000.0, 1e-9);
  EXPECT_GE(log.time_s.back(), 11.5 - 1e-9);
  EXPECT_LT(log.time_s.back(), 11.5 + 1 / 125.0 + 1e-9);
  EXPECT_NEAR(static_cast<double>(log.rows()), 1.5 * 2000, 2000 / 125.0 + 1);
  EXPECT_EQ(log.command_rad.size(), 1u);
  EXPECT_NEAR(log.command_rad[0].back(), 0.3, 1e-15);
  EXPECT_NEAR(log.encoder_rad[0].back(), 0.3, c.encoder_resolution_rad);
}

TEST(TwinSimulate, TakesAJointTrajectory) {
  // A trajectory already on the command grid reaches the controller unchanged: the same log as
  // the plain command. Sparse samples are resampled through the trajectory's interpolant.
  const Robot rig = load_robot("rig", 0);
  TwinConfig c = quiet_config(500, 2000);
  const JointCommand cmd = move({0.0}, {0.3}, 0.4, 500);
  const JointTrajectory traj = make_trajectory({"motor"}, cmd.time_s, cmd.position_rad);
  EXPECT_EQ(simulate(rig, c, traj, 0.2), simulate(rig, c, cmd, 0.2));
  // Through (0, 0), (0.2, 0.05), (0.4, 0.3) the interpolant is the parabola 2.5 t² − 0.25 t:
  // 0 at t = 0.1 s, where straight lines would give 0.025.
  const JointTrajectory sparse = make_trajectory({"motor"}, {0.0, 0.2, 0.4}, {{0.0, 0.05, 0.3}});
  const SimulationLog log = simulate(rig, c, sparse, 0.2);
  bool seen = false;
  for (std::size_t i = 0; i < log.rows(); ++i) {
    if (std::abs(log.time_s[i] - 0.101) < 1e-9) {  // inside the period that starts at 0.1 s
      EXPECT_NEAR(log.command_rad[0][i], 0.0, 1e-12);
      seen = true;
    }
  }
  EXPECT_TRUE(seen);
  const JointTrajectory two = make_trajectory({"a", "b"}, {0.0}, {{0.0}, {0.0}});
  try {
    (void)simulate(rig, c, two, 0.1, "two.csv");
    FAIL() << "no error";
  } catch (const InvalidData& e) {
    EXPECT_EQ(
        std::string(e.what()).rfind("two.csv has 2 joint columns, robot 'rig' has 1 motors", 0), 0u)
        << e.what();
  }
}

TEST(TwinSimulate, BadInputIsRejected) {
  const Robot robot = load_robot("cr16", 0);
  JointCommand good = move(std::vector<double>(6, 0.0), deg({10, 0, 0, 0, 0, 0}), 0.1, 100);
  TwinConfig c;
  EXPECT_NO_THROW((void)simulate(robot, quiet_config(100, 100), good, 0.0));

  JointCommand five = good;
  five.position_rad.pop_back();
  try {
    (void)simulate(robot, c, five, 1.0, "traj.csv");
    FAIL() << "no error";
  } catch (const InvalidData& e) {
    EXPECT_EQ(
        std::string(e.what()).rfind("traj.csv has 5 joint columns, robot 'cr16' has 6 motors", 0),
        0u)
        << e.what();
  }
  JointCommand backwards = good;
  backwards.time_s[3] = backwards.time_s[2];
  EXPECT_THROW((void)simulate(robot, c, backwards, 1.0), InvalidData);
  JointCommand outside = good;
  outside.position_rad[2][4] = 3.0;  // J3 beyond 160°
  EXPECT_THROW((void)simulate(robot, c, outside, 1.0), InvalidData);
  JointCommand ragged = good;
  ragged.position_rad[1].pop_back();
  EXPECT_THROW((void)simulate(robot, c, ragged, 1.0), InvalidData);
  EXPECT_THROW((void)simulate(robot, c, JointCommand{{}, std::vector<std::vector<double>>(6)}, 1.0),
               InvalidData);
  EXPECT_THROW((void)simulate(robot, c, good, -1.0), InvalidArgument);

  auto bad = [&](auto edit) {
    TwinConfig b;
    edit(b);
    EXPECT_THROW((void)Twin(robot, b, std::vector<double>(6, 0.0)), InvalidArgument)
        << b.to_string();
  };
  bad([](TwinConfig& b) { b.command_rate_hz = 0; });
  bad([](TwinConfig& b) { b.command_rate_hz = NAN; });
  bad([](TwinConfig& b) { b.max_step_s = 2.5e-3; });
  bad([](TwinConfig& b) { b.servo_bandwidth_hz = -1; });
  bad([](TwinConfig& b) { b.accelerometer.sample_rate_hz = 0; });
  bad([](TwinConfig& b) { b.accelerometer.range_mps2 = -1; });
  bad([](TwinConfig& b) { b.accelerometer.noise_density_mps2_per_sqrt_hz = -1; });
  bad([](TwinConfig& b) { b.encoder_resolution_rad = -1; });
  EXPECT_THROW((void)Twin(robot, c, deg({0, 0, 170, 0, 0, 0})), InvalidArgument);
  EXPECT_THROW((void)Twin(robot, c, std::vector<double>(3, 0.0)), InvalidArgument);
  Twin twin(robot, c, std::vector<double>(6, 0.0));
  EXPECT_THROW(twin.set_link_state(std::vector<double>(5, 0.0), std::vector<double>(6, 0.0)),
               InvalidArgument);
}

namespace settle {

TEST(TwinDrive, FrictionAndHysteresisDissipateAndStiffenSmallMotion) {
  // The CR16's drive effects (data/robots/cr16.json "drive"): with the stiffness-proportional
  // damping off, a free vibration still loses energy (friction, hysteresis loops), and the
  // hysteresis slope in parallel with the springs raises the small-amplitude frequency above
  // the modal analysis's (which has neither).
  RobotDescription d = read_robot_description("cr16");
  d.damping_beta_s = 0;
  const Robot robot(d, default_payload(d, 16));
  auto free_vibration = [&](bool effects, double* zero_crossing_hz) {
    TwinConfig c = quiet_config(1000, 1000);
    c.servo_bandwidth_hz = 0;
    c.drive_effects = effects;
    const std::vector<double> pose = test::deg({0, -30, 90, 0, 120, 0});
    Twin twin(robot, c, pose);
    const double e_rest = twin.energy_j();
    std::vector<double> q(twin.link_position_rad().begin(), twin.link_position_rad().end());
    q[1] += 2e-4;
    twin.set_link_state(q, std::vector<double>(6, 0.0));
    const double e0 = twin.energy_j() - e_rest;
    std::vector<double> x;
    for (int k = 0; k < 1000; ++k) {
      twin.step(pose);
      x.push_back(twin.link_position_rad()[1] - q[1] + 2e-4);
    }
    // The first three periods, from interpolated upward crossings of the mean of the first
    // 0.6 s.
    double mean = 0;
    for (std::size_t i = 0; i < 600; ++i) mean += x[i] / 600.0;
    std::vector<double> ups;
    for (std::size_t i = 1; i < 600 && ups.size() < 4; ++i) {
      const double a = x[i - 1] - mean, b = x[i] - mean;
      if (a < 0 && b >= 0) ups.push_back((static_cast<double>(i) - 1 + a / (a - b)) * 1e-3);
    }
    *zero_crossing_hz = ups.size() == 4 ? 3.0 / (ups[3] - ups[0]) : 0.0;
    return (twin.energy_j() - e_rest) / e0;
  };
  double f_plain = 0, f_drive = 0;
  const double kept_plain = free_vibration(false, &f_plain);
  const double kept_drive = free_vibration(true, &f_drive);
  EXPECT_GT(kept_plain, 0.99);  // nothing dissipates without the effects
  EXPECT_LT(kept_drive, 0.5);   // friction and hysteresis do
  EXPECT_GT(f_drive, f_plain * 1.005) << f_plain << " Hz -> " << f_drive << " Hz";
}

TEST(TwinDrive, TorqueFeasibleLimitsSlowAMoveToTheMotorsPeak) {
  // A full-speed 16 kg move of the outstretched arm needs more than its motors give: the
  // limits come back slowed so that the rigid-body torque (with the rotor inertia) stays within
  // 90 % of each motor's peak, and no slower than that; gravity beyond the peak is an error.
  RobotDescription d = read_robot_description("cr16");
  const Robot robot(d, default_payload(d, 16));
  const std::vector<double> from = test::deg({0, 0, 0, 0, 0, 0}),
                            to = test::deg({60, 80, 30, 0, 0, 0});
  const JointLimits full = motion_limits(robot);
  auto peak_ratio = [&](const JointLimits& l) {
    const JointTrajectory p = resample(plan_move(from, to, l, Profile::scurve), 1000.0);
    const auto n = static_cast<Eigen::Index>(p.samples());
    Eigen::MatrixXd q(6, n), qd(6, n), qdd(6, n);
    for (Eigen::Index j = 0; j < 6; ++j)
      for (Eigen::Index i = 0; i < n; ++i) {
        const auto jj = static_cast<std::size_t>(j), ii = static_cast<std::size_t>(i);
        q(j, i) = p.positions_rad[jj][ii];
        qd(j, i) = p.velocities_rad_s[jj][ii];
        qdd(j, i) = p.accelerations_rad_s2[jj][ii];
      }
    const Eigen::MatrixXd tau = robot.inverse_dynamics(q, qd, qdd);
    double worst = 0;
    for (Eigen::Index j = 0; j < 6; ++j) {
      const DriveEffects& e = d.joints[static_cast<std::size_t>(j)].drive;
      for (Eigen::Index i = 0; i < n; ++i)
        worst = std::max(
            worst, std::abs(tau(j, i) + e.rotor_inertia_kgm2 * qdd(j, i)) / e.motor_peak_torque_nm);
    }
    return worst;
  };
  ASSERT_GT(peak_ratio(full), 0.9);
  const JointLimits slow = torque_feasible_limits(robot, from, to, full, Profile::scurve);
  EXPECT_LT(slow.velocity_rad_s[0], full.velocity_rad_s[0]);
  const double r = peak_ratio(slow);
  EXPECT_LE(r, 0.9 * 1.01);
  EXPECT_GT(r, 0.9 * 0.97);  // the smallest slow-down that fits, not more
  // A move that fits is left alone.
  const std::vector<double> near = test::deg({0, 0, 0, 0, 5, 0});
  EXPECT_EQ(torque_feasible_limits(robot, from, near, full, Profile::scurve), full);
  // Gravity alone over the peak: no duration fits.
  RobotDescription weak = d;
  weak.joints[1].drive.motor_peak_torque_nm = 20;
  const Robot weak_robot(weak, default_payload(weak, 16));
  EXPECT_THROW((void)torque_feasible_limits(weak_robot, from, to, motion_limits(weak_robot),
                                            Profile::scurve),
               InvalidData);
}

TEST(TwinDrive, MotorSpeedSaturates) {
  // A setpoint far away: the servo would accelerate the motor beyond its speed limit, which the
  // drive caps (a 1 ms pull back to the limit, so within 2 % of it).
  const RobotDescription d = read_robot_description("cr16");
  const Robot robot(d, default_payload(d, 0));
  TwinConfig c = quiet_config(1000, 1000);
  c.drive_effects = true;
  const std::vector<double> pose = test::deg({0, 0, 90, 0, 90, 0});
  Twin twin(robot, c, pose);
  std::vector<double> target = pose;
  target[3] += 1.0;
  double previous = twin.motor_position_rad()[3], fastest = 0;
  for (int k = 0; k < 300; ++k) {
    twin.step(target);
    const double now = twin.motor_position_rad()[3];
    fastest = std::max(fastest, std::abs(now - previous) / twin.command_period_s());
    previous = now;
  }
  const double limit = d.joints[3].drive.motor_max_speed_rad_s;
  ASSERT_GT(limit, 0);
  EXPECT_LT(fastest, limit * 1.02);
  EXPECT_GT(fastest, limit * 0.9);
}

}  // namespace settle
