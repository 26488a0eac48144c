#pragma once
// Shared by the binding files of the `settle` Python module: the numpy conversions and the
// functions each file defines.
//
// Array conventions (docs/python.md): 1-D float64 arrays for sequences; 2-D arrays have one
// row per sample (time) and one column per joint or axis, the layout of settle's CSV files,
// while the C++ value types hold one vector per joint (joint-major). Every conversion copies
// and checks the shape, throwing settle::InvalidArgument naming the argument.
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>

#include <cstddef>
#include <span>
#include <string>
#include <vector>

namespace settle::python {

namespace py = pybind11;

/// A float64 array, C-contiguous (other dtypes and layouts are converted by numpy).
using Array = py::array_t<double, py::array::c_style | py::array::forcecast>;

/// A 1-D array (a scalar is taken as one value) as a vector.
std::vector<double> to_vector(const Array& a, const char* what);
/// A vector as a new 1-D array.
Array to_array(std::span<const double> values);
/// A 2-D array of `rows` × `columns` as a new array.
Array to_array_2d(std::span<const double> row_major, std::size_t rows, std::size_t columns);
/// Joint-major columns (columns[j][k]: column j, row k) as a (rows, columns) array.
Array columns_to_array(const std::vector<std::vector<double>>& columns);
/// A (rows, columns) array (a 1-D array is one column) as joint-major columns.
std::vector<std::vector<double>> array_to_columns(const Array& a, const char* what);
/// A (rows, columns) array as one vector per row.
std::vector<std::vector<double>> array_to_rows(const Array& a, const char* what);

/// One double member of every element of a list as an array: field_array<&Sample::mass_kg>(v).
template <auto Field, typename T>
Array field_array(const std::vector<T>& list) {
  std::vector<double> out;
  out.reserve(list.size());
  for (const T& e : list) out.push_back(e.*Field);
  return to_array(out);
}

void bind_core(py::module_& m);
void bind_identify(py::module_& m);
void bind_trajectory(py::module_& m);
void bind_models(py::module_& m);
void bind_robot(py::module_& m);

}  // namespace settle::python
