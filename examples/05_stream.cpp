// Example 5: shape a move in real time, one command tick at a time, at 500 Hz, and check it
// against offline shaping of the same samples.
// Build: part of the CMake project (target example_05_stream). Run without arguments.
#include <cmath>
#include <cstdio>
#include <numbers>
#include <vector>

#include "settle/design.hpp"
#include "settle/robot.hpp"
#include "settle/streaming.hpp"
#include "settle/trajectory.hpp"

int main() {
  const double deg = std::numbers::pi / 180.0, rate = 500.0;
  const std::vector<double> from(6, 0.0);
  const std::vector<double> to{45 * deg, -10 * deg, 30 * deg, 0.0, 20 * deg, 0.0};
  const settle::JointLimits limits = settle::motion_limits(settle::load_robot("cr16", 0.0));
  const settle::JointTrajectory grid = settle::resample(settle::plan_move(from, to, limits), rate);
  const settle::Shaper ei = settle::ei(settle::Mode{9.5, 0.02}, 0.05, rate);
  const settle::JointTrajectory offline = settle::shape(grid, ei).trajectory;

  settle::StreamingConfig config;  // sizes fixed before the control loop: step() never allocates
  config.joints = 6;
  config.sample_rate_hz = rate;
  settle::StreamingShaper filter(config, ei, from);
  std::vector<double> in(6), out(6);
  double worst = 0.0;
  for (std::size_t k = 0; k < offline.samples(); ++k) {
    const std::size_t i = std::min(k, grid.samples() - 1);  // hold the target after the move
    for (std::size_t j = 0; j < 6; ++j) in[j] = grid.positions_rad[j][i];
    filter.step(in, out);  // one tick: what a 500 Hz loop calls
    for (std::size_t j = 0; j < 6; ++j) {
      worst = std::max(worst, std::abs(out[j] - offline.positions_rad[j][k]));
    }
  }
  std::printf("%lld ticks, delay %zu samples, largest difference from offline %.1e rad\n",
              static_cast<long long>(filter.ticks()), filter.delay_samples(), worst);
  return worst < 1e-12 ? 0 : 1;
}
