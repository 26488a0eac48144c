// Designs a shaper for the first mode of the cr16 robot description, found by the library's
// own data lookup, and prints what tests/package.sh checks:
//   data_dir <folder>
//   first_mode_hz <f> damping <zeta>
//   shaper zvd impulses <n> duration_s <T> residual_at_mode <V>
#include <cstdio>

#include "settle/design.hpp"
#include "settle/robot.hpp"
#include "settle/shaper.hpp"
#include "settle/version.hpp"

int main() {
  try {
    std::printf("settle %s\n", settle::kVersion);
    std::printf("data_dir %s\n", settle::data_dir().string().c_str());
    const settle::Robot robot = settle::load_robot("cr16", 8.0);
    const settle::ModalAnalysis modes = robot.modes(robot.description().home_rad);
    const settle::Mode first = modes.modes.front().to_mode();
    std::printf("first_mode_hz %.6f damping %.6f\n", first.frequency_hz, first.damping_ratio);
    const settle::Shaper shaper = settle::zvd(first, 250.0);
    std::printf("shaper %s impulses %zu duration_s %.6f residual_at_mode %.3e\n",
                shaper.name.c_str(), shaper.impulses.size(), shaper.duration_s(),
                settle::residual_vibration(shaper, first));
    return 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "settle_consumer: %s\n", e.what());
    return 1;
  }
}
