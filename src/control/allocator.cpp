// Minimum-norm current allocation within limits (see allocator.h for the maths).
#include "magloc/control/allocator.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include <Eigen/Cholesky>

namespace magloc::control {

using Matrix5N = Eigen::Matrix<double, 5, Eigen::Dynamic, 0, 5, kMaxCoils>;
using Vector5 = Eigen::Matrix<double, 5, 1>;
using Matrix5 = Eigen::Matrix<double, 5, 5>;

void PerpendicularBasis(const Eigen::Vector3d& u, Eigen::Vector3d* e1, Eigen::Vector3d* e2) {
  // Pick the world axis least aligned with u, so the cross product is well conditioned.
  const Eigen::Vector3d a = std::abs(u.x()) < 0.6 ? Eigen::Vector3d::UnitX()
                            : std::abs(u.y()) < 0.6 ? Eigen::Vector3d::UnitY()
                                                    : Eigen::Vector3d::UnitZ();
  *e1 = a.cross(u).normalized();
  *e2 = u.cross(*e1);
}

CurrentAllocator::CurrentAllocator(const Eigen::VectorXd& limits_A) {
  if (limits_A.size() == 0 || limits_A.size() > kMaxCoils) {
    throw std::invalid_argument("CurrentAllocator: number of coils must be 1.." +
                                std::to_string(kMaxCoils));
  }
  for (Eigen::Index i = 0; i < limits_A.size(); ++i) {
    if (!(limits_A[i] > 0.0) || !std::isfinite(limits_A[i])) {
      throw std::invalid_argument("CurrentAllocator: coil " + std::to_string(i) +
                                  " has a non-positive current limit");
    }
  }
  limits_A_ = limits_A;
}

void CurrentAllocator::Allocate(const WrenchMatrix6& A, const Eigen::Vector3d& direction,
                                const Wrench& wrench, AllocationResult* result) const {
  const int n = num_coils();
  AllocationResult& r = *result;
  r.currents_A.setZero(n);
  r.feasible = false;
  r.residual = 1.0;
  r.saturated_coils = 0;
  r.iterations = 0;
  if (A.cols() != n || !A.allFinite() || !wrench.allFinite() || !direction.allFinite() ||
      direction.norm() < 1e-9) {
    return;
  }
  const Eigen::Vector3d u = direction.normalized();
  Eigen::Vector3d e1, e2;
  PerpendicularBasis(u, &e1, &e2);

  // The 5-row system: force, and torque on e1, e2.
  Matrix5N A5(5, n);
  A5.topRows<3>() = A.topRows<3>();
  A5.row(3) = e1.transpose() * A.bottomRows<3>();
  A5.row(4) = e2.transpose() * A.bottomRows<3>();
  Vector5 w5;
  w5.head<3>() = wrench.head<3>();
  w5(3) = e1.dot(wrench.tail<3>());
  w5(4) = e2.dot(wrench.tail<3>());
  // Row scaling: each row to unit norm (a row of zeros stays zero).
  for (int k = 0; k < 5; ++k) {
    const double s = A5.row(k).norm();
    if (s > 0.0) {
      A5.row(k) /= s;
      w5(k) /= s;
    }
  }

  // Redistributed pseudo-inverse. `fixed[i]` marks a coil clamped at its limit.
  Eigen::Matrix<bool, Eigen::Dynamic, 1, 0, kMaxCoils, 1> fixed(n);
  fixed.setConstant(false);
  CoilVector& I = r.currents_A;
  Matrix5N Af(5, n);
  for (int pass = 0; pass <= n; ++pass) {
    r.iterations = pass + 1;
    // Remaining wrench after the clamped coils, and the free columns.
    Vector5 rem = w5;
    Af.setZero();
    int num_free = 0;
    for (int i = 0; i < n; ++i) {
      if (fixed[i]) {
        rem -= A5.col(i) * I[i];
      } else {
        Af.col(i) = A5.col(i);
        ++num_free;
      }
    }
    if (num_free == 0) break;
    Matrix5 M = Af * Af.transpose();
    const double lambda2 = 1e-10 * std::max(M.trace(), 1e-300);
    M.diagonal().array() += lambda2;
    const Vector5 y = M.ldlt().solve(rem);
    bool violated = false;
    for (int i = 0; i < n; ++i) {
      if (fixed[i]) continue;
      I[i] = Af.col(i).dot(y);
      if (std::abs(I[i]) > limits_A_[i]) violated = true;
    }
    if (!violated) break;
    // Clamp every free coil that is out of range, then re-allocate the rest.
    for (int i = 0; i < n; ++i) {
      if (!fixed[i] && std::abs(I[i]) > limits_A_[i]) {
        I[i] = std::copysign(limits_A_[i], I[i]);
        fixed[i] = true;
      }
    }
  }
  // Final guard: finite and in range whatever happened above.
  for (int i = 0; i < n; ++i) {
    if (!std::isfinite(I[i])) I[i] = 0.0;
    I[i] = std::clamp(I[i], -limits_A_[i], limits_A_[i]);
    if (std::abs(I[i]) >= limits_A_[i] * (1.0 - 1e-12)) ++r.saturated_coils;
  }
  const double wn = w5.norm();
  const double miss = (A5 * I - w5).norm();
  r.residual = wn > 0.0 ? miss / wn : miss;
  r.feasible = r.residual <= kFeasibleTolerance;
}

}  // namespace magloc::control
