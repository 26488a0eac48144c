#pragma once
// A physics-like pose → first-mode law for testing pose models without the digital twin, shared
// by tests/test_pose_model.cpp and bench/pose_model_study.cpp.
//
// The arm is CR16-like in its vertical plane: joints 2, 3, 4 parallel and horizontal (link
// lengths 0.512 m and 0.363 m, from the CR16 URDF), joint 5 turning the flange offset out of that
// plane, link masses of the CR16 URDF scaled by 1.9 towards the quoted 40 kg. Each elastic joint j
// sees the inertia I_j(q, m) of everything outboard of it, and the first mode follows Dunkerley's
// formula 1/ω² = Σ_j I_j / k_j (a lower bound of the fundamental of a chain of springs). The
// joint stiffness depends on the gravity torque like a harmonic drive's (stiffer under load,
// docs/twin.md): k_j = k0_j (1 + 0.3 tanh(|τ_j| / τ_ref_j)). Damping is stiffness-proportional
// plus a constant part: ζ = 0.004 + 1e-4 s · ω. So 1/f² is nearly linear in the payload but
// not exactly (the torque-dependent stiffness), and trigonometric in the angles.

#include <array>
#include <cmath>
#include <cstdint>
#include <numbers>
#include <random>
#include <vector>

#include "settle/pose_model.hpp"

