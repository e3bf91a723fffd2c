// magloc.simulate: the simulated sensor array (src/sensors) on arrays of poses, and the seeded
// magnet paths of the simulated experiments.
#include <cmath>
#include <limits>
#include <memory>
#include <random>
#include <stdexcept>

#include <pybind11/stl.h>

#include "arrays.h"
#include "bindings.h"
#include "magloc/physics/coil_field.h"
#include "magloc/sensors/sim_paths.h"
#include "magloc/sensors/simulated_array.h"

namespace magloc::python {

namespace {

F64Array Rows3(const py::handle& obj, const std::string& name, py::ssize_t n) {
  F64Array a = AsFloat64(obj, name);
  if (n < 0) {
    CheckShape(a, {-1, 3}, name, "(N, 3)");
  } else {
    CheckShape(a, {n, 3}, name, "(" + std::to_string(n) + ", 3) (one row per pose)");
  }
  CheckFiniteRows(a, name);
  return a;
}

py::tuple Poses(const std::vector<MagnetPose>& poses) {
  const py::ssize_t n = static_cast<py::ssize_t>(poses.size());
  py::array_t<double> p = NewArray({n, 3}), u = NewArray({n, 3});
  auto pv = p.mutable_unchecked<2>();
  auto uv = u.mutable_unchecked<2>();
  for (py::ssize_t i = 0; i < n; ++i) {
    for (int k = 0; k < 3; ++k) {
      pv(i, k) = poses[static_cast<std::size_t>(i)].position_m[k];
      uv(i, k) = poses[static_cast<std::size_t>(i)].direction[k];
    }
  }
  return py::make_tuple(p, u);
}

py::array_t<double> Readings(const Rig& rig, const py::handle& positions_obj,
                             const py::handle& directions_obj, const std::string& sensor,
                             double noise, std::uint64_t seed, const py::handle& currents_obj,
                             const std::string& truth, const py::handle& background_obj) {
  if (rig.num_sensors() > sensors::kMaxSensors) Fail("rig: too many sensors");
  const F64Array positions = Rows3(positions_obj, "positions", -1);
  const py::ssize_t n = positions.shape(0);
  const F64Array directions = Rows3(directions_obj, "directions", n);
  sensors::SimulatedArrayConfig config;
  try {
    config.spec = sensors::SensorSpecByName(sensor);
  } catch (const std::invalid_argument& e) {
    Fail(std::string("sensor: ") + e.what());
  }
  try {
    config.truth = sensors::TruthModelByName(truth);
  } catch (const std::invalid_argument& e) {
    Fail(std::string("truth: ") + e.what());
  }
  if (!(noise >= 0.0 && noise < 1.0)) Fail("noise: expected a fraction in [0, 1)");
  config.noise.percent = noise;
  if (!background_obj.is_none()) config.noise.background_T = Vector3(background_obj, "background");
  config.seed = seed;
  F64Array currents;
  const bool have_currents = !currents_obj.is_none();
  Eigen::MatrixXd G;
  if (have_currents) {
    currents = AsFloat64(currents_obj, "currents");
    CheckShape(currents, {n, rig.num_coils()}, "currents",
               "(" + std::to_string(n) + ", " + std::to_string(rig.num_coils()) +
                   ") (one row per pose)");
    CheckFiniteRows(currents, "currents");
    G = physics::GainMatrix(rig, RuntimeCoilArray(rig));
  }
  std::vector<MagnetPose> poses(static_cast<std::size_t>(n));
  for (py::ssize_t i = 0; i < n; ++i) {
    MagnetPose& pose = poses[static_cast<std::size_t>(i)];
    const double* p = positions.data() + 3 * i;
    const double* u = directions.data() + 3 * i;
    pose.position_m = Eigen::Vector3d(p[0], p[1], p[2]);
    CheckMetres(pose.position_m, "positions", i);
    const Eigen::Vector3d d(u[0], u[1], u[2]);
    if (!(d.norm() > 0)) Fail("directions: row " + std::to_string(i) + " is the zero vector");
    pose.direction = d.normalized();
    for (int s = 0; s < rig.num_sensors(); ++s) {
      if (physics::InsideCylinderMagnet(rig.magnet, pose,
                                        rig.sensors[static_cast<std::size_t>(s)].position_m)) {
        Fail("positions: row " + std::to_string(i) + " puts sensor " + std::to_string(s) +
             " inside the magnet");
      }
    }
  }
  const int A = rig.num_axes();
  py::array_t<double> out = NewArray({n, rig.num_sensors(), 3});
  double* o = out.mutable_data();
  const double* i_in = have_currents ? currents.data() : nullptr;
  {
    py::gil_scoped_release release;
    sensors::SimulatedSensorArray array(rig, config, G);
    sensors::SensorFrame frame;
    Eigen::VectorXd cur(have_currents ? rig.num_coils() : 0);
    for (py::ssize_t k = 0; k < n; ++k) {
      for (Eigen::Index c = 0; c < cur.size(); ++c) cur[c] = i_in[k * cur.size() + c];
      array.SetTruth(poses[static_cast<std::size_t>(k)], cur);
      array.Read(&frame, 0.0);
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

void BindSimulate(py::module_& simulate) {
  simulate.def("readings", &Readings, py::arg("rig"), py::arg("positions"),
               py::arg("directions"), py::arg("sensor") = "ideal", py::arg("noise") = 0.0,
               py::arg("seed") = 1, py::arg("currents") = py::none(),
               py::arg("truth") = "cylinder", py::arg("background") = py::none(), R"doc(
Simulated array readings (the simulated sensor array of section 4.1.1), one frame per pose.

positions: (N, 3) magnet centres, m. directions: (N, 3) magnetization axes (normalized here).
sensor: 'hmc5983' | 'future' | 'ideal' (range, quantization, noise floor, saturation).
noise: the thesis percentError, a fraction: each reading *= 1 + U(-noise, noise).
seed: the noise generator's seed. currents: (N, C) coil currents, A (their field G @ I is
added). truth: 'cylinder' (exact) | 'dipole'. background: (3,) uniform field, T.
Returns (N, S, 3) readings in tesla (board frame, projected on each sensor's axes); NaN where
an axis saturated.)doc");
  simulate.def(
      "hand_trajectory",
      [](const Rig& rig, int frames, double dt, std::uint64_t seed) {
        if (frames < 0) Fail("frames: must be >= 0");
        if (!(dt > 0)) Fail("dt: must be > 0 (seconds)");
        return Poses(sensors::HandTrajectory(rig.workspace, frames, dt, seed));
      },
      py::arg("rig"), py::arg("frames"), py::arg("dt") = 0.002, py::arg("seed") = 1,
      "A smooth hand-motion-like magnet path through the rig's workspace (frames poses, dt "
      "seconds apart; the path of `magloc bench localize`). Returns (positions (N, 3) m, "
      "directions (N, 3)).");
  simulate.def(
      "random_poses",
      [](const Rig& rig, int count, std::uint64_t seed) {
        if (count < 0) Fail("count: must be >= 0");
        std::mt19937_64 rng(seed);
        std::vector<MagnetPose> poses(static_cast<std::size_t>(count));
        for (MagnetPose& p : poses) p = sensors::RandomWorkspacePose(rig.workspace, &rng);
        return Poses(poses);
      },
      py::arg("rig"), py::arg("count"), py::arg("seed") = 1,
      "Independent poses uniform in the workspace volume, directions uniform on the sphere. "
      "Returns (positions (N, 3) m, directions (N, 3)).");
}

}  // namespace magloc::python
