// CurrentAllocator: wrench -> coil currents (section 3.4.3, eq. 3-1/3-2).
//
// Input: the wrench matrix A (6 x N, force rows N/A then torque rows N m/A) of the MODEL coils at
// the ESTIMATED pose, the magnet direction u, and the requested wrench w = (F, T).
// Output: currents I (A, size N), each within [-limit_i, +limit_i], always finite.
//
// A cylinder is symmetric about u, so the torque about u is identically zero: the allocation
// uses 5 rows, the force and the torque projected on two unit vectors e1, e2 perpendicular to u.
// Each row is divided by its norm (so newtons and newton-metres weigh alike) and the minimum-norm
// solution of the scaled system is
//
//   I = A5^T (A5 A5^T + lambda^2 1)^-1 w5,
//
// (damped minimum norm: lambda is tiny and only guards a rank-deficient A5; the thesis used
// LAPACK dgels for the same minimum-norm problem). Limits: when some current would exceed its
// limit, that coil is clamped at the limit and the remaining wrench is re-allocated over the
// free coils ("redistributed pseudo-inverse"), until no free coil is out of range or none is
// left. If the request still cannot be met, the result is the best found within the limits,
// `feasible` is false and `residual` says by how much it falls short. A non-finite input gives
// zero currents and `feasible` false; a non-finite number never leaves this function.
//
// Change penalty: with `set_change_weight(rho)` and the previous cycle's currents I_p, the
// solution minimizes |I|^2 + rho |I - I_p|^2 subject to the same rows, i.e.
//   I = I_c + A5^T (A5 A5^T + lambda^2 1)^-1 (w5 - A5 I_c),   I_c = rho / (1 + rho) I_p:
// the wrench is met exactly as before (so the penalty costs no tracking while feasible); what
// changes is how the 27 - 5 free directions of the null space are used - they follow the last
// currents instead of jumping to the new minimum norm each cycle. The cost is a current norm
// above the minimum (bounded by the limits; rho = 0 is the thesis's minimum norm).
//
// Every output is finite for every input: rows are scaled by a norm that cannot overflow, and a
// request beyond the floating-point range gives zero currents, feasible false, residual 1.
//
// No heap allocation: work arrays have a compile-time maximum size (kMaxCoils).
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>

namespace magloc::control {

constexpr int kMaxCoils = 64;
using CoilVector = Eigen::Matrix<double, Eigen::Dynamic, 1, 0, kMaxCoils, 1>;
using WrenchMatrix6 = Eigen::Matrix<double, 6, Eigen::Dynamic, 0, 6, kMaxCoils>;
using Wrench = Eigen::Matrix<double, 6, 1>;  ///< (Fx, Fy, Fz [N], Tx, Ty, Tz [N m]).

struct AllocationResult {
  CoilVector currents_A;
  bool feasible = false;    ///< The (5-row) wrench was met within the limits.
  double residual = 0.0;    ///< |A5 I - w5| / |w5| in row-scaled units (0 when met).
  int saturated_coils = 0;  ///< Coils at their limit.
  int iterations = 0;       ///< Redistribution passes.
  /// 6-row allocation: how far from the 5-row solution's own field towards the target the
  /// field along the axis got (1 = the target; less when the limits could not meet both).
  double field_fraction = 0.0;
};

class CurrentAllocator {
 public:
  /// `limits_A` holds the positive current limit of each coil (size N <= kMaxCoils).
  /// @throws std::invalid_argument for N == 0, N > kMaxCoils or a non-positive limit.
  explicit CurrentAllocator(const Eigen::VectorXd& limits_A);

  int num_coils() const { return static_cast<int>(limits_A_.size()); }
  const CoilVector& limits_A() const { return limits_A_; }

  /// Allocates currents for the requested wrench. `A` is 6 x N; `direction` the magnet axis.
  /// Writes into `result` (no allocation). The torque about `direction` in `wrench` is ignored.
  void Allocate(const WrenchMatrix6& A, const Eigen::Vector3d& direction, const Wrench& wrench,
                AllocationResult* result, const CoilVector* previous_A = nullptr) const;

  /// The same with a sixth row: the field along the magnet axis, sum_i I_i (u . B_i) =
  /// `field_target_T`, with `field_row(i)` = u . B_i (T/A). With a positive target the magnet
  /// is a compass pointing the right way (passive tilt stiffness M_T B); with none (the 5-row
  /// problem) the lifting field is anti-aligned with the magnet and the tilt is unstable with
  /// stiffness -M_T |B|. The wrench comes first: when the limits cannot meet the wrench and
  /// the target together, the target is lowered towards the field of the 5-row solution (by
  /// bisection, kFieldBisections halvings) to the highest one that still meets the wrench
  /// (`field_fraction` says how far it got); when not even the wrench can be met, the 6-row
  /// best effort is returned, infeasible.
  void Allocate(const WrenchMatrix6& A, const Eigen::Vector3d& direction, const Wrench& wrench,
                const CoilVector& field_row, double field_target_T,
                AllocationResult* result, const CoilVector* previous_A = nullptr) const;

  /// rho >= 0 (see the header note); applies when `previous_A` is given.
  void set_change_weight(double rho) { change_weight_ = rho > 0.0 ? rho : 0.0; }
  double change_weight() const { return change_weight_; }

  /// Relative feasibility threshold on `residual`.
  static constexpr double kFeasibleTolerance = 1e-6;
  /// Bisection steps on the field target when the 6-row request is infeasible (1/64).
  static constexpr int kFieldBisections = 6;

 private:
  void Solve(int rows, AllocationResult* result, const CoilVector* previous_A) const;
  CoilVector limits_A_;
  double change_weight_ = 0.0;
  // Work arrays (mutable: Allocate is logically const). Not thread-safe per instance.
  mutable Eigen::Matrix<double, 6, Eigen::Dynamic, 0, 6, kMaxCoils> Ak_;
  mutable Eigen::Matrix<double, 6, 1> wk_;
};

/// Two unit vectors e1, e2 with (e1, e2, u) right-handed and orthonormal (u unit).
void PerpendicularBasis(const Eigen::Vector3d& u, Eigen::Vector3d* e1, Eigen::Vector3d* e2);

}  // namespace magloc::control
