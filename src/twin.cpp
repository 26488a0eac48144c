#include "settle/twin.hpp"

#include <mujoco/mujoco.h>

#include <algorithm>
#include <cmath>
#include <complex>
#include <limits>

#include "settle/error.hpp"

namespace settle {

std::string_view to_string(StepStatus status) {
  switch (status) {
    case StepStatus::ok:
      return "ok";
    case StepStatus::clamped:
      return "clamped";
    case StepStatus::rejected:
      return "rejected";
    case StepStatus::diverged:
      return "diverged";
  }
  return "?";
}

namespace {

void require(bool ok, const std::string& message) {
  if (!ok) throw InvalidArgument(message);
}

bool finite_in(double x, double lo, double hi) {
  return std::isfinite(x) && x >= lo && x <= hi;
}

}  // namespace

double AccelerometerConfig::noise_std_mps2() const {
  return noise_density_mps2_per_sqrt_hz * std::sqrt(0.5 * sample_rate_hz);
}

void AccelerometerConfig::validate() const {
  require(std::isfinite(sample_rate_hz) && sample_rate_hz >= 1 && sample_rate_hz <= 1e6,
          "accelerometer sample rate " + format_number(sample_rate_hz) + " Hz must be in [1, 1e6]");
  require(std::isfinite(range_mps2) && range_mps2 > 0,
          "accelerometer range " + format_number(range_mps2) + " m/s^2 must be finite and > 0");
  require(finite_in(resolution_mps2, 0, range_mps2), "accelerometer resolution " +
                                                         format_number(resolution_mps2) +
                                                         " m/s^2 must be in [0, range]");
  require(finite_in(noise_density_mps2_per_sqrt_hz, 0, std::numeric_limits<double>::max()),
          "accelerometer noise density " + format_number(noise_density_mps2_per_sqrt_hz) +
              " m/s^2/sqrt(Hz) must be finite and >= 0");
}

std::string AccelerometerConfig::to_string() const {
  return "AccelerometerConfig{" + format_number(sample_rate_hz) + ", " + format_number(range_mps2) +
         ", " + format_number(resolution_mps2) + ", " +
         format_number(noise_density_mps2_per_sqrt_hz) + "}";
}

void TwinConfig::validate() const {
  require(std::isfinite(command_rate_hz) && command_rate_hz >= 1 && command_rate_hz <= 10000,
          "command rate " + format_number(command_rate_hz) + " Hz must be in [1, 10000]");
  require(finite_in(servo_bandwidth_hz, 0, 1e5),
          "servo bandwidth " + format_number(servo_bandwidth_hz) + " Hz must be in [0, 1e5]");
  require(std::isfinite(max_step_s) && max_step_s > 0 && max_step_s <= 2e-3,
          "maximum RK4 step " + format_number(max_step_s) + " s must be in (0, 2e-3]");
  require(finite_in(encoder_resolution_rad, 0, 1),
          "encoder resolution " + format_number(encoder_resolution_rad) + " rad must be in [0, 1]");
  accelerometer.validate();
}

std::string TwinConfig::to_string() const {
  return "TwinConfig{" + format_number(command_rate_hz) +
         ", CommandInterpolation::" + std::string(settle::to_string(interpolation)) + ", " +
         format_number(servo_bandwidth_hz) + ", " + format_number(max_step_s) + ", " +
         accelerometer.to_string() + ", " + format_number(encoder_resolution_rad) + ", " +
         std::to_string(seed) + ", " + (drive_effects ? "true" : "false") + ", " +
         (rigid_terms_every_stage ? "true" : "false") + "}";
}

namespace {

// xoshiro256** seeded by splitmix64: a small, fast generator whose sequence is fixed by the
// seed on every platform (std::normal_distribution's is not).
class Random {
 public:
  explicit Random(std::uint64_t seed) noexcept {
    for (auto& s : state_) {
      seed += 0x9e3779b97f4a7c15ULL;
      std::uint64_t z = seed;
      z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
      z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
      s = z ^ (z >> 31);
    }
  }
  // Uniform in (0, 1).
  double uniform() noexcept {
    const std::uint64_t r = rotl(state_[1] * 5, 7) * 9;
    const std::uint64_t t = state_[1] << 17;
    state_[2] ^= state_[0];
    state_[3] ^= state_[1];
    state_[1] ^= state_[2];
    state_[0] ^= state_[3];
    state_[2] ^= t;
    state_[3] = rotl(state_[3], 45);
    return (static_cast<double>(r >> 11) + 0.5) * 0x1.0p-53;
  }
  // Standard normal: Marsaglia's polar method (no trigonometry), both values used.
  double normal() noexcept {
    if (have_spare_) {
      have_spare_ = false;
      return spare_;
    }
    double u = 0.0, v = 0.0, r2 = 0.0;
    do {
      u = 2.0 * uniform() - 1.0;
      v = 2.0 * uniform() - 1.0;
      r2 = u * u + v * v;
    } while (r2 >= 1.0 || r2 == 0.0);
    const double f = std::sqrt(-2.0 * std::log(r2) / r2);
    spare_ = v * f;
    have_spare_ = true;
    return u * f;
  }

