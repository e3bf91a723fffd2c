// One calibration run (`magloc calibrate`, Table 3-5 items 6-8): the samples with truth split
// into training and held-out blocks, the array calibration fitted on the training frames, and
// the held-out frames localized with the runtime's localizer before and after it. The caller
// loads the log, the rig and the coil model and prints or saves the result; this module never
// touches a file.
//
// A run that cannot produce a usable calibration throws CalibrationRunFailed with the counts
// that say why (too few readable frames, too few to hold out, no held-out frame localized with
// the fit, none accepted by the runtime localizer's gates, or a fit that makes the held-out
// error worse than the raw frames): a figure is never computed over nothing.
#pragma once

#include <cstddef>
#include <functional>
#include <stdexcept>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "magloc/calib/array_fit.h"
#include "magloc/calib/calibration.h"
#include "magloc/core/rig.h"
#include "magloc/sensors/recorded_sample.h"

namespace magloc::physics {
class CoilArrayField;
}

namespace magloc::calib {

struct CalibrationRunConfig {
  DataKind kind = DataKind::kOptotrak;
  int block_frames = 10;  ///< Held-out split: blocks of this many consecutive frames ...
  int every_blocks = 5;   ///< ... of which every this-many-th is held out.
  bool fit_position = true;
  bool fit_polynomial = true;
  /// "" when usable, else "--flag: what is wrong" (the CLI's flag names).
  std::string Validate() const;
};

/// The coil model's gain matrix (3S x N, T/A) at the sensor sites of `rig`: called with the
/// nominal rig for the fit's "before" and with the calibrated sensor positions for "after" (a
/// measured gain matrix that cannot move with the sensors returns itself both times).
using GainAtSensors = std::function<Eigen::MatrixXd(const Rig& rig)>;

/// What maglev data need beside the samples (unused for velmex and optotrak data).
struct CoilModelForFit {
  const physics::CoilArrayField* coils = nullptr;  ///< The fit's coil term.
  GainAtSensors gain;                              ///< The validation localizer's G.
};

struct CalibrationRunProgress {
  std::function<void(int done, int total)> fit;       ///< Once per sensor.
  std::function<void(int done, int total)> validate;  ///< Over both held-out passes.
};

struct CalibrationRunResult {
  ArrayCalibration calibration;
  std::vector<SensorFitReport> reports;  ///< One per sensor.
  ErrorSummary before;                   ///< Held-out frames, raw.
  ErrorSummary after;                    ///< Held-out frames through the calibration.
  std::size_t training_frames = 0;
  std::size_t held_out_frames = 0;
  int unfitted_sensors = 0;       ///< Sensors without one valid reading (left identity).
  double fit_rms_before_T = 0.0;  ///< Fit residual over all sensors, rms, T.
  double fit_rms_after_T = 0.0;
};

/// The run produced nothing usable; what() gives the counts.
class CalibrationRunFailed : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// Runs the calibration on `with_truth` (every sample has a truth pose; `name` labels them in
/// messages, e.g. the log's path). @throws std::invalid_argument for an invalid config or
/// maglev data without a coil model, CalibrationRunFailed as above.
CalibrationRunResult RunCalibration(const Rig& rig,
                                    const std::vector<sensors::RecordedSample>& with_truth,
                                    const CalibrationRunConfig& config,
                                    const CoilModelForFit& coil_model, const std::string& name,
                                    const CalibrationRunProgress& progress = {});

/// A fitted calibration against the one injected into a simulation, rms over the sensors both
/// hold: the size of the injected error and what is left of it after the fit.
struct CalibrationComparison {
  int sensors = 0;
  double rotation_injected_rad = 0.0, rotation_residual_rad = 0.0;
  double position_injected_m = 0.0, position_residual_m = 0.0;
  double gain_injected = 0.0, gain_residual = 0.0;
  double offset_injected_T = 0.0, offset_residual_T = 0.0;
};

CalibrationComparison CompareCalibrations(const ArrayCalibration& injected,
                                          const ArrayCalibration& fitted);

}  // namespace magloc::calib
