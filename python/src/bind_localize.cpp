// magloc.Localizer: the LM localizers of src/localize over (N, ...) arrays of frames. Frames are
// solved in order in C++ with the GIL released; one Localizer keeps its warm-start state between
// calls (reset() forgets it) and serializes concurrent calls.
#include <cmath>
#include <memory>
#include <mutex>
#include <stdexcept>
#include <vector>

#include <pybind11/stl.h>

#include "arrays.h"
#include "bindings.h"
#include "magloc/calib/coil_test.h"
#include "magloc/localize/lm_localizer.h"
#include "magloc/sensors/sensor_spec.h"

namespace magloc::python {

namespace {

using localize::LocalizerKind;

template <typename F>
auto Named(const std::string& name, F&& f) {
  try {
    return f();
  } catch (const std::invalid_argument& e) {
    Fail(name + ": " + e.what());
  }
}

/// The coil model of a Localizer: None (the physical G, shipped table), "table" | "exact", a
/// saved empirical model (path), or a (3S, C) array in T/A.
Eigen::MatrixXd GainFromCoilModel(const Rig& rig, const py::object& coil_model) {
  Eigen::MatrixXd G;
  if (coil_model.is_none()) return physics::GainMatrix(rig, RuntimeCoilArray(rig));
  if (py::isinstance<py::str>(coil_model)) {
    const std::string s = coil_model.cast<std::string>();
    if (s == "table" || s == "exact") {
      return physics::GainMatrix(rig, physics::MakeCoilArray(rig, CoilModelByName(s)));
    }
    try {
      G = calib::LoadCoilModel(s);
    } catch (const std::exception& e) {
      Fail(std::string("coil_model: ") + e.what());
    }
  } else {
    const F64Array a = AsFloat64(coil_model, "coil_model");
    if (a.ndim() != 2) Fail("coil_model: expected a (3S, C) gain matrix, got " + ShapeString(a));
    CheckFiniteRows(a, "coil_model");
    G.resize(a.shape(0), a.shape(1));
    auto v = a.unchecked<2>();
    for (Eigen::Index r = 0; r < G.rows(); ++r) {
      for (Eigen::Index c = 0; c < G.cols(); ++c) G(r, c) = v(r, c);
    }
  }
  if (G.rows() != rig.num_axes() || G.cols() != rig.num_coils()) {
    Fail("coil_model: gain matrix is " + std::to_string(G.rows()) + "x" +
         std::to_string(G.cols()) + ", the rig needs " + std::to_string(rig.num_axes()) + "x" +
         std::to_string(rig.num_coils()));
  }
  return G;
}

class PyLocalizer {
 public:
  PyLocalizer(std::shared_ptr<Rig> rig, const std::string& algo, const std::string& sensor,
              const std::string& weighting, bool fit_background, const py::object& coil_model,
              double noise)
      : rig_(std::move(rig)) {
    if (!rig_) Fail("rig: expected a magloc.Rig, got None");
    if (rig_->num_sensors() > sensors::kMaxSensors) Fail("rig: too many sensors");
    options_.kind = Named("algo", [&] { return localize::LocalizerKindByName(algo); });
    options_.sensor = Named("sensor", [&] { return sensors::SensorSpecByName(sensor); });
    options_.weighting = Named("weighting", [&] { return localize::WeightingByName(weighting); });
    options_.fit_background = fit_background;
    if (!(noise >= 0.0 && noise < 1.0)) Fail("noise: expected a fraction in [0, 1)");
    options_.noise.percent = noise;
    if (options_.kind != LocalizerKind::kDipole) G_ = GainFromCoilModel(*rig_, coil_model);
    loc_ = Named("rig",
                 [&] { return std::make_unique<localize::LmLocalizer>(*rig_, options_, G_); });
  }

