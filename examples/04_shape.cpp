// Example 4: plan a joint move and shape it offline for an 8 Hz mode on a 125 Hz command grid.
// The shaped command ends on the target exactly, later by the shaper's delay, and never
// faster than the planned one.
// Build: part of the CMake project (target example_04_shape). Run without arguments.
#include <cmath>
#include <cstdio>
#include <numbers>
#include <vector>

#include "settle/design.hpp"
#include "settle/robot.hpp"
#include "settle/trajectory.hpp"

int main() {
  const double deg = std::numbers::pi / 180.0;
  const std::vector<double> from(6, 0.0);
  const std::vector<double> to{60 * deg, 20 * deg, -30 * deg, 0.0, 0.0, 0.0};
  const settle::JointTrajectory move =
      settle::plan_move(from, to, settle::motion_limits(settle::load_robot("cr16", 0.0)));
  const settle::Shaper zvd = settle::zvd(settle::Mode{8.0, 0.02}, 125.0);
  settle::ShapeOptions options;
  options.sample_rate_hz = 125.0;
  const settle::ShapeResult r = settle::shape(move, zvd, options);
  const auto& q = r.trajectory.positions_rad;
  double end_error = 0.0;
  for (std::size_t j = 0; j < 6; ++j)
    end_error = std::max(end_error, std::abs(q[j].back() - to[j]));
  std::printf("move %.3f s, shaped %.3f s (+%.3f s), %zu samples at 125 Hz, end error %.1e rad\n",
              move.end_time_s(), r.trajectory.end_time_s(), zvd.duration_s(),
              r.trajectory.samples(), end_error);
  std::printf("J1 peak speed %.3f rad/s unshaped, %.3f shaped; within the peaks: %s\n",
              r.unshaped.velocity_rad_s[0], r.shaped.velocity_rad_s[0],
              r.within_unshaped_peaks ? "yes" : "no");
  return end_error < 1e-12 && r.within_unshaped_peaks ? 0 : 1;
}
