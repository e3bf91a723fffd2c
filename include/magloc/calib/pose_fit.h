// A self-contained dipole pose fit (Ceres LM) used by the calibration and validation tools to
// turn frames into poses: the evaluation yardstick, independent of the live localizers.
//
// Model of valid axis i = 3 s + a:  f_i = axes_s.row(a) . B_dipole(p, u; sensor s) + c_i
// where c is the known coil field at each axis (T; the maglev term G I, or none). Residual
// (f_i - measured_i) / 1e-7 T. Direction u on ceres::SphereManifold<3> (no gimbal lock), or
// fixed (given orientation). Warm start from a previous pose; cold start from the best few
// points of a coarse workspace grid.
#pragma once

#include <Eigen/Core>

#include "magloc/core/pose.h"
#include "magloc/core/rig.h"
#include "magloc/sensors/sensor_array.h"

namespace magloc::calib {

struct PoseFitResult {
  MagnetPose pose;
  bool converged = false;
  int iterations = 0;
  double rms_residual_T = 0.0;
  int num_valid = 0;
};

/// One LM solve from `initial`. `coil_T` (size >= frame.num_axes()) may be null.
PoseFitResult FitPose(const Rig& rig, const sensors::SensorFrame& frame,
                      const Eigen::VectorXd* coil_T, const MagnetPose& initial,
                      bool fixed_direction = false, int max_iterations = 50);

/// Sequential localizer: warm-starts from the last estimate, cold-starts when the warm solve's
/// residual is implausible (> 3x the previous good one and > 0.03 G rms) or there is none.
class ChainedPoseFit {
 public:
  explicit ChainedPoseFit(const Rig& rig) : rig_(rig) {}
  PoseFitResult Solve(const sensors::SensorFrame& frame, const Eigen::VectorXd* coil_T = nullptr,
                      const Eigen::Vector3d* given_direction = nullptr);
  void Reset() { have_previous_ = false; }
  int cold_starts() const { return cold_starts_; }

 private:
  PoseFitResult ColdStart(const sensors::SensorFrame& frame, const Eigen::VectorXd* coil_T,
                          const Eigen::Vector3d* given_direction);
  const Rig& rig_;
  bool have_previous_ = false;
  MagnetPose previous_;
  double previous_rms_T_ = 0.0;
  int cold_starts_ = 0;
};

}  // namespace magloc::calib