namespace settle::test {

/// The mode of the synthetic arm at a pose [rad] and payload [kg].
inline Mode synthetic_arm_mode(const JointPose& q, double payload_kg) {
  constexpr double g = 9.81;
  constexpr double l2 = 0.512, l3 = 0.363, d5 = 0.125, tool = 0.19;
  constexpr double scale = 1.9;
  // Absolute angles in the vertical plane: θ2 = 0 points the upper arm straight up.
  const double p2 = std::numbers::pi / 2 - q[1];
  const double p3 = p2 - q[2];
  const double p4 = p3 - q[3];
  struct Body {
    double x, z, m, i0;
  };
  const double ex = l2 * std::cos(p2), ez = l2 * std::sin(p2);
  const double wx = ex + l3 * std::cos(p3), wz = ez + l3 * std::sin(p3);
  const double w5x = wx + d5 * std::cos(p4), w5z = wz + d5 * std::sin(p4);
  // The flange offset turns about the wrist direction with θ5: only cos θ5 stays in the plane.
  const double tx = w5x + tool * std::cos(q[4]) * std::cos(p4 - std::numbers::pi / 2);
  const double tz = w5z + tool * std::cos(q[4]) * std::sin(p4 - std::numbers::pi / 2);
  const std::array<Body, 4> bodies{{
      {0.4 * ex, 0.4 * ez, 10.222 * scale, 0.07 * scale},                            // link 2
      {ex + 0.47 * (wx - ex), ez + 0.47 * (wz - ez), 3.754 * scale, 0.012 * scale},  // link 3
      {w5x, w5z, (1.169 + 1.223 + 0.205) * scale, 0.004 * scale},                    // wrist
      {tx, tz, payload_kg, 0.02 * payload_kg},                                       // payload
  }};
  struct Joint {
    double x, z;
    std::size_t first_body;
    double k0, tau_ref;
  };
  const std::array<Joint, 3> joints{{
      {0.0, 0.0, 0, 1.0e5, 100.0},
      {ex, ez, 1, 5.0e4, 50.0},
      {wx, wz, 2, 2.0e4, 10.0},
  }};
  double compliance_inertia = 0.0;  // Σ I_j / k_j [s²]
  for (const Joint& j : joints) {
    double inertia = 0.0, torque = 0.0;
    for (std::size_t b = j.first_body; b < bodies.size(); ++b) {
      const double dx = bodies[b].x - j.x, dz = bodies[b].z - j.z;
      inertia += bodies[b].m * (dx * dx + dz * dz) + bodies[b].i0;
      torque += g * bodies[b].m * dx;
    }
    const double k = j.k0 * (1.0 + 0.3 * std::tanh(std::abs(torque) / j.tau_ref));
    compliance_inertia += inertia / k;
  }
  // Joint 5 swings the payload about the wrist axis: a pose-independent compliance.
  compliance_inertia += (payload_kg * tool * tool + 0.01) / 2.0e4;
  const double omega = 1.0 / std::sqrt(compliance_inertia);
  return Mode{omega / (2.0 * std::numbers::pi), 0.004 + 1e-4 * omega};
}

/// The flange's height above joint 2 [m] and horizontal reach [m] of the synthetic arm, for
/// the safety box of the grid.
inline std::array<double, 2> synthetic_arm_flange(const JointPose& q) {
  const double p2 = std::numbers::pi / 2 - q[1];
  const double p3 = p2 - q[2];
  const double p4 = p3 - q[3];
  const double x = 0.512 * std::cos(p2) + 0.363 * std::cos(p3) + 0.125 * std::cos(p4);
  const double z = 0.512 * std::sin(p2) + 0.363 * std::sin(p3) + 0.125 * std::sin(p4);
  return {z, x};
}

/// A Cartesian safety box like the paper's: the flange stays 0.2 m above joint 2 and at least
/// 0.45 m in front of it. On the 15° grid it keeps 233 of 700 arm poses, ×10 positions of
/// axis 5 = 2330 poses per payload (the paper measured 2328).
inline bool synthetic_arm_safe(const JointPose& q) {
  const auto [z, x] = synthetic_arm_flange(q);
  return z > 0.2 && x > 0.45;
}

/// Degrees to radians.
inline double deg(double d) {
  return d * std::numbers::pi / 180.0;
}

/// The paper-like grid (sec. 4.2.2): axis 2 at 7 positions over 0–90°, axes 3, 4, 5 in
/// `step_deg` steps over 0–135°, −135–0° and −90–45°, axes 1 and 6 fixed at `q1` and `q6`,
/// unsafe poses dropped, each pose at every payload.
inline std::vector<std::pair<JointPose, double>> synthetic_grid(
    const std::vector<double>& payloads_kg, double step_deg = 15.0, double q1 = 0.0,
    double q6 = 0.0) {
  std::vector<std::pair<JointPose, double>> poses;
  for (double m : payloads_kg) {
    for (double a2 = 0; a2 <= 90 + 1e-9; a2 += 15) {
      for (double a3 = 0; a3 <= 135 + 1e-9; a3 += step_deg) {
        for (double a4 = -135; a4 <= 1e-9; a4 += step_deg) {
          for (double a5 = -90; a5 <= 45 + 1e-9; a5 += step_deg) {
            const JointPose q{q1, deg(a2), deg(a3), deg(a4), deg(a5), q6};
            if (synthetic_arm_safe(q)) poses.emplace_back(q, m);
          }
        }
      }
    }
  }
  return poses;
}

/// Random safe poses inside the grid's box (axes 1 and 6 anywhere in ±180°) with payloads
/// uniform in [0, max_payload_kg].
inline std::vector<std::pair<JointPose, double>> synthetic_random_poses(std::size_t count,
                                                                        std::uint64_t seed,
                                                                        double max_payload_kg) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  std::vector<std::pair<JointPose, double>> poses;
  while (poses.size() < count) {
    const JointPose q{deg(-180 + 360 * unit(rng)), deg(90 * unit(rng)),
                      deg(135 * unit(rng)),        deg(-135 * unit(rng)),
                      deg(-90 + 135 * unit(rng)),  deg(-180 + 360 * unit(rng))};
    if (synthetic_arm_safe(q)) poses.emplace_back(q, max_payload_kg * unit(rng));
  }
  return poses;
}

/// A calibration dataset of the synthetic arm at `poses`, the frequency and damping perturbed
/// by Gaussian relative noise of `frequency_noise` and `damping_noise` (stds recorded as such).
inline CalibrationDataset synthetic_dataset(const std::vector<std::pair<JointPose, double>>& poses,
                                            double frequency_noise, double damping_noise,
                                            std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> normal(0.0, 1.0);
  CalibrationDataset data;
  for (const auto& [q, m] : poses) {
    const Mode truth = synthetic_arm_mode(q, m);
    CalibrationSample s;
    s.pose_rad = q;
    s.payload_kg = m;
    s.frequency_hz = truth.frequency_hz * (1.0 + frequency_noise * normal(rng));
    s.damping_ratio = truth.damping_ratio * (1.0 + damping_noise * normal(rng));
    s.frequency_std_hz = frequency_noise * truth.frequency_hz;
    s.damping_std = damping_noise * truth.damping_ratio;
    s.quality = 1.0;
    data.samples.push_back(s);
  }
  return data;
}

}  // namespace settle::test
