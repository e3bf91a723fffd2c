#include "magloc/physics/dipole.h"

#include <cmath>

namespace magloc::physics {

Eigen::Vector3d DipoleField(const Eigen::Vector3d& moment_Am2, const Eigen::Vector3d& source_m,
                            const Eigen::Vector3d& at_m) {
  return DipoleFieldT<double>(moment_Am2, source_m, at_m);
}

Eigen::Vector3d DipoleFieldWithJacobians(double moment_magnitude_Am2,
                                         const Eigen::Vector3d& source_m,
                                         const Eigen::Vector3d& direction,
                                         const Eigen::Vector3d& at_m,
                                         Eigen::Matrix3d* J_B_p, Eigen::Matrix3d* J_B_u) {
  // With P = x - p, k = mu0/4pi * M:
  //   B = k (3 (u.P) P / R^5 - u / R^3)
  //   dB/dP = k (3/R^5 [(u.P) I + P u^T + u P^T] - 15 (u.P) P P^T / R^7) = field gradient
  //   dB/dp = -dB/dP;   dB/du = k (3 P P^T / R^5 - I / R^3).
  const Eigen::Vector3d P = at_m - source_m;
  const double r2 = P.squaredNorm();
  const double r = std::sqrt(r2);
  const double inv_r3 = 1.0 / (r2 * r);
  const double inv_r5 = inv_r3 / r2;
  const double k = kMu0Over4Pi * moment_magnitude_Am2;
  const double uP = direction.dot(P);
  if (J_B_p != nullptr) {
    const double inv_r7 = inv_r5 / r2;
    Eigen::Matrix3d grad = 3.0 * inv_r5 *
                               (uP * Eigen::Matrix3d::Identity() + P * direction.transpose() +
                                direction * P.transpose()) -
                           15.0 * uP * inv_r7 * (P * P.transpose());
    *J_B_p = -k * grad;
  }
  if (J_B_u != nullptr) {
    *J_B_u = k * (3.0 * inv_r5 * (P * P.transpose()) - inv_r3 * Eigen::Matrix3d::Identity());
  }
  return k * (3.0 * uP * inv_r5 * P - inv_r3 * direction);
}

Eigen::Matrix3d DipoleFieldGradient(const Eigen::Vector3d& moment_Am2,
                                    const Eigen::Vector3d& source_m, const Eigen::Vector3d& at_m) {
  const double m = moment_Am2.norm();
  if (m == 0.0) return Eigen::Matrix3d::Zero();
  Eigen::Matrix3d J_B_p;
  DipoleFieldWithJacobians(m, source_m, moment_Am2 / m, at_m, &J_B_p, nullptr);
  return -J_B_p;
}

}  // namespace magloc::physics
