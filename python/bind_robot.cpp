// settle Python module: robot descriptions and modes, the digital twin, calibration on the
// twin or from a log, and the twin's evaluation of shapers.
#include <pybind11/eigen.h>
#include <pybind11/stl.h>
#include <pybind11/stl/filesystem.h>

#include "bind.hpp"
#include "settle/calibration.hpp"
#include "settle/error.hpp"
#include "settle/evaluation.hpp"
#include "settle/io.hpp"
#include "settle/robot.hpp"
#include "settle/twin.hpp"

namespace settle::python {

namespace {

TwinConfig twin_config(double command_rate_hz, double accel_rate_hz, double servo_bandwidth_hz,
                       std::uint64_t seed, bool drive_effects, const std::string& interpolation) {
  TwinConfig c;
  c.command_rate_hz = command_rate_hz;
  c.accelerometer.sample_rate_hz = accel_rate_hz;
  c.servo_bandwidth_hz = servo_bandwidth_hz;
  c.seed = seed;
  c.drive_effects = drive_effects;
  if (interpolation == "linear") {
    c.interpolation = CommandInterpolation::linear;
  } else if (interpolation == "hold") {
    c.interpolation = CommandInterpolation::hold;
  } else {
    throw InvalidArgument("interpolation '" + interpolation + "' must be linear or hold");
  }
  c.validate();
  return c;
}

py::dict log_to_dict(const SimulationLog& log) {
  std::vector<std::vector<double>> acc(log.acc_mps2.begin(), log.acc_mps2.end());
  return py::dict(py::arg("time_s") = to_array(log.time_s),
                  py::arg("command_rad") = columns_to_array(log.command_rad),
                  py::arg("encoder_rad") = columns_to_array(log.encoder_rad),
                  py::arg("acc_mps2") = columns_to_array(acc),
                  py::arg("final_link_rad") = to_array(log.final_link_rad));
}

}  // namespace

void bind_robot(py::module_& m) {
  m.def("data_dir", &data_dir, "The folder holding robots/ (SETTLE_DATA_DIR overrides)");
  m.def("robot_names", &robot_names, "The robots in data_dir()/robots");

  py::class_<RobotDescription>(m, "RobotDescription", "A robot description (data/robots/*.json)")
      .def_readonly("name", &RobotDescription::name)
      .def_readonly("title", &RobotDescription::title)
      .def_readonly("mjcf", &RobotDescription::mjcf)
      .def_readonly("mass_scale", &RobotDescription::mass_scale)
      .def_readonly("damping_beta_s", &RobotDescription::damping_beta_s)
      .def_property_readonly("home_rad",
                             [](const RobotDescription& d) { return to_array(d.home_rad); })
      .def_property_readonly("payload_max_kg",
                             [](const RobotDescription& d) { return d.payload.max_kg; })
      .def_property_readonly("motors", [](const RobotDescription& d) { return d.motors.size(); })
      .def_readonly("notes", &RobotDescription::notes);
  m.def("read_robot_description", &read_robot_description, py::arg("name_or_path"));

  py::class_<StaticState>(m, "StaticState", "The sagged rest of the elastic arm at a pose")
      .def_property_readonly("pose_rad", [](const StaticState& s) { return to_array(s.pose_rad); })
      .def_property_readonly("link_rad", [](const StaticState& s) { return to_array(s.link_rad); })
      .def_property_readonly("deflection_rad",
                             [](const StaticState& s) { return to_array(s.deflection_rad); })
      .def_property_readonly("torque_nm",
                             [](const StaticState& s) { return to_array(s.torque_nm); });
  py::class_<ElasticMode>(m, "ElasticMode", "One mode of the linearised elastic model")
      .def_readonly("frequency_hz", &ElasticMode::frequency_hz)
      .def_readonly("damping_ratio", &ElasticMode::damping_ratio)
      .def_property_readonly("omega_rad_s", &ElasticMode::omega_rad_s)
      .def_property_readonly("tcp_direction",
                             [](const ElasticMode& e) { return to_array(e.tcp_direction); })
      .def_property_readonly("joint_shape",
                             [](const ElasticMode& e) { return to_array(e.joint_shape); })
      .def("to_mode", &ElasticMode::to_mode)
      .def("__repr__", &ElasticMode::to_string);
  py::class_<ModalAnalysis>(m, "ModalAnalysis")
      .def_readonly("rest", &ModalAnalysis::rest)
      .def_readonly("modes", &ModalAnalysis::modes, "Ascending in frequency")
      .def_property_readonly(
          "frequency_hz",
          [](const ModalAnalysis& a) { return field_array<&ElasticMode::frequency_hz>(a.modes); })
      .def_property_readonly("damping_ratio", [](const ModalAnalysis& a) {
        return field_array<&ElasticMode::damping_ratio>(a.modes);
      });

  py::class_<Robot>(m, "Robot", "A loaded robot with its payload (MuJoCo)")
      .def(py::init(&load_robot), py::arg("name_or_path"), py::arg("payload_kg") = 0.0,
           "load_robot(): a description by name (data_dir()) or path, default payload shape")
      .def_property_readonly("description", &Robot::description)
      .def_property_readonly("payload_kg", [](const Robot& r) { return r.payload().mass_kg; })
      .def_property_readonly("motor_count", &Robot::motor_count)
      .def_property_readonly("dof", &Robot::dof)
      .def(
          "modes",
          [](const Robot& r, std::optional<Array> pose) {
            const auto q = pose ? to_vector(*pose, "pose_rad") : r.description().home_rad;
            r.check_pose(q, "pose_rad");
            py::gil_scoped_release release;
            return r.modes(q);
          },
          py::arg("pose_rad") = py::none(),
          "Modal analysis at the rest reached when pose_rad is commanded (default: home)")
      .def(
          "equilibrium",
          [](const Robot& r, const Array& pose) {
            return r.equilibrium(to_vector(pose, "pose_rad"));
          },
          py::arg("pose_rad"))
      .def(
          "flange_position_m",
          [](const Robot& r, const Array& pose) {
            return to_array(r.flange_pose(to_vector(pose, "pose_rad")).position_m);
          },
          py::arg("pose_rad"), "TCP position [m] of the rigid arm at a commanded pose")
      .def(
          "mass_matrix",
          [](const Robot& r, const Array& link) {
            return r.mass_matrix(to_vector(link, "link_rad"));
          },
          py::arg("link_rad"), "M(q) [kg m^2], dof x dof")
      .def(
          "motion_limits",
          [](const Robot& r, double fraction) { return motion_limits(r, fraction); },
          py::arg("speed_fraction") = 1.0, "Planning limits from the motors' speeds");
  m.def("load_robot", &load_robot, py::arg("name_or_path"), py::arg("payload_kg") = 0.0);

  m.def(
      "simulate",
      [](const Robot& robot, const JointTrajectory& trajectory, double settle_s,
         double command_rate_hz, double accel_rate_hz, double servo_bandwidth_hz,
         std::uint64_t seed, bool drive_effects, const std::string& interpolation) {
        const TwinConfig c = twin_config(command_rate_hz, accel_rate_hz, servo_bandwidth_hz, seed,
                                         drive_effects, interpolation);
        SimulationLog log;
        {
          py::gil_scoped_release release;
          log = simulate(robot, c, trajectory, settle_s);
        }
        return log_to_dict(log);
      },
      py::arg("robot"), py::arg("trajectory"), py::arg("settle_s") = 1.0,
      py::arg("command_rate_hz") = 500.0, py::arg("accel_rate_hz") = 26667.0,
      py::arg("servo_bandwidth_hz") = 40.0, py::arg("seed") = 1, py::arg("drive_effects") = true,
      py::arg("interpolation") = "linear",
      "Runs the twin over a trajectory and settle_s after it: a dict of arrays, time_s (rows,), "
      "command_rad and encoder_rad (rows, motors), acc_mps2 (rows, 3) in the sensor frame, "
      "final_link_rad (dof,)");

  m.def(
      "calibrate_on_twin",
      [](const std::string& robot, const std::vector<double>& payloads_kg, const std::string& grid,
         std::uint64_t seed, unsigned threads, double settle_s) {
        CalibrationOptions o;
        o.grid = parse_calibration_grid(grid);
        o.payloads_kg = payloads_kg;
        o.seed = seed;
        o.threads = threads;
        o.settle_s = settle_s;
        o.validate();
        const RobotDescription d = read_robot_description(robot);
        py::gil_scoped_release release;
        return calibrate_on_twin(d, o);
      },
      py::arg("robot") = "cr16", py::arg("payloads_kg") = std::vector<double>{0.0, 8.0, 16.0},
      py::arg("grid") = "coarse", py::arg("seed") = 1, py::arg("threads") = 0,
      py::arg("settle_s") = 1.5, "settle calibrate on the twin: the dataset of every stop");
  m.def(
      "calibrate_from_log",
      [](const CsvTable& log, double payload_kg) {
        py::gil_scoped_release release;
        return calibrate_from_log(log, payload_kg);
      },
      py::arg("log"), py::arg("payload_kg"),
      "settle calibrate --log: the dataset of a recorded log (read_csv())");

  py::class_<MoveMetrics>(m, "MoveMetrics", "What one run of a move on the twin measured")
      .def_readonly("shaper", &MoveMetrics::shaper)
      .def_readonly("peak_residual_mps2", &MoveMetrics::peak_residual_mps2)
      .def_readonly("settle_time_s", &MoveMetrics::settle_time_s)
      .def_readonly("settled", &MoveMetrics::settled)
      .def_readonly("delay_s", &MoveMetrics::delay_s)
      .def_readonly("move_time_s", &MoveMetrics::move_time_s)
      .def_readonly("flange_error_m", &MoveMetrics::flange_error_m)
      .def_property_readonly("trace_time_s",
                             [](const MoveMetrics& x) { return to_array(x.trace_time_s); })
      .def_property_readonly("trace_mps2",
                             [](const MoveMetrics& x) { return to_array(x.trace_mps2); });
  m.def(
      "compare_shapers",
      [](const Robot& robot, const Array& from, const Array& to, const std::vector<Shaper>& shapers,
         double command_rate_hz, std::uint64_t seed) {
        MoveSpec move{to_vector(from, "from_rad"), to_vector(to, "to_rad"),
                      robot.payload().mass_kg};
        MoveOptions o;
        o.command_rate_hz = command_rate_hz;
        o.seed = seed;
        o.validate();
        py::gil_scoped_release release;
        return compare_shapers(robot, move, shapers, o);
      },
      py::arg("robot"), py::arg("from_rad"), py::arg("to_rad"), py::arg("shapers"),
      py::arg("command_rate_hz") = 500.0, py::arg("seed") = 1,
      "One move on the twin unshaped, then with each shaper: the unshaped run first");
  m.def(
      "evaluate",
      [](const std::string& robot, const PoseModel& model, std::size_t poses, std::uint64_t seed,
         std::size_t modes, double command_rate_hz, std::size_t threads) {
        EvaluationOptions o;
        o.poses = poses;
        o.seed = seed;
        o.modes = modes;
        o.move.command_rate_hz = command_rate_hz;
        o.threads = threads;
        o.validate();
        EvaluationResult r;
        {
          py::gil_scoped_release release;
          r = evaluate(robot, model, o);
        }
        py::list summary;
        for (const ShaperSummary& s : r.summary) {
          summary.append(py::dict(
              py::arg("shaper") = s.shaper, py::arg("median_reduction") = s.median_reduction,
              py::arg("p10_reduction") = s.p10_reduction,
              py::arg("median_delay_s") = s.median_delay_s,
              py::arg("median_settle_s") = s.median_settle_s, py::arg("unsettled") = s.unsettled,
              py::arg("median_flange_error_m") = s.median_flange_error_m));
        }
        return py::dict(py::arg("summary") = summary,
                        py::arg("median_frequency_error") = r.median_frequency_error,
                        py::arg("cases") = r.cases.size());
      },
      py::arg("robot"), py::arg("model"), py::arg("poses") = 30, py::arg("seed") = 1,
      py::arg("modes") = 2, py::arg("command_rate_hz") = 500.0, py::arg("threads") = 0,
      "settle evaluate: random moves on the twin, every shaper and model command; the summary");
}

}  // namespace settle::python
