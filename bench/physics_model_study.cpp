// The physics pose model against the quadratic one on the same data and the SAME held-out sets,
// against the twin's modal truth (Robot::modes of data/robots/cr16.json). docs/pose_model.md
// ("Physics model") quotes its output.
//
// Training data: the calibration grid (settle::plan_calibration_poses) at payloads 0, 8, 16 kg,
// the truth's first mode with the identification's noise (0.3 % on f, 8 % on ζ, seeded), or a
// real calibrated dataset (`settle calibrate` output) given with --dataset. The physics fit
// starts from a deliberately wrong description: joint stiffnesses ×0.7, 1.4, 0.6, 1.3, 0.8, 1.5,
// mass scale ×1.3, β ×0.7. Held-out sets (random poses and payloads, noise-free truth):
//   inside   axes 2–5 uniform in the training box, axes 1 and 6 anywhere, payload 0–16 kg;
//   beyond   axes 2–5 up to 20° beyond the box on each side (within the joint limits);
//   payload  models refitted on the 0 and 8 kg stops only, payload uniform in 8–16 kg.
//
// Usage: physics_model_study [--grid paper|coarse] [--seed S] [--held-out N] [--threads T]
//                            [--dataset CALIBRATED.csv]

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <numbers>
#include <random>
#include <string>

#include "settle/calibration.hpp"
#include "settle/io.hpp"
#include "settle/physics_model.hpp"

using namespace settle;

namespace {

constexpr double kDeg = std::numbers::pi / 180.0;

double seconds_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

RobotDescription wrong_start(const RobotDescription& truth) {
  constexpr double k[6] = {0.7, 1.4, 0.6, 1.3, 0.8, 1.5};
  RobotDescription w = truth;
  for (std::size_t j = 0; j < 6; ++j) {
    for (double& x : w.joints[j].stiffness.stiffness_nm_per_rad) x *= k[j];
  }
  w.mass_scale *= 1.3;
  w.damping_beta_s *= 0.7;
  return w;
}

CalibrationSample truth_sample(const Robot& robot, const JointPose& q, double payload) {
  const ElasticMode m = robot.modes(std::span<const double>(q.data(), q.size())).modes[0];
  CalibrationSample s;
  s.pose_rad = q;
  s.payload_kg = payload;
  s.frequency_hz = m.frequency_hz;
  s.damping_ratio = m.damping_ratio;
  return s;
}

CalibrationDataset synthetic(const RobotDescription& truth, CalibrationGrid grid,
                             std::uint64_t seed) {
  const auto poses = plan_calibration_poses(truth, grid);
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> noise;
  CalibrationDataset data;
  for (double m : {0.0, 8.0, 16.0}) {
    const Robot robot(truth, default_payload(truth, m));
    for (const auto& q : poses) {
      JointPose p{};
      std::copy(q.begin(), q.end(), p.begin());
      CalibrationSample s = truth_sample(robot, p, m);
      s.frequency_hz *= 1 + 0.003 * noise(rng);
      s.damping_ratio *= 1 + 0.08 * noise(rng);
      s.frequency_std_hz = 0.003 * s.frequency_hz;
      s.damping_std = 0.08 * s.damping_ratio;
      data.samples.push_back(s);
    }
  }
  return data;
}

// Random held-out truth: axes 2–5 in the training box widened by `beyond_deg`, payloads in
// [payload_lo, payload_hi].
CalibrationDataset held_out(const RobotDescription& truth, const TrainingRange& box,
                            double beyond_deg, double payload_lo, double payload_hi,
                            std::size_t count, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  const Robot limits(truth, default_payload(truth, 0.0));
  CalibrationDataset out;
  for (std::size_t i = 0; i < count; ++i) {
    JointPose q{};
    for (std::size_t j = 0; j < 6; ++j) {
      const JointLimit& l = limits.limits()[j];
      const InputRange& r = box.inputs[j];
      double lo = r.varied ? r.min - beyond_deg * kDeg : -std::numbers::pi;
      double hi = r.varied ? r.max + beyond_deg * kDeg : std::numbers::pi;
      lo = std::max(lo, l.lower_rad);
      hi = std::min(hi, l.upper_rad);
      q[j] = lo + (hi - lo) * u(rng);
    }
    const double m = payload_lo + (payload_hi - payload_lo) * u(rng);
    const Robot robot(truth, default_payload(truth, m));
    out.samples.push_back(truth_sample(robot, q, m));
  }
  return out;
}

struct Row {
  std::string set;
  std::string model;
  PredictionErrorSummary e;
  double fit_s = 0.0;
  double predict_ms = 0.0;
};

Row evaluate(const std::string& set, const std::string& name, const PoseModel& model,
             const CalibrationDataset& truth, double fit_s) {
  const auto t0 = std::chrono::steady_clock::now();
  Row r{set, name, evaluate_pose_model(model, truth), fit_s, 0.0};
  r.predict_ms = 1e3 * seconds_since(t0) / static_cast<double>(truth.samples.size());
  return r;
}

}  // namespace

