// A test oracle for the product localizer (localize::LmLocalizer): the same dipole pose fit
// written independently, with a Ceres AutoDiffCostFunction and a ceres::Problem (DENSE_QR LM,
// tight tolerances), so that a test can check the localizer's analytic residual and Jacobian
// and its solutions against automatic differentiation on the same frames. Never used by the
// product.
//
// Model of valid axis i = 3 s + a:  f_i = axes_s.row(a) . B_dipole(p, u; sensor s) + c_i
// where c is the known coil field at each axis (T; the maglev term G I, or none). Residual
// (f_i - measured_i) / 1e-7 T, the same weight on every valid axis (which is the localizer's
// noise weighting for a sensor whose sigma does not depend on the reading). Direction u on
// ceres::SphereManifold<3>, or fixed (given orientation).
#pragma once

#include <Eigen/Core>

#include "magloc/core/pose.h"
#include "magloc/core/rig.h"
#include "magloc/sensors/sensor_array.h"

namespace magloc::testing {

struct AutodiffFitResult {
  MagnetPose pose;
  /// Ceres reported CONVERGENCE (a tolerance met; the iteration limit is not convergence).
  bool converged = false;
  int iterations = 0;
  double rms_residual_T = 0.0;
  int num_valid = 0;
};

/// One LM solve from `initial`. `coil_T` (size >= frame.num_axes()) may be null.
AutodiffFitResult AutodiffFitPose(const Rig& rig, const sensors::SensorFrame& frame,
                                  const Eigen::VectorXd* coil_T, const MagnetPose& initial,
                                  bool fixed_direction = false, int max_iterations = 100);

/// The residual vector (T, one per axis of `frame`, 0 for invalid axes) and its Jacobian with
/// respect to (p [m], u [free 3-vector]) by automatic differentiation of the oracle's functor.
void AutodiffResidualAndJacobian(const Rig& rig, const sensors::SensorFrame& frame,
                                 const Eigen::VectorXd* coil_T, const MagnetPose& pose,
                                 Eigen::VectorXd* residual_T, Eigen::MatrixXd* J_r_pu);

}  // namespace magloc::testing