  py::dict Localize(const py::handle& B_obj, const py::handle& currents_obj,
                    const py::handle& direction_obj, bool warm) {
    const int S = rig_->num_sensors(), A = 3 * S;
    const F64Array B = AsFloat64(B_obj, "B");
    const std::string expected =
        "(N, " + std::to_string(S) + ", 3) or (N, " + std::to_string(A) + ")";
    if (!((B.ndim() == 3 && B.shape(1) == S && B.shape(2) == 3) ||
          (B.ndim() == 2 && B.shape(1) == A))) {
      Fail("B: expected shape " + expected + " (tesla), got " + ShapeString(B));
    }
    const py::ssize_t n = B.shape(0);
    for (py::ssize_t i = 0; i < n * A; ++i) {
      if (std::isinf(B.data()[i])) {
        Fail("B: frame " + std::to_string(i / A) + " axis " + std::to_string(i % A) +
             " is infinite (use NaN for a missing or saturated axis)");
      }
    }
    CheckTeslaReadings(B.data(), n * A, "B");
    const bool maglev = options_.kind == LocalizerKind::kMaglev;
    const bool given = options_.kind == LocalizerKind::kGivenOrientation;
    F64Array currents, direction;
    const py::ssize_t C = rig_->num_coils();
    if (maglev && currents_obj.is_none()) {
      Fail("currents: the maglev localizer needs the coil currents, (N, " + std::to_string(C) +
           ") amperes");
    }
    if (!currents_obj.is_none()) {
      currents = AsFloat64(currents_obj, "currents");
      CheckShape(currents, {n, C}, "currents",
                 "(" + std::to_string(n) + ", " + std::to_string(C) + ") (one row per frame)");
      CheckFiniteRows(currents, "currents");
    }
    // The dipole localizer ignores currents (checked all the same, so one call fits all).
    const bool have_currents = !currents_obj.is_none() && options_.kind != LocalizerKind::kDipole;
    if (given && direction_obj.is_none()) {
      Fail("direction: the given-orientation localizer needs the magnet direction, (N, 3)");
    }
    if (given) {
      direction = AsFloat64(direction_obj, "direction");
      CheckShape(direction, {n, 3}, "direction",
                 "(" + std::to_string(n) + ", 3) (one row per frame)");
      CheckFiniteRows(direction, "direction");
      for (py::ssize_t i = 0; i < n; ++i) {
        const double* d = direction.data() + 3 * i;
        if (!(d[0] * d[0] + d[1] * d[1] + d[2] * d[2] > 0)) {
          Fail("direction: row " + std::to_string(i) + " is the zero vector");
        }
      }
    }

    py::array_t<double> position = NewArray({n, 3}), dir_out = NewArray({n, 3}),
                        cost = NewArray({n}), cov = NewArray({n, 5, 5});
    py::array_t<double> background = NewArray({options_.fit_background ? n : 0, 3});
    py::array_t<std::int32_t> iterations = NewArrayOf<std::int32_t>({n});
    std::vector<std::string> status(static_cast<std::size_t>(n)), reason(status.size());
    double* p_out = position.mutable_data();
    double* u_out = dir_out.mutable_data();
    double* c_out = cost.mutable_data();
    double* cov_out = cov.mutable_data();
    double* bg_out = background.mutable_data();
    std::int32_t* it_out = iterations.mutable_data();
    const double* b_in = B.data();
    const double* i_in = have_currents ? currents.data() : nullptr;
    const double* d_in = given ? direction.data() : nullptr;
    {
      py::gil_scoped_release release;
      std::lock_guard<std::mutex> lock(mutex_);
      sensors::SensorFrame frame;
      Eigen::VectorXd cur(G_.cols());
      Eigen::Vector3d dir;
      localize::LocalizerInput in;
      in.frame = &frame;
      in.currents_A = have_currents ? &cur : nullptr;
      in.given_direction = given ? &dir : nullptr;
      for (py::ssize_t k = 0; k < n; ++k) {
        frame.num_sensors = S;
        frame.utime_sample = 0;
        frame.sequence = static_cast<std::uint32_t>(k);
        for (int a = 0; a < A; ++a) {
          const double b = b_in[k * A + a];
          const bool ok = !std::isnan(b);
          frame.field_T[a] = ok ? b : 0.0;
          frame.valid[static_cast<std::size_t>(a)] = ok;
        }
        if (i_in != nullptr) {
          for (Eigen::Index c = 0; c < cur.size(); ++c) cur[c] = i_in[k * cur.size() + c];
        }
        if (d_in != nullptr) dir = Eigen::Vector3d(d_in[3 * k], d_in[3 * k + 1], d_in[3 * k + 2]);
        if (!warm) loc_->Reset();
        const localize::PoseEstimate e = loc_->Solve(in);
        for (int j = 0; j < 3; ++j) {
          p_out[3 * k + j] = e.pose.position_m[j];
          u_out[3 * k + j] = e.pose.direction[j];
        }
        if (options_.fit_background) {
          for (int j = 0; j < 3; ++j) bg_out[3 * k + j] = loc_->background_T()[j];
        }
        c_out[k] = e.cost;
        it_out[k] = e.iterations;
        for (int r = 0; r < 5; ++r) {
          for (int c = 0; c < 5; ++c) cov_out[25 * k + 5 * r + c] = e.covariance(r, c);
        }
        status[static_cast<std::size_t>(k)] = localize::ToString(e.status);
        reason[static_cast<std::size_t>(k)] = e.reason;
      }
    }
    py::dict out;
    out["position"] = position;
    out["direction"] = dir_out;
    out["status"] = StringArray(status);
    out["reason"] = StringArray(reason);
    out["iterations"] = iterations;
    out["cost"] = cost;
    out["covariance"] = cov;
    if (options_.fit_background) out["background"] = background;
    return out;
  }