 private:
  static std::uint64_t rotl(std::uint64_t x, int k) noexcept { return (x << k) | (x >> (64 - k)); }
  std::uint64_t state_[4]{};
  double spare_ = 0.0;
  bool have_spare_ = false;
};

struct DataDeleter {
  void operator()(mjData* d) const { mj_deleteData(d); }
};

// RK4's amplification factor R(z) = 1 + z + z²/2 + z³/6 + z⁴/24.
double rk4_gain(std::complex<double> z) {
  return std::abs(1.0 + z * (1.0 + z * (0.5 + z * (1.0 / 6.0 + z / 24.0))));
}

// Largest step h ≤ h_max with |R(hλ)| ≤ 1 for every eigenvalue λ (scanned from small h up,
// so the first unstable step is found even where the stable region is not convex).
double rk4_stable_step(const Eigen::VectorXcd& eigenvalues, double h_max) {
  double rho = 0.0;
  for (const auto& l : eigenvalues) rho = std::max(rho, std::abs(l));
  if (rho == 0.0) return h_max;
  const double h_scan_end = std::min(h_max, 4.0 / rho);
  constexpr int kScan = 400;
  double h_ok = h_scan_end;
  for (int i = 1; i <= kScan; ++i) {
    const double h = h_scan_end * i / kScan;
    bool stable = true;
    for (const auto& l : eigenvalues) stable = stable && rk4_gain(h * l) <= 1.0 + 1e-12;
    if (!stable) {
      h_ok = h_scan_end * (i - 1) / kScan;
      break;
    }
  }
  return h_ok;
}

}  // namespace

struct Twin::Impl {
  Robot robot;
  TwinConfig config;
  const mjModel* m = nullptr;
  std::unique_ptr<mjData, DataDeleter> d;
  std::size_t nv = 0;             // link hinges
  std::size_t nm = 0;             // motors
  std::vector<int> spring_motor;  // per hinge: motor index or −1
  std::vector<JointStiffness> stiffness;
  std::vector<DriveEffects> drive;  // per hinge; all zero when the effects are off
  std::vector<int> hinge_of_motor;  // per motor: its hinge (MuJoCo dof)
  std::size_t z_offset = 0;         // index of the hysteresis states in y
  std::vector<JointLimit> limits;
  double beta = 0.0;
  double omega_servo = 0.0;  // rad/s, 0: motor = reference
  int sensor_adr = 0;

  // State y = [q (nv), q̇ (nv), θ_motor (nm), θ̇_motor (nm)] and RK4 scratch.
  std::vector<double> y, k1, k2, k3, k4, ytmp;
  // Rigid-body terms at the last four step ends (dense mass matrix nv×nv, then the bias
  // forces nv), entry (newest − k) at index (rigid_head − k) mod 4; rigid_count valid entries.
  std::vector<double> rigid_history;
  std::size_t rigid_head = 0;
  std::size_t rigid_count = 0;
  // The extrapolated terms of the current stage: M's Cholesky factor (lower) and the bias.
  std::vector<double> chol, bias_ext, rhs;
  // Reference: from `from` at the period start to `to` at its end (linear) or `to` (hold).
  std::vector<double> ref_from, ref_to, reference, motor_pos, motor_vel;
  std::vector<double> tau;

  double period = 0.0;  // command period [s]
  double h = 0.0;       // RK4 step [s]
  int substeps = 1;
  std::int64_t step_count = 0;    // RK4 steps taken
  std::int64_t period_count = 0;  // command periods taken
  bool diverged = false;

  // Sensor frames at the last four step ends: [acc x, y, z, θ_motor…], frame (newest − k) at
  // index (head − k) mod 4.
  std::size_t frame_size = 0;
  std::vector<double> frames;
  std::size_t head = 0;
  std::int64_t next_sample = 1;  // index of the next accelerometer sample (sample 0 is t = 0)
  double sample_rate = 0.0;
  double noise_std = 0.0;
  double lsb = 0.0;
  double range = 0.0;
  Random random{1};

  std::vector<double> out_time, out_acc, out_encoder;
  std::size_t out_count = 0;

  Impl(const Robot& r, const TwinConfig& c) : robot(r), config(c) {}

  double period_start() const noexcept { return static_cast<double>(period_count) * period; }

  // Motor positions and speeds at time t for the motor part of the state.
  void motors_at(double t, const double* state) noexcept {
    const double alpha = config.interpolation == CommandInterpolation::linear
                             ? std::clamp((t - period_start()) / period, 0.0, 1.0)
                             : 1.0;
    for (std::size_t j = 0; j < nm; ++j) {
      const double r = ref_from[j] + (ref_to[j] - ref_from[j]) * alpha;
      const double rdot = config.interpolation == CommandInterpolation::linear
                              ? (ref_to[j] - ref_from[j]) / period
                              : 0.0;
      if (omega_servo > 0) {
        motor_pos[j] = state[2 * nv + j];
        motor_vel[j] = state[2 * nv + nm + j];
      } else {
        motor_pos[j] = r;
        motor_vel[j] = rdot;
      }
      reference[j] = r;
    }
  }

  // MuJoCo's position and velocity stages at the link state: mass matrix factorisation and
  // bias forces (gravity, Coriolis, centrifugal). Everything qacc needs except the springs.
  void dynamics_stage(const double* state) noexcept {
    for (std::size_t i = 0; i < nv; ++i) {
      d->qpos[i] = state[i];
      d->qvel[i] = state[nv + i];
    }
    mj_kinematics(m, d.get());
    mj_comPos(m, d.get());
    mj_crb(m, d.get());
    mj_factorM(m, d.get());
    mj_comVel(m, d.get());
    mj_rne(m, d.get(), 0, d->qfrc_bias);
  }

