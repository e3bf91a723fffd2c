// magloc.Rig: the rig model (sensor array, coil array, magnet, workspace), SI throughout.
#include <memory>

#include <pybind11/stl.h>

#include "arrays.h"
#include "bindings.h"
#include "magloc/core/rig.h"

namespace magloc::python {

namespace {

py::array_t<double> SensorPositions(const Rig& rig) {
  py::array_t<double> out = NewArray({rig.num_sensors(), 3});
  auto v = out.mutable_unchecked<2>();
  for (int s = 0; s < rig.num_sensors(); ++s) {
    for (int k = 0; k < 3; ++k) v(s, k) = rig.sensors[static_cast<std::size_t>(s)].position_m[k];
  }
  return out;
}

py::array_t<double> SensorAxes(const Rig& rig) {
  py::array_t<double> out = NewArray({rig.num_sensors(), 3, 3});
  auto v = out.mutable_unchecked<3>();
  for (int s = 0; s < rig.num_sensors(); ++s) {
    const Eigen::Matrix3d& A = rig.sensors[static_cast<std::size_t>(s)].axes;
    for (int i = 0; i < 3; ++i) {
      for (int j = 0; j < 3; ++j) v(s, i, j) = A(i, j);
    }
  }
  return out;
}

template <typename Get>
py::array_t<double> CoilVectors(const Rig& rig, Get get) {
  py::array_t<double> out = NewArray({rig.num_coils(), 3});
  auto v = out.mutable_unchecked<2>();
  for (int c = 0; c < rig.num_coils(); ++c) {
    const Eigen::Vector3d x = get(rig.coils[static_cast<std::size_t>(c)]);
    for (int k = 0; k < 3; ++k) v(c, k) = x[k];
  }
  return out;
}

template <typename Get>
py::array_t<double> CoilScalars(const Rig& rig, Get get) {
  py::array_t<double> out = NewArray({rig.num_coils()});
  auto v = out.mutable_unchecked<1>();
  for (int c = 0; c < rig.num_coils(); ++c) v(c) = get(rig.coils[static_cast<std::size_t>(c)]);
  return out;
}

py::dict ToDict(const Rig& rig) {
  py::dict sensors, coils, magnet, workspace, d;
  sensors["positions_m"] = SensorPositions(rig);
  sensors["axes"] = SensorAxes(rig);
  coils["centres_m"] = CoilVectors(rig, [](const CoilSpec& c) { return c.centre_m; });
  coils["axes"] = CoilVectors(rig, [](const CoilSpec& c) { return c.axis; });
  coils["inner_radius_m"] = CoilScalars(rig, [](const CoilSpec& c) { return c.inner_radius_m; });
  coils["outer_radius_m"] = CoilScalars(rig, [](const CoilSpec& c) { return c.outer_radius_m; });
  coils["height_m"] = CoilScalars(rig, [](const CoilSpec& c) { return c.height_m; });
  coils["turns"] = CoilScalars(rig, [](const CoilSpec& c) { return c.turns; });
  coils["resistance_ohm"] = CoilScalars(rig, [](const CoilSpec& c) { return c.resistance_ohm; });
  coils["current_limit_A"] =
      CoilScalars(rig, [](const CoilSpec& c) { return c.current_limit_A; });
  coils["gain"] = CoilScalars(rig, [](const CoilSpec& c) { return c.gain; });
  magnet["shape"] = rig.magnet.shape;
  magnet["diameter_m"] = rig.magnet.diameter_m;
  magnet["length_m"] = rig.magnet.length_m;
  magnet["remanence_T"] = rig.magnet.remanence_T;
  magnet["density_kgpm3"] = rig.magnet.density_kgpm3;
  magnet["moment_Am2"] = rig.magnet.Moment_Am2();
  magnet["mass_kg"] = rig.magnet.Mass_kg();
  workspace["z_min_m"] = rig.workspace.z_min_m;
  workspace["z_max_m"] = rig.workspace.z_max_m;
  workspace["xy_radius_m"] = rig.workspace.xy_radius_m;
  d["name"] = rig.name;
  d["path"] = rig.source_path;
  d["coil_top_z_m"] = rig.coil_top_z_m();
  d["sensors"] = sensors;
  d["coils"] = coils;
  d["magnet"] = magnet;
  d["workspace"] = workspace;
  return d;
}

}  // namespace

void BindRig(py::module_& m) {
  py::register_exception_translator([](std::exception_ptr p) {
    try {
      if (p) std::rethrow_exception(p);
    } catch (const RigError& e) {
      PyErr_SetString(PyExc_ValueError, e.what());
    }
  });
  py::class_<Rig, std::shared_ptr<Rig>>(m, "Rig", R"doc(
The rig: sensor array, coil array, magnet and workspace, as loaded from a YAML file under
models/ (millimetres in the file, SI here). Board frame: origin at the centre of the sensor
array, sensors in the plane z = 0, z up towards the coils and the magnet.)doc")
      .def_static(
          "load",
          [](const py::object& path) {
            const std::string p =
                path.is_none()
                    ? DefaultRigPath()
                    : py::module_::import("os").attr("fspath")(path).cast<std::string>();
            return std::make_shared<Rig>(LoadRig(p));
          },
          py::arg("path") = py::none(),
          "Loads a rig file (YAML); None loads the default rig (models/default_rig.yaml).\n"
          "Raises ValueError 'file: key: what is wrong' for a missing or malformed file.")
      .def_property_readonly("name", [](const Rig& r) { return r.name; }, "Rig name.")
      .def_property_readonly("path", [](const Rig& r) { return r.source_path; },
                             "File the rig was loaded from.")
      .def_property_readonly("num_sensors", &Rig::num_sensors, "Number of magnetometers S.")
      .def_property_readonly("num_coils", &Rig::num_coils, "Number of coils C.")
      .def_property_readonly("sensor_positions", &SensorPositions,
                             "(S, 3) sensor positions, metres (board frame).")
      .def_property_readonly("sensor_axes", &SensorAxes,
                             "(S, 3, 3) sensor axes: reading a of sensor s is the field "
                             "projected on sensor_axes[s, a] (unit vectors, board frame).")
      .def_property_readonly(
          "coil_centres",
          [](const Rig& r) { return CoilVectors(r, [](const CoilSpec& c) { return c.centre_m; }); },
          "(C, 3) coil winding centres, metres.")
      .def_property_readonly(
          "coil_axes",
          [](const Rig& r) { return CoilVectors(r, [](const CoilSpec& c) { return c.axis; }); },
          "(C, 3) coil axes (unit; positive current gives field along +axis).")
      .def_property_readonly("magnet_moment", [](const Rig& r) { return r.magnet.Moment_Am2(); },
                             "Dipole moment magnitude of the magnet, A m^2 (B_r V / mu0).")
      .def("to_dict", &ToDict,
           "Everything as a dict of numbers and numpy arrays; keys carry their SI unit "
           "(positions_m, remanence_T, ...).")
      .def("__repr__", [](const Rig& r) {
        return "<magloc.Rig '" + r.name + "': " + std::to_string(r.num_sensors()) + " sensors, " +
               std::to_string(r.num_coils()) + " coils>";
      });
}

}  // namespace magloc::python
