// Example 6: prove it on the twin. The paper's single-joint rig swings its flexible ruler
// 0.3 rad; unshaped, the ruler rings after the stop; shaped with ZVD for the mode of its modal
// analysis, it stops. Prints the peak residual acceleration after the move.
// Build: part of the CMake project (target example_06_simulate). Run without arguments.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <vector>

#include "settle/design.hpp"
#include "settle/robot.hpp"
#include "settle/trajectory.hpp"
#include "settle/twin.hpp"

namespace {
// Largest |a - a_rest| of the x axis after `after_s` (a_rest: the last sample).
double residual_after(const settle::SimulationLog& log, double after_s) {
  const auto& a = log.acc_mps2[0];
  double peak = 0.0;
  for (std::size_t i = 0; i < log.rows(); ++i) {
    if (log.time_s[i] > after_s) peak = std::max(peak, std::abs(a[i] - a.back()));
  }
  return peak;
}
}  // namespace

int main() {
  const settle::Robot rig = settle::load_robot("rig", 0.0);
  const settle::Mode mode = rig.modes(rig.description().home_rad).modes.front().to_mode();
  const settle::JointTrajectory move = settle::plan_move(
      std::vector<double>{0.0}, std::vector<double>{0.3}, settle::motion_limits(rig, 0.5));
  settle::TwinConfig config;
  config.command_rate_hz = 500.0;
  config.accelerometer.sample_rate_hz = 1000.0;
  const settle::Shaper zvd = settle::zvd(mode, config.command_rate_hz);
  settle::ShapeOptions grid;
  grid.sample_rate_hz = config.command_rate_hz;
  const double end_s = move.end_time_s() + zvd.duration_s();
  const double unshaped = residual_after(settle::simulate(rig, config, move, 3.0), end_s);
  const double shaped = residual_after(
      settle::simulate(rig, config, settle::shape(move, zvd, grid).trajectory, 3.0), end_s);
  std::printf(
      "mode %.3f Hz; residual after the move: unshaped %.3f m/s^2, ZVD %.4f m/s^2 (%.1f %% less)\n",
      mode.frequency_hz, unshaped, shaped, 100 * (1 - shaped / unshaped));
  return shaped < 0.5 * unshaped ? 0 : 1;
}
