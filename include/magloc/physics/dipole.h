// Point-dipole field (eq. 3-5) with analytic Jacobians.
//
//   B(x) = mu0/(4 pi) * (3 (m.P) P / R^5 - m / R^3),   P = x - p,  R = |P|,  m = M_T u.
//
// Jacobians are named J_out_in: J_B_p = dB/dp (3x3), J_B_u = dB/du (3x3, u treated as a free
// 3-vector; project onto the tangent plane of the sphere where u is constrained to be unit).
#pragma once

#include <Eigen/Core>

#include "magloc/core/units.h"

namespace magloc::physics {

/// Field (T) at `at_m` of a dipole of moment `moment_Am2` (vector, A m^2) located at `source_m`.
/// Precondition: at_m != source_m.
Eigen::Vector3d DipoleField(const Eigen::Vector3d& moment_Am2, const Eigen::Vector3d& source_m,
                            const Eigen::Vector3d& at_m);

/// Field of a dipole of strength `moment_magnitude_Am2` along unit `direction` at `source_m`,
/// with the Jacobians w.r.t. source position and direction (either may be null).
Eigen::Vector3d DipoleFieldWithJacobians(double moment_magnitude_Am2,
                                         const Eigen::Vector3d& source_m,
                                         const Eigen::Vector3d& direction,
                                         const Eigen::Vector3d& at_m,
                                         Eigen::Matrix3d* J_B_p, Eigen::Matrix3d* J_B_u);

/// Spatial gradient of the dipole field at `at_m`: G(i, j) = dB_i / dx_j (T/m). Symmetric and
/// traceless (curl- and divergence-free field).
Eigen::Matrix3d DipoleFieldGradient(const Eigen::Vector3d& moment_Am2,
                                    const Eigen::Vector3d& source_m, const Eigen::Vector3d& at_m);

/// Templated form for automatic differentiation (Ceres Jets) and tests.
template <typename T>
Eigen::Matrix<T, 3, 1> DipoleFieldT(const Eigen::Matrix<T, 3, 1>& moment_Am2,
                                    const Eigen::Matrix<T, 3, 1>& source_m,
                                    const Eigen::Matrix<T, 3, 1>& at_m) {
  using std::sqrt;
  const Eigen::Matrix<T, 3, 1> P = at_m - source_m;
  const T r2 = P.squaredNorm();
  const T r = sqrt(r2);
  const T inv_r3 = T(1.0) / (r2 * r);
  const T inv_r5 = inv_r3 / r2;
  return T(kMu0Over4Pi) * (T(3.0) * moment_Am2.dot(P) * inv_r5 * P - moment_Am2 * inv_r3);
}

}  // namespace magloc::physics
