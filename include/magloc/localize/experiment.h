// A simulated localization experiment (section 4.1): a SimulatedSensorArray driven along a
// magnet path, with coil currents in the readings, feeding one LmLocalizer; errors against the
// truth. Pure and seeded: the same config gives the same numbers (except solves_per_second).
//
// Paths: kTrajectory (sensors::HandTrajectory, warm starts frame to frame, dt 2 ms like the
// thesis's Optotrak recording) or kRandom (sensors::RandomWorkspacePose, independent frames:
// the localizer is Reset() before every frame, so every frame is a cold start).
// Coils: kOff; kRandom (each current uniform in +-limit, new every frame); kLevitation (the
// minimum-norm currents that hold the magnet at its pose against gravity with zero torque,
// A(pose) I = [0 0 m g 0 0 0], via physics::WrenchMatrix, clipped to +-limit).
#pragma once

#include <array>
#include <cstdint>
#include <functional>

#include <Eigen/Core>

#include "magloc/core/rig.h"
#include "magloc/localize/lm_localizer.h"
#include "magloc/sensors/simulated_array.h"

namespace magloc::physics {
class CoilArrayField;
}

namespace magloc::localize {

enum class PathKind { kRandom, kTrajectory };
enum class CoilPattern { kOff, kRandom, kLevitation };
PathKind PathKindByName(const std::string& name);        ///< @throws std::invalid_argument
CoilPattern CoilPatternByName(const std::string& name);  ///< @throws std::invalid_argument

struct ExperimentConfig {
  LocalizerOptions localizer;
  sensors::SimulatedArrayConfig array;
  PathKind path = PathKind::kTrajectory;
  CoilPattern coils = CoilPattern::kOff;
  int frames = 1000;
  double dt_s = 0.002;
  std::uint64_t seed = 1;
  /// Position error above which a frame counts as failed (m).
  double failure_threshold_m = 0.010;
};

struct ErrorStats {
  double mean = 0, median = 0, p95 = 0, max = 0;
};
/// Mean, median, 95th percentile (nearest rank) and max of `values` (all zero when empty).
ErrorStats ComputeStats(std::vector<double> values);

struct ExperimentResult {
  ErrorStats position_error_mm;
  ErrorStats orientation_error_rad;
  double failure_rate = 0;  ///< Share of frames with no pose or position error > threshold.
  double solves_per_second = 0;
  double mean_iterations = 0;
  int frames = 0;
  std::array<int, 5> status_counts{};  ///< Indexed by EstimateStatus.
  double max_frame_time_s = 0;
};

/// Runs the experiment. `gain_matrix` is the rig's G (needed unless coils are off and the
/// localizer is not kMaglev); `coil_array` is needed for kLevitation. `progress(done)` is called
/// every few hundred frames when set.
/// @throws std::invalid_argument for an inconsistent config.
ExperimentResult RunLocalizeExperiment(const Rig& rig, const ExperimentConfig& config,
                                       const Eigen::MatrixXd& gain_matrix,
                                       const physics::CoilArrayField* coil_array,
                                       const std::function<void(long)>& progress = nullptr);

/// Minimum-norm currents holding a magnet at `pose` against gravity (zero torque), clipped to
/// each coil's limit.
Eigen::VectorXd LevitationCurrents(const Rig& rig, const physics::CoilArrayField& coils,
                                   const MagnetPose& pose);

}  // namespace magloc::localize
