// magloc.Calibration: an array calibration file (`magloc calibrate --out CAL.yaml`) applied to
// readings, the same calibration the CLI's replay, sensors and error commands apply
// (calib::FrameCalibration), and the rig it moves (the calibrated sensor sites).
#include <cmath>
#include <memory>
#include <string>

#include "arrays.h"
#include "bindings.h"
#include "magloc/calib/calibrated_sensor_array.h"
#include "magloc/calib/calibration.h"
#include "magloc/sensors/sensor_array.h"

namespace magloc::python {

namespace {

struct PyCalibration {
  std::shared_ptr<const calib::ArrayCalibration> array;
  std::string path;
};

PyCalibration Load(const std::string& path) {
  try {
    return {std::make_shared<const calib::ArrayCalibration>(calib::LoadCalibration(path)), path};
  } catch (const std::exception& e) {
    throw py::value_error(std::string("Calibration.load: ") + e.what());
  }
}

/// (N, S, 3) tesla -> the calibrated (N, S, 3); NaN stays NaN (an invalid axis), and an axis
/// the calibration cannot invert becomes NaN with its whole sensor.
py::array_t<double> Apply(const PyCalibration& c, const py::handle& readings) {
  F64Array B = AsFloat64(readings, "B");
  if (B.ndim() != 3 || B.shape(2) != 3) Fail("B: expected (N, S, 3) readings in tesla");
  const py::ssize_t n = B.shape(0), S = B.shape(1);
  if (S != c.array->num_sensors()) {
    Fail("B: " + std::to_string(S) + " sensors, the calibration (" + c.path + ") has " +
         std::to_string(c.array->num_sensors()));
  }
  if (3 * S > sensors::kMaxAxes) Fail("B: too many sensors");
  CheckTeslaReadings(B.data(), n * S * 3, "B");
  py::array_t<double> out = NewArray({n, S, 3});
  const double* in = B.data();
  double* o = out.mutable_data();
  {
    py::gil_scoped_release release;
    const calib::FrameCalibration cal(c.array, Eigen::VectorXd());
    sensors::SensorFrame frame;
    frame.num_sensors = static_cast<int>(S);
    const int A = static_cast<int>(3 * S);
    for (py::ssize_t k = 0; k < n; ++k) {
      for (int a = 0; a < A; ++a) {
        const double v = in[k * A + a];
        frame.valid[static_cast<std::size_t>(a)] = std::isfinite(v);
        frame.field_T[a] = std::isfinite(v) ? v : 0.0;
      }
      cal.Apply(&frame);
      for (int a = 0; a < A; ++a) {
        o[k * A + a] = frame.valid[static_cast<std::size_t>(a)]
                           ? frame.field_T[a]
                           : std::numeric_limits<double>::quiet_NaN();
      }
    }
  }
  return out;
}

}  // namespace

void BindCalibration(py::module_& m) {
  py::class_<PyCalibration>(m, "Calibration", R"doc(An array calibration (magloc calibrate).

    cal = magloc.Calibration.load("cal.yaml")
    B_cal = cal.apply(B)            # (N, S, 3) tesla in, calibrated (N, S, 3) out
    rig_cal = cal.rig(rig)          # the rig with the calibrated sensor sites

The same calibration the CLI applies (replay --calibration, sensors --calibration, error):
each axis's polynomial inverted and the sensor's rotation undone; NaN marks an axis that is
missing or that the calibration could not invert (then its whole sensor).)doc")
      .def_static("load", &Load, py::arg("path"), "Loads a calibration file (YAML).")
      .def("apply", &Apply, py::arg("B"), "Calibrated readings (N, S, 3) tesla.")
      .def(
          "rig",
          [](const PyCalibration& c, const Rig& rig) {
            if (rig.num_sensors() != c.array->num_sensors()) {
              Fail("rig: " + std::to_string(rig.num_sensors()) + " sensors, the calibration has " +
                   std::to_string(c.array->num_sensors()));
            }
            auto moved = std::make_shared<Rig>(rig);
            calib::ApplyCalibration(*c.array, moved.get());
            return moved;
          },
          py::arg("rig"), "The rig with the sensor sites the calibration moved.")
      .def_property_readonly("num_sensors",
                             [](const PyCalibration& c) { return c.array->num_sensors(); })
      .def("__repr__", [](const PyCalibration& c) {
        return "<magloc.Calibration '" + c.path + "': " + std::to_string(c.array->num_sensors()) +
               " sensors>";
      });
}

}  // namespace magloc::python
