// The setup of a levitation run from plain options: the one place that turns what a user asks
// for (LevitationOptions: the flags of `sim levitate`, `demo`, `levitate`, the study's cells and
// the plant bridge) into the run's config (LevitationSimConfig: the world, the lab's model and
// the runtime), the lab's coil model (ResolveCoilModel) and its localizers
// (MakeLocalizerFactory). The CLI only maps flags onto LevitationOptions; Python and tests build
// the same struct.
#pragma once

#include <cstdint>
#include <limits>
#include <memory>
#include <stdexcept>
#include <string>

#include <Eigen/Core>

#include "magloc/core/rig.h"
#include "magloc/sim/sim_run.h"

namespace magloc::sim {

/// A setup that cannot be built from its options (an unknown name, a combination that does not
/// go together). The message names the option as the CLI spells it.
class SetupError : public std::invalid_argument {
 public:
  using std::invalid_argument::invalid_argument;
};

/// What a levitation run is asked to be (defaults are `magloc sim levitate`'s).
struct LevitationOptions {
  std::string localizer = "optotrak";
  std::string alongside = "maglev";
  std::string sensor = "hmc5983";
  std::string coil_model_error = "realistic";
  bool alternation = false;
  /// Alternation timing (ms); NaN = derived from the sensor's conversion window and the
  /// amplifier (sim/alternation_timing.h).
  double alt_period_ms = std::numeric_limits<double>::quiet_NaN();
  double alt_window_ms = std::numeric_limits<double>::quiet_NaN();
  double alt_settle_ms = std::numeric_limits<double>::quiet_NaN();
  std::string path = "circle";
  double duration_s = 10.0;
  bool lockstep = false;
  double rate_hz = 800.0;
  double latency_ms = 0.5;
  double position_hz = 12.0;
  double direction_hz = 40.0;
  double integral_hz = 0.0;
  double field_along_axis_mT = std::numeric_limits<double>::quiet_NaN();
  std::string estimator = "kalman";  ///< kalman | alpha-beta.
  /// Kalman: localizer sigmas times this. A localizer's covariance knows nothing of the coil-
  /// model error, nor a real-time loop's timing jitter; at 1 the filter passes the pose noise
  /// into the currents (Optotrak circle: current step p95 0.99 A; at 4 about 0.3-0.45 A for
  /// the same tracking within a few um) and loses the magnet in real time on a shared machine.
  double measurement_inflation = 4.0;
  double current_change_weight = 4.0;  ///< Kalman: allocation change penalty rho.
  int allocation_rows = 0;             ///< 5 | 6; 0 = 6 if a field along the axis is given, else 5.
  double supply_V = 48.0;
  double height_mm = 40.0;  ///< Path centre height above the coil tops.
  bool exact_field = false;
  /// The lab's coil model: "physical" (the rig's nominal coils), "calibrated[:FRAMES]" (run the
  /// coil test of section 4.2.2 on the simulated plant first, FRAMES frames per step, and
  /// identify the coils: localizers and controller use them), "empirical[:FRAMES]" (the same
  /// test's empirical G, localizers only), or a file (coil-test --save-model / --save-coils).
  std::string coil_model = "physical";
  /// The lab's stated relative error of the physical model or a model file (the localizers'
  /// residual gate allows for it); a calibrated or empirical model states its coil test's own
  /// residual instead. 0.02: the coils' gain tolerance.
  double coil_model_uncertainty = 0.02;
  /// "window" (a reading averages its conversion window) | "instant".
  std::string sensor_timing = "window";
  /// Eddy-current lag of the coil field at the sensors (ms); NaN = the rig's sensor_board value.
  double eddy_ms = std::numeric_limits<double>::quiet_NaN();
  /// The localizers' model of that lag (ms); NaN = the rig's value.
  double eddy_model_ms = std::numeric_limits<double>::quiet_NaN();
  /// Amplifier PWM ripple amplitude (mA, per coil x U(0.5, 1.5), 20 kHz) and zero offset (mA,
  /// 1 sigma per coil), as the sensors see them.
  double amp_ripple_mA = 10.0;
  double amp_offset_mA = 2.0;
  /// "window" (G x the measured currents averaged over the frame's window) | "latest".
  std::string localizer_currents = "window";
  /// Real-time runs: no SCHED_FIFO / mlockall attempt (plain threads).
  bool no_realtime = false;
};

/// The run's config from its options and seed: controller, amplifier, alternation timing
/// (derived from the sensor and the amplifier unless given), the LQR's actuation delay, the
/// world's errors and the path. A problem with the alternation timing that does not stop the
/// run is returned in `warning` ("" if none).
/// @throws SetupError for options that do not make a run.
LevitationSimConfig BuildSimConfig(const Rig& rig, const LevitationOptions& o, std::uint64_t seed,
                                   std::string* warning = nullptr);

/// The lab's coil model, resolved from o.coil_model.
struct CoilModelResolution {
  /// The gain matrix the localizers get instead of the model coils' (an empirical G:
  /// "empirical" or a G file), or null.
  std::shared_ptr<const Eigen::MatrixXd> gain_override;
  /// One line on the in-place coil test's figures ("" when none ran).
  std::string summary;
};
/// Resolves o.coil_model: sets cfg->model_coils (identified coils: "calibrated", or a coils
/// file), cfg->coil_model_label and cfg->coil_model_uncertainty (the lab's stated error of the
/// model: o.coil_model_uncertainty, or the coil test's own residual) and returns the gain
/// override and the in-place coil test's summary.
/// @throws SetupError for a bad model spec or file.
CoilModelResolution ResolveCoilModel(const Rig& rig, const LevitationOptions& o,
                                     LevitationSimConfig* cfg);

/// FRAMES of "calibrated[:FRAMES]" / "empirical[:FRAMES]" (default 32); `prefix` is the length
/// of the model's name. @throws SetupError for a bad FRAMES.
int CoilTestFrames(const std::string& spec, std::size_t prefix);

/// The runtime's magnetic localizers (localize::RuntimeLocalizerOptions), their residual gate
/// allowing a coil model wrong by `coil_model_error_fraction`: the lab's stated error
/// (LevitationSimConfig::coil_model_uncertainty, after ResolveCoilModel), never the world's.
/// `gain_override`: the localizers subtract this G instead of the model rig's (null: model).
LocalizerFactory MakeLocalizerFactory(
    double coil_model_error_fraction,
    std::shared_ptr<const Eigen::MatrixXd> gain_override = nullptr);

}  // namespace magloc::sim
