// libFuzzer target: the trajectory CSV reader and every trajectory writer. Any text either
// parses (and then writes as CSV that reads back to the same samples, and as ROS JSON/YAML and
// ServoJ or is refused by them with a settle::Error) or is refused with InvalidData.

#include <cstddef>
#include <cstdint>
#include <string>

#include "fuzz_support.hpp"
#include "settle/error.hpp"
#include "settle/trajectory_io.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace settle;
  const std::string text(reinterpret_cast<const char*>(data), size);
  JointTrajectory t;
  try {
    t = parse_trajectory_csv(text, "fuzz.csv");
  } catch (const InvalidData&) {
    return 0;
  }
  const std::string csv = trajectory_to_csv(t);
  const JointTrajectory back = parse_trajectory_csv(csv, "written.csv");
  fuzz::require(back.joint_names == t.joint_names, "CSV round trip keeps the joint names");
  fuzz::require(back.time_s == t.time_s, "CSV round trip keeps the times");
  fuzz::require(back.positions_rad == t.positions_rad, "CSV round trip keeps the positions");
  for (int format = 0; format < 3; ++format) {
    try {
      const std::string out = format == 0   ? trajectory_to_ros_json(t)
                              : format == 1 ? trajectory_to_ros_yaml(t)
                                            : trajectory_to_servoj(t);
      fuzz::require(!out.empty(), "a writer that succeeds writes something");
    } catch (const Error&) {
    }
  }
  return 0;
}
