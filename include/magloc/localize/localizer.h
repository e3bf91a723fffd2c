// Localizer: estimates the magnet pose from one SensorFrame (plus, for the maglev localizer,
// the coil currents in force when the frame was sampled, and for the given-orientation
// localizer the known direction). Implementations are pure and single-threaded; the
// application layer runs each one in its own thread and publishes its estimates.
#pragma once

#include <cstdint>
#include <string>

#include <Eigen/Core>

#include "magloc/core/pose.h"
#include "magloc/sensors/sensor_array.h"

namespace magloc::localize {

enum class EstimateStatus : std::int8_t {
  kOk = 0,
  kNotConverged = 1,
  kImplausible = 2,  ///< Outside the workspace or residual too large; `reason` says which.
  kNoData = 3,       ///< Too few valid axes to fit.
  kColdStart = 4,    ///< Found by a cold start, not yet confirmed by a warm solve.
};
const char* ToString(EstimateStatus s);

struct PoseEstimate {
  std::int64_t utime_sample = 0;
  MagnetPose pose;
  EstimateStatus status = EstimateStatus::kNoData;
  std::string reason;  ///< Empty when ok. (Short; assigned from string literals in hot paths.)
  int iterations = 0;
  double cost = 0.0;          ///< Final 0.5 |r|^2 (weighted residual when weighting is on).
  double solve_time_s = 0.0;
  /// Covariance of (x, y, z [m], two tangent angles of the direction [rad]) from the
  /// Jacobian at the solution: sigma^2 (J^T J)^-1.
  Eigen::Matrix<double, 5, 5> covariance = Eigen::Matrix<double, 5, 5>::Zero();
  bool good() const { return status == EstimateStatus::kOk; }
};

/// What a solve may use besides the frame.
struct LocalizerInput {
  const sensors::SensorFrame* frame = nullptr;
  /// Coil currents (A) in force at frame time; required by the maglev localizer.
  const Eigen::VectorXd* currents_A = nullptr;
  /// Known magnet direction (IMU); required by the given-orientation localizer.
  const Eigen::Vector3d* given_direction = nullptr;
};

class Localizer {
 public:
  virtual ~Localizer() = default;
  /// Short name: "dipole", "maglev", "given-orientation".
  virtual std::string name() const = 0;
  /// One estimate from one frame. Warm-starts from the previous good estimate; cold-starts
  /// (searches the workspace) when there is none or the warm solve fails.
  virtual PoseEstimate Solve(const LocalizerInput& input) = 0;
  /// Forget the previous estimate: the next Solve cold-starts.
  virtual void Reset() = 0;
};

}  // namespace magloc::localize
