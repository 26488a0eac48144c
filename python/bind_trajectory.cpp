// settle Python module: trajectories, planning, offline and streaming shaping, trajectory files.
#include <pybind11/stl.h>
#include <pybind11/stl/filesystem.h>

#include <algorithm>
#include <cmath>

#include "bind.hpp"
#include "settle/error.hpp"
#include "settle/io.hpp"
#include "settle/streaming.hpp"
#include "settle/trajectory.hpp"
#include "settle/trajectory_io.hpp"

namespace settle::python {

namespace {

Interpolation parse_interpolation(const std::string& name) {
  if (name == "quintic") return Interpolation::quintic;
  if (name == "cubic") return Interpolation::cubic;
  throw InvalidArgument("interpolation '" + name + "' must be quintic or cubic");
}

std::vector<std::vector<double>> optional_columns(const std::optional<Array>& a, const char* what) {
  return a ? array_to_columns(*a, what) : std::vector<std::vector<double>>{};
}

ShapeOptions shape_options(double rate, bool centre) {
  ShapeOptions o;
  o.sample_rate_hz = rate;
  o.centre_delay = centre;
  return o;
}

// The Python StreamingShaper: the C++ filter, set up from a shaper, stepping blocks of ticks.
class PyStreamingShaper {
 public:
  PyStreamingShaper(const Shaper& shaper, const Array& initial_rad,
                    std::optional<double> sample_rate_hz, std::optional<std::size_t> max_delay,
                    std::size_t max_impulses, std::size_t max_segments)
      : filter_(config(shaper, initial_rad, sample_rate_hz, max_delay, max_impulses, max_segments),
                shaper, to_vector(initial_rad, "initial_positions_rad")) {}

  // Shapes a block; `out`, when given, receives it (same shape, float64, C-contiguous,
  // writable), so a loop over blocks allocates nothing.
  py::object step(const Array& block, std::optional<py::array> out) {
    const std::size_t n = filter_.config().joints;
    const bool one = block.ndim() == 1;
    if (block.ndim() > 2 || block.ndim() == 0 ||
        block.shape(block.ndim() - 1) != static_cast<py::ssize_t>(n)) {
      throw InvalidArgument("step takes (ticks, " + std::to_string(n) + ") or (" +
                            std::to_string(n) + ",) commands [rad], got an array of " +
                            std::to_string(block.ndim()) + " dimensions with last size " +
                            std::to_string(block.ndim() ? block.shape(block.ndim() - 1) : 0));
    }
    const std::size_t ticks = one ? 1 : static_cast<std::size_t>(block.shape(0));
    py::array result;
    if (out) {
      result = *out;
      const bool fits = py::isinstance<py::array_t<double>>(result) &&
                        (result.flags() & py::array::c_style) && result.writeable() &&
                        result.ndim() == block.ndim() &&
                        std::equal(block.shape(), block.shape() + block.ndim(), result.shape());
      if (!fits) {
        throw InvalidArgument(
            "out must be a writable C-contiguous float64 array of the block's shape");
      }
    } else {
      result = one ? Array(static_cast<py::ssize_t>(n))
                   : Array({static_cast<py::ssize_t>(ticks), static_cast<py::ssize_t>(n)});
    }
    const double* in = block.data();
    double* o = static_cast<double*>(result.mutable_data());
    {
      py::gil_scoped_release release;
      for (std::size_t k = 0; k < ticks; ++k) {
        (void)filter_.step({in + k * n, n}, {o + k * n, n});
      }
    }
    return result;
  }

  StreamingShaper& filter() { return filter_; }

 private:
  static StreamingConfig config(const Shaper& shaper, const Array& initial_rad,
                                std::optional<double> rate, std::optional<std::size_t> max_delay,
                                std::size_t max_impulses, std::size_t max_segments) {
    StreamingConfig c;
    c.joints = static_cast<std::size_t>(initial_rad.size());
    c.sample_rate_hz = rate.value_or(shaper.sample_rate_hz);
    if (!(c.sample_rate_hz > 0.0)) {
      throw InvalidArgument(
          "StreamingShaper needs a command rate: design the shaper with sample_rate_hz or pass "
          "sample_rate_hz");
    }
    c.max_delay_samples = max_delay.value_or(std::max<std::size_t>(
        1000, static_cast<std::size_t>(std::ceil(shaper.duration_s() * c.sample_rate_hz)) * 4));
    c.max_impulses = max_impulses;
    c.max_segments = max_segments;
    c.validate();
    return c;
  }