  void Reset() {
    py::gil_scoped_release release;
    std::lock_guard<std::mutex> lock(mutex_);
    loc_->Reset();
  }

  std::string algo() const { return localize::ToString(options_.kind); }
  const std::shared_ptr<Rig>& rig() const { return rig_; }

 private:
  std::shared_ptr<Rig> rig_;
  localize::LocalizerOptions options_;
  Eigen::MatrixXd G_;
  std::unique_ptr<localize::LmLocalizer> loc_;
  std::mutex mutex_;
};

}  // namespace

void BindLocalizer(py::module_& m) {
  py::class_<PyLocalizer>(m, "Localizer", R"doc(
The Levenberg-Marquardt magnet localizers (section 3.7), solving frame after frame in C++.

algo: 'dipole' (fit a dipole to the readings), 'maglev' (to the readings minus the coil field
G @ currents) or 'given-orientation' (position only; the direction comes with each frame).
sensor: 'hmc5983' | 'future' | 'ideal': the noise model the weights and the residual gate
assume. weighting: 'noise' (1/sigma per axis) or 'none' (the thesis). fit_background: also fit
a uniform background field (T). coil_model: None (physical G from the shipped coil table),
'table' | 'exact', the path of a saved empirical coil model, or a (3S, C) array in T/A.
noise: the thesis percentError (fraction) the weights assume.)doc")
      .def(py::init<std::shared_ptr<Rig>, const std::string&, const std::string&,
                    const std::string&, bool, const py::object&, double>(),
           py::arg("rig"), py::arg("algo") = "dipole", py::arg("sensor") = "ideal",
           py::arg("weighting") = "noise", py::arg("fit_background") = false,
           py::arg("coil_model") = py::none(), py::arg("noise") = 0.0)
      .def("localize", &PyLocalizer::Localize, py::arg("B"), py::arg("currents") = py::none(),
           py::arg("direction") = py::none(), py::arg("warm") = true, R"doc(
Localizes N frames in order.

B: (N, S, 3) or (N, 3S) readings in tesla, board frame, as projected on each sensor's axes;
NaN marks a missing or saturated axis. currents: (N, C) coil currents in amperes (required by
'maglev', optional for 'given-orientation'). direction: (N, 3) known magnet directions
(required by 'given-orientation'). warm: each frame warm-starts from the previous good
estimate (also across calls); False cold-starts every frame.

Returns a dict of arrays: position (N, 3) m, direction (N, 3) unit, status (N,) str ('ok',
'cold-start', 'not-converged', 'implausible', 'no-data'), reason (N,) str, iterations (N,),
cost (N,) (0.5 |weighted residual|^2), covariance (N, 5, 5) of (x, y, z [m], two tangent
angles of the direction [rad]), and background (N, 3) T when fit_background.
Raises ValueError for wrong shapes or dtypes, infinities, or NaN currents/directions.)doc")
      .def("reset", &PyLocalizer::Reset, "Forget the warm-start state: the next frame cold-starts.")
      .def_property_readonly("algo", &PyLocalizer::algo,
                             "'dipole', 'maglev' or 'given-orientation'.")
      .def_property_readonly("rig", &PyLocalizer::rig, "The rig it localizes in.");
}

}  // namespace magloc::python
