// libFuzzer target: the robot description reader (JSON; the MJCF it names is not read: that
// is MuJoCo's parser). Any text is a description or InvalidData; a description read has the
// documented ranges.

#include <cmath>
#include <cstddef>
#include <cstdint>
#include <string>

#include "fuzz_support.hpp"
#include "settle/error.hpp"
#include "settle/robot.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace settle;
  const std::string text(reinterpret_cast<const char*>(data), size);
  try {
    const RobotDescription d = parse_robot_description(text, "/fuzz/robot.json");
    fuzz::require(d.mass_scale >= 1e-3 && d.mass_scale <= 1e3, "mass_scale range");
    fuzz::require(d.damping_beta_s >= 0 && d.damping_beta_s <= 1, "damping_beta_s range");
    fuzz::require(!d.motors.empty() && d.home_rad.size() == d.motors.size(), "motors and home");
    for (const MotorSpec& m : d.motors) {
      fuzz::require(m.max_speed_rad_s > 0 && std::isfinite(m.max_speed_rad_s), "motor speed");
    }
    for (const ElasticJointSpec& j : d.joints) {
      fuzz::require(j.stiffness.max_stiffness_nm_per_rad() > 0, "positive stiffness");
    }
  } catch (const InvalidData&) {
  }
  return 0;
}
