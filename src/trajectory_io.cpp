// Trajectory CSV and the robot exports (trajectory_io.hpp).

#include "settle/trajectory_io.hpp"

#include <cmath>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <iterator>
#include <nlohmann/json.hpp>
#include <numbers>
#include <set>
#include <sstream>

#include "settle/error.hpp"
#include "settle/io.hpp"

namespace settle {
namespace {

// The 1-based line of the `row`-th non-skipped line (0 = the header, 1 = the first data row),
// skipping what parse_csv() skips: blank lines and comment lines.
std::size_t line_of(std::string_view text, std::size_t row) {
  std::size_t line = 0, pos = 0, seen = 0;
  while (pos <= text.size()) {
    const std::size_t end = text.find('\n', pos);
    std::string_view l = text.substr(pos, end == std::string_view::npos ? end : end - pos);
    pos = end == std::string_view::npos ? text.size() + 1 : end + 1;
    ++line;
    while (!l.empty() && (l.front() == ' ' || l.front() == '\t')) l.remove_prefix(1);
    while (!l.empty() && (l.back() == ' ' || l.back() == '\t' || l.back() == '\r'))
      l.remove_suffix(1);
    if (l.empty() || l.front() == '#') continue;
    if (seen++ == row) return line;
  }
  return line;
}

struct RosTime {
  long long sec = 0;
  long long nanosec = 0;
};

// builtin_interfaces/Duration holds its seconds in an int32.
constexpr double kMaxRosSeconds = 2147483647.0;

RosTime ros_time(double seconds) {
  if (!(seconds >= 0.0 && seconds < kMaxRosSeconds)) {
    throw InvalidArgument("time from start " + format_number(seconds) +
                          " s does not fit a ROS Duration (int32 seconds, at most 2147483647 s)");
  }
  RosTime t;
  t.sec = static_cast<long long>(std::floor(seconds));
  t.nanosec = std::llround((seconds - static_cast<double>(t.sec)) * 1e9);
  if (t.nanosec >= 1'000'000'000) {
    ++t.sec;
    t.nanosec -= 1'000'000'000;
  }
  return t;
}

// A float literal every YAML reader types as a float: shortest round trip, with a decimal
// point (YAML 1.1 reads "1e-05" and "3" as a string and an integer).
std::string yaml_number(double x) {
  std::string s = format_number(x);
  const auto e = s.find_first_of("eE");
  if (s.find('.') == std::string::npos) s.insert(e == std::string::npos ? s.size() : e, ".0");
  return s;
}

// Valid UTF-8 (RFC 3629: no overlong forms, no surrogates, at most U+10FFFF)?
bool is_utf8(std::string_view s) {
  std::size_t i = 0;
  while (i < s.size()) {
    const auto c = static_cast<unsigned char>(s[i]);
    std::size_t extra = 0;
    unsigned min = 0;
    unsigned code = 0;
    if (c < 0x80) {
      ++i;
      continue;
    } else if ((c & 0xE0) == 0xC0) {
      extra = 1, min = 0x80, code = c & 0x1Fu;
    } else if ((c & 0xF0) == 0xE0) {
      extra = 2, min = 0x800, code = c & 0x0Fu;
    } else if ((c & 0xF8) == 0xF0) {
      extra = 3, min = 0x10000, code = c & 0x07u;
    } else {
      return false;
    }
    if (i + extra >= s.size()) return false;  // cut short
    for (std::size_t k = 1; k <= extra; ++k) {
      const auto d = static_cast<unsigned char>(s[i + k]);
      if ((d & 0xC0) != 0x80) return false;
      code = (code << 6) | (d & 0x3Fu);
    }
    if (code < min || code > 0x10FFFF || (code >= 0xD800 && code <= 0xDFFF)) return false;
    i += extra + 1;
  }
  return true;
}

// ROS strings are UTF-8: a joint name that is not cannot go into a JointTrajectory message.
void check_ros_names(const JointTrajectory& trajectory) {
  for (std::size_t j = 0; j < trajectory.joints(); ++j) {
    if (!is_utf8(trajectory.joint_names[j])) {
      throw InvalidArgument("the name of joint " + std::to_string(j + 1) +
                            " is not valid UTF-8, which a ROS message needs: rename the column");
    }
  }
}

std::string yaml_list(const std::vector<std::vector<double>>& m, std::size_t k) {
  std::string s = "[";
  for (std::size_t j = 0; j < m.size(); ++j) s += (j ? ", " : "") + yaml_number(m[j][k]);
  return s + "]";
}

}  // namespace

JointTrajectory parse_trajectory_csv(std::string_view text, std::string source) {
  const CsvTable table = parse_csv(text, source);
  if (table.columns.front() != "time_s") {
    throw InvalidData(source + " line " + std::to_string(line_of(text, 0)) +
                      ": the first column is '" + table.columns.front() +
                      "'; a trajectory CSV starts with time_s, then one column per joint");
  }
  if (table.columns.size() < 2) {
    throw InvalidData(source +
                      ": only a time_s column; a trajectory CSV needs at least one joint column");
  }
  std::set<std::string> names;
  for (std::size_t c = 1; c < table.columns.size(); ++c) {
    if (!names.insert(table.columns[c]).second) {
      throw InvalidData(source + ": joint column '" + table.columns[c] + "' appears twice");
    }
  }
  const std::vector<double>& t = table.data.front();
  for (std::size_t r = 1; r < t.size(); ++r) {
    if (!(t[r] > t[r - 1])) {
      throw InvalidData(source + " line " + std::to_string(line_of(text, r + 1)) + ": time_s " +
                        format_number(t[r]) + " does not come after " + format_number(t[r - 1]) +
                        " on the row before: time must increase strictly");
    }
  }
  std::vector<std::string> joints(table.columns.begin() + 1, table.columns.end());
  std::vector<std::vector<double>> positions(table.data.begin() + 1, table.data.end());
  try {
    return make_trajectory(std::move(joints), t, std::move(positions));
  } catch (const InvalidArgument& e) {
    throw InvalidData(source + ": " + e.what());
  }
}

JointTrajectory read_trajectory_csv(const std::filesystem::path& path) {
  if (path == "-") {
    const std::string text{std::istreambuf_iterator<char>(std::cin), {}};
    if (std::cin.bad()) throw IoError("cannot read standard input");
    return parse_trajectory_csv(text, "<stdin>");
  }
  return parse_trajectory_csv(read_text_file(path), path.string());
}

std::string trajectory_to_csv(const JointTrajectory& trajectory) {
  trajectory.validate();
  std::vector<std::string> columns{"time_s"};
  columns.insert(columns.end(), trajectory.joint_names.begin(), trajectory.joint_names.end());
  std::vector<std::vector<double>> data{trajectory.time_s};
  data.insert(data.end(), trajectory.positions_rad.begin(), trajectory.positions_rad.end());
  return format_csv(columns, data);
}

std::string trajectory_to_ros_json(const JointTrajectory& trajectory, int indent) {
  trajectory.validate();
  check_ros_names(trajectory);
  nlohmann::ordered_json head;
  head["header"] = {{"stamp", {{"sec", 0}, {"nanosec", 0}}}, {"frame_id", ""}};
  head["joint_names"] = trajectory.joint_names;
  std::vector<std::string> points;
  const double t0 = trajectory.start_time_s();
  for (std::size_t k = 0; k < trajectory.samples(); ++k) {
    nlohmann::ordered_json p;
    auto column = [&](const std::vector<std::vector<double>>& m) {
      auto values = nlohmann::ordered_json::array();
      for (const auto& joint : m) values.push_back(joint[k]);
      return values;
    };
    p["positions"] = column(trajectory.positions_rad);
    p["velocities"] = column(trajectory.velocities_rad_s);
    p["accelerations"] = column(trajectory.accelerations_rad_s2);
    p["effort"] = nlohmann::ordered_json::array();
    const RosTime t = ros_time(trajectory.time_s[k] - t0);
    p["time_from_start"] = {{"sec", t.sec}, {"nanosec", t.nanosec}};
    points.push_back(p.dump());
  }
  if (indent < 0) {
    std::string out = head.dump();
    out.pop_back();  // the closing brace: the points follow
    out += ",\"points\":[";
    for (std::size_t k = 0; k < points.size(); ++k) out += (k ? "," : "") + points[k];
    return out + "]}\n";
  }
  // One point per line keeps a long trajectory readable and diffable.
  std::string out = head.dump(indent);
  out.resize(out.size() - 2);  // "\n}"
  const std::string pad(static_cast<std::size_t>(indent), ' ');
  out += ",\n" + pad + "\"points\": [\n";
  for (std::size_t k = 0; k < points.size(); ++k)
    out += pad + pad + points[k] + (k + 1 < points.size() ? ",\n" : "\n");
  return out + pad + "]\n}\n";
}

namespace {

// The JointTrajectory message as block YAML, every line prefixed by `pad`.
std::string ros_yaml_message(const JointTrajectory& trajectory, const std::string& pad) {
  trajectory.validate();
  check_ros_names(trajectory);
  std::string out = pad + "header:\n" + pad + "  stamp:\n" + pad + "    sec: 0\n" + pad +
                    "    nanosec: 0\n" + pad + "  frame_id: ''\n" + pad + "joint_names: [";
  for (std::size_t j = 0; j < trajectory.joints(); ++j)
    out += (j ? ", " : "") + nlohmann::json(trajectory.joint_names[j]).dump();
  out += "]\n" + pad + "points:\n";
  const double t0 = trajectory.start_time_s();
  for (std::size_t k = 0; k < trajectory.samples(); ++k) {
    const RosTime t = ros_time(trajectory.time_s[k] - t0);
    out += pad + "  - positions: " + yaml_list(trajectory.positions_rad, k) + "\n";
    out += pad + "    velocities: " + yaml_list(trajectory.velocities_rad_s, k) + "\n";
    out += pad + "    accelerations: " + yaml_list(trajectory.accelerations_rad_s2, k) + "\n";
    out += pad + "    effort: []\n";
    out += pad + "    time_from_start:\n" + pad + "      sec: " + std::to_string(t.sec) + "\n" +
           pad + "      nanosec: " + std::to_string(t.nanosec) + "\n";
  }
  return out;
}

}  // namespace

std::string trajectory_to_ros_yaml(const JointTrajectory& trajectory) {
  return ros_yaml_message(trajectory, "");
}

std::string trajectory_to_ros_goal_yaml(const JointTrajectory& trajectory,
                                        const RosGoalOptions& options) {
  if (!(options.goal_time_tolerance_s >= 0.0) || !std::isfinite(options.goal_time_tolerance_s)) {
    throw InvalidArgument("goal time tolerance " + format_number(options.goal_time_tolerance_s) +
                          " s must be finite and >= 0");
  }
  if (!(options.goal_position_tolerance_rad >= 0.0) ||
      !std::isfinite(options.goal_position_tolerance_rad)) {
    throw InvalidArgument("goal position tolerance " +
                          format_number(options.goal_position_tolerance_rad) +
                          " rad must be finite and >= 0");
  }
  std::string out = "trajectory:\n" + ros_yaml_message(trajectory, "  ");
  out += "path_tolerance: []\n";
  if (options.goal_position_tolerance_rad > 0.0) {
    out += "goal_tolerance:\n";
    for (const std::string& name : trajectory.joint_names) {
      out += "  - name: " + nlohmann::json(name).dump() +
             "\n    position: " + yaml_number(options.goal_position_tolerance_rad) +
             "\n    velocity: 0.0\n    acceleration: 0.0\n";
    }
  } else {
    out += "goal_tolerance: []\n";
  }
  const RosTime t = ros_time(options.goal_time_tolerance_s);
  out += "goal_time_tolerance:\n  sec: " + std::to_string(t.sec) +
         "\n  nanosec: " + std::to_string(t.nanosec) + "\n";
  return out;
}

std::string trajectory_to_servoj(const JointTrajectory& trajectory) {
  trajectory.validate();
  if (trajectory.joints() != 6) {
    throw InvalidArgument("ServoJ commands the six joints of a Dobot CR arm; the trajectory has " +
                          std::to_string(trajectory.joints()));
  }
  if (trajectory.samples() < 2 || !is_uniform(trajectory)) {
    throw InvalidArgument(
        "ServoJ needs samples at a fixed command rate; the trajectory's are not uniformly "
        "spaced: resample it to a command rate (--sample-rate-hz)");
  }
  const double t = (trajectory.end_time_s() - trajectory.start_time_s()) /
                   static_cast<double>(trajectory.samples() - 1);
  if (t < 0.02 - 1e-12 || t > 3600.0) {
    throw InvalidArgument("ServoJ's t must be in [0.02, 3600] s; the samples are " +
                          format_number(t) + " s apart (" + format_number(1.0 / t) +
                          " Hz): use a command rate of at most 50 Hz (about 33 Hz is "
                          "recommended)");
  }
  std::string out;
  char buffer[64];
  for (std::size_t k = 0; k < trajectory.samples(); ++k) {
    out += "ServoJ(";
    for (std::size_t j = 0; j < 6; ++j) {
      std::snprintf(buffer, sizeof buffer, "%s%.6f", j ? "," : "",
                    trajectory.positions_rad[j][k] * 180.0 / std::numbers::pi);
      out += buffer;
    }
    std::snprintf(buffer, sizeof buffer, ",t=%.9g)\n", t);
    out += buffer;
  }
  return out;
}

}  // namespace settle