  // Spring torques and the state derivative, using the current dynamics_stage().
  void derivative_stage(double t, const double* state, double* dstate) noexcept {
    forces_stage(t, state, dstate, d->qfrc_bias, d->qfrc_smooth);
    mj_solveM(m, d.get(), d->qacc, d->qfrc_smooth, 1);
    for (std::size_t i = 0; i < nv; ++i) {
      dstate[i] = state[nv + i];
      dstate[nv + i] = d->qacc[i];
    }
  }

  // The state derivative with the rigid-body terms extrapolated (extrapolate_rigid()) instead
  // of evaluated: MuJoCo's data is not touched.
  void derivative_extrapolated(double t, const double* state, double* dstate) noexcept {
    forces_stage(t, state, dstate, bias_ext.data(), rhs.data());
    // Forward and back substitution with the Cholesky factor L Lᵀ.
    for (std::size_t i = 0; i < nv; ++i) {
      double v = rhs[i];
      for (std::size_t k = 0; k < i; ++k) v -= chol[i * nv + k] * rhs[k];
      rhs[i] = v / chol[i * nv + i];
    }
    for (std::size_t i = nv; i-- > 0;) {
      double v = rhs[i];
      for (std::size_t k = i + 1; k < nv; ++k) v -= chol[k * nv + i] * rhs[k];
      rhs[i] = v / chol[i * nv + i];
    }
    for (std::size_t i = 0; i < nv; ++i) {
      dstate[i] = state[nv + i];
      dstate[nv + i] = rhs[i];
    }
  }

  // Records the rigid-body terms of the last full evaluation (d at a step end).
  void push_rigid() noexcept {
    rigid_head = (rigid_head + 1) % 4;
    double* e = rigid_history.data() + rigid_head * (nv * nv + nv);
    mj_fullM(m, e, d->qM);
    std::copy_n(d->qfrc_bias, nv, e + nv * nv);
    rigid_count = std::min<std::size_t>(rigid_count + 1, 4);
  }

  // The rigid-body terms at x steps after the newest entry, by the polynomial through the
  // valid entries (cubic once four are there), into chol (factorised) and bias_ext. False if
  // the extrapolated mass matrix is not positive definite (then the caller evaluates).
  bool extrapolate_rigid(double x) noexcept {
    const std::size_t n = rigid_count;
    double w[4] = {1, 0, 0, 0};  // weight of entry newest − k
    for (std::size_t k = 0; k < n; ++k) {
      double l = 1.0;
      for (std::size_t j = 0; j < n; ++j) {
        if (j != k)
          l *= (x + static_cast<double>(j)) / (static_cast<double>(j) - static_cast<double>(k));
      }
      w[k] = l;
    }
    const std::size_t size = nv * nv + nv;
    for (std::size_t i = 0; i < nv * nv; ++i) chol[i] = 0.0;
    for (std::size_t i = 0; i < nv; ++i) bias_ext[i] = 0.0;
    for (std::size_t k = 0; k < std::max<std::size_t>(n, 1); ++k) {
      const double* e = rigid_history.data() + ((rigid_head + 4 - k) % 4) * size;
      for (std::size_t i = 0; i < nv * nv; ++i) chol[i] += w[k] * e[i];
      for (std::size_t i = 0; i < nv; ++i) bias_ext[i] += w[k] * e[nv * nv + i];
    }
    // In-place Cholesky of the lower triangle.
    for (std::size_t j = 0; j < nv; ++j) {
      double djj = chol[j * nv + j];
      for (std::size_t k = 0; k < j; ++k) djj -= chol[j * nv + k] * chol[j * nv + k];
      if (!(djj > 0)) return false;
      djj = std::sqrt(djj);
      chol[j * nv + j] = djj;
      for (std::size_t i = j + 1; i < nv; ++i) {
        double v = chol[i * nv + j];
        for (std::size_t k = 0; k < j; ++k) v -= chol[i * nv + k] * chol[j * nv + k];
        chol[i * nv + j] = v / djj;
      }
    }
    return true;
  }

