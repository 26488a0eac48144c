// The `settle` Python module (the extension settle._settle, re-exported by the settle package):
// a thin pybind11 client over the library, numpy arrays in and out. This file: the module, the
// errors, the array conversions, modes, shapers and their design; bind_*.cpp the rest.
#include <pybind11/operators.h>
#include <pybind11/stl.h>
#include <pybind11/stl/filesystem.h>

#include <algorithm>
#include <utility>

#include "bind.hpp"
#include "settle/design.hpp"
#include "settle/error.hpp"
#include "settle/io.hpp"
#include "settle/robustness.hpp"
#include "settle/version.hpp"

namespace settle::python {

std::vector<double> to_vector(const Array& a, const char* what) {
  if (a.ndim() > 1) {
    throw InvalidArgument(std::string(what) + " must be a 1-D array, got " +
                          std::to_string(a.ndim()) + " dimensions");
  }
  return {a.data(), a.data() + a.size()};
}

Array to_array(std::span<const double> values) {
  Array out(static_cast<py::ssize_t>(values.size()));
  std::copy(values.begin(), values.end(), out.mutable_data());
  return out;
}

Array to_array_2d(std::span<const double> row_major, std::size_t rows, std::size_t columns) {
  Array out({static_cast<py::ssize_t>(rows), static_cast<py::ssize_t>(columns)});
  std::copy(row_major.begin(), row_major.end(), out.mutable_data());
  return out;
}

Array columns_to_array(const std::vector<std::vector<double>>& columns) {
  const std::size_t n = columns.size();
  const std::size_t rows = n == 0 ? 0 : columns.front().size();
  Array out({static_cast<py::ssize_t>(rows), static_cast<py::ssize_t>(n)});
  double* p = out.mutable_data();
  for (std::size_t r = 0; r < rows; ++r) {
    for (std::size_t c = 0; c < n; ++c) *p++ = columns[c][r];
  }
  return out;
}

namespace {
std::pair<std::size_t, std::size_t> shape_2d(const Array& a, const char* what) {
  if (a.ndim() == 1) return {static_cast<std::size_t>(a.shape(0)), 1};
  if (a.ndim() != 2) {
    throw InvalidArgument(std::string(what) + " must be a 2-D array (one row per sample), got " +
                          std::to_string(a.ndim()) + " dimensions");
  }
  return {static_cast<std::size_t>(a.shape(0)), static_cast<std::size_t>(a.shape(1))};
}
}  // namespace

std::vector<std::vector<double>> array_to_columns(const Array& a, const char* what) {
  const auto [rows, n] = shape_2d(a, what);
  std::vector<std::vector<double>> out(n, std::vector<double>(rows));
  const double* p = a.data();
  for (std::size_t r = 0; r < rows; ++r) {
    for (std::size_t c = 0; c < n; ++c) out[c][r] = *p++;
  }
  return out;
}

std::vector<std::vector<double>> array_to_rows(const Array& a, const char* what) {
  const auto [rows, n] = shape_2d(a, what);
  std::vector<std::vector<double>> out(rows);
  for (std::size_t r = 0; r < rows; ++r) out[r].assign(a.data() + r * n, a.data() + (r + 1) * n);
  return out;
}

namespace {

Mode checked_mode(double frequency_hz, double damping_ratio) {
  const Mode mode{frequency_hz, damping_ratio};
  mode.validate("mode");
  return mode;
}

}  // namespace

void bind_core(py::module_& m) {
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

  // V at every frequency [Hz] of `f` and damping of `z` (one of them may be a scalar): an
  // array of the larger one's shape, or a float for two scalars.
  const auto residual_of = [](const Shaper& s, const Array& f, const Array& z) -> py::object {
    if (f.size() != 1 && z.size() != 1 && f.size() != z.size()) {
      throw InvalidArgument("frequency_hz has " + std::to_string(f.size()) +
                            " values and damping_ratio " + std::to_string(z.size()) +
                            ": give one value or as many");
    }
    const Array& shape_of = f.size() >= z.size() ? f : z;
    const py::ssize_t n = shape_of.size();
    Array out(std::vector<py::ssize_t>(shape_of.shape(), shape_of.shape() + shape_of.ndim()));
    for (py::ssize_t i = 0; i < n; ++i) {
      const double fi = f.data()[f.size() == 1 ? 0 : i];
      const double zi = z.data()[z.size() == 1 ? 0 : i];
      out.mutable_data()[i] = residual_vibration(s, checked_mode(fi, zi));
    }
    if (f.ndim() == 0 && z.ndim() == 0) return py::float_(out.data()[0]);
    return out;
  };
  py::class_<Shaper>(m, "Shaper", "An input shaper: impulses sorted by time, summing to 1")
      .def(py::init<>())
      .def_readwrite("name", &Shaper::name)
      .def_readwrite("modes", &Shaper::modes)
      .def_readwrite("impulses", &Shaper::impulses)
      .def_readwrite("sample_rate_hz", &Shaper::sample_rate_hz)
      .def_property_readonly(
          "times_s",
          [](const Shaper& s) {
            std::vector<double> t;
            for (const Impulse& i : s.impulses) t.push_back(i.time_s);
            return to_array(t);
          },
          "Impulse times [s] as an array")
      .def_property_readonly(
          "amplitudes",
          [](const Shaper& s) {
            std::vector<double> a;
            for (const Impulse& i : s.impulses) a.push_back(i.amplitude);
            return to_array(a);
          },
          "Impulse amplitudes as an array")
      .def_property_readonly("duration_s", &Shaper::duration_s)
      .def("is_positive", &Shaper::is_positive)
      .def("validate", &Shaper::validate)
      .def(
          "residual",
          [residual_of](const Shaper& s, const Array& f, std::optional<Array> z) {
            const double design_z = s.modes.empty() ? 0.0 : s.modes.front().damping_ratio;
            return residual_of(s, f, z ? *z : Array(py::float_(design_z)));
          },
          py::arg("frequency_hz"), py::arg("damping_ratio") = py::none(),
          "Residual vibration V at each frequency [Hz] (an array or a float), at the damping "
          "ratio(s) given or the first design mode's")
      .def("to_json", [](const Shaper& s) { return shaper_to_json(s); })
      .def(py::self == py::self)
      .def("__repr__", &Shaper::to_string);
  m.def("make_shaper", &make_shaper, py::arg("name"), py::arg("modes"), py::arg("impulses"),
        py::arg("sample_rate_hz") = 0.0);
  m.def(
      "make_shaper",
      [](std::string name, std::vector<Mode> modes, const Array& times_s, const Array& amplitudes,
         double rate) {
        const auto t = to_vector(times_s, "times_s");
        const auto a = to_vector(amplitudes, "amplitudes");
        if (t.size() != a.size()) {
          throw InvalidArgument("times_s has " + std::to_string(t.size()) + " values, amplitudes " +
                                std::to_string(a.size()));
        }
        std::vector<Impulse> impulses;
        for (std::size_t i = 0; i < t.size(); ++i) impulses.push_back({t[i], a[i]});
        return make_shaper(std::move(name), std::move(modes), std::move(impulses), rate);
      },
      py::arg("name"), py::arg("modes"), py::arg("times_s"), py::arg("amplitudes"),
      py::arg("sample_rate_hz") = 0.0, "A shaper from arrays of impulse times [s] and amplitudes");
  m.def("shaper_from_json",
        [](const std::string& text) { return shaper_from_json(text, "<python>"); });
  m.def("residual_vibration", py::overload_cast<const Shaper&, const Mode&>(&residual_vibration),
        py::arg("shaper"), py::arg("mode"), "Percentage residual vibration V (eq. 8)");
  m.def("residual_vibration", residual_of, py::arg("shaper"), py::arg("frequency_hz"),
        py::arg("damping_ratio") = 0.0,
        "V at each frequency [Hz] and damping ratio (numpy arrays broadcast)");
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
      .def_readwrite("damping_high", &SiBand::damping_high)
      .def("__repr__", &SiBand::to_string);
  m.def(
      "si",
      [](std::vector<SiBand> bands, double vtol, double rate) {
        SiSpec spec{std::move(bands), vtol, rate};
        py::gil_scoped_release release;
        return si(spec);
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
        py::gil_scoped_release release;
        return design(r);
      },
      py::arg("kind"), py::arg("modes"), py::arg("vtol") = 0.05, py::arg("band_hz") = py::none(),
      py::arg("damping_range") = py::none(), py::arg("sample_rate_hz") = 0.0,
      "Design a shaper by name (zv, zvd, zvdd, zvddd, mzv, ei, ei2, ei3, si)");

  m.def(
      "sensitivity_curve",
      [](const Shaper& s, double zeta, double lo, double hi, int points) {
        const auto curve = sensitivity_curve(s, zeta, lo, hi, points);
        std::vector<double> f, v;
        for (const auto& p : curve) {
          f.push_back(p.frequency_hz);
          v.push_back(p.residual);
        }
        return py::make_tuple(to_array(f), to_array(v));
      },
      py::arg("shaper"), py::arg("damping_ratio"), py::arg("from_hz"), py::arg("to_hz"),
      py::arg("points") = 201, "(frequency_hz, residual): two arrays of `points` values");
  py::class_<InsensitivityBand>(m, "InsensitivityBand")
      .def_readonly("low_hz", &InsensitivityBand::low_hz)
      .def_readonly("high_hz", &InsensitivityBand::high_hz)
      .def_readonly("width", &InsensitivityBand::width);
  m.def("insensitivity_band", &insensitivity_band, py::arg("shaper"), py::arg("mode"),
        py::arg("vtol") = 0.05);
  m.def(
      "insensitivity_width",
      [](const Shaper& s, const Mode& mode, double vtol) {
        return insensitivity_band(s, mode, vtol).width;
      },
      py::arg("shaper"), py::arg("mode"), py::arg("vtol") = 0.05);
}

}  // namespace settle::python

