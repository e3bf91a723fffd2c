// numpy <-> C++ at the module's edge: every array argument goes through AsFloat64 (real dtypes
// only, converted to C-contiguous float64) and a shape check, and bad input becomes a
// ValueError naming the argument ("points: expected shape (N, 3), got (4, 2)").
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>

namespace magloc::python {

namespace py = pybind11;

using F64Array = py::array_t<double, py::array::c_style | py::array::forcecast>;

/// Raises ValueError with `message` (helper so call sites read as one line).
[[noreturn]] void Fail(const std::string& message);

/// `obj` as a C-contiguous float64 array. ValueError for None, non-numeric or complex/bool
/// dtypes. The array keeps the data alive (a copy only when a conversion is needed).
F64Array AsFloat64(const py::handle& obj, const std::string& name);

/// "(4, 2)" for an array of that shape.
std::string ShapeString(const py::array& a);

/// ValueError unless `a` has shape `shape` (-1 = any size, as "N").
void CheckShape(const py::array& a, const std::vector<py::ssize_t>& shape,
                const std::string& name, const std::string& expected);

/// ValueError naming the first row of the (N, k) array `a` that holds a NaN or infinity.
void CheckFiniteRows(const F64Array& a, const std::string& name);

/// A finite 3-vector from a (3,) array-like.
Eigen::Vector3d Vector3(const py::handle& obj, const std::string& name);
/// A finite, non-zero 3-vector from a (3,) array-like, normalized.
Eigen::Vector3d Direction3(const py::handle& obj, const std::string& name);

/// Units at the edge. Readings are tesla: ValueError when the median |B| of the finite entries
/// is above kMaxMedianReadingT (0.05 T = 500 G; a rig's sensors sit in ~5e-5 T of Earth's field
/// plus the magnet's and up to ~0.01 T of the coils': readings in gauss have medians of 0.3-100).
constexpr double kMaxMedianReadingT = 0.05;
void CheckTeslaReadings(const double* values, py::ssize_t count, const std::string& name);
/// Magnet positions are metres: ValueError when a coordinate is beyond kMaxPositionM (1 m; a
/// rig's workspace is ~0.1 m across, and millimetres put it at tens to hundreds).
constexpr double kMaxPositionM = 1.0;
void CheckMetres(const Eigen::Vector3d& position_m, const std::string& name, py::ssize_t row);

/// A new C-order array of `shape` made by numpy itself (numpy.empty). pybind11 < 2.12 (Debian
/// 12's 2.10) computes a new array's strides from its own view of numpy's dtype struct, which
/// NumPy 2 changed: arrays it allocates there get wrong strides (int64 columns of zeros, strings
/// cut). Every array the module returns is made here.
py::object NewNumpyArray(const std::vector<py::ssize_t>& shape, const char* dtype);
template <typename T>
py::array_t<T> NewArrayOf(const std::vector<py::ssize_t>& shape);
template <>
inline py::array_t<double> NewArrayOf<double>(const std::vector<py::ssize_t>& shape) {
  return py::array_t<double>(NewNumpyArray(shape, "float64"));
}
template <>
inline py::array_t<std::int32_t> NewArrayOf<std::int32_t>(const std::vector<py::ssize_t>& shape) {
  return py::array_t<std::int32_t>(NewNumpyArray(shape, "int32"));
}
template <>
inline py::array_t<std::int64_t> NewArrayOf<std::int64_t>(const std::vector<py::ssize_t>& shape) {
  return py::array_t<std::int64_t>(NewNumpyArray(shape, "int64"));
}
template <>
inline py::array_t<bool> NewArrayOf<bool>(const std::vector<py::ssize_t>& shape) {
  return py::array_t<bool>(NewNumpyArray(shape, "bool"));
}

/// A new float64 array of `shape` (C order; NewArrayOf).
py::array_t<double> NewArray(std::vector<py::ssize_t> shape);

/// A numpy array of fixed-width unicode strings from `values`.
py::array StringArray(const std::vector<std::string>& values);

}  // namespace magloc::python