  // Spring, damper, friction and hysteresis torques and the non-link part of the derivative;
  // rhs = the link torques minus `bias`, which M q̈ must equal.
  void forces_stage(double t, const double* state, double* dstate, const double* bias,
                    double* rhs_out) noexcept {
    motors_at(t, state);
    for (std::size_t i = 0; i < nv; ++i) {
      const int j = spring_motor[i];
      const double ref = j >= 0 ? motor_pos[static_cast<std::size_t>(j)] : 0.0;
      const double refdot = j >= 0 ? motor_vel[static_cast<std::size_t>(j)] : 0.0;
      const double phi = ref - state[i];
      const double phidot = refdot - state[nv + i];
      double spring = 0.0, tangent = 0.0;
      stiffness[i].evaluate(phi, spring, tangent);
      const DriveEffects& e = drive[i];
      const double z = e.hysteresis_nm > 0 ? state[z_offset + i] : 0.0;
      tau[i] = spring + beta * tangent * phidot + z;
      const double qdot = state[nv + i];
      const double friction =
          -e.coulomb_nm * std::tanh(qdot / e.friction_speed_rad_s) - e.viscous_nm_s_per_rad * qdot;
      rhs_out[i] = tau[i] + friction - bias[i];
      if (e.hysteresis_nm > 0) {
        dstate[z_offset + i] =
            e.hysteresis_stiffness_nm_per_rad * (phidot - std::abs(phidot) * z / e.hysteresis_nm);
      } else if (z_offset > 0) {
        dstate[z_offset + i] = 0.0;
      }
    }
    for (std::size_t j = 0; j < nm; ++j) {
      if (omega_servo > 0) {
        const double th = state[2 * nv + j];
        const double om = state[2 * nv + nm + j];
        dstate[2 * nv + j] = om;
        double acc = omega_servo * omega_servo * (reference[j] - th) - 2.0 * omega_servo * om;
        const auto hinge = static_cast<std::size_t>(hinge_of_motor[j]);
        const DriveEffects& e = drive[hinge];
        // The motor's torque limit bounds its acceleration against the joint's reaction; its
        // speed limit is a stiff (1 ms) pull back to the limit.
        if (e.motor_peak_torque_nm > 0) {
          acc = std::clamp(acc, (-e.motor_peak_torque_nm - tau[hinge]) / e.rotor_inertia_kgm2,
                           (e.motor_peak_torque_nm - tau[hinge]) / e.rotor_inertia_kgm2);
        }
        if (e.motor_max_speed_rad_s > 0) {
          constexpr double kSpeedPull = 1e3;  // 1/s
          acc = std::clamp(acc, kSpeedPull * (-e.motor_max_speed_rad_s - om),
                           kSpeedPull * (e.motor_max_speed_rad_s - om));
        }
        dstate[2 * nv + nm + j] = acc;
      } else {
        dstate[2 * nv + j] = 0.0;
        dstate[2 * nv + nm + j] = 0.0;
      }
    }
  }

  void derivative(double t, const double* state, double* dstate) noexcept {
    dynamics_stage(state);
    derivative_stage(t, state, dstate);
  }

  // Records the sensor frame at the state whose derivative was evaluated last (d holds its
  // accelerations): the MuJoCo accelerometer (specific force in the site frame) and the
  // motor angles.
  void record_frame() noexcept {
    mj_sensorAcc(m, d.get());
    head = (head + 1) % 4;
    double* f = frames.data() + head * frame_size;
    for (int a = 0; a < 3; ++a) f[a] = d->sensordata[sensor_adr + a];
    for (std::size_t j = 0; j < nm; ++j) f[3 + j] = motor_pos[j];
  }

  void fill_history() noexcept {
    for (std::size_t k = 1; k < 4; ++k) {
      std::copy_n(frames.data() + head * frame_size, frame_size,
                  frames.data() + ((head + k) % 4) * frame_size);
    }
  }

  // Nearest multiple of `step` (0: unchanged). The cast rounds faster than std::round, which
  // is a library call without SSE4.1; |value / step| stays far below 2⁶³.
  static double quantise(double value, double step) noexcept {
    if (step <= 0) return value;
    const double x = value / step;
    return static_cast<double>(static_cast<std::int64_t>(x + (x >= 0 ? 0.5 : -0.5))) * step;
  }

  // Emits the samples in (t_end − h, t_end] from the cubic through the last four frames.
  void emit_samples(double t_end) noexcept {
    const double* f0 = frames.data() + ((head + 1) % 4) * frame_size;  // t_end − 3h
    const double* f1 = frames.data() + ((head + 2) % 4) * frame_size;  // t_end − 2h
    const double* f2 = frames.data() + ((head + 3) % 4) * frame_size;  // t_end − h
    const double* f3 = frames.data() + head * frame_size;              // t_end
    while (out_count < out_time.size()) {
      const double ts = static_cast<double>(next_sample) / sample_rate;
      if (ts > t_end + 1e-12) break;
      const double x = (ts - t_end) / h;  // in (−1, 0]
      // Lagrange weights for nodes at x = −3, −2, −1, 0.
      const double w0 = -(x + 2) * (x + 1) * x / 6.0;
      const double w1 = (x + 3) * (x + 1) * x / 2.0;
      const double w2 = -(x + 3) * (x + 2) * x / 2.0;
      const double w3 = (x + 3) * (x + 2) * (x + 1) / 6.0;
      out_time[out_count] = ts;
      for (std::size_t a = 0; a < 3; ++a) {
        double v = w0 * f0[a] + w1 * f1[a] + w2 * f2[a] + w3 * f3[a];
        v += noise_std * random.normal();
        // Clip to the range, then quantise (an LSB-exact full scale).
        v = std::clamp(v, -range, range);
        out_acc[3 * out_count + a] = quantise(v, lsb);
      }
      for (std::size_t j = 0; j < nm; ++j) {
        const std::size_t k = 3 + j;
        const double v = w0 * f0[k] + w1 * f1[k] + w2 * f2[k] + w3 * f3[k];
        out_encoder[nm * out_count + j] = quantise(v, config.encoder_resolution_rad);
      }
      ++out_count;
      ++next_sample;
    }
  }

