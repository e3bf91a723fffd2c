// magloc.field: the field models of src/physics on (N, 3) arrays of points (metres, tesla).
#include <cmath>
#include <stdexcept>

#include "arrays.h"
#include "bindings.h"
#include "magloc/physics/dipole.h"

namespace magloc::python {

physics::CoilModelKind CoilModelByName(const std::string& model) {
  if (model == "table") return physics::CoilModelKind::kTable;
  if (model == "exact") return physics::CoilModelKind::kExact;
  Fail("model: expected 'exact' or 'table', got '" + model + "'");
}

physics::CoilArrayField RuntimeCoilArray(const Rig& rig) {
  try {
    return physics::MakeCoilArray(rig, physics::CoilModelKind::kTable);
  } catch (const std::exception&) {
    return physics::MakeCoilArray(rig, physics::CoilModelKind::kExact);
  }
}

namespace {

physics::CoilArrayField CoilArray(const Rig& rig, const std::string& model) {
  const physics::CoilModelKind kind = CoilModelByName(model);
  try {
    return physics::MakeCoilArray(rig, kind);
  } catch (const std::exception& e) {
    Fail(std::string("rig: ") + e.what());
  }
}

/// Checked (N, 3) finite points.
F64Array Points(const py::handle& obj) {
  F64Array p = AsFloat64(obj, "points");
  CheckShape(p, {-1, 3}, "points", "(N, 3)");
  CheckFiniteRows(p, "points");
  return p;
}

/// Evaluates f(point) -> Vector3d for every row of `points` without the GIL.
template <typename F>
py::array_t<double> Map(const F64Array& points, F f) {
  const py::ssize_t n = points.shape(0);
  py::array_t<double> out = NewArray({n, 3});
  const double* in = points.data();
  double* o = out.mutable_data();
  {
    py::gil_scoped_release release;
    for (py::ssize_t i = 0; i < n; ++i) {
      const Eigen::Vector3d b = f(Eigen::Vector3d(in[3 * i], in[3 * i + 1], in[3 * i + 2]));
      o[3 * i] = b.x();
      o[3 * i + 1] = b.y();
      o[3 * i + 2] = b.z();
    }
  }
  return out;
}

void CheckAwayFrom(const F64Array& points, const Eigen::Vector3d& source, const char* what) {
  const double* in = points.data();
  for (py::ssize_t i = 0; i < points.shape(0); ++i) {
    if (Eigen::Vector3d(in[3 * i], in[3 * i + 1], in[3 * i + 2]) == source) {
      Fail("points: row " + std::to_string(i) + " is at the " + what + " (field undefined)");
    }
  }
}

}  // namespace

void BindField(py::module_& field) {
  field.def(
      "dipole",
      [](const py::handle& moment_vec, const py::handle& position, const py::handle& points) {
        const Eigen::Vector3d m = Vector3(moment_vec, "moment_vec");
        const Eigen::Vector3d p = Vector3(position, "position");
        const F64Array pts = Points(points);
        CheckAwayFrom(pts, p, "dipole position");
        return Map(pts, [&](const Eigen::Vector3d& x) { return physics::DipoleField(m, p, x); });
      },
      py::arg("moment_vec"), py::arg("position"), py::arg("points"),
      "Point-dipole field (eq. 3-5).\n\n"
      "moment_vec: (3,) dipole moment, A m^2. position: (3,) dipole location, m.\n"
      "points: (N, 3) field points, m. Returns (N, 3) flux density, T.");
  field.def(
      "cylinder",
      [](const Rig& rig, const py::handle& position, const py::handle& direction,
         const py::handle& points) {
        MagnetPose pose;
        pose.position_m = Vector3(position, "position");
        pose.direction = Direction3(direction, "direction");
        const F64Array pts = Points(points);
        const MagnetSpec magnet = rig.magnet;
        return Map(pts, [&](const Eigen::Vector3d& x) {
          return physics::CylinderMagnetField(magnet, pose, x);
        });
      },
      py::arg("rig"), py::arg("position"), py::arg("direction"), py::arg("points"),
      "Exact field of the rig's magnet, a uniformly magnetized cylinder (valid inside too).\n\n"
      "position: (3,) magnet centre, m. direction: (3,) magnetization axis (normalized here).\n"
      "points: (N, 3), m. Returns (N, 3) flux density, T.");
  field.def(
      "coil",
      [](const Rig& rig, int index, double current, const py::handle& points,
         const std::string& model) {
        if (index < 0 || index >= rig.num_coils()) {
          Fail("index: coil " + std::to_string(index) + " out of range 0.." +
               std::to_string(rig.num_coils() - 1));
        }
        if (!std::isfinite(current)) Fail("current: is not finite");
        const F64Array pts = Points(points);
        const physics::CoilArrayField coils = CoilArray(rig, model);
        return Map(pts, [&](const Eigen::Vector3d& x) {
          return Eigen::Vector3d(current * coils.FieldPerAmp(index, x));
        });
      },
      py::arg("rig"), py::arg("index"), py::arg("current"), py::arg("points"),
      py::arg("model") = "exact",
      "Field of coil `index` of the rig carrying `current` amperes (thick solenoid, gain "
      "applied).\n\nmodel: 'exact' (elliptic integrals, the reference) or 'table' (the shipped "
      "interpolated table, the runtime default).\npoints: (N, 3), m. Returns (N, 3), T.");
  field.def(
      "gain_matrix",
      [](const Rig& rig, const std::string& model) {
        const physics::CoilArrayField coils = CoilArray(rig, model);
        Eigen::MatrixXd G;
        {
          py::gil_scoped_release release;
          G = physics::GainMatrix(rig, coils);
        }
        py::array_t<double> out = NewArray({G.rows(), G.cols()});
        auto v = out.mutable_unchecked<2>();
        for (Eigen::Index r = 0; r < G.rows(); ++r) {
          for (Eigen::Index c = 0; c < G.cols(); ++c) v(r, c) = G(r, c);
        }
        return out;
      },
      py::arg("rig"), py::arg("model") = "table",
      "Sensor gain matrix G (3S, C), T/A: G[3 s + a, i] is the field of coil i at 1 A at "
      "sensor s projected on its axis a. Readings of the coils alone are G @ currents.");
  field.def(
      "wrench_matrix",
      [](const Rig& rig, const py::handle& position, const py::handle& direction,
         const std::string& model) {
        MagnetPose pose;
        pose.position_m = Vector3(position, "position");
        pose.direction = Direction3(direction, "direction");
        const physics::CoilArrayField coils = CoilArray(rig, model);
        const Eigen::Matrix<double, 6, Eigen::Dynamic> A =
            physics::WrenchMatrix(coils, pose, rig.magnet.Moment_Am2());
        py::array_t<double> out = NewArray({6, A.cols()});
        auto v = out.mutable_unchecked<2>();
        for (int r = 0; r < 6; ++r) {
          for (Eigen::Index c = 0; c < A.cols(); ++c) v(r, c) = A(r, c);
        }
        return out;
      },
      py::arg("rig"), py::arg("position"), py::arg("direction"), py::arg("model") = "table",
      "Wrench matrix A(pose) (6, C) (eq. 3-1/3-2): column i is the force (N/A, rows 0-2) and "
      "torque (N m/A, rows 3-5) on the rig's magnet at `position` (m) along `direction` from "
      "coil i at 1 A.");
}

}  // namespace magloc::python
