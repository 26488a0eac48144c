// settle Python module: identification of modes from accelerometer records (identify.hpp).
#include <pybind11/operators.h>
#include <pybind11/stl.h>

#include "bind.hpp"
#include "settle/error.hpp"
#include "settle/identify.hpp"
#include "settle/io.hpp"
#include "settle/tune.hpp"

namespace settle::python {

namespace {

IdentifyOptions make_options(const std::string& method, std::size_t modes,
                             std::optional<std::pair<double, double>> band_hz,
                             std::optional<double> start_s, std::optional<double> end_s,
                             double sensor_range, double quantum, double samples_per_cycle,
                             double noise_floor_ratio) {
  IdentifyOptions o;
  o.method = parse_identify_method(method);
  o.modes = modes;
  if (band_hz) o.band_hz = Range{band_hz->first, band_hz->second};
  o.start_s = start_s;
  o.end_s = end_s;
  o.sensor_range = sensor_range;
  o.quantum = quantum;
  o.samples_per_cycle = samples_per_cycle;
  o.noise_floor_ratio = noise_floor_ratio;
  o.validate();
  return o;
}

}  // namespace

void bind_identify(py::module_& m) {
  py::class_<IdentifiedMode>(m, "IdentifiedMode",
                             "One identified mode: s(t) = A exp(-zeta w_n t) cos(w_d t + phi)")
      .def_readonly("frequency_hz", &IdentifiedMode::frequency_hz)
      .def_readonly("damping_ratio", &IdentifiedMode::damping_ratio)
      .def_readonly("amplitude", &IdentifiedMode::amplitude)
      .def_readonly("phase_rad", &IdentifiedMode::phase_rad)
      .def_readonly("frequency_std_hz", &IdentifiedMode::frequency_std_hz)
      .def_readonly("damping_std", &IdentifiedMode::damping_std)
      .def_readonly("amplitude_std", &IdentifiedMode::amplitude_std)
      .def_readonly("snr_db", &IdentifiedMode::snr_db)
      .def_readonly("displacement_amplitude", &IdentifiedMode::displacement_amplitude)
      .def_readonly("dominant", &IdentifiedMode::dominant)
      .def("mode", &IdentifiedMode::mode, "The mode as a validated settle.Mode")
      .def(py::self == py::self)
      .def("__repr__", &IdentifiedMode::to_string);

  py::class_<Segment>(m, "Segment", "The fitted free-decay window")
      .def_readonly("start_s", &Segment::start_s)
      .def_readonly("end_s", &Segment::end_s)
      .def_readonly("begin", &Segment::begin)
      .def_readonly("end", &Segment::end)
      .def_property_readonly("duration_s", &Segment::duration_s)
      .def("__repr__", &Segment::to_string);

  py::class_<IdentifyResult>(m, "IdentifyResult", "What identify() found, or why nothing")
      .def_property_readonly(
          "status", [](const IdentifyResult& r) { return std::string(to_string(r.status)); })
      .def_readonly("message", &IdentifyResult::message)
      .def_property_readonly(
          "method", [](const IdentifyResult& r) { return std::string(to_string(r.method)); })
      .def_readonly("segment", &IdentifyResult::segment)
      .def_readonly("modes", &IdentifyResult::modes, "Modes sorted by frequency")
      .def_readonly("persistent", &IdentifyResult::persistent)
      .def_readonly("offset", &IdentifyResult::offset)
      .def_readonly("noise_std", &IdentifyResult::noise_std)
      .def_readonly("r_squared", &IdentifyResult::r_squared)
      .def_readonly("misfit", &IdentifyResult::misfit)
      .def_readonly("sample_rate_hz", &IdentifyResult::sample_rate_hz)
      .def_readonly("fit_sample_rate_hz", &IdentifyResult::fit_sample_rate_hz)
      .def_readonly("decimation", &IdentifyResult::decimation)
      .def_readonly("fit_samples", &IdentifyResult::fit_samples)
      .def_readonly("model_order", &IdentifyResult::model_order)
      .def_readonly("clipped_samples", &IdentifyResult::clipped_samples)
      .def_readonly("quantum", &IdentifyResult::quantum)
      .def_readonly("resampled", &IdentifyResult::resampled)
      .def_property_readonly("direction",
                             [](const IdentifyResult& r) { return to_array(r.direction); })
      .def_readonly("iterations", &IdentifyResult::iterations)
      .def_readonly("converged", &IdentifyResult::converged)
      .def_property_readonly("ok", &IdentifyResult::ok)
      .def_property_readonly(
          "dominant",
          [](const IdentifyResult& r) -> std::optional<IdentifiedMode> {
            if (const IdentifiedMode* d = r.dominant()) return *d;
            return std::nullopt;
          },
          "The mode with the largest displacement, or None")
      .def_property_readonly(
          "frequency_hz",
          [](const IdentifyResult& r) {
            return field_array<&IdentifiedMode::frequency_hz>(r.modes);
          },
          "Every mode's frequency [Hz] as an array")
      .def_property_readonly("damping_ratio",
                             [](const IdentifyResult& r) {
                               return field_array<&IdentifiedMode::damping_ratio>(r.modes);
                             })
      .def_property_readonly("frequency_std_hz",
                             [](const IdentifyResult& r) {
                               return field_array<&IdentifiedMode::frequency_std_hz>(r.modes);
                             })
      .def_property_readonly("damping_std",
                             [](const IdentifyResult& r) {
                               return field_array<&IdentifiedMode::damping_std>(r.modes);
                             })
      .def_property_readonly(
          "amplitude",
          [](const IdentifyResult& r) { return field_array<&IdentifiedMode::amplitude>(r.modes); })
      .def(
          "to_json", [](const IdentifyResult& r) { return identify_result_to_json(r); },
          "settle identify --format json's document");

  m.def(
      "identify",
      [](const Array& signal, std::optional<double> sample_rate_hz, std::optional<Array> time_s,
         const std::string& method, std::size_t modes,
         std::optional<std::pair<double, double>> band_hz, std::optional<double> start_s,
         std::optional<double> end_s, double sensor_range, double quantum, double samples_per_cycle,
         double noise_floor_ratio) {
        const IdentifyOptions options =
            make_options(method, modes, band_hz, start_s, end_s, sensor_range, quantum,
                         samples_per_cycle, noise_floor_ratio);
        if (signal.ndim() > 2) {
          throw InvalidArgument("signal must be 1-D or a 2-D array (samples, axes), got " +
                                std::to_string(signal.ndim()) + " dimensions");
        }
        if (time_s.has_value() == sample_rate_hz.has_value()) {
          throw InvalidArgument("identify takes either time_s or sample_rate_hz");
        }
        if (signal.ndim() == 2 && signal.shape(1) > 1) {
          // Several axes: projected on the direction of largest residual motion.
          const auto axes = array_to_columns(signal, "signal");
          std::vector<double> t;
          if (time_s) {
            t = to_vector(*time_s, "time_s");
          } else {
            for (std::size_t k = 0; k < axes.front().size(); ++k) {
              t.push_back(static_cast<double>(k) / *sample_rate_hz);
            }
          }
          py::gil_scoped_release release;
          return identify_principal(t, axes, options);
        }
        const auto s = signal.ndim() == 2 ? array_to_columns(signal, "signal").front()
                                          : to_vector(signal, "signal");
        if (time_s) {
          const auto t = to_vector(*time_s, "time_s");
          py::gil_scoped_release release;
          return identify(t, s, options);
        }
        py::gil_scoped_release release;
        return identify(s, *sample_rate_hz, options);
      },
      py::arg("signal"), py::arg("sample_rate_hz") = py::none(), py::arg("time_s") = py::none(),
      py::arg("method") = "auto", py::arg("modes") = 0, py::arg("band_hz") = py::none(),
      py::arg("start_s") = py::none(), py::arg("end_s") = py::none(), py::arg("sensor_range") = 0.0,
      py::arg("quantum") = 0.0, py::arg("samples_per_cycle") = 16.0,
      py::arg("noise_floor_ratio") = 1.0,
      "Identify the modes of the free decay in a record: `signal` 1-D, or (samples, axes) for "
      "several axes (projected on the principal direction); sampled at `sample_rate_hz` from "
      "t = 0 or at `time_s`. method: auto, matrix-pencil, log-decrement, two-peak, nls.");

  py::class_<WorstResidual>(m, "WorstResidual", "The largest residual over a band and where")
      .def_readonly("residual", &WorstResidual::residual)
      .def_readonly("frequency_hz", &WorstResidual::frequency_hz)
      .def_readonly("damping_ratio", &WorstResidual::damping_ratio);
  py::class_<TuneCandidate>(m, "TuneCandidate", "One shaper of a tune() comparison")
      .def_readonly("shaper", &TuneCandidate::shaper)
      .def_readonly("delay_s", &TuneCandidate::delay_s)
      .def_readonly("worst", &TuneCandidate::worst)
      .def_readonly("residual_at_mode", &TuneCandidate::residual_at_mode)
      .def_readonly("meets_vtol", &TuneCandidate::meets_vtol)
      .def_readonly("pareto", &TuneCandidate::pareto);
  py::class_<TuneResult>(m, "TuneResult", "Every shaper scored over the band; the recommendation")
      .def_readonly("mode", &TuneResult::mode)
      .def_property_readonly(
          "band_hz",
          [](const TuneResult& t) { return py::make_tuple(t.band_hz.low, t.band_hz.high); })
      .def_property_readonly(
          "damping_range",
          [](const TuneResult& t) { return py::make_tuple(t.damping.low, t.damping.high); })
      .def_readonly("candidates", &TuneResult::candidates, "By increasing delay")
      .def_readonly("recommended", &TuneResult::recommended, "Index into candidates")
      .def_property_readonly("recommendation",
                             [](const TuneResult& t) { return t.candidates[t.recommended]; })
      .def_readonly("reason", &TuneResult::reason)
      .def_readonly("skipped", &TuneResult::skipped);
  m.def(
      "tune",
      [](const Mode& mode, double frequency_std_hz, double damping_std, double margin,
         double sigma_factor, double vtol, double rate,
         std::optional<std::vector<std::string>> shapers) {
        TuneOptions o;
        o.margin = margin;
        o.sigma_factor = sigma_factor;
        o.vtol = vtol;
        o.sample_rate_hz = rate;
        if (shapers) {
          o.shapers.clear();
          for (const std::string& s : *shapers) o.shapers.push_back(parse_shaper_kind(s));
        }
        py::gil_scoped_release release;
        return tune(mode, frequency_std_hz, damping_std, o);
      },
      py::arg("mode"), py::arg("frequency_std_hz") = 0.0, py::arg("damping_std") = 0.0,
      py::arg("margin") = 0.1, py::arg("sigma_factor") = 2.0, py::arg("vtol") = 0.05,
      py::arg("sample_rate_hz") = 0.0, py::arg("shapers") = py::none(),
      "settle tune for a mode: every shaper scored by delay and worst residual over "
      "f +- max(margin f, sigma_factor std); the shortest within vtol recommended");
  m.def(
      "worst_residual",
      [](const Shaper& s, std::pair<double, double> band, std::pair<double, double> damping,
         std::size_t dampings, std::size_t points) {
        return worst_residual(s, Range{band.first, band.second},
                              Range{damping.first, damping.second}, dampings, points);
      },
      py::arg("shaper"), py::arg("band_hz"), py::arg("damping_range") = std::pair{0.0, 0.0},
      py::arg("dampings") = 5, py::arg("points") = 1001);

  py::class_<Stop>(m, "Stop", "One stop of a commanded motion")
      .def_readonly("index", &Stop::index)
      .def_readonly("time_s", &Stop::time_s)
      .def_readonly("end_index", &Stop::end_index)
      .def_readonly("end_s", &Stop::end_s)
      .def("__repr__", &Stop::to_string);
  m.def(
      "find_stops",
      [](const Array& time_s, const Array& joints_rad, double speed, double rest) {
        const auto t = to_vector(time_s, "time_s");
        const auto q = array_to_columns(joints_rad, "joints_rad");
        StopOptions o{speed, rest};
        o.validate();
        py::gil_scoped_release release;
        return find_stops(t, q, o);
      },
      py::arg("time_s"), py::arg("joints_rad"), py::arg("speed_threshold_rad_s") = 1e-4,
      py::arg("min_rest_s") = 0.2,
      "Every stop of a log: joints_rad is (samples, joints) of commanded angles [rad]");
  m.def(
      "identify_stops",
      [](const Array& time_s, const Array& signal, const Array& joints_rad,
         std::optional<std::pair<double, double>> band_hz, std::size_t modes,
         const std::string& method) {
        const auto t = to_vector(time_s, "time_s");
        const auto s = to_vector(signal, "signal");
        const auto q = array_to_columns(joints_rad, "joints_rad");
        const IdentifyOptions o =
            make_options(method, modes, band_hz, std::nullopt, std::nullopt, 0.0, 0.0, 16.0, 1.0);
        py::gil_scoped_release release;
        return identify_stops(t, s, q, o);
      },
      py::arg("time_s"), py::arg("signal"), py::arg("joints_rad"), py::arg("band_hz") = py::none(),
      py::arg("modes") = 0, py::arg("method") = "auto",
      "identify() on the free decay after every stop of a log (one result per stop)");
}

}  // namespace settle::python