  bool state_finite() const noexcept {
    for (double v : y) {
      if (!std::isfinite(v)) return false;
    }
    return true;
  }
};

Twin::Twin(const Robot& robot, const TwinConfig& config, std::span<const double> pose)
    : impl_(std::make_unique<Impl>(robot, config)) {
  config.validate();
  const StaticState rest = robot.equilibrium(pose);  // validates the pose
  Impl& s = *impl_;
  s.m = robot.model();
  s.d.reset(mj_makeData(s.m));
  if (!s.d) throw Error("MuJoCo could not allocate the twin's workspace");
  s.nv = robot.dof();
  s.nm = robot.motor_count();
  bool hysteresis = false;
  for (const ElasticJointSpec& sp : robot.springs()) {
    s.spring_motor.push_back(sp.motor);
    s.stiffness.push_back(sp.stiffness);
    s.drive.push_back(config.drive_effects ? sp.drive : DriveEffects{});
    hysteresis = hysteresis || s.drive.back().hysteresis_nm > 0;
  }
  s.hinge_of_motor = robot.motor_dofs();
  s.limits = robot.limits();
  s.beta = robot.description().damping_beta_s;
  s.omega_servo = 2.0 * std::numbers::pi * config.servo_bandwidth_hz;
  s.sensor_adr = s.m->sensor_adr[robot.accelerometer_sensor()];

  // State: links, motors, then one hysteresis torque per hinge when any drive has one.
  s.z_offset = hysteresis ? 2 * s.nv + 2 * s.nm : 0;
  const std::size_t n = 2 * s.nv + 2 * s.nm + (hysteresis ? s.nv : 0);
  for (auto* v : {&s.y, &s.k1, &s.k2, &s.k3, &s.k4, &s.ytmp}) v->assign(n, 0.0);
  s.rigid_history.assign(4 * (s.nv * s.nv + s.nv), 0.0);
  s.chol.assign(s.nv * s.nv, 0.0);
  s.bias_ext.assign(s.nv, 0.0);
  s.rhs.assign(s.nv, 0.0);
  s.ref_from.assign(pose.begin(), pose.end());
  s.ref_to = s.ref_from;
  s.motor_pos = s.ref_from;
  s.motor_vel.assign(s.nm, 0.0);
  s.tau.assign(s.nv, 0.0);
  s.reference = s.ref_from;
  for (std::size_t i = 0; i < s.nv; ++i) s.y[i] = rest.link_rad[i];
  for (std::size_t j = 0; j < s.nm; ++j) s.y[2 * s.nv + j] = pose[j];

  // Step size: RK4 must be stable for the stiffest mode at the start pose, taking every joint
  // at its stiffest segment (the piecewise law may stiffen during the motion).
  {
    const auto nvi = static_cast<Eigen::Index>(s.nv);
    const Eigen::MatrixXd M = robot.mass_matrix(rest.link_rad);
    Eigen::MatrixXd K = robot.gravity_stiffness(rest.link_rad);
    Eigen::MatrixXd D = Eigen::MatrixXd::Zero(nvi, nvi);
    for (Eigen::Index i = 0; i < nvi; ++i) {
      const auto ii = static_cast<std::size_t>(i);
      const DriveEffects& e = s.drive[ii];
      const double k = s.stiffness[ii].max_stiffness_nm_per_rad();
      K(i, i) += k + e.hysteresis_stiffness_nm_per_rad;
      // The friction's slope at rest acts as viscous damping on the link.
      D(i, i) = s.beta * k + e.viscous_nm_s_per_rad + e.coulomb_nm / e.friction_speed_rad_s;
    }
    Eigen::MatrixXd A = Eigen::MatrixXd::Zero(2 * nvi, 2 * nvi);
    const Eigen::LDLT<Eigen::MatrixXd> Mf(M);
    A.topRightCorner(nvi, nvi).setIdentity();
    A.bottomLeftCorner(nvi, nvi) = -Mf.solve(K);
    A.bottomRightCorner(nvi, nvi) = -Mf.solve(D);
    Eigen::VectorXcd lambda = Eigen::EigenSolver<Eigen::MatrixXd>(A, false).eigenvalues();
    if (s.omega_servo > 0) {
      // The servo filter's double pole at −ω_s.
      lambda.conservativeResize(lambda.size() + 1);
      lambda[lambda.size() - 1] = -s.omega_servo;
    }
    const double h_stable = 0.7 * rk4_stable_step(lambda, config.max_step_s / 0.7);
    s.period = 1.0 / config.command_rate_hz;
    const double h_target = std::min(config.max_step_s, h_stable);
    if (!(h_target > 0)) {
      throw InvalidArgument("robot '" + robot.description().name +
                            "': no stable RK4 step found for its stiffest mode");
    }
    // Bounded before the cast: a mode stiffer than any arm's (a tiny inertia on a stiff
    // spring) would need more steps than a simulation can take.
    if (!(s.period / h_target <= 1e6)) {
      throw InvalidArgument("robot '" + robot.description().name + "': its stiffest mode needs " +
                            format_number(s.period / h_target) +
                            " RK4 steps per command period; at most 1e6 (check the stiffnesses "
                            "and inertias)");
    }
    s.substeps = static_cast<int>(std::ceil(s.period / h_target - 1e-9));
    s.h = s.period / s.substeps;
  }

  // Sensor sampling.
  const AccelerometerConfig& acc = config.accelerometer;
  s.sample_rate = acc.sample_rate_hz;
  s.noise_std = acc.noise_std_mps2();
  s.lsb = acc.resolution_mps2;
  // The largest code inside the range: ±16 g at 0.488 mg/LSB is ±32786 codes.
  s.range = s.lsb > 0 ? std::floor(acc.range_mps2 / s.lsb) * s.lsb : acc.range_mps2;
  s.random = Random(config.seed);
  const auto per_period = static_cast<std::size_t>(std::ceil(s.period * s.sample_rate)) + 2;
  s.out_time.assign(per_period, 0.0);
  s.out_acc.assign(3 * per_period, 0.0);
  s.out_encoder.assign(s.nm * per_period, 0.0);
  s.frame_size = 3 + s.nm;
  s.frames.assign(4 * s.frame_size, 0.0);

  s.derivative(0.0, s.y.data(), s.k1.data());
  s.record_frame();
  s.fill_history();  // at rest: the past was the same as now
  s.push_rigid();
}

Twin::~Twin() = default;
Twin::Twin(Twin&&) noexcept = default;
Twin& Twin::operator=(Twin&&) noexcept = default;

StepStatus Twin::step(std::span<const double> setpoint) noexcept {
  Impl& s = *impl_;
  s.out_count = 0;
  if (s.diverged) return StepStatus::diverged;
  StepStatus status = StepStatus::ok;
  bool usable = setpoint.size() == s.nm;
  for (std::size_t j = 0; usable && j < s.nm; ++j) usable = std::isfinite(setpoint[j]);
  // The new period starts where the previous reference ended.
  for (std::size_t j = 0; j < s.nm; ++j) s.ref_from[j] = s.ref_to[j];
  if (!usable) {
    status = StepStatus::rejected;
  } else {
    for (std::size_t j = 0; j < s.nm; ++j) {
      const double v = std::clamp(setpoint[j], s.limits[j].lower_rad, s.limits[j].upper_rad);
      if (v != setpoint[j]) status = StepStatus::clamped;
      s.ref_to[j] = v;
    }
  }
  const std::size_t n = s.y.size();
  const double t0 = s.period_start();
  // k1 at the period start: the link dynamics are those of the last evaluation (same state),
  // only the reference changed, so re-solving with the new spring torques suffices.
  s.derivative_stage(t0, s.y.data(), s.k1.data());
  const bool extrapolate = !s.config.rigid_terms_every_stage;
  // An inner stage: the rigid-body terms extrapolated to it, or MuJoCo's own when so
  // configured or when the extrapolated mass matrix is not positive definite.
  auto inner = [&s](double t, bool extrapolated, const double* state, double* dstate) noexcept {
    if (extrapolated) {
      s.derivative_extrapolated(t, state, dstate);
    } else {
      s.derivative(t, state, dstate);
    }
  };
  for (int sub = 0; sub < s.substeps; ++sub) {
    const double t = t0 + s.h * sub;
    const double h = s.h;
    const bool mid = extrapolate && s.extrapolate_rigid(0.5);
    for (std::size_t i = 0; i < n; ++i) s.ytmp[i] = s.y[i] + 0.5 * h * s.k1[i];
    inner(t + 0.5 * h, mid, s.ytmp.data(), s.k2.data());
    for (std::size_t i = 0; i < n; ++i) s.ytmp[i] = s.y[i] + 0.5 * h * s.k2[i];
    inner(t + 0.5 * h, mid, s.ytmp.data(), s.k3.data());
    const bool end = extrapolate && s.extrapolate_rigid(1.0);
    for (std::size_t i = 0; i < n; ++i) s.ytmp[i] = s.y[i] + h * s.k3[i];
    inner(t + h, end, s.ytmp.data(), s.k4.data());
    for (std::size_t i = 0; i < n; ++i) {
      s.y[i] += h / 6.0 * (s.k1[i] + 2.0 * s.k2[i] + 2.0 * s.k3[i] + s.k4[i]);
    }
    ++s.step_count;
    if (!s.state_finite()) {
      s.diverged = true;
      return StepStatus::diverged;
    }
    // The derivative at the new state is the next step's k1, and d then holds the new state's
    // accelerations for the sensor.
    const double t_end = t0 + s.h * (sub + 1);
    s.derivative(t_end, s.y.data(), s.k1.data());
    s.record_frame();
    s.push_rigid();
    s.emit_samples(t_end);
  }
  ++s.period_count;
  return status;
}

std::span<const double> Twin::sample_time_s() const noexcept {
  return {impl_->out_time.data(), impl_->out_count};
}
std::span<const double> Twin::sample_acc_mps2() const noexcept {
  return {impl_->out_acc.data(), 3 * impl_->out_count};
}
std::span<const double> Twin::sample_encoder_rad() const noexcept {
  return {impl_->out_encoder.data(), impl_->nm * impl_->out_count};
}
double Twin::time_s() const noexcept {
  return impl_->period_start();
}
double Twin::command_period_s() const noexcept {
  return impl_->period;
}
double Twin::step_s() const noexcept {
  return impl_->h;
}
std::size_t Twin::motor_count() const noexcept {
  return impl_->nm;
}
std::span<const double> Twin::link_position_rad() const noexcept {
  return {impl_->y.data(), impl_->nv};
}
std::span<const double> Twin::link_velocity_rad_s() const noexcept {
  return {impl_->y.data() + impl_->nv, impl_->nv};
}
std::span<const double> Twin::motor_position_rad() const noexcept {
  return {impl_->motor_pos.data(), impl_->nm};
}

double Twin::energy_j() const noexcept {
  // d holds the last evaluation, which is always at the current state (see step()).
  const Impl& s = *impl_;
  mj_mulM(s.m, s.d.get(), s.d->qfrc_smooth, s.d->qvel);
  double e = 0.5 * mju_dot(s.d->qvel, s.d->qfrc_smooth, s.m->nv);
  for (int b = 1; b < s.m->nbody; ++b) {
    e -= s.m->body_mass[b] * mju_dot3(s.m->opt.gravity, s.d->xipos + 3 * b);
  }
  for (std::size_t i = 0; i < s.nv; ++i) {
    const int j = s.spring_motor[i];
    const double ref = j >= 0 ? s.motor_pos[static_cast<std::size_t>(j)] : 0.0;
    e += s.stiffness[i].energy_j(ref - s.y[i]);
  }
  return e;
}

void Twin::set_link_state(std::span<const double> q, std::span<const double> v) {
  Impl& s = *impl_;
  if (q.size() != s.nv || v.size() != s.nv) {
    throw InvalidArgument("link state needs " + std::to_string(s.nv) + " angles and speeds, got " +
                          std::to_string(q.size()) + " and " + std::to_string(v.size()));
  }
  for (std::size_t i = 0; i < s.nv; ++i) {
    if (!std::isfinite(q[i]) || !std::isfinite(v[i])) {
      throw InvalidArgument("link state holds a non-finite value at hinge " + std::to_string(i));
    }
    s.y[i] = q[i];
    s.y[s.nv + i] = v[i];
  }
  s.derivative(s.period_start(), s.y.data(), s.k1.data());
  s.record_frame();
  s.fill_history();
  s.rigid_count = 0;  // the state jumped: no past to extrapolate from
  s.push_rigid();
}

// ---------------------------------------------------------------------------------------------

namespace {

void check_command(const Robot& robot, const JointCommand& c, std::string_view source) {
  const std::string where(source);
  const auto& names = robot.description().motors;
  if (c.position_rad.size() != robot.motor_count()) {
    std::string list;
    for (const auto& mtr : names) list += (list.empty() ? "" : ", ") + mtr.name;
    throw InvalidData(where + " has " + std::to_string(c.position_rad.size()) +
                      " joint columns, robot '" + robot.description().name + "' has " +
                      std::to_string(robot.motor_count()) + " motors (" + list + ")");
  }
  if (c.time_s.empty()) throw InvalidData(where + " has no samples");
  for (std::size_t i = 0; i < c.time_s.size(); ++i) {
    if (!std::isfinite(c.time_s[i]) || (i > 0 && !(c.time_s[i] > c.time_s[i - 1]))) {
      throw InvalidData(where + ", sample " + std::to_string(i) + ": time " +
                        format_number(c.time_s[i]) + " s must be finite and increasing");
    }
  }
  constexpr double kDeg = 180.0 / std::numbers::pi;
  for (std::size_t j = 0; j < c.position_rad.size(); ++j) {
    if (c.position_rad[j].size() != c.time_s.size()) {
      throw InvalidData(where + ": joint " + names[j].name + " has " +
                        std::to_string(c.position_rad[j].size()) + " samples, time has " +
                        std::to_string(c.time_s.size()));
    }
    const JointLimit& l = robot.limits()[j];
    for (std::size_t i = 0; i < c.time_s.size(); ++i) {
      const double q = c.position_rad[j][i];
      if (!std::isfinite(q) || q < l.lower_rad || q > l.upper_rad) {
        throw InvalidData(where + ", sample " + std::to_string(i) + ": joint " + names[j].name +
                          " = " + format_number(q) + " rad (" + format_number(q * kDeg) +
                          " deg) is outside its limits [" + format_number(l.lower_rad * kDeg) +
                          ", " + format_number(l.upper_rad * kDeg) + "] deg");
      }
    }
  }
}

// The command at time t: linear interpolation, held beyond the ends.
void sample_command(const JointCommand& c, double t, std::vector<double>& out) {
  const auto& ts = c.time_s;
  std::size_t hi = static_cast<std::size_t>(std::upper_bound(ts.begin(), ts.end(), t) - ts.begin());
  for (std::size_t j = 0; j < out.size(); ++j) {
    const auto& q = c.position_rad[j];
    if (hi == 0) {
      out[j] = q.front();
    } else if (hi == ts.size()) {
      out[j] = q.back();
    } else {
      const double a = (t - ts[hi - 1]) / (ts[hi] - ts[hi - 1]);
      out[j] = q[hi - 1] + a * (q[hi] - q[hi - 1]);
    }
  }
}

}  // namespace

JointLimits torque_feasible_limits(const Robot& robot, std::span<const double> from_rad,
                                   std::span<const double> to_rad, const JointLimits& limits,
                                   Profile profile, double torque_fraction) {
  if (!(std::isfinite(torque_fraction) && torque_fraction > 0.0 && torque_fraction <= 1.0)) {
    throw InvalidArgument("torque fraction " + format_number(torque_fraction) +
                          " must be in (0, 1]");
  }
  const auto& springs = robot.springs();
  const std::vector<int>& dofs = robot.motor_dofs();
  bool limited = false;
  for (int d : dofs)
    limited = limited || springs[static_cast<std::size_t>(d)].drive.motor_peak_torque_nm > 0;
  if (!limited) return limits;
  const JointTrajectory plan = resample(plan_move(from_rad, to_rad, limits, profile), 500.0);
  const auto nv = static_cast<Eigen::Index>(robot.dof());
  const auto n = static_cast<Eigen::Index>(plan.samples());
  Eigen::MatrixXd q = Eigen::MatrixXd::Zero(nv, n), qd = q, qdd = q;
  for (std::size_t j = 0; j < dofs.size(); ++j) {
    const auto d = static_cast<Eigen::Index>(dofs[j]);
    for (Eigen::Index i = 0; i < n; ++i) {
      const auto ii = static_cast<std::size_t>(i);
      q(d, i) = plan.positions_rad[j][ii];
      qd(d, i) = plan.velocities_rad_s[j][ii];
      qdd(d, i) = plan.accelerations_rad_s2[j][ii];
    }
  }
  const Eigen::MatrixXd full = robot.inverse_dynamics(q, qd, qdd);
  const Eigen::MatrixXd gravity =
      robot.inverse_dynamics(q, Eigen::MatrixXd::Zero(nv, n), Eigen::MatrixXd::Zero(nv, n));
  // |g + x·d| ≤ c·T for x = 1/k² ∈ (0, 1]: feasible x form [0, x*] when |g| ≤ c·T.
  double x_max = 1.0;
  for (std::size_t j = 0; j < dofs.size(); ++j) {
    const auto d = static_cast<Eigen::Index>(dofs[j]);
    const DriveEffects& e = springs[static_cast<std::size_t>(dofs[j])].drive;
    if (e.motor_peak_torque_nm <= 0) continue;
    const double cap = torque_fraction * e.motor_peak_torque_nm;
    for (Eigen::Index i = 0; i < n; ++i) {
      const double g = gravity(d, i);
      const double dyn = full(d, i) - g + e.rotor_inertia_kgm2 * qdd(d, i);
      if (std::abs(g) > cap) {
        throw InvalidData("joint " + plan.joint_names[j] + " needs " + format_number(g) +
                          " N*m against gravity alone at t = " +
                          format_number(plan.time_s[static_cast<std::size_t>(i)]) +
                          " s of the move, over " + format_number(torque_fraction) +
                          " of its motor's peak " + format_number(e.motor_peak_torque_nm) +
                          " N*m: no duration makes this move feasible");
      }
      if (dyn > 0) x_max = std::min(x_max, (cap - g) / dyn);
      if (dyn < 0) x_max = std::min(x_max, (cap + g) / -dyn);
    }
  }
  if (x_max >= 1.0) return limits;
  const double k = 1.0 / std::sqrt(x_max) * (1.0 + 1e-6);
  JointLimits slow = limits;
  for (double& v : slow.velocity_rad_s) v /= k;
  for (double& a : slow.acceleration_rad_s2) a /= k * k;
  for (double& jr : slow.jerk_rad_s3) jr /= k * k * k;
  return slow;
}

SimulationLog simulate(const Robot& robot, const TwinConfig& config, const JointCommand& command,
                       double settle_s, std::string_view source) {
  config.validate();
  if (!std::isfinite(settle_s) || settle_s < 0 || settle_s > 3600) {
    throw InvalidArgument("settle time " + format_number(settle_s) + " s must be in [0, 3600]");
  }
  check_command(robot, command, source);
  const std::size_t nm = robot.motor_count();
  std::vector<double> setpoint(nm);
  for (std::size_t j = 0; j < nm; ++j) setpoint[j] = command.position_rad[j].front();
  Twin twin(robot, config, setpoint);

  const double t0 = command.time_s.front();
  const double duration = command.time_s.back() - t0 + settle_s;
  const double period = twin.command_period_s();
  const auto periods = static_cast<std::int64_t>(std::ceil(duration / period - 1e-9));
  const auto rows_expected = static_cast<std::size_t>(static_cast<double>(periods) * period *
                                                      config.accelerometer.sample_rate_hz) +
                             2;

  SimulationLog log;
  log.time_s.reserve(rows_expected);
  log.command_rad.assign(nm, {});
  log.encoder_rad.assign(nm, {});
  for (std::size_t j = 0; j < nm; ++j) {
    log.command_rad[j].reserve(rows_expected);
    log.encoder_rad[j].reserve(rows_expected);
  }
  for (auto& a : log.acc_mps2) a.reserve(rows_expected);

  for (std::int64_t k = 0; k < periods; ++k) {
    sample_command(command, t0 + static_cast<double>(k) * period, setpoint);
    if (twin.step(setpoint) == StepStatus::diverged) {
      throw NoResult("the simulation of robot '" + robot.description().name +
                     "' diverged at t = " + format_number(twin.time_s()) + " s");
    }
    const auto times = twin.sample_time_s();
    const auto acc = twin.sample_acc_mps2();
    const auto enc = twin.sample_encoder_rad();
    for (std::size_t i = 0; i < times.size(); ++i) {
      log.time_s.push_back(t0 + times[i]);
      for (std::size_t a = 0; a < 3; ++a) log.acc_mps2[a].push_back(acc[3 * i + a]);
      for (std::size_t j = 0; j < nm; ++j) {
        log.command_rad[j].push_back(setpoint[j]);
        log.encoder_rad[j].push_back(enc[nm * i + j]);
      }
    }
  }
  const auto links = twin.link_position_rad();
  log.final_link_rad.assign(links.begin(), links.end());
  return log;
}

SimulationLog simulate(const Robot& robot, const TwinConfig& config,
                       const JointTrajectory& trajectory, double settle_s,
                       std::string_view source) {
  config.validate();
  if (trajectory.joints() != robot.motor_count()) {
    JointCommand shape;
    shape.time_s = trajectory.time_s;
    shape.position_rad = trajectory.positions_rad;
    check_command(robot, shape, source);  // throws the joint-count message
  }
  const JointTrajectory sampled = resample(trajectory, config.command_rate_hz);
  return simulate(robot, config, JointCommand{sampled.time_s, sampled.positions_rad}, settle_s,
                  source);
}

}  // namespace settle
