// Fitting the array calibration (calibration.h) from frames with ground-truth poses, and
// measuring localization error before/after on held-out frames (section 4.2.1, Table 4-8).
//
// The fit: for each sensor s independently (the truth poses are given, so sensors do not
// couple), ceres::Problem over w_s (3), dp_s (3), and per axis offset, g1, g2, g3 (4 x 3), one
// AutoDiffCostFunction residual block per frame:
//   r = (SensorForward(params, A_s, B_magnet(truth; p_s + dp_s) + B_coil) - measured) / sigma
// with invalid (saturated) axes contributing zero, plus weak Gaussian priors (g2, g3 ~ N(0,
// 0.05), w ~ N(0, 0.2 rad), dp ~ N(0, 5 mm)) that keep the poorly excited higher-order terms
// well posed when the data span only a fraction of a gauss. The coil term, when currents were
// recorded, is the coil model's field at the nominal site plus its gradient times dp.
#pragma once

#include <functional>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "magloc/calib/calibration.h"
#include "magloc/core/rig.h"
#include "magloc/localize/lm_localizer.h"
#include "magloc/sensors/recorded_sample.h"

namespace magloc::physics {
class CoilArrayField;
}

namespace magloc::calib {

/// Which calibration dataset (Table 3-5 items 6-8 / 11-13).
enum class DataKind { kVelmex, kOptotrak, kMaglev };
/// "velmex" | "optotrak" | "maglev". @throws std::invalid_argument.
DataKind DataKindByName(const std::string& name);

struct FitOptions {
  bool fit_rotation = true;
  bool fit_position = true;
  bool fit_polynomial = true;
  double noise_T = 2e-7;          ///< Residual scale (1 sigma of a reading).
  int max_iterations = 100;
  /// Coil model for datasets with currents (maglev); null = coils ignored.
  const physics::CoilArrayField* coils = nullptr;
};

struct SensorFitReport {
  int frames = 0;
  int iterations = 0;
  double rms_before_T = 0.0;
  double rms_after_T = 0.0;
  bool converged = false;
};

/// Fits from the samples with truth. `progress(done, total)` is called once per sensor.
/// @throws std::invalid_argument when fewer than 20 samples have truth.
ArrayCalibration FitArrayCalibration(const Rig& rig,
                                     const std::vector<sensors::RecordedSample>& train,
                                     const FitOptions& options,
                                     std::vector<SensorFitReport>* reports = nullptr,
                                     const std::function<void(int, int)>& progress = nullptr);

/// Held-out split: samples in blocks of `block`; every `every`-th block is held out.
void SplitHeldOut(const std::vector<sensors::RecordedSample>& all, int block, int every,
                  std::vector<sensors::RecordedSample>* train,
                  std::vector<sensors::RecordedSample>* held);

struct FrameError {
  std::int64_t utime_sample = 0;
  MagnetPose truth;
  MagnetPose estimate;
  /// The localizer's fit converged (a tolerance met, not the iteration limit) inside the
  /// workspace; the pose and errors below are that fit's. False: no data, not converged, or
  /// a fit that left the workspace (localize: "outside space").
  bool ok = false;
  /// Converged and inside the runtime localizer's gates (workspace, residual): an estimate the
  /// runtime would use. Uncalibrated frames typically fail the residual gate.
  bool accepted = false;
  localize::EstimateStatus status = localize::EstimateStatus::kNoData;
  std::string reason;  ///< The localizer's reason when not accepted ("residual high", ...).
  double position_error_m = 0.0;
  double orientation_error_rad = 0.0;
  /// The reference pose can be scored: a finite position within kMaxReferenceDistance_m of
  /// the array, a finite non-zero direction. An error against anything else is no figure.
  bool position_scored = true;
  bool orientation_scored = true;
  int num_valid = 0;
};

/// A reference position farther than this from the array's origin is no pose of a rig (a rig's
/// workspace is at most a metre, core/rig.cpp): the frame is counted, not scored.
inline constexpr double kMaxReferenceDistance_m = 1.0;

struct ErrorSummary {
  int frames = 0;
  int failed = 0;    ///< No converged fit inside the workspace.
  int rejected = 0;  ///< Converged but outside the gates (counted in the errors below).
  /// Converged frames with a position / orientation error (FrameError::*_scored): the figures
  /// below are over these; the others are counted here and have none.
  int position_scored = 0;
  int orientation_scored = 0;
  double mean_position_error_m = 0.0;
  double median_position_error_m = 0.0;
  double p95_position_error_m = 0.0;
  double max_position_error_m = 0.0;
  double mean_orientation_error_rad = 0.0;
};

/// Localizes every sample with truth with the runtime's localizer (localize::LmLocalizer with
/// `localizer`, normally localize::RuntimeLocalizerOptions: the options the runtime flies
/// with), in sample order (warm starts from frame to frame, as live), after the array
/// calibration `calibration` (null = raw frames) through FrameCalibration, on the rig with the
/// calibrated sensor positions. `gain_matrix` (3S x N, T/A, at those positions) is the coil
/// model the maglev localizer subtracts (G I, for samples with currents) and the
/// given-orientation localizer too when given; the given-orientation localizer gets the truth
/// direction. `progress(done, total)` every 50 frames.
/// @throws std::invalid_argument for kind maglev without a gain matrix, or a mis-sized one.
std::vector<FrameError> LocalizeAndCompare(const Rig& rig,
                                           const std::vector<sensors::RecordedSample>& samples,
                                           const ArrayCalibration* calibration,
                                           const Eigen::MatrixXd* gain_matrix,
                                           const localize::LocalizerOptions& localizer,
                                           const std::function<void(int, int)>& progress = nullptr);

ErrorSummary Summarize(const std::vector<FrameError>& errors);

/// Per-frame errors as CSV (mm, rad; Table 3-5 items 9-13, "error.csv").
void WriteErrorCsv(const std::vector<FrameError>& errors, const std::string& path);

}  // namespace magloc::calib
