#include "arrays.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>

namespace magloc::python {

void Fail(const std::string& message) { throw py::value_error(message); }

F64Array AsFloat64(const py::handle& obj, const std::string& name) {
  if (obj.is_none()) Fail(name + ": expected an array of numbers, got None");
  py::array any = py::array::ensure(obj);
  if (!any) {
    Fail(name + ": expected an array of numbers, got " + std::string(py::str(obj.get_type())));
  }
  const char kind = any.dtype().kind();
  if (kind != 'f' && kind != 'i' && kind != 'u') {
    Fail(name + ": expected real numbers (float64), got dtype " +
         std::string(py::str(static_cast<py::object>(any.dtype()))));
  }
  F64Array out = F64Array::ensure(any);
  if (!out) Fail(name + ": cannot be converted to float64");
  return out;
}

std::string ShapeString(const py::array& a) {
  std::string s = "(";
  for (py::ssize_t i = 0; i < a.ndim(); ++i) {
    if (i > 0) s += ", ";
    s += std::to_string(a.shape(i));
  }
  if (a.ndim() == 1) s += ",";
  return s + ")";
}

void CheckShape(const py::array& a, const std::vector<py::ssize_t>& shape,
                const std::string& name, const std::string& expected) {
  bool ok = a.ndim() == static_cast<py::ssize_t>(shape.size());
  for (std::size_t i = 0; ok && i < shape.size(); ++i) {
    ok = shape[i] < 0 || a.shape(static_cast<py::ssize_t>(i)) == shape[i];
  }
  if (!ok) Fail(name + ": expected shape " + expected + ", got " + ShapeString(a));
}

void CheckFiniteRows(const F64Array& a, const std::string& name) {
  const py::ssize_t rows = a.ndim() == 0 ? 1 : a.shape(0);
  const py::ssize_t per_row = rows == 0 ? 0 : a.size() / rows;
  const double* d = a.data();
  for (py::ssize_t r = 0; r < rows; ++r) {
    for (py::ssize_t k = 0; k < per_row; ++k) {
      if (!std::isfinite(d[r * per_row + k])) {
        Fail(name + ": row " + std::to_string(r) + " is not finite (NaN or infinity)");
      }
    }
  }
}

Eigen::Vector3d Vector3(const py::handle& obj, const std::string& name) {
  const F64Array a = AsFloat64(obj, name);
  CheckShape(a, {3}, name, "(3,)");
  const Eigen::Vector3d v(a.data()[0], a.data()[1], a.data()[2]);
  if (!v.allFinite()) Fail(name + ": is not finite (NaN or infinity)");
  return v;
}

Eigen::Vector3d Direction3(const py::handle& obj, const std::string& name) {
  const Eigen::Vector3d v = Vector3(obj, name);
  if (!(v.norm() > 0)) Fail(name + ": must be a non-zero vector");
  return v.normalized();
}

void CheckTeslaReadings(const double* values, py::ssize_t count, const std::string& name) {
  std::vector<double> mag;
  mag.reserve(static_cast<std::size_t>(count));
  for (py::ssize_t i = 0; i < count; ++i) {
    if (std::isfinite(values[i])) mag.push_back(std::abs(values[i]));
  }
  if (mag.empty()) return;
  auto mid = mag.begin() + static_cast<std::ptrdiff_t>(mag.size() / 2);
  std::nth_element(mag.begin(), mid, mag.end());
  if (*mid > kMaxMedianReadingT) {
    Fail(name + ": the median |B| is " + std::to_string(*mid) +
         ", above 0.05 T (500 G): readings look like gauss; magloc takes tesla (1 G = 1e-4 T)");
  }
}

void CheckMetres(const Eigen::Vector3d& position_m, const std::string& name, py::ssize_t row) {
  if (position_m.cwiseAbs().maxCoeff() > kMaxPositionM) {
    Fail(name + ": row " + std::to_string(row) + " is " + std::to_string(position_m.norm()) +
         " from the origin, beyond 1 m: positions look like millimetres; magloc takes metres");
  }
}

py::object NewNumpyArray(const std::vector<py::ssize_t>& shape, const char* dtype) {
  py::tuple dims(shape.size());
  for (std::size_t i = 0; i < shape.size(); ++i) dims[i] = py::int_(shape[i]);
  return py::module_::import("numpy").attr("empty")(dims, py::arg("dtype") = dtype);
}

py::array_t<double> NewArray(std::vector<py::ssize_t> shape) { return NewArrayOf<double>(shape); }

py::array StringArray(const std::vector<std::string>& values) {
  // numpy builds the array from Python strings itself. Filling a py::array of dtype "<UN" here
  // relied on pybind11's view of numpy's dtype struct, which NumPy 2 changed (pybind11 < 2.12
  // reads the wrong itemsize there: strides of 4 bytes, 'ld-startok' for 'cold-start').
  std::size_t width = 1;
  py::list items;
  for (const std::string& v : values) {
    width = std::max(width, v.size());
    items.append(py::str(v));
  }
  const py::object array = py::module_::import("numpy").attr("array");
  return array(items, py::arg("dtype") = "<U" + std::to_string(width));
}

}  // namespace magloc::python
