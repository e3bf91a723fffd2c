// Shared pieces of the levitation subcommands (sim levitate, sim study, bench control, demo).
#pragma once

#include <limits>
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
  double supply_V = 48.0;
  double height_mm = 40.0;  ///< Path centre height above the coil tops.
  bool exact_field = false;
};

void AddLevitationOptions(CLI::App* cmd, LevitationOptions* o);
control::LevitationSimConfig BuildSimConfig(const Rig& rig, const LevitationOptions& o,
                                            std::uint64_t seed);
control::LocalizerFactory MakeLocalizerFactory(double coil_model_error_fraction);
nlohmann::json ResultJson(const control::LevitationSimConfig& c,
                          const control::LevitationResult& r);
void PrintSummary(const control::LevitationSimConfig& c, const control::LevitationResult& r);
/// Runs the lockstep sim, paced to the wall clock unless o.lockstep; optional status line.
control::LevitationResult RunWithPacing(const Rig& rig, const control::LevitationSimConfig& cfg,
                                        const LevitationOptions& o, bool status_line);

}  // namespace magloc::app
