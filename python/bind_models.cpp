// settle Python module: calibration datasets, pose models (fit, predict, files), CSV files.
#include <pybind11/stl.h>
#include <pybind11/stl/filesystem.h>

#include "bind.hpp"
#include "settle/error.hpp"
#include "settle/io.hpp"
#include "settle/model_command.hpp"
#include "settle/model_io.hpp"
#include "settle/physics_model.hpp"
#include "settle/pose_model.hpp"
#include "settle/robot.hpp"

namespace settle::python {

namespace {

JointPose joint_pose(const Array& a) {
  const auto v = to_vector(a, "pose_rad");
  if (v.size() != kPoseJointCount) {
    throw InvalidArgument("pose_rad has " + std::to_string(v.size()) +
                          " angles, a pose model takes " + std::to_string(kPoseJointCount));
  }
  JointPose p{};
  std::copy(v.begin(), v.end(), p.begin());
  return p;
}

CalibrationDataset dataset_from_arrays(const Array& pose_rad, const Array& payload_kg,
                                       const Array& frequency_hz, const Array& damping_ratio,
                                       std::optional<Array> frequency_std_hz,
                                       std::optional<Array> damping_std,
                                       std::optional<Array> quality) {
  const auto poses = array_to_rows(pose_rad, "pose_rad");
  const auto m = to_vector(payload_kg, "payload_kg");
  const auto f = to_vector(frequency_hz, "frequency_hz");
  const auto z = to_vector(damping_ratio, "damping_ratio");
  const auto fs = frequency_std_hz ? to_vector(*frequency_std_hz, "frequency_std_hz")
                                   : std::vector<double>(poses.size(), 0.0);
  const auto zs =
      damping_std ? to_vector(*damping_std, "damping_std") : std::vector<double>(poses.size(), 0.0);
  const auto q = quality ? to_vector(*quality, "quality") : std::vector<double>(poses.size(), 1.0);
  for (const auto& [name, size] : {std::pair{"payload_kg", m.size()},
                                   {"frequency_hz", f.size()},
                                   {"damping_ratio", z.size()},
                                   {"frequency_std_hz", fs.size()},
                                   {"damping_std", zs.size()},
                                   {"quality", q.size()}}) {
    if (size != poses.size()) {
      throw InvalidArgument(std::string(name) + " has " + std::to_string(size) +
                            " values, pose_rad " + std::to_string(poses.size()) + " rows");
    }
  }
  CalibrationDataset d;
  for (std::size_t i = 0; i < poses.size(); ++i) {
    if (poses[i].size() != kPoseJointCount) {
      throw InvalidArgument("pose_rad must be (samples, 6), got " +
                            std::to_string(poses[i].size()) + " columns");
    }
    CalibrationSample s;
    std::copy(poses[i].begin(), poses[i].end(), s.pose_rad.begin());
    s.payload_kg = m[i];
    s.frequency_hz = f[i];
    s.damping_ratio = z[i];
    s.frequency_std_hz = fs[i];
    s.damping_std = zs[i];
    s.quality = q[i];
    d.samples.push_back(s);
  }
  d.validate();
  return d;
}

py::tuple predictions_to_arrays(const std::vector<ModePrediction>& p) {
  std::vector<double> f, z, fs, zs;
  for (const ModePrediction& x : p) {
    f.push_back(x.frequency_hz);
    z.push_back(x.damping_ratio);
    fs.push_back(x.frequency_std_hz);
    zs.push_back(x.damping_std);
  }
  return py::make_tuple(to_array(f), to_array(z), to_array(fs), to_array(zs));
}

}  // namespace

void bind_models(py::module_& m) {
  py::class_<CalibrationSample>(m, "CalibrationSample", "One calibration stop and its mode")
      .def_property_readonly("pose_rad",
                             [](const CalibrationSample& s) { return to_array(s.pose_rad); })
      .def_readonly("payload_kg", &CalibrationSample::payload_kg)
      .def_readonly("frequency_hz", &CalibrationSample::frequency_hz)
      .def_readonly("damping_ratio", &CalibrationSample::damping_ratio)
      .def_readonly("frequency_std_hz", &CalibrationSample::frequency_std_hz)
      .def_readonly("damping_std", &CalibrationSample::damping_std)
      .def_readonly("quality", &CalibrationSample::quality)
      .def_property_readonly("identified", [](const CalibrationSample& s) {
        return s.status == SampleStatus::identified;
      });

  py::class_<CalibrationDataset>(m, "CalibrationDataset",
                                 "Calibration stops: poses, payloads and identified modes")
      .def(py::init(&dataset_from_arrays), py::arg("pose_rad"), py::arg("payload_kg"),
           py::arg("frequency_hz"), py::arg("damping_ratio"),
           py::arg("frequency_std_hz") = py::none(), py::arg("damping_std") = py::none(),
           py::arg("quality") = py::none(),
           "From arrays: pose_rad (samples, 6), the others one value per sample")
      .def_readonly("samples", &CalibrationDataset::samples)
      .def("__len__", [](const CalibrationDataset& d) { return d.samples.size(); })
      .def_property_readonly("identified_count", &CalibrationDataset::identified_count)
      .def_property_readonly("failed_count", &CalibrationDataset::failed_count)
      .def_property_readonly("pose_rad",
                             [](const CalibrationDataset& d) {
                               std::vector<double> rows;
                               for (const auto& s : d.samples) {
                                 rows.insert(rows.end(), s.pose_rad.begin(), s.pose_rad.end());
                               }
                               return to_array_2d(rows, d.samples.size(), kPoseJointCount);
                             })
      .def_property_readonly("payload_kg",
                             [](const CalibrationDataset& d) {
                               return field_array<&CalibrationSample::payload_kg>(d.samples);
                             })
      .def_property_readonly("frequency_hz",
                             [](const CalibrationDataset& d) {
                               return field_array<&CalibrationSample::frequency_hz>(d.samples);
                             })
      .def_property_readonly("damping_ratio",
                             [](const CalibrationDataset& d) {
                               return field_array<&CalibrationSample::damping_ratio>(d.samples);
                             })
      .def_property_readonly("frequency_std_hz",
                             [](const CalibrationDataset& d) {
                               return field_array<&CalibrationSample::frequency_std_hz>(d.samples);
                             })
      .def_property_readonly("damping_std", [](const CalibrationDataset& d) {
        return field_array<&CalibrationSample::damping_std>(d.samples);
      });
  m.def("read_calibration_dataset", &read_calibration_dataset, py::arg("path"),
        "A dataset CSV (settle calibrate's output)");
  m.def("parse_calibration_dataset", &parse_calibration_dataset, py::arg("text"),
        py::arg("source") = "<python>");
  m.def("format_calibration_dataset", &format_calibration_dataset, py::arg("dataset"));
  m.def(
      "write_calibration_dataset",
      [](const std::filesystem::path& path, const CalibrationDataset& d) {
        write_file_atomic(path, format_calibration_dataset(d));
      },
      py::arg("path"), py::arg("dataset"));

  py::class_<ModePrediction>(m, "ModePrediction", "A predicted mode with its uncertainty")
      .def_readonly("frequency_hz", &ModePrediction::frequency_hz)
      .def_readonly("damping_ratio", &ModePrediction::damping_ratio)
      .def_readonly("frequency_std_hz", &ModePrediction::frequency_std_hz)
      .def_readonly("damping_std", &ModePrediction::damping_std)
      .def_readonly("extrapolated", &ModePrediction::extrapolated)
      .def_readonly("clamped", &ModePrediction::clamped)
      .def("mode", &ModePrediction::mode)
      .def("to_json", [](const ModePrediction& p) { return mode_prediction_to_json(p); })
      .def("__repr__", &ModePrediction::to_string);

  py::class_<PoseModel>(m, "PoseModel", "A pose model: pose [rad] and payload [kg] to the mode")
      .def_property_readonly("kind", [](const PoseModel& p) { return std::string(p.kind()); })
      .def(
          "predict",
          [](const PoseModel& p, const Array& pose, double payload) {
            return p.predict(joint_pose(pose), payload);
          },
          py::arg("pose_rad"), py::arg("payload_kg"))
      .def(
          "predict_modes",
          [](const PoseModel& p, const Array& pose, double payload, std::size_t count) {
            const JointPose q = joint_pose(pose);
            py::gil_scoped_release release;
            return p.predict_modes(q, payload, count);
          },
          py::arg("pose_rad"), py::arg("payload_kg"), py::arg("count"))
      .def(
          "predict_many",
          [](const PoseModel& p, const Array& poses, const Array& payloads) {
            const auto rows = array_to_rows(poses, "pose_rad");
            const auto kg = to_vector(payloads, "payload_kg");
            if (kg.size() != rows.size()) {
              throw InvalidArgument("payload_kg has " + std::to_string(kg.size()) +
                                    " values, pose_rad " + std::to_string(rows.size()) + " rows");
            }
            std::vector<JointPose> q;
            for (const auto& r : rows) q.push_back(joint_pose(to_array(r)));
            std::vector<ModePrediction> out;
            {
              py::gil_scoped_release release;
              for (std::size_t i = 0; i < q.size(); ++i) out.push_back(p.predict(q[i], kg[i]));
            }
            return predictions_to_arrays(out);
          },
          py::arg("pose_rad"), py::arg("payload_kg"),
          "(frequency_hz, damping_ratio, frequency_std_hz, damping_std) arrays for (n, 6) poses "
          "and n payloads")
      .def(
          "evaluate",
          [](const PoseModel& p, const CalibrationDataset& held_out) {
            const PredictionErrorSummary s = evaluate_pose_model(p, held_out);
            return py::dict(py::arg("samples") = s.samples,
                            py::arg("extrapolated") = s.extrapolated,
                            py::arg("frequency_median_relative_error") = s.frequency.median,
                            py::arg("frequency_p95_relative_error") = s.frequency.p95,
                            py::arg("frequency_within_2std") = s.frequency.within_2std,
                            py::arg("damping_median_relative_error") = s.damping.median,
                            py::arg("damping_p95_relative_error") = s.damping.p95,
                            py::arg("damping_within_2std") = s.damping.within_2std);
          },
          py::arg("dataset"), "Relative prediction errors on a held-out dataset")
      .def("to_json", [](const PoseModel& p) { return pose_model_to_json(p, std::nullopt); })
      .def("summary_json",
           [](const PoseModel& p) { return pose_model_summary_to_json(p, std::nullopt); });
  py::class_<QuadraticPoseModel, PoseModel>(m, "QuadraticPoseModel",
                                            "The paper's quadratic model (eqs. 14-15)")
      .def_property_readonly("identifiable", [](const QuadraticPoseModel& q) {
        std::vector<std::string> names;
        for (std::size_t i = 0; i < kQuadraticTermCount; ++i) {
          if (q.identifiable[i]) names.push_back(quadratic_term_names()[i]);
        }
        return names;
      });
  py::class_<PhysicsPoseModel, PoseModel>(m, "PhysicsPoseModel",
                                          "The fitted elastic-joint model of the arm")
      .def_readonly("robot_source", &PhysicsPoseModel::robot_source)
      .def_readonly("iterations", &PhysicsPoseModel::iterations)
      .def("unidentifiable_parameters", &PhysicsPoseModel::unidentifiable_parameters);

  py::class_<PhysicsModelCommand>(m, "ModelCommand",
                                  "The model command's setpoints (settle shape --method model)")
      .def_property_readonly("command",
                             [](const PhysicsModelCommand& c) { return c.result.command; })
      .def_property_readonly("link_reference",
                             [](const PhysicsModelCommand& c) { return c.result.link_reference; })
      .def_property_readonly("delay_s",
                             [](const PhysicsModelCommand& c) { return c.result.delay_s; })
      .def_property_readonly(
          "final_pose_rad",
          [](const PhysicsModelCommand& c) { return to_array(c.result.final_pose_rad); })
      .def_property_readonly(
          "static_compensation_rad",
          [](const PhysicsModelCommand& c) { return to_array(c.result.static_compensation_rad); })
      .def_property_readonly("peaks", [](const PhysicsModelCommand& c) { return c.result.peaks; })
      .def_property_readonly(
          "command_rate_hz",
          [](const PhysicsModelCommand& c) { return c.options.controller.command_rate_hz; })
      .def_property_readonly(
          "servo_bandwidth_hz",
          [](const PhysicsModelCommand& c) { return c.options.controller.servo_bandwidth_hz; })
      .def_property_readonly("shaper",
                             [](const PhysicsModelCommand& c) { return c.options.shaper; });
  m.def(
      "model_command",
      [](const PhysicsPoseModel& model, const JointTrajectory& plan, double payload_kg,
         double command_rate_hz, std::optional<double> servo_bandwidth_hz, double smoothing_s,
         std::optional<std::string> shaper, std::optional<double> vtol) {
        PhysicsCommandOptions o;
        o.command_rate_hz = command_rate_hz;
        o.servo_bandwidth_hz = servo_bandwidth_hz;
        o.smoothing_s = smoothing_s;
        if (shaper) o.shaper = parse_shaper_kind(*shaper);
        o.vtol = vtol;
        py::gil_scoped_release release;
        return model_command(model, plan, payload_kg, o);
      },
      py::arg("model"), py::arg("plan"), py::arg("payload_kg"), py::arg("command_rate_hz") = 500.0,
      py::arg("servo_bandwidth_hz") = py::none(), py::arg("smoothing_s") = 0.01,
      py::arg("shaper") = py::none(), py::arg("vtol") = py::none(),
      "settle shape --method model: the setpoints that make the physics model's links follow "
      "the plan (6 joints) and rest at its end with payload_kg, optionally with a robust shaper "
      "(its kind) on top");

  m.def(
      "fit_quadratic",
      [](const CalibrationDataset& d, const std::string& ft, const std::string& dt, bool weighted,
         bool paper) {
        QuadraticFitOptions o = paper ? QuadraticFitOptions::paper() : QuadraticFitOptions{};
        if (!paper) {
          o.frequency_transform = parse_target_transform(ft);
          o.damping_transform = parse_target_transform(dt);
          o.weighted = weighted;
        }
        py::gil_scoped_release release;
        return fit_quadratic(d, o);
      },
      py::arg("dataset"), py::arg("frequency_transform") = "log",
      py::arg("damping_transform") = "log", py::arg("weighted") = false, py::arg("paper") = false,
      "The quadratic pose model (paper=True: the paper's plain eq. 22)");
  m.def(
      "fit_physics",
      [](const CalibrationDataset& d, const std::string& robot, unsigned threads,
         std::size_t associated_modes) {
        PhysicsFitOptions o;
        o.threads = threads;
        o.associated_modes = associated_modes;
        o.validate();
        RobotDescription nominal = read_robot_description(robot);
        py::gil_scoped_release release;
        return fit_physics(d, nominal, robot, o);
      },
      py::arg("dataset"), py::arg("robot") = "cr16", py::arg("threads") = 0,
      py::arg("associated_modes") = 2,
      "The physics model fitted from the nominal description `robot` (name or JSON path)");
  m.def(
      "fit_pose_model",
      [](const std::filesystem::path& dataset, const std::string& kind,
         const std::string& robot) -> std::unique_ptr<PoseModel> {
        const CalibrationDataset d = read_calibration_dataset(dataset);
        if (kind == "quadratic") {
          py::gil_scoped_release release;
          return std::make_unique<QuadraticPoseModel>(fit_quadratic(d));
        }
        if (kind == "physics") {
          RobotDescription nominal = read_robot_description(robot);
          py::gil_scoped_release release;
          return std::make_unique<PhysicsPoseModel>(fit_physics(d, nominal, robot));
        }
        throw InvalidArgument("model kind '" + kind + "' must be quadratic or physics");
      },
      py::arg("dataset"), py::arg("kind") = "quadratic", py::arg("robot") = "cr16",
      "settle fit: a model of `kind` fitted to a dataset CSV file with the default options");
  m.def(
      "cross_validate",
      [](const CalibrationDataset& d, const std::string& kind, std::size_t folds,
         std::uint64_t seed, const std::string& robot) {
        PoseModelFitter fitter;
        if (kind == "quadratic") {
          fitter = quadratic_fitter();
        } else if (kind == "physics") {
          fitter = physics_fitter(read_robot_description(robot), robot);
        } else {
          throw InvalidArgument("model kind '" + kind + "' must be quadratic or physics");
        }
        CrossValidationResult r;
        {
          py::gil_scoped_release release;
          r = cross_validate(d, fitter, CrossValidationOptions{folds, seed});
        }
        const PredictionErrorSummary& e = r.summary.errors;
        std::vector<std::size_t> index = r.sample_index;
        return py::dict(py::arg("folds") = r.summary.folds, py::arg("samples") = e.samples,
                        py::arg("extrapolated") = e.extrapolated,
                        py::arg("frequency_median_relative_error") = e.frequency.median,
                        py::arg("frequency_p95_relative_error") = e.frequency.p95,
                        py::arg("frequency_within_2std") = e.frequency.within_2std,
                        py::arg("damping_median_relative_error") = e.damping.median,
                        py::arg("damping_p95_relative_error") = e.damping.p95,
                        py::arg("sample_index") = index, py::arg("predictions") = r.predictions);
      },
      py::arg("dataset"), py::arg("kind") = "quadratic", py::arg("folds") = 5, py::arg("seed") = 1,
      py::arg("robot") = "cr16",
      "settle fit's k-fold cross-validation: held-out errors and each held-out prediction");
  m.def(
      "read_pose_model",
      [](const std::filesystem::path& path) { return std::move(read_pose_model(path).model); },
      py::arg("path"), "A model file (settle fit's output)");
  m.def(
      "pose_model_from_json",
      [](const std::string& text) {
        return std::move(pose_model_from_json(text, "<python>").model);
      },
      py::arg("text"));
  m.def(
      "write_pose_model",
      [](const std::filesystem::path& path, const PoseModel& model) {
        write_pose_model(path, model, std::nullopt);
      },
      py::arg("path"), py::arg("model"));

  py::class_<CsvTable>(m, "CsvTable", "A numeric CSV table")
      .def_readonly("source", &CsvTable::source)
      .def_readonly("columns", &CsvTable::columns)
      .def_property_readonly(
          "data", [](const CsvTable& t) { return columns_to_array(t.data); },
          "(rows, columns) array")
      .def_property_readonly("rows", &CsvTable::rows)
      .def(
          "column",
          [](const CsvTable& t, const std::string& name) { return to_array(t.column(name)); },
          py::arg("name"))
      .def("__getitem__",
           [](const CsvTable& t, const std::string& name) { return to_array(t.column(name)); })
      .def("__contains__", [](const CsvTable& t, const std::string& name) { return t.has(name); });
  m.def("read_csv", &read_csv, py::arg("path"));
  m.def("parse_csv", &parse_csv, py::arg("text"), py::arg("source") = "<python>");
  m.def(
      "format_csv",
      [](const std::vector<std::string>& columns, const Array& data) {
        return format_csv(columns, array_to_columns(data, "data"));
      },
      py::arg("columns"), py::arg("data"), "CSV text of a (rows, columns) array");
  m.def(
      "write_csv",
      [](const std::filesystem::path& path, const std::vector<std::string>& columns,
         const Array& data) {
        const auto cols = array_to_columns(data, "data");
        if (cols.size() != columns.size()) {
          throw InvalidArgument("data has " + std::to_string(cols.size()) + " columns, " +
                                std::to_string(columns.size()) + " names given");
        }
        write_file_atomic(path, format_csv(columns, cols));
      },
      py::arg("path"), py::arg("columns"), py::arg("data"), "Writes a (rows, columns) array");
}

}  // namespace settle::python