  StreamingShaper filter_;
};

}  // namespace

void bind_trajectory(py::module_& m) {
  py::class_<JointTrajectory>(m, "JointTrajectory",
                              "A sampled joint trajectory; arrays are (samples, joints) [rad]")
      .def_readonly("joint_names", &JointTrajectory::joint_names)
      .def_property_readonly("time_s", [](const JointTrajectory& t) { return to_array(t.time_s); })
      .def_property_readonly(
          "positions_rad",
          [](const JointTrajectory& t) { return columns_to_array(t.positions_rad); })
      .def_property_readonly(
          "velocities_rad_s",
          [](const JointTrajectory& t) { return columns_to_array(t.velocities_rad_s); })
      .def_property_readonly(
          "accelerations_rad_s2",
          [](const JointTrajectory& t) { return columns_to_array(t.accelerations_rad_s2); })
      .def_property_readonly(
          "interpolation",
          [](const JointTrajectory& t) { return std::string(to_string(t.interpolation)); })
      .def_property_readonly("joints", &JointTrajectory::joints)
      .def_property_readonly("samples", &JointTrajectory::samples)
      .def_property_readonly("start_time_s", &JointTrajectory::start_time_s)
      .def_property_readonly("end_time_s", &JointTrajectory::end_time_s)
      .def("__eq__", [](const JointTrajectory& a, const JointTrajectory& b) { return a == b; })
      .def("__repr__", [](const JointTrajectory& t) {
        return "JointTrajectory(" + std::to_string(t.joints()) + " joints, " +
               std::to_string(t.samples()) + " samples, " + std::to_string(t.start_time_s()) +
               " .. " + std::to_string(t.end_time_s()) + " s)";
      });
  m.def(
      "make_trajectory",
      [](const Array& time_s, const Array& positions_rad, std::optional<Array> velocities,
         std::optional<Array> accelerations, std::optional<std::vector<std::string>> names,
         const std::string& interpolation) {
        auto q = array_to_columns(positions_rad, "positions_rad");
        auto n = names.value_or(default_joint_names(q.size()));
        return make_trajectory(std::move(n), to_vector(time_s, "time_s"), std::move(q),
                               optional_columns(velocities, "velocities_rad_s"),
                               optional_columns(accelerations, "accelerations_rad_s2"),
                               parse_interpolation(interpolation));
      },
      py::arg("time_s"), py::arg("positions_rad"), py::arg("velocities_rad_s") = py::none(),
      py::arg("accelerations_rad_s2") = py::none(), py::arg("joint_names") = py::none(),
      py::arg("interpolation") = "quintic",
      "A trajectory from (samples, joints) arrays; without velocities and accelerations they "
      "come from the cubic spline through the positions");
  m.def(
      "resample",
      [](const JointTrajectory& t, double rate) {
        py::gil_scoped_release release;
        return resample(t, rate);
      },
      py::arg("trajectory"), py::arg("sample_rate_hz"));
  m.def(
      "resample",
      [](const JointTrajectory& t, const Array& times) {
        const auto ts = to_vector(times, "time_s");
        py::gil_scoped_release release;
        return resample(t, std::span<const double>(ts));
      },
      py::arg("trajectory"), py::arg("time_s"));
  m.def("is_uniform", &is_uniform, py::arg("trajectory"));

  py::class_<MotionPeaks>(m, "MotionPeaks", "Peak |velocity|, |acceleration|, |jerk| per joint")
      .def_property_readonly("velocity_rad_s",
                             [](const MotionPeaks& p) { return to_array(p.velocity_rad_s); })
      .def_property_readonly("acceleration_rad_s2",
                             [](const MotionPeaks& p) { return to_array(p.acceleration_rad_s2); })
      .def_property_readonly("jerk_rad_s3",
                             [](const MotionPeaks& p) { return to_array(p.jerk_rad_s3); });
  m.def("peaks", &peaks, py::arg("trajectory"));

  py::class_<JointLimits>(m, "JointLimits", "Per-joint planning limits (arrays, one per joint)")
      .def(py::init([](const Array& v, const Array& a, const Array& j, std::optional<Array> lo,
                       std::optional<Array> hi) {
             JointLimits l;
             l.velocity_rad_s = to_vector(v, "velocity_rad_s");
             l.acceleration_rad_s2 = to_vector(a, "acceleration_rad_s2");
             l.jerk_rad_s3 = to_vector(j, "jerk_rad_s3");
             if (lo) l.position_min_rad = to_vector(*lo, "position_min_rad");
             if (hi) l.position_max_rad = to_vector(*hi, "position_max_rad");
             l.validate(l.velocity_rad_s.size());
             return l;
           }),
           py::arg("velocity_rad_s"), py::arg("acceleration_rad_s2"), py::arg("jerk_rad_s3"),
           py::arg("position_min_rad") = py::none(), py::arg("position_max_rad") = py::none())
      .def_property_readonly("velocity_rad_s",
                             [](const JointLimits& l) { return to_array(l.velocity_rad_s); })
      .def_property_readonly("acceleration_rad_s2",
                             [](const JointLimits& l) { return to_array(l.acceleration_rad_s2); })
      .def_property_readonly("jerk_rad_s3",
                             [](const JointLimits& l) { return to_array(l.jerk_rad_s3); })
      .def_property_readonly("position_min_rad",
                             [](const JointLimits& l) { return to_array(l.position_min_rad); })
      .def_property_readonly("position_max_rad",
                             [](const JointLimits& l) { return to_array(l.position_max_rad); })
      .def("__repr__", &JointLimits::to_string);

  m.def(
      "plan_move",
      [](const Array& from, const Array& to, const JointLimits& limits,
         const std::string& profile) {
        const auto a = to_vector(from, "from_rad");
        const auto b = to_vector(to, "to_rad");
        const Profile p = parse_profile(profile);
        py::gil_scoped_release release;
        return plan_move(a, b, limits, p);
      },
      py::arg("from_rad"), py::arg("to_rad"), py::arg("limits"), py::arg("profile") = "scurve",
      "A rest-to-rest move (trapezoid or scurve profile) under the limits (a robot's: "
      "Robot.motion_limits())");
  py::class_<PlannedPath>(m, "PlannedPath")
      .def_readonly("trajectory", &PlannedPath::trajectory)
      .def_property_readonly("departure_times_s",
                             [](const PlannedPath& p) { return to_array(p.departure_times_s); })
      .def_property_readonly("arrival_times_s",
                             [](const PlannedPath& p) { return to_array(p.arrival_times_s); });
  m.def(
      "plan_path",
      [](const Array& waypoints, const JointLimits& limits, const std::string& profile,
         double dwell_s, std::optional<Array> dwells_s, double start_time_s,
         std::optional<std::vector<std::string>> names) {
        PathRequest r;
        r.waypoints_rad = array_to_rows(waypoints, "waypoints_rad");
        r.limits = limits;
        r.profile = parse_profile(profile);
        r.dwell_s = dwell_s;
        if (dwells_s) r.dwells_s = to_vector(*dwells_s, "dwells_s");
        r.start_time_s = start_time_s;
        if (names) r.joint_names = *names;
        py::gil_scoped_release release;
        return plan_path(r);
      },
      py::arg("waypoints_rad"), py::arg("limits"), py::arg("profile") = "scurve",
      py::arg("dwell_s") = 0.0, py::arg("dwells_s") = py::none(), py::arg("start_time_s") = 0.0,
      py::arg("joint_names") = py::none(),
      "A path through (waypoints, joints) waypoints [rad], stopping at each");

  py::class_<ShapeResult>(m, "ShapeResult")
      .def_readonly("trajectory", &ShapeResult::trajectory)
      .def_readonly("unshaped", &ShapeResult::unshaped)
      .def_readonly("shaped", &ShapeResult::shaped)
      .def_readonly("within_unshaped_peaks", &ShapeResult::within_unshaped_peaks);
  m.def(
      "shape",
      [](const JointTrajectory& t, const Shaper& s, double rate, bool centre) {
        const ShapeOptions o = shape_options(rate, centre);
        py::gil_scoped_release release;
        return shape(t, s, o);
      },
      py::arg("trajectory"), py::arg("shaper"), py::arg("sample_rate_hz") = 0.0,
      py::arg("centre_delay") = false,
      "Offline shaping: every joint by the shaper, exact at the output times");
  m.def(
      "shape",
      [](const JointTrajectory& t, const std::vector<std::pair<double, Shaper>>& segments,
         double rate, bool centre) {
        std::vector<SegmentShaper> s;
        for (const auto& [start, shaper] : segments) s.push_back({start, shaper});
        const ShapeOptions o = shape_options(rate, centre);
        py::gil_scoped_release release;
        return shape(t, s, o);
      },
      py::arg("trajectory"), py::arg("segments"), py::arg("sample_rate_hz") = 0.0,
      py::arg("centre_delay") = false,
      "Offline shaping with one shaper per segment: segments = [(start_time_s, shaper), ...]");
  m.def(
      "shape_array",
      [](const Array& time_s, const Array& positions_rad, const Shaper& s, double rate) {
        const JointTrajectory t = make_trajectory(
            default_joint_names(array_to_columns(positions_rad, "positions_rad").size()),
            to_vector(time_s, "time_s"), array_to_columns(positions_rad, "positions_rad"));
        ShapeResult r;
        {
          py::gil_scoped_release release;
          r = shape(t, s, shape_options(rate, false));
        }
        return py::make_tuple(to_array(r.trajectory.time_s),
                              columns_to_array(r.trajectory.positions_rad));
      },
      py::arg("time_s"), py::arg("positions_rad"), py::arg("shaper"),
      py::arg("sample_rate_hz") = 0.0,
      "Arrays in, arrays out: (time_s, positions_rad) of the shaped (samples, joints) motion");

  py::class_<PyStreamingShaper>(m, "StreamingShaper",
                                "The real-time shaping filter; step() takes a block of ticks")
      .def(py::init<const Shaper&, const Array&, std::optional<double>, std::optional<std::size_t>,
                    std::size_t, std::size_t>(),
           py::arg("shaper"), py::arg("initial_positions_rad"),
           py::arg("sample_rate_hz") = py::none(), py::arg("max_delay_samples") = py::none(),
           py::arg("max_impulses") = 32, py::arg("max_segments") = 4,
           "At rest at initial_positions_rad (one per joint), at the shaper's command rate")
      .def("step", &PyStreamingShaper::step, py::arg("commands_rad"), py::arg("out") = py::none(),
           "Shapes one tick ((joints,) array) or a block ((ticks, joints) array), into `out` if "
           "given (same shape, float64, C-contiguous)")
      .def(
          "next_segment",
          [](PyStreamingShaper& s, const Shaper& shaper) {
            return s.filter().next_segment(shaper);
          },
          py::arg("shaper"), "Inputs from the next tick on use `shaper`; False: retry later")
      .def(
          "reset",
          [](PyStreamingShaper& s, const Array& q) {
            s.filter().reset(to_vector(q, "positions_rad"));
          },
          py::arg("positions_rad"))
      .def_property_readonly("joints",
                             [](PyStreamingShaper& s) { return s.filter().config().joints; })
      .def_property_readonly(
          "sample_rate_hz", [](PyStreamingShaper& s) { return s.filter().config().sample_rate_hz; })
      .def_property_readonly("ticks", [](PyStreamingShaper& s) { return s.filter().ticks(); })
      .def_property_readonly("active_segments",
                             [](PyStreamingShaper& s) { return s.filter().active_segments(); })
      .def_property_readonly("delay_samples",
                             [](PyStreamingShaper& s) { return s.filter().delay_samples(); });

  m.def("read_trajectory_csv", &read_trajectory_csv, py::arg("path"),
        "A trajectory CSV (time_s,<joint>,...; radians)");
  m.def("parse_trajectory_csv", &parse_trajectory_csv, py::arg("text"),
        py::arg("source") = "<python>");
  m.def(
      "write_trajectory_csv",
      [](const std::filesystem::path& path, const JointTrajectory& t) {
        write_file_atomic(path, trajectory_to_csv(t));
      },
      py::arg("path"), py::arg("trajectory"));
  m.def("trajectory_to_csv", &trajectory_to_csv, py::arg("trajectory"));
  m.def("trajectory_to_ros_json", &trajectory_to_ros_json, py::arg("trajectory"),
        py::arg("indent") = 2);
  m.def("trajectory_to_ros_yaml", &trajectory_to_ros_yaml, py::arg("trajectory"));
  m.def(
      "trajectory_to_ros_goal_yaml",
      [](const JointTrajectory& t, double goal_time_tolerance_s,
         double goal_position_tolerance_rad) {
        RosGoalOptions o;
        o.goal_time_tolerance_s = goal_time_tolerance_s;
        o.goal_position_tolerance_rad = goal_position_tolerance_rad;
        return trajectory_to_ros_goal_yaml(t, o);
      },
      py::arg("trajectory"), py::kw_only(),
      py::arg("goal_time_tolerance_s") = RosGoalOptions{}.goal_time_tolerance_s,
      py::arg("goal_position_tolerance_rad") = RosGoalOptions{}.goal_position_tolerance_rad,
      "A control_msgs/action/FollowJointTrajectory goal as YAML (settle shape --format "
      "ros-goal), for ros2 action send_goal");
  m.def("trajectory_to_servoj", &trajectory_to_servoj, py::arg("trajectory"));
}

}  // namespace settle::python