PYBIND11_MODULE(_settle, m) {
  using namespace settle;
  namespace py = pybind11;
  m.doc() = "settle: input shaping that makes robot arms stop dead";
  m.attr("__version__") = kVersion;

  // settle::Error subclasses become Python exceptions deriving from ValueError / RuntimeError /
  // OSError.
  static py::exception<Error> error(m, "Error", PyExc_RuntimeError);
  static py::exception<InvalidArgument> invalid_argument(m, "InvalidArgument", PyExc_ValueError);
  static py::exception<InvalidData> invalid_data(m, "InvalidData", PyExc_ValueError);
  static py::exception<IoError> io_error(m, "IoError", PyExc_OSError);
  static py::exception<NoResult> no_result(m, "NoResult", error.ptr());
  py::register_exception_translator([](std::exception_ptr p) {
    try {
      if (p) std::rethrow_exception(p);
    } catch (const InvalidArgument& e) {
      invalid_argument(e.what());
    } catch (const InvalidData& e) {
      invalid_data(e.what());
    } catch (const IoError& e) {
      io_error(e.what());
    } catch (const NoResult& e) {
      no_result(e.what());
    } catch (const Error& e) {
      error(e.what());
    }
  });

  settle::python::bind_core(m);
  settle::python::bind_identify(m);
  settle::python::bind_trajectory(m);
  settle::python::bind_models(m);
  settle::python::bind_robot(m);
}
