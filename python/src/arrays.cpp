#include "arrays.h"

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

py::array_t<double> NewArray(std::vector<py::ssize_t> shape) {
  return py::array_t<double>(shape);
}

py::array StringArray(const std::vector<std::string>& values) {
  std::size_t width = 1;
  for (const std::string& v : values) width = std::max(width, v.size());
  py::array out(py::dtype("<U" + std::to_string(width)),
                std::vector<py::ssize_t>{static_cast<py::ssize_t>(values.size())});
  auto* chars = static_cast<std::uint32_t*>(out.mutable_data());
  std::memset(chars, 0, values.size() * width * sizeof(std::uint32_t));
  for (std::size_t i = 0; i < values.size(); ++i) {
    for (std::size_t c = 0; c < values[i].size(); ++c) {
      chars[i * width + c] = static_cast<unsigned char>(values[i][c]);
    }
  }
  return out;
}

}  // namespace magloc::python
