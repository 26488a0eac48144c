// Example 2: model how the first mode varies with pose and payload, and predict it.
// The "calibration" here is the modal analysis of the cr16 description at random poses and
// payloads (on a real arm: settle calibrate, one identified stop per pose); the paper's
// quadratic model is fitted to it and predicts the mode at a pose it has not seen.
// Build: part of the CMake project (target example_02_model). Run without arguments.
#include <cmath>
#include <cstdio>
#include <numbers>
#include <random>

#include "settle/pose_model.hpp"
#include "settle/robot.hpp"

int main() {
  const double deg = std::numbers::pi / 180.0;
  std::mt19937_64 rng(2);
  std::uniform_real_distribution<double> q2(-20 * deg, 40 * deg), q3(30 * deg, 120 * deg);
  const double payloads[] = {0.0, 8.0, 16.0};
  settle::CalibrationDataset dataset;
  for (const double kg : payloads) {
    const settle::Robot robot = settle::load_robot("cr16", kg);
    for (int i = 0; i < 25; ++i) {
      settle::CalibrationSample s;
      s.pose_rad = {0.0, q2(rng), q3(rng), 0.0, 90 * deg, 0.0};
      s.payload_kg = kg;
      const settle::ElasticMode first = robot.modes(s.pose_rad).modes.front();
      s.frequency_hz = first.frequency_hz;
      s.damping_ratio = first.damping_ratio;
      dataset.samples.push_back(s);
    }
  }
  const settle::QuadraticPoseModel model = settle::fit_quadratic(dataset);
  const settle::JointPose pose{0.0, 15 * deg, 75 * deg, 0.0, 90 * deg, 0.0};
  const settle::ModePrediction p = model.predict(pose, 12.0);
  const double truth = settle::load_robot("cr16", 12.0).modes(pose).modes.front().frequency_hz;
  std::printf("predicted f = %.3f +- %.3f Hz at 12 kg, modal analysis %.3f Hz\n", p.frequency_hz,
              p.frequency_std_hz, truth);
  return std::abs(p.frequency_hz - truth) < 0.05 * truth ? 0 : 1;
}
