// Shared by the log-reading commands (record, replay, export, calibrate, error, coil-test):
// loading logs, calibrations and coil models with the CLI's checks and messages (a bad input
// file is a UsageError: exit 2), and the JSON of their summaries.
#pragma once

#include <functional>
#include <string>

#include <Eigen/Core>
#include <nlohmann/json.hpp>

#include "magloc/app/cli.h"
#include "magloc/bus/recording.h"
#include "magloc/calib/array_fit.h"
#include "magloc/calib/calibration.h"
#include "magloc/core/rig.h"
#include "magloc/localize/lm_localizer.h"
#include "magloc/physics/coil_field.h"

namespace magloc::app {

/// The rig's coils with the tabulated field model (the exact one when no table fits).
physics::CoilArrayField MakeCoils(const Rig& rig);
/// True for an identified-coils file (coil-test --save-coils).
bool IsCoilsFile(const std::string& path);
/// The rig with the coils of an identified-coils file, or as it is.
Rig WithCoilModel(const Rig& rig, const std::string& coil_model_path);
/// G of the rig's (or identified) coils, or the measured matrix of a coil-model file, checked
/// against the rig's size.
Eigen::MatrixXd ModelGainMatrix(const Rig& rig, const std::string& coil_model_path);
/// Every log a command reads comes through here: a regular file, the libraries' stderr kept
/// out of the terminal (--verbose shows it), holding frames. `tap` sees every event.
bus::Recording LoadLog(const std::string& path, bool quiet, const bus::EventTap& tap = nullptr);
/// The log's frames and currents must have the rig's sizes; non-finite reference poses and
/// currents are dropped with a counted warning.
void CheckLogForRig(bus::Recording* rec, const Rig& rig, const std::string& path);
calib::ArrayCalibration LoadCal(const std::string& path);
/// A calibration for `rig`: one entry per sensor of the rig.
calib::ArrayCalibration LoadCal(const std::string& path, const Rig& rig);
nlohmann::json ReportJson(const bus::LogReadReport& r);
/// Figures over the converged frames only; with none they are null.
nlohmann::json SummaryJson(const calib::ErrorSummary& s);
/// SummaryJson plus the gates' "rejected" and "accepted" counts.
nlohmann::json CalibSummaryJson(const calib::ErrorSummary& s);
/// The runtime's localizer options for calibration data read by the HMC5983.
localize::LocalizerOptions CalibrationLocalizer(localize::LocalizerKind kind);
std::function<void(int, int)> ProgressFn(Progress* p);

}  // namespace magloc::app
