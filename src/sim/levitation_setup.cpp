#include "magloc/sim/levitation_setup.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <utility>

#include <fmt/format.h>

#include "magloc/calib/coil_identification.h"
#include "magloc/calib/coil_test.h"
#include "magloc/control/coil_driver.h"
#include "magloc/core/coil_model_error.h"
#include "magloc/core/units.h"
#include "magloc/core/validate.h"
#include "magloc/localize/lm_localizer.h"
#include "magloc/physics/coil_field.h"
#include "magloc/sensors/sensor_spec.h"
#include "magloc/sim/alternation_timing.h"
#include "magloc/sim/in_place_coil_test.h"

namespace magloc::sim {

LocalizerFactory MakeLocalizerFactory(double coil_model_error_fraction,
                                      std::shared_ptr<const Eigen::MatrixXd> gain_override) {
  return [coil_model_error_fraction, gain_override](
             const std::string& name, const Rig& rig, const sensors::SensorSpec& sensor,
             const Eigen::MatrixXd& gain) -> std::unique_ptr<localize::Localizer> {
    const localize::LocalizerOptions o = localize::RuntimeLocalizerOptions(
        localize::LocalizerKindByName(name), sensor, coil_model_error_fraction);
    if (o.kind == localize::LocalizerKind::kDipole) return localize::MakeLocalizer(rig, o);
    return localize::MakeLocalizer(rig, o, gain_override ? *gain_override : gain);
  };
}

int CoilTestFrames(const std::string& spec, std::size_t prefix) {
  if (spec.size() <= prefix) return 32;
  if (spec[prefix] != ':') {
    throw SetupError("--coil-model: expected " + spec.substr(0, prefix) + "[:FRAMES]");
  }
  long long n = 0;
  std::string why;
  if (!validate::ParseInteger(spec.substr(prefix + 1), 1, 1024, &n, &why)) {
    throw SetupError("--coil-model " + spec.substr(0, prefix) + ":FRAMES: " + why);
  }
  return static_cast<int>(n);
}

namespace {

/// A coil model from a file: identified coils (into cfg->model_coils) or an empirical G.
CoilModelResolution LoadCoilModelFile(const Rig& rig, const std::string& path,
                                      LevitationSimConfig* cfg) {
  CoilModelResolution out;
  try {
    if (calib::IsIdentifiedCoilsFile(path)) {
      cfg->model_coils = calib::LoadIdentifiedCoils(path, rig);
      cfg->coil_model_label = "identified coils (" + path + ")";
      return out;
    }
    cfg->coil_model_label = "empirical G (" + path + ")";
    auto G = std::make_shared<Eigen::MatrixXd>(calib::LoadCoilModel(path));
    if (G->rows() != rig.num_axes() || G->cols() != rig.num_coils()) {
      throw SetupError(fmt::format("--coil-model {}: a {}x{} model for a rig of {}x{}", path,
                                   G->rows(), G->cols(), rig.num_axes(), rig.num_coils()));
    }
    out.gain_override = std::move(G);
    return out;
  } catch (const SetupError&) {
    throw;
  } catch (const std::exception& e) {
    throw SetupError(std::string("--coil-model: ") + e.what());
  }
}

}  // namespace

CoilModelResolution ResolveCoilModel(const Rig& rig, const LevitationOptions& o,
                                     LevitationSimConfig* cfg) {
  cfg->model_coils.clear();
  // The lab's coil model and its stated error (the localizers' residual gate allows for it):
  // the options' for the physical model or a file, the coil test's own residual otherwise;
  // never the world's coil_error, which no lab knows (issue 21).
  cfg->coil_model_label = "nominal coils";
  cfg->coil_model_uncertainty = o.coil_model_uncertainty;
  if (o.coil_model.empty() || o.coil_model == "physical") return {};
  const bool identify = o.coil_model.rfind("calibrated", 0) == 0;
  const bool empirical = o.coil_model.rfind("empirical", 0) == 0;
  if (!identify && !empirical) return LoadCoilModelFile(rig, o.coil_model, cfg);
  InPlaceCoilTestConfig t;
  t.frames_per_step = CoilTestFrames(o.coil_model, identify ? 10 : 9);
  t.empirical = empirical;
  t.sensor = cfg->sensor;
  t.coil_error = cfg->coil_error;
  t.seed = cfg->seed;
  t.plant_field = cfg->plant_field;
  t.model_field = cfg->model_field;
  InPlaceCoilTestResult r;
  try {
    r = RunInPlaceCoilTest(rig, t);
  } catch (const std::invalid_argument& e) {
    throw SetupError(std::string("--coil-model: ") + e.what());
  }
  CoilModelResolution out;
  if (empirical) {
    cfg->coil_model_label = "empirical G (in-place coil test)";
    cfg->coil_model_uncertainty = r.empirical_noise;
    out.summary = fmt::format(
        "coil model: in-place coil test ({} frames/step, {} sensor): empirical G off the plant "
        "by {:.2e} (physical model {:.2e})",
        t.frames_per_step, cfg->sensor, r.empirical_G_error, r.physical_G_error);
    out.gain_override = r.empirical_G;
    return out;
  }
  cfg->model_coils = r.identified_coils;
  cfg->coil_model_label = "identified coils (in-place coil test)";
  cfg->coil_model_uncertainty = r.identified_residual;
  const calib::CoilParameterError& e = r.identified_vs_plant;
  const calib::CoilParameterError& e0 = r.nominal_vs_plant;
  out.summary = fmt::format(
      "coil model: in-place coil test ({} frames/step, {} sensor), coils identified ({} "
      "failed): gain rms {:.2e} (nominal {:.2e}), centre rms {:.3f} mm ({:.3f}), tilt rms "
      "{:.3f} deg ({:.3f}); {}/{} within 3 sigma; G off the plant by {:.2e} (empirical {:.2e}, "
      "physical {:.2e})",
      t.frames_per_step, cfg->sensor, r.failed_coils, e.gain_rms, e0.gain_rms, e.centre_rms_m * 1e3,
      e0.centre_rms_m * 1e3, e.tilt_rms_rad * 180 / kPi, e0.tilt_rms_rad * 180 / kPi,
      e.within_3_sigma, e.coils, r.identified_G_error, r.empirical_G_error, r.physical_G_error);
  return out;
}

namespace {

/// The names of o.alongside (comma list, "none" or empty: none), the followed one left out.
std::vector<std::string> AlongsideLocalizers(const LevitationOptions& o) {
  std::vector<std::string> names;
  if (o.alongside == "none" || o.alongside.empty()) return names;
  const std::string& s = o.alongside;
  std::size_t start = 0;
  while (start <= s.size()) {
    const std::size_t comma = s.find(',', start);
    const std::string name =
        s.substr(start, comma == std::string::npos ? std::string::npos : comma - start);
    if (!name.empty()) {
      try {
        localize::LocalizerKindByName(name);
      } catch (const std::exception& e) {
        throw SetupError(std::string("--alongside: ") + e.what());
      }
      if (name != o.localizer) names.push_back(name);
    }
    if (comma == std::string::npos) break;
    start = comma + 1;
  }
  return names;
}

/// The controller's rates, gains, estimator and allocation rows from the options.
void SetController(const LevitationOptions& o, control::ControllerConfig* c) {
  c->rate_hz = o.rate_hz;
  c->position_natural_hz = o.position_hz;
  c->direction_natural_hz = o.direction_hz;
  c->position_integral_hz = o.integral_hz;
  int rows = o.allocation_rows;
  if (rows == 0) rows = std::isnan(o.field_along_axis_mT) ? 5 : 6;
  if (rows == 5 && !std::isnan(o.field_along_axis_mT)) {
    throw SetupError("--field-along-axis-mT: needs --allocation-rows 6");
  }
  c->field_along_axis_T =
      rows == 6 ? (std::isnan(o.field_along_axis_mT) ? 1.0 : o.field_along_axis_mT) * 1e-3
                : std::numeric_limits<double>::quiet_NaN();
  c->estimator_config.measurement_inflation = o.measurement_inflation;
  c->current_change_weight = o.current_change_weight;
  try {
    c->estimator = control::ParseEstimatorKind(o.estimator);
  } catch (const std::exception& e) {
    throw SetupError(std::string("--estimator: ") + e.what());
  }
  c->direction_integral_hz = o.integral_hz;
}

/// The alternation timing: defaults from the sensor's conversion window, the amplifier and the
/// lab's eddy lag (c->eddy_model_tau_s, not the world's: the lab times its windows by what it
/// believes, issue 21); given options override. Returns a warning ("" if none).
std::string SetAlternation(const Rig& rig, const LevitationOptions& o,
                           const sensors::SensorSpec& spec, LevitationSimConfig* c) {
  const Eigen::MatrixXd G = physics::GainMatrix(rig, physics::MakeCoilArray(rig, c->model_field));
  const AlternationTiming t =
      DeriveAlternationTiming(rig, spec, c->amplifier, G.size() > 0 ? G.cwiseAbs().maxCoeff() : 0.0,
                              c->eddy_model_tau_s, o.rate_hz, o.alt_period_ms * 1e-3);
  control::AlternationConfig& a = c->controller.alternation;
  a.settle_s = std::isnan(o.alt_settle_ms) ? t.settle_s : o.alt_settle_ms * 1e-3;
  a.window_s =
      std::isnan(o.alt_window_ms) ? a.settle_s + spec.conversion_window_s : o.alt_window_ms * 1e-3;
  if (std::isnan(o.alt_period_ms)) {
    a.period_s = t.period_s;
    if (!std::isnan(o.alt_window_ms) || !std::isnan(o.alt_settle_ms)) {
      // A window the user gave: the default period's duty rule applies to it.
      const double cycle = 1.0 / o.rate_hz;
      a.period_s = std::max(
          t.period_s, std::ceil(a.window_s / (1.0 - kDefaultDutyFloor) / cycle - 1e-9) * cycle);
    }
  } else {
    a.period_s = o.alt_period_ms * 1e-3;
  }
  if (a.window_s + 1e-12 < spec.conversion_window_s) {
    throw SetupError(fmt::format(
        "--alt-window-ms: a {:.2f} ms quiet window cannot hold the {} sensor's {:.2f} ms "
        "conversion at all",
        a.window_s * 1e3, spec.name, spec.conversion_window_s * 1e3));
  }
  return AlternationConversionProblem(a, spec);
}

}  // namespace

LevitationSimConfig BuildSimConfig(const Rig& rig, const LevitationOptions& o, std::uint64_t seed,
                                   std::string* warning) {
  if (warning != nullptr) warning->clear();
  LevitationSimConfig c;
  c.control_source = o.localizer;
  c.magnetic_localizers = AlongsideLocalizers(o);
  c.sensor = o.sensor;
  try {
    c.coil_error = ParseCoilModelError(o.coil_model_error);
  } catch (const std::exception& e) {
    throw SetupError(e.what());
  }
  c.seed = seed;
  c.duration_s = o.duration_s;
  SetController(o, &c.controller);
  c.amplifier.latency_s = o.latency_ms * 1e-3;
  c.amplifier.supply_V = o.supply_V;
  c.eddy_tau_s = std::isnan(o.eddy_ms) ? rig.eddy_tau_s : o.eddy_ms * 1e-3;
  c.eddy_model_tau_s = std::isnan(o.eddy_model_ms) ? rig.eddy_tau_s : o.eddy_model_ms * 1e-3;
  c.coil_model_uncertainty = o.coil_model_uncertainty;
  sensors::SensorSpec spec;
  try {
    spec = sensors::SensorSpecByName(o.sensor);
  } catch (const std::exception& e) {
    throw SetupError(std::string("--sensor: ") + e.what());
  }
  c.controller.alternation.enabled = o.alternation;
  if (o.alternation) {
    const std::string problem = SetAlternation(rig, o, spec, &c);
    if (!problem.empty() && warning != nullptr) *warning = "alternation: " + problem;
  }
  if (const std::string e = c.controller.Validate(); !e.empty()) throw SetupError(e);
  // The LQR's actuation delay: the latency plus the current loop's time constant L / (R + K).
  if (rig.num_coils() > 0) {
    const CoilSpec& coil = rig.coils.front();
    c.controller.actuation_delay_s =
        c.amplifier.latency_s +
        control::WheelerInductance_H(coil) / (coil.resistance_ohm + c.amplifier.loop_gain_ohm);
  }
  c.plant_field = o.exact_field ? physics::CoilModelKind::kExact : physics::CoilModelKind::kTable;
  c.realtime.enabled = !o.no_realtime;
  c.sensor_timing = sensors::SensorTimingByName(o.sensor_timing);
  c.localizer_latest_currents = o.localizer_currents == "latest";
  c.amplifier_errors.ripple_A = o.amp_ripple_mA * 1e-3;
  c.amplifier_errors.zero_offset_sigma_A = o.amp_offset_mA * 1e-3;
  c.path.kind = control::ParsePathKind(o.path);
  c.path.centre_m = Eigen::Vector3d(0.0, 0.0, rig.coil_top_z_m() + o.height_mm * 1e-3);
  return c;
}

}  // namespace magloc::sim