int main(int argc, char** argv) {
  CalibrationGrid grid = CalibrationGrid::paper;
  std::uint64_t seed = 1;
  std::size_t count = 1000;
  unsigned threads = 0;
  std::string dataset_path;
  for (int i = 1; i + 1 < argc; i += 2) {
    const std::string key = argv[i];
    const std::string value = argv[i + 1];
    if (key == "--grid") {
      grid = parse_calibration_grid(value);
    } else if (key == "--seed") {
      seed = std::strtoull(value.c_str(), nullptr, 10);
    } else if (key == "--held-out") {
      count = std::strtoull(value.c_str(), nullptr, 10);
    } else if (key == "--threads") {
      threads = static_cast<unsigned>(std::strtoul(value.c_str(), nullptr, 10));
    } else if (key == "--dataset") {
      dataset_path = value;
    } else {
      std::fprintf(stderr, "unknown option %s\n", key.c_str());
      return 2;
    }
  }
  const RobotDescription truth = read_robot_description("cr16");
  const RobotDescription start = wrong_start(truth);
  const CalibrationDataset data =
      dataset_path.empty() ? synthetic(truth, grid, seed) : read_calibration_dataset(dataset_path);
  std::printf("training: %s, %zu stops (%zu identified); held-out: %zu per set, seed %llu\n",
              dataset_path.empty() ? (std::string(to_string(grid)) + " grid, synthetic").c_str()
                                   : dataset_path.c_str(),
              data.samples.size(), data.identified_count(), count,
              static_cast<unsigned long long>(seed));

  PhysicsFitOptions options;
  options.threads = threads;
  std::vector<Row> rows;
  auto fit_both = [&](const CalibrationDataset& train, const std::string& set,
                      const CalibrationDataset& test) {
    auto t0 = std::chrono::steady_clock::now();
    const PhysicsPoseModel physics = fit_physics(train, start, "", options);
    const double physics_s = seconds_since(t0);
    t0 = std::chrono::steady_clock::now();
    const QuadraticPoseModel quadratic = fit_quadratic(train);
    const double quadratic_s = seconds_since(t0);
    rows.push_back(evaluate(set, "physics", physics, test, physics_s));
    rows.push_back(evaluate(set, "quadratic", quadratic, test, quadratic_s));
    return physics;
  };

  const TrainingRange box = TrainingRange::of(data, 1e-3, 1e-2);
  const CalibrationDataset inside = held_out(truth, box, 0.0, 0.0, 16.0, count, seed + 1);
  const CalibrationDataset beyond = held_out(truth, box, 20.0, 0.0, 16.0, count, seed + 2);
  const PhysicsPoseModel full = fit_both(data, "inside", inside);
  rows.push_back(evaluate("beyond", "physics", full, beyond, rows[0].fit_s));
  rows.push_back(evaluate("beyond", "quadratic", fit_quadratic(data), beyond, rows[1].fit_s));

  CalibrationDataset light;
  for (const CalibrationSample& s : data.samples) {
    if (s.payload_kg <= 8.0 + 1e-9) light.samples.push_back(s);
  }
  const CalibrationDataset heavy = held_out(truth, box, 0.0, 8.0, 16.0, count, seed + 3);
  fit_both(light, "payload 8-16 kg (trained 0-8)", heavy);

  std::printf("\nphysics fit from the wrong start (nominal -> fitted +- relative std):\n");
  for (const PhysicsParameter& p : full.parameters) {
    std::printf("  %-24s %10.5g -> %-10.5g +- %.3f %%%s\n", p.name.c_str(), p.nominal, p.value,
                100 * p.log_std, p.identifiable ? "" : "  (unidentifiable)");
  }
  std::printf(
      "  %zu LM iterations, residual spread %.3f %% (f), %.2f %% (zeta), %zu stops "
      "matched to a higher mode\n\n",
      full.iterations, 100 * full.frequency_log_std, 100 * full.damping_log_std,
      full.higher_mode_samples);

  std::printf(
      "| held-out set | model | f median | f P95 | f max | zeta median | zeta P95 | f within "
      "2 std | extrapolated | fit s | predict ms |\n");
  std::printf("|---|---|---|---|---|---|---|---|---|---|---|\n");
  for (const Row& r : rows) {
    std::printf(
        "| %s | %s | %.3f %% | %.3f %% | %.3f %% | %.2f %% | %.2f %% | %.2f | %zu / %zu | %.2f | "
        "%.3f |\n",
        r.set.c_str(), r.model.c_str(), 100 * r.e.frequency.median, 100 * r.e.frequency.p95,
        100 * r.e.frequency.max, 100 * r.e.damping.median, 100 * r.e.damping.p95,
        r.e.frequency.within_2std, r.e.extrapolated, r.e.samples, r.fit_s, r.predict_ms);
  }
  return 0;
}
