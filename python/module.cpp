// The `settle` Python module: value types and the design functions of settle::core.
#include <pybind11/operators.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include "settle/design.hpp"
#include "settle/error.hpp"
#include "settle/io.hpp"
#include "settle/robustness.hpp"
#include "settle/version.hpp"

namespace py = pybind11;
using namespace settle;

PYBIND11_MODULE(settle, m) {
  m.doc() = "settle: input shaping that makes robot arms stop dead";
  m.attr("__version__") = kVersion;

  // settle::Error subclasses become Python exceptions deriving from ValueError / RuntimeError.
  static py::exception<Error> error(m, "Error", PyExc_RuntimeError);
  static py::exception<InvalidArgument> invalid_argument(m, "InvalidArgument", PyExc_ValueError);
  static py::exception<InvalidData> invalid_data(m, "InvalidData", PyExc_ValueError);
  static py::exception<NoResult> no_result(m, "NoResult", error.ptr());
  py::register_exception_translator([](std::exception_ptr p) {
    try {
      if (p) std::rethrow_exception(p);
    } catch (const InvalidArgument& e) {
      invalid_argument(e.what());
    } catch (const InvalidData& e) {
      invalid_data(e.what());
    } catch (const NoResult& e) {
      no_result(e.what());
    } catch (const Error& e) {
      error(e.what());
    }
  });

  py::class_<Mode>(m, "Mode", "A vibration mode: undamped natural frequency [Hz] and damping ratio")
      .def(py::init<>())
      .def(py::init([](double f, double z) {
             return Mode{f, z};
           }),
           py::arg("frequency_hz"), py::arg("damping_ratio") = 0.0)
      .def_readwrite("frequency_hz", &Mode::frequency_hz)
      .def_readwrite("damping_ratio", &Mode::damping_ratio)
      .def_property_readonly("omega_rad_s", &Mode::omega_rad_s)
      .def_property_readonly("damped_period_s", &Mode::damped_period_s)
      .def("validate", &Mode::validate, py::arg("what") = "mode")
      .def(py::self == py::self)
      .def("__repr__", &Mode::to_string);
  m.def("mode_from_omega", &mode_from_omega, py::arg("omega_rad_s"), py::arg("damping_ratio"));

  py::class_<Impulse>(m, "Impulse", "One impulse: delay [s] and amplitude")
      .def(py::init([](double t, double a) {
             return Impulse{t, a};
           }),
           py::arg("time_s"), py::arg("amplitude"))
      .def_readwrite("time_s", &Impulse::time_s)
      .def_readwrite("amplitude", &Impulse::amplitude)
      .def(py::self == py::self)
      .def("__repr__", &Impulse::to_string);

  py::class_<Shaper>(m, "Shaper", "An input shaper: impulses sorted by time, summing to 1")
      .def(py::init<>())
      .def_readwrite("name", &Shaper::name)
      .def_readwrite("modes", &Shaper::modes)
      .def_readwrite("impulses", &Shaper::impulses)
      .def_readwrite("sample_rate_hz", &Shaper::sample_rate_hz)
      .def_property_readonly("duration_s", &Shaper::duration_s)
      .def("is_positive", &Shaper::is_positive)
      .def("validate", &Shaper::validate)
      .def("to_json", [](const Shaper& s) { return shaper_to_json(s); })
      .def(py::self == py::self)
      .def("__repr__", &Shaper::to_string);
  m.def("make_shaper", &make_shaper, py::arg("name"), py::arg("modes"), py::arg("impulses"),
        py::arg("sample_rate_hz") = 0.0);
  m.def("shaper_from_json",
        [](const std::string& text) { return shaper_from_json(text, "<python>"); });
  m.def("residual_vibration", py::overload_cast<const Shaper&, const Mode&>(&residual_vibration),
        py::arg("shaper"), py::arg("mode"), "Percentage residual vibration V (eq. 8)");
  m.def("convolve", &convolve);

  m.def("zv", &zv, py::arg("mode"), py::arg("sample_rate_hz") = 0.0);
  m.def("zvd", &zvd, py::arg("mode"), py::arg("sample_rate_hz") = 0.0);
  m.def("zv_family", &zv_family, py::arg("mode"), py::arg("derivative_order"),
        py::arg("sample_rate_hz") = 0.0);
  m.def("mzv", &mzv, py::arg("mode"), py::arg("sample_rate_hz") = 0.0);
  m.def("ei", &ei, py::arg("mode"), py::arg("vtol") = 0.05, py::arg("sample_rate_hz") = 0.0);
  m.def("ei2", &ei2, py::arg("mode"), py::arg("vtol") = 0.05, py::arg("sample_rate_hz") = 0.0);
  m.def("ei3", &ei3, py::arg("mode"), py::arg("vtol") = 0.05, py::arg("sample_rate_hz") = 0.0);
  m.def("ei_curve_fit", &ei_curve_fit, py::arg("mode"), py::arg("vtol") = 0.05);
  m.def("discretize", &discretize, py::arg("shaper"), py::arg("mode"), py::arg("sample_rate_hz"));

  py::class_<SiBand>(m, "SiBand")
      .def(py::init([](double lo, double hi, double zlo, double zhi) {
             return SiBand{lo, hi, zlo, zhi};
           }),
           py::arg("low_hz"), py::arg("high_hz"), py::arg("damping_low") = 0.0,
           py::arg("damping_high") = 0.0)
      .def_readwrite("low_hz", &SiBand::low_hz)
      .def_readwrite("high_hz", &SiBand::high_hz)
      .def_readwrite("damping_low", &SiBand::damping_low)
      .def_readwrite("damping_high", &SiBand::damping_high);
  m.def(
      "si",
      [](std::vector<SiBand> bands, double vtol, double rate) {
        return si(SiSpec{std::move(bands), vtol, rate});
      },
      py::arg("bands"), py::arg("vtol") = 0.05, py::arg("sample_rate_hz") = 0.0,
      "Shortest shaper with V <= vtol over every band");

  m.def(
      "design",
      [](const std::string& kind, std::vector<Mode> modes, double vtol,
         std::optional<std::pair<double, double>> band_hz,
         std::optional<std::pair<double, double>> damping_range, double rate) {
        DesignRequest r;
        r.kind = parse_shaper_kind(kind);
        r.modes = std::move(modes);
        r.vtol = vtol;
        if (band_hz) r.band_hz = Range{band_hz->first, band_hz->second};
        if (damping_range) r.damping_range = Range{damping_range->first, damping_range->second};
        r.sample_rate_hz = rate;
        return design(r);
      },
      py::arg("kind"), py::arg("modes"), py::arg("vtol") = 0.05, py::arg("band_hz") = py::none(),
      py::arg("damping_range") = py::none(), py::arg("sample_rate_hz") = 0.0,
      "Design a shaper by name (zv, zvd, zvdd, zvddd, mzv, ei, ei2, ei3, si)");

  m.def(
      "sensitivity_curve",
      [](const Shaper& s, double zeta, double lo, double hi, int points) {
        const auto curve = sensitivity_curve(s, zeta, lo, hi, points);
        std::vector<std::pair<double, double>> out;
        for (const auto& p : curve) out.emplace_back(p.frequency_hz, p.residual);
        return out;
      },
      py::arg("shaper"), py::arg("damping_ratio"), py::arg("from_hz"), py::arg("to_hz"),
      py::arg("points") = 201, "List of (frequency_hz, residual)");
  m.def(
      "insensitivity_width",
      [](const Shaper& s, const Mode& mode, double vtol) {
        return insensitivity_band(s, mode, vtol).width;
      },
      py::arg("shaper"), py::arg("mode"), py::arg("vtol") = 0.05);
}
