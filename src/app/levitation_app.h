// Shared pieces of the levitation subcommands (sim levitate, sim study, bench control, demo).
#pragma once

#include <limits>
#include <memory>
#include <string>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include "magloc/control/levitation_sim.h"

namespace magloc::app {

/// Flags shared by the levitation subcommands (defaults are `magloc sim levitate`'s).
struct LevitationOptions {
  std::string localizer = "optotrak";
  std::string alongside = "maglev";
  std::string sensor = "hmc5983";
  std::string coil_model_error = "realistic";
  bool alternation = false;
  double alt_period_ms = 20.0;
  double alt_window_ms = 6.0;
  double alt_settle_ms = 3.0;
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
  double measurement_inflation = 1.0;  ///< Kalman: localizer sigmas times this.
  double current_change_weight = 4.0;  ///< Kalman: allocation change penalty rho.
  int allocation_rows = 0;           ///< 5 | 6; 0 = 6 if a field along the axis is given, else 5.
  double supply_V = 48.0;
  double height_mm = 40.0;  ///< Path centre height above the coil tops.
  bool exact_field = false;
  /// The coil model the magnetic localizers subtract: "physical" (the rig's nominal model),
  /// "calibrated[:FRAMES]" (run the coil test of section 4.2.2 on the simulated plant first and
  /// use the fitted empirical G, FRAMES frames per step), or a file from coil-test --save-model.
  std::string coil_model = "physical";
};

/// The gain matrix the localizers get instead of the physical model's, or null for "physical".
/// "calibrated" prints one line about the in-place coil test unless `quiet`.
std::shared_ptr<const Eigen::MatrixXd> ResolveCoilModel(const Rig& rig, const LevitationOptions& o,
                                                        const control::LevitationSimConfig& cfg,
                                                        bool quiet);

void AddLevitationOptions(CLI::App* cmd, LevitationOptions* o);
control::LevitationSimConfig BuildSimConfig(const Rig& rig, const LevitationOptions& o,
                                            std::uint64_t seed);
/// `gain_override`: the localizers subtract this G instead of the model rig's (null: model).
control::LocalizerFactory MakeLocalizerFactory(
    double coil_model_error_fraction,
    std::shared_ptr<const Eigen::MatrixXd> gain_override = nullptr);
nlohmann::json ResultJson(const control::LevitationSimConfig& c,
                          const control::LevitationResult& r);
void PrintSummary(const control::LevitationSimConfig& c, const control::LevitationResult& r);
/// Runs the lockstep sim, paced to the wall clock unless o.lockstep; optional status line.
control::LevitationResult RunWithPacing(const Rig& rig, const control::LevitationSimConfig& cfg,
                                        const LevitationOptions& o, bool status_line);

}  // namespace magloc::app
