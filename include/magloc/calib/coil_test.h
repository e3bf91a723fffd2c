// The coil calibration test of section 4.2.2 (Tables 4-11 and 4-12), simulated and analysed.
//
// Sequence: each coil alone from -max to +max in `step` (0.1 A from -0.8 A to +0.8 A: 17
// steps), then adjacent pairs (i, i+1 mod N) through the same range together; a frame batch is
// recorded after each step. The whole sequence runs twice: without the magnet, then with it
// (the with-magnet run carries a tracker pose on MAGLOC_POSE_OPTOTRAK; that is how the
// analysis tells the runs apart).
//
// Models compared on the pair steps:
//   physical   b = G_model I (+ the dipole field of the magnet at the tracked pose)
//   empirical  b = b0 + G_emp I, with G_emp(k, i) the least-squares slope of axis k against
//              coil i's current over coil i's single steps (step-averaged frames, saturated axes
//              excluded), b0 the zero-current average of the same run (sensor offsets, and the
//              magnet in the with-magnet run). An entry with fewer than 4 unsaturated steps
//              falls back to G_model (counted).
// Relative error per axis component c in {x, y, z} = sum |measured - expected| / sum |measured|
// over pair steps and sensors, valid axes only (the thesis's "total error divided by the actual
// sensor reading"); also relative to the coil part alone, sum |err| / sum |measured - b0|.
#pragma once

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "magloc/core/pose.h"
#include "magloc/core/rig.h"
#include "magloc/localize/lm_localizer.h"
#include "magloc/sensors/recorded_sample.h"
#include "magloc/sensors/sensor_spec.h"

namespace magloc::calib {

struct CoilTestStep {
  Eigen::VectorXd currents_A;
  int coil_a = -1;  ///< Stepped coil (single and pair steps).
  int coil_b = -1;  ///< Second coil of a pair step, -1 for a single step.
};

std::vector<CoilTestStep> CoilTestSequence(int num_coils, double max_A = 0.8, double step_A = 0.1);

/// The sensors of the simulated test (sensors::SensorModel, instantaneous: the steps are static).
struct CoilTestSimOptions {
  int frames_per_step = 8;
  double rate_hz = 160.0;
  double noise_T = 2e-7;
  double lsb_T = 1e-4 / 230.0;
  int max_count = 2047;
  double range_T = 0.0;  ///< Rated range (masked beyond; 0 = none). HMC5983 gain 7: 8.1e-4.
  /// Per-chip offset after an exposure beyond range_T, until the next set/reset (sensor_spec.h).
  double overload_offset_sigma_T = 0.0;
  double set_reset_period_s = 0.0;
  std::uint64_t seed = 1;
  MagnetPose magnet;  ///< Where the magnet sits in the with-magnet run.
  CoilTestSimOptions() { magnet.position_m = Eigen::Vector3d(0.005, -0.02, 0.08); }
};

/// Simulates both runs against the true gain matrix `true_G` (3S x N): the magnet as a dipole
/// in the with-magnet run, none in the other. One sample per frame, in time order, with the
/// step's currents, and in the with-magnet run the magnet pose as the tracker's truth (that is
/// how the analysis tells the runs apart). bus::WriteSamples writes them as a log:
/// MAGLOC_CURRENTS at each step, MAGLOC_FRAME_RAW for each frame, MAGLOC_POSE_OPTOTRAK.
std::vector<sensors::RecordedSample> SimulateCoilTest(
    const Rig& rig, const Eigen::MatrixXd& true_G, const CoilTestSimOptions& options,
    const std::function<void(int, int)>& progress = nullptr);

struct RelativeError {
  Eigen::Vector3d per_axis = Eigen::Vector3d::Zero();  ///< x, y, z components.
  double overall = 0.0;
  Eigen::Vector3d coil_part = Eigen::Vector3d::Zero();  ///< Relative to the coil field alone.
  double coil_part_overall = 0.0;
  std::int64_t samples = 0;
};

struct LocalizationDuringTest {
  int steps = 0;
  int failed = 0;    ///< No converged fit inside the workspace.
  int rejected = 0;  ///< Converged, but the runtime localizer's residual gate rejects it.
  Eigen::Vector3d mean_estimate_m = Eigen::Vector3d::Zero();
  Eigen::Vector3d truth_m = Eigen::Vector3d::Zero();
  /// Over the converged fits (rejected ones included: their pose is the fit's).
  double mean_position_error_m = 0.0;
  double median_position_error_m = 0.0;
};

struct CoilTestAnalysis {
  int num_steps_without = 0, num_steps_with = 0;
  Eigen::MatrixXd empirical_G;      ///< 3S x N (T/A), from the no-magnet single steps.
  Eigen::VectorXd baseline_T;       ///< Zero-current average without the magnet.
  int fallback_entries = 0;         ///< Entries of empirical_G taken from the model.
  /// Per entry of empirical_G, the unsaturated single steps its slope used (0: fell back).
  Eigen::MatrixXi empirical_steps;
  RelativeError physical_without, physical_with, empirical_without, empirical_with;
  LocalizationDuringTest localize_physical, localize_empirical;
  /// Noise floor: rms over axes of the spread of frames within a step (T), and the predicted
  /// 1-sigma error of an empirical gain from it (T/A).
  double frame_noise_T = 0.0;
  double predicted_gain_sigma_TpA = 0.0;
  double saturated_fraction = 0.0;  ///< Of axis readings in the single steps.
  /// Per step (in log order, both runs): measured average and the two models' expectations
  /// (T, 3S columns), whether the magnet was present, and whether an axis was valid.
  Eigen::MatrixXd trace_measured, trace_physical, trace_empirical;
  Eigen::MatrixXi trace_valid;
  std::vector<bool> trace_magnet;
  std::vector<Eigen::VectorXd> trace_currents;
};

/// Analyses the samples of a coil test (SimulateCoilTest, or a recording's) against the
/// physical gain matrix `model_G`. Table 4-12's localization runs the runtime's maglev localizer
/// (localize::RuntimeLocalizerOptions for `sensor`, the sensor that read the test) on each pair
/// step's average. @throws std::invalid_argument when the samples hold no coil-test steps.
CoilTestAnalysis AnalyzeCoilTest(const Rig& rig,
                                 const std::vector<sensors::RecordedSample>& samples,
                                 const Eigen::MatrixXd& model_G, const sensors::SensorSpec& sensor,
                                 const std::function<void(int, int)>& progress = nullptr);

/// Per-entry relative error of a gain matrix against the truth, over entries whose true field
/// at 0.8 A is within the sensor range: median and rms of |G - G_true| / |G_true| weighted by
/// |G_true| (sum |dG| / sum |G_true|).
double GainMatrixRelativeError(const Eigen::MatrixXd& G, const Eigen::MatrixXd& true_G,
                               double max_field_T = 8.1e-4, double current_A = 0.8);

/// Saves / loads an empirical coil model (G in gauss per ampere, sensor-major rows) as YAML.
void SaveCoilModel(const Eigen::MatrixXd& G, const Eigen::VectorXd& baseline_T,
                   const std::string& description, const std::string& path);
Eigen::MatrixXd LoadCoilModel(const std::string& path, Eigen::VectorXd* baseline_T = nullptr);

}  // namespace magloc::calib
