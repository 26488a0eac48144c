// Example 3: design shapers for the paper's single-joint rig and compare their robustness.
// Build: part of the CMake project (target example_03_design_shaper). Run without arguments.
#include <cstdio>

#include "settle/design.hpp"
#include "settle/robustness.hpp"

int main() {
  // The rig's measured mode: 17.872 rad/s (the paper's "Hz" is a slip: its eq. 33 holds only for
  // rad/s), ζ = 0.0089.
  const settle::Mode rig = settle::mode_from_omega(17.872, 0.0089);
  std::printf("%-6s %10s %12s %12s\n", "shaper", "delay [s]", "V at +10 %", "width(5 %)");
  for (const settle::Shaper& s :
       {settle::zv(rig), settle::zvd(rig), settle::ei(rig, 0.05), settle::ei2(rig, 0.05)}) {
    const settle::Mode off{rig.frequency_hz * 1.1, rig.damping_ratio};
    std::printf("%-6s %10.4f %11.2f%% %12.3f\n", s.name.c_str(), s.duration_s(),
                100 * settle::residual_vibration(s, off),
                settle::insensitivity_band(s, rig, 0.05).width);
  }
  // The same ZVD on a Dobot ServoJ-like 33 Hz command grid: still zero vibration at the mode.
  const settle::Shaper grid = settle::zvd(rig, 33.0);
  std::printf("zvd on 33 Hz grid: %zu impulses, V(f_n) = %.2e\n", grid.impulses.size(),
              settle::residual_vibration(grid, rig));
  return 0;
}
