// Quick start (README.md): the mode a fitted model predicts where a move ends, an EI shaper for
// it on the 500 Hz command grid, and the move shaped tick by tick as a control loop does.
// Build: part of the CMake project (target example_00_quickstart). Run with the model file
// `settle fit` wrote: example_00_quickstart physics.json
#include <algorithm>
#include <cstdio>
#include <vector>

#include "settle/design.hpp"
#include "settle/model_io.hpp"
#include "settle/robot.hpp"
#include "settle/streaming.hpp"
#include "settle/trajectory.hpp"

int main(int argc, char** argv) {
  if (argc != 2) {
    std::fprintf(stderr, "usage: %s MODEL.json (settle fit ... -o MODEL.json)\n", argv[0]);
    return 2;
  }
  const double rate = 500.0, payload = 8.0;
  const settle::JointPose target{0.0, 0.52, 0.52, 0.0, 0.0, 0.0};  // [rad]
  const settle::PoseModelFile file = settle::read_pose_model(argv[1]);
  const settle::ModePrediction p = file.model->predict(target, payload);
  const settle::Shaper ei = settle::ei(p.mode(), 0.05, rate);

  const settle::Robot arm = settle::load_robot("cr16", payload);
  const std::vector<double> from(6, 0.0), to(target.begin(), target.end());
  const settle::JointTrajectory move =
      settle::resample(settle::plan_move(from, to, settle::motion_limits(arm)), rate);

  settle::StreamingConfig config;  // sized before the loop: step() never allocates
  config.joints = 6;
  config.sample_rate_hz = rate;
  settle::StreamingShaper filter(config, ei, from);
  std::vector<double> in(6), out(6);
  for (std::size_t k = 0; k < move.samples() + filter.delay_samples(); ++k) {
    const std::size_t i = std::min(k, move.samples() - 1);  // hold the target after the move
    for (std::size_t j = 0; j < 6; ++j) in[j] = move.positions_rad[j][i];
    filter.step(in, out);  // one tick: send `out` to the robot
  }
  std::printf("%.3f Hz predicted, EI adds %.3f s, last setpoint q2 = %.4f rad\n", p.frequency_hz,
              ei.duration_s(), out[1]);
  return 0;
}
