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

#include "magloc/bus/recording.h"
#include "magloc/calib/calibration.h"
#include "magloc/core/rig.h"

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
ArrayCalibration FitArrayCalibration(const Rig& rig, const std::vector<bus::RecordedSample>& train,
                                     const FitOptions& options,
                                     std::vector<SensorFitReport>* reports = nullptr,
                                     const std::function<void(int, int)>& progress = nullptr);

/// Held-out split: samples in blocks of `block`; every `every`-th block is held out.
void SplitHeldOut(const std::vector<bus::RecordedSample>& all, int block, int every,
                  std::vector<bus::RecordedSample>* train, std::vector<bus::RecordedSample>* held);

struct FrameError {
  std::int64_t utime_sample = 0;
  MagnetPose truth;
  MagnetPose estimate;
  bool ok = false;
  double position_error_m = 0.0;
  double orientation_error_rad = 0.0;
  int num_valid = 0;
};

struct ErrorSummary {
  int frames = 0;
  int failed = 0;
  double mean_position_error_m = 0.0;
  double median_position_error_m = 0.0;
  double p95_position_error_m = 0.0;
  double max_position_error_m = 0.0;
  double mean_orientation_error_rad = 0.0;
};

/// Localizes every sample with truth (ChainedPoseFit) after applying `calibration` (null =
/// raw) to the frame and the rig, subtracting the coil field G I when `gain_matrix` (3S x N,
/// T/A, nominal axes) is given and the sample has currents; with `given_orientation` the
/// truth direction is given. `progress(done, total)` every 50 frames.
std::vector<FrameError> LocalizeAndCompare(const Rig& rig, const std::vector<bus::RecordedSample>& samples,
                                           const ArrayCalibration* calibration,
                                           const Eigen::MatrixXd* gain_matrix,
                                           bool given_orientation = false,
                                           const std::function<void(int, int)>& progress = nullptr);

ErrorSummary Summarize(const std::vector<FrameError>& errors);

/// Per-frame errors as CSV (mm, rad; Table 3-5 items 9-13, "error.csv").
void WriteErrorCsv(const std::vector<FrameError>& errors, const std::string& path);

}  // namespace magloc::calib
