// magloc.sim: a simulated levitation run on the same library as `magloc sim levitate`
// (sim::BuildSimConfig, sim::ResolveCoilModel, sim::RunSimulated on the lockstep clock), its
// report the document `magloc sim levitate --json` prints.
#include <cstdint>
#include <functional>
#include <map>
#include <string>

#include <pybind11/stl.h>

#include "bindings.h"
#include "magloc/sim/levitation_setup.h"
#include "magloc/sim/run_report.h"

namespace magloc::python {

namespace {

using Setter = std::function<void(sim::LevitationOptions*, const py::handle&)>;

template <typename T>
Setter Field(T sim::LevitationOptions::*member) {
  return [member](sim::LevitationOptions* o, const py::handle& v) { o->*member = v.cast<T>(); };
}

/// Keyword -> option; the names are the CLI's flags with '_' for '-'.
const std::map<std::string, Setter>& Options() {
  using O = sim::LevitationOptions;
  static const std::map<std::string, Setter> options = {
      {"localizer", Field(&O::localizer)},
      {"alongside", Field(&O::alongside)},
      {"sensor", Field(&O::sensor)},
      {"coil_model_error", Field(&O::coil_model_error)},
      {"alternation", Field(&O::alternation)},
      {"alt_period_ms", Field(&O::alt_period_ms)},
      {"alt_window_ms", Field(&O::alt_window_ms)},
      {"alt_settle_ms", Field(&O::alt_settle_ms)},
      {"path", Field(&O::path)},
      {"duration", Field(&O::duration_s)},
      {"rate_hz", Field(&O::rate_hz)},
      {"latency_ms", Field(&O::latency_ms)},
      {"position_hz", Field(&O::position_hz)},
      {"direction_hz", Field(&O::direction_hz)},
      {"integral_hz", Field(&O::integral_hz)},
      {"field_along_axis_mT", Field(&O::field_along_axis_mT)},
      {"estimator", Field(&O::estimator)},
      {"measurement_inflation", Field(&O::measurement_inflation)},
      {"current_change_weight", Field(&O::current_change_weight)},
      {"allocation_rows", Field(&O::allocation_rows)},
      {"supply_v", Field(&O::supply_V)},
      {"height_mm", Field(&O::height_mm)},
      {"exact_field", Field(&O::exact_field)},
      {"coil_model", Field(&O::coil_model)},
      {"coil_model_uncertainty", Field(&O::coil_model_uncertainty)},
      {"sensor_timing", Field(&O::sensor_timing)},
      {"eddy_ms", Field(&O::eddy_ms)},
      {"eddy_model_ms", Field(&O::eddy_model_ms)},
      {"amp_ripple_mA", Field(&O::amp_ripple_mA)},
      {"amp_offset_mA", Field(&O::amp_offset_mA)},
      {"localizer_currents", Field(&O::localizer_currents)},
  };
  return options;
}

py::object Levitate(const Rig& rig, std::uint64_t seed, const py::kwargs& kwargs) {
  sim::LevitationOptions o;
  o.lockstep = true;
  for (const auto& [key, value] : kwargs) {
    const std::string name = key.cast<std::string>();
    const auto it = Options().find(name);
    if (it == Options().end()) {
      std::string known;
      for (const auto& [k, s] : Options()) known += (known.empty() ? "" : ", ") + k;
      throw py::value_error("levitate: unknown option '" + name + "' (options: " + known + ")");
    }
    try {
      it->second(&o, value);
    } catch (const py::cast_error&) {
      throw py::type_error("levitate: " + name + ": " + std::string(py::str(value.get_type())) +
                           " is not its type");
    }
  }
  std::string report;
  try {
    sim::LevitationSimConfig cfg = sim::BuildSimConfig(rig, o, seed);
    const sim::CoilModelResolution model = sim::ResolveCoilModel(rig, o, &cfg);
    py::gil_scoped_release release;
    const runtime::RunResult r = sim::RunSimulated(
        rig, cfg, sim::MakeLocalizerFactory(cfg.coil_model_uncertainty, model.gain_override),
        sim::Scheduler::kLockstep);
    report = sim::RunReportJson(cfg, r).dump();
  } catch (const std::invalid_argument& e) {
    throw py::value_error(std::string("levitate: ") + e.what());
  }
  return py::module_::import("json").attr("loads")(report);
}

}  // namespace

void BindSim(py::module_& m) {
  m.def("levitate", &Levitate, py::arg("rig"), py::kw_only(), py::arg("seed") = 1,
        R"doc(A simulated levitation run on the lockstep clock; returns the report as a dict.

The same library and the same document as `magloc sim levitate --lockstep --json`: the keyword
options are that command's flags with '_' for '-' (localizer="maglev", sensor="future",
coil_model="calibrated", path="circle", duration=30.0, alongside="none", ...), with the same
defaults. ValueError for an unknown option or a setup the CLI would refuse.

    report = magloc.sim.levitate(magloc.Rig.load(), localizer="maglev", sensor="future",
                                 alongside="none", duration=5.0)
    report["stable"], report["tracking_error_mm"]["rms"]
)doc");
}

}  // namespace magloc::python
