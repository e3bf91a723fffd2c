// Minimum-norm current allocation within limits (see allocator.h for the maths).
#include "magloc/control/allocator.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include <Eigen/Cholesky>

namespace magloc::control {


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

namespace {
bool BuildReduced(const WrenchMatrix6& A, const Eigen::Vector3d& direction, const Wrench& wrench,
                  int n, Eigen::Matrix<double, 6, Eigen::Dynamic, 0, 6, kMaxCoils>* Ak,
                  Eigen::Matrix<double, 6, 1>* wk) {
  if (A.cols() != n || !A.allFinite() || !wrench.allFinite() || !direction.allFinite() ||
      !(direction.stableNorm() >= 1e-9) || !std::isfinite(direction.stableNorm())) {
    return false;
  }
  const Eigen::Vector3d u = direction.stableNormalized();
  Eigen::Vector3d e1, e2;
  PerpendicularBasis(u, &e1, &e2);
  Ak->resize(6, n);
  Ak->topRows<3>() = A.topRows<3>();
  Ak->row(3) = e1.transpose() * A.bottomRows<3>();
  Ak->row(4) = e2.transpose() * A.bottomRows<3>();
  Ak->row(5).setZero();
  wk->head<3>() = wrench.head<3>();
  (*wk)(3) = e1.dot(wrench.tail<3>());
  (*wk)(4) = e2.dot(wrench.tail<3>());
  (*wk)(5) = 0.0;
  return Ak->allFinite() && wk->allFinite();
}

void ResetResult(int n, AllocationResult* r) {
  r->currents_A.setZero(n);
  r->feasible = false;
  r->residual = 1.0;
  r->saturated_coils = 0;
  r->iterations = 0;
  r->field_fraction = 0.0;
}
}  // namespace

void CurrentAllocator::Allocate(const WrenchMatrix6& A, const Eigen::Vector3d& direction,
                                const Wrench& wrench, AllocationResult* result,
                                const CoilVector* previous_A) const {
  ResetResult(num_coils(), result);
  if (!BuildReduced(A, direction, wrench, num_coils(), &Ak_, &wk_)) return;
  Solve(5, result, previous_A);
}

void CurrentAllocator::Allocate(const WrenchMatrix6& A, const Eigen::Vector3d& direction,
                                const Wrench& wrench, const CoilVector& field_row,
                                double field_target_T, AllocationResult* result,
                                const CoilVector* previous_A) const {
  ResetResult(num_coils(), result);
  if (field_row.size() != num_coils() || !field_row.allFinite() ||
      !std::isfinite(field_target_T)) {
    return;
  }
  auto solve6 = [&](double target, AllocationResult* r) {
    ResetResult(num_coils(), r);
    if (!BuildReduced(A, direction, wrench, num_coils(), &Ak_, &wk_)) return false;
    Ak_.row(5) = field_row.transpose();
    wk_(5) = target;
    Solve(6, r, previous_A);
    return true;
  };
  if (!solve6(field_target_T, result)) return;
  result->field_fraction = 1.0;
  if (result->feasible) return;
  // The wrench first: the field along the axis gets what the limits leave. The 5-row
  // solution's own field f5 is always attainable with the wrench (if the wrench is); bisect
  // for the largest fraction a of the way from f5 to the target that is still feasible.
  AllocationResult five;
  ResetResult(num_coils(), &five);
  if (!BuildReduced(A, direction, wrench, num_coils(), &Ak_, &wk_)) return;
  Solve(5, &five, previous_A);
  if (!five.feasible) return;  // Not even the wrench: the 6-row best effort stands.
  const double f5 = field_row.dot(five.currents_A);
  double lo = 0.0, hi = 1.0;
  AllocationResult best = five, trial;
  best.field_fraction = 0.0;
  for (int it = 0; it < kFieldBisections; ++it) {
    const double mid = 0.5 * (lo + hi);
    if (!solve6(f5 + mid * (field_target_T - f5), &trial)) return;
    if (trial.feasible) {
      lo = mid;
      best = trial;
      best.field_fraction = mid;
    } else {
      hi = mid;
    }
  }
  best.iterations += result->iterations;
  *result = best;
}

void CurrentAllocator::Solve(int rows, AllocationResult* result,
                             const CoilVector* previous_A) const {
  const int n = num_coils();
  AllocationResult& r = *result;
  using Matrix6 = Eigen::Matrix<double, 6, 6>;
  using Vector6 = Eigen::Matrix<double, 6, 1>;
  // Row scaling: each row to unit norm (a row of zeros stays zero). stableNorm cannot
  // overflow; a target that overflows once scaled is beyond any current.
  for (int k = 0; k < rows; ++k) {
    const double s = Ak_.row(k).stableNorm();
    if (s > 0.0 && std::isfinite(s)) {
      Ak_.row(k) /= s;
      wk_(k) /= s;
    }
  }
  if (!Ak_.topRows(rows).allFinite() || !wk_.head(rows).allFinite()) return;
  // The centre the change penalty pulls towards (zero without it).
  CoilVector centre = CoilVector::Zero(n);
  if (previous_A != nullptr && change_weight_ > 0.0 && previous_A->size() == n &&
      previous_A->allFinite()) {
    centre = (change_weight_ / (1.0 + change_weight_)) * *previous_A;
    for (int i = 0; i < n; ++i) centre[i] = std::clamp(centre[i], -limits_A_[i], limits_A_[i]);
  }
  // Unused rows (the 5-row problem) become identity rows in the normal matrix below.
  // Redistributed pseudo-inverse. `fixed[i]` marks a coil clamped at its limit.
  Eigen::Matrix<bool, Eigen::Dynamic, 1, 0, kMaxCoils, 1> fixed(n);
  fixed.setConstant(false);
  CoilVector& I = r.currents_A;
  Eigen::Matrix<double, 6, Eigen::Dynamic, 0, 6, kMaxCoils> Af(6, n);
  for (int pass = 0; pass <= n; ++pass) {
    r.iterations = pass + 1;
    Vector6 rem = wk_;
    Af.setZero();
    int num_free = 0;
    for (int i = 0; i < n; ++i) {
      if (fixed[i]) {
        rem -= Ak_.col(i) * I[i];
      } else {
        Af.col(i) = Ak_.col(i);
        rem -= Ak_.col(i) * centre[i];
        ++num_free;
      }
    }
    if (num_free == 0) break;
    Matrix6 M = Af * Af.transpose();
    const double lambda2 = 1e-10 * std::max(M.trace(), 1e-300);
    M.diagonal().array() += lambda2;
    for (int k = rows; k < 6; ++k) {
      M.row(k).setZero();
      M.col(k).setZero();
      M(k, k) = 1.0;
      rem(k) = 0.0;
    }
    const Vector6 y = M.ldlt().solve(rem);
    bool violated = false;
    for (int i = 0; i < n; ++i) {
      if (fixed[i]) continue;
      I[i] = centre[i] + Af.col(i).dot(y);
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
  // Residual relative to the request, computed in units of its largest entry (no overflow).
  const double c = wk_.head(rows).cwiseAbs().maxCoeff();
  if (c > 0.0) {
    const double miss = ((Ak_.topRows(rows) * I - wk_.head(rows)) / c).stableNorm();
    r.residual = miss / (wk_.head(rows) / c).stableNorm();
  } else {
    r.residual = (Ak_.topRows(rows) * I).stableNorm();
  }
  if (!std::isfinite(r.residual)) r.residual = 1.0;
  r.feasible = r.residual <= kFeasibleTolerance;
}

}  // namespace magloc::control
