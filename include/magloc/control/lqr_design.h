// LQR design of the levitation controller from the model linearized at the operating point.
//
// In:  the MODEL coils, the model magnet, the allocator (limits), the operating pose (the
//      setpoint), the allocation's sixth row (field along the axis, NaN = 5 rows), the
//      actuation duty, the control period Ts and the actuation delay d (command -> current).
// Out: the hover currents I0, the stiffness of the plant with the currents frozen at I0, the
//      discrete LQR gain, and the open- and closed-loop eigenvalues (for the record).
//
// Model. Error state e = (p - p_sp [3], theta [2], v - v_sp [3], omega [2]): theta the tilt of
// u away from the setpoint direction in the tangent basis (e1, e2) of u_sp, omega the angular
// rate in the same basis. Input v = the wrench deviation at the operating point (F [3], torque
// in (e1, e2) [2]). With the currents frozen at I0, the wrench of the model coils plus Earth's
// field changes with the pose: dW = Ks (dp, theta) (finite differences of A(pose) I0, both
// force-from-position and the torque-from-tilt M (B . u) term that makes the 5-row hover
// unstable). So
//     de/dt = [0 1; D Ks 0] e + [0; D] v,   D = diag(1/m, 1/m, 1/m, 1/J, 1/J),
// sampled with a zero-order hold at Ts and a delay d (the amplifier latency and the current
// loop): e_{k+1} = Phi e_k + Gamma0 v_{k-n} + Gamma1 v_{k-n-1}, n = floor(d / Ts), the delayed
// inputs kept as states. The controller allocates at its ESTIMATED pose, so the wrench it asks
// for there is W = v + Ks e: the allocation re-linearizes every cycle, the LQR sees the frozen-
// current plant between samples.
//
// Weights (Bryson): |e_p| <= p_ref, |theta| <= theta_ref, force <= m w_p^2 p_ref, torque <=
// J w_r^2 theta_ref: for a stable double integrator these give a closed loop of natural
// frequency w_p (w_r) and damping 0.71; the LQR keeps that spirit on the real (unstable, delayed)
// plant. Velocities are not weighted.
#pragma once

#include <complex>
#include <string>

#include <Eigen/Core>

#include "magloc/control/allocator.h"
#include "magloc/core/pose.h"
#include "magloc/core/rig.h"
#include "magloc/physics/coil_field.h"

namespace magloc::control {

struct LqrSpec {
  double position_natural_hz = 12.0;
  double direction_natural_hz = 40.0;
  double position_ref_m = 1e-4;
  double tilt_ref_rad = 5e-3;
  double period_s = 1.25e-3;
  double delay_s = 6e-4;
  double duty = 1.0;  ///< Actuation duty (alternation): hover currents carry weight / duty.
  Eigen::Vector3d background_field_T{2.0e-5, 0.0, -4.5e-5};
  double field_along_axis_T = 0.0;  ///< NaN: the 5-row allocation.
};

struct LqrDesign {
  bool ok = false;
  std::string error;
  MagnetPose pose;                      ///< Operating point.
  Eigen::Vector3d e1, e2;               ///< Tangent basis of the operating direction.
  CoilVector hover_currents_A;
  bool hover_feasible = false;
  double field_along_axis_T = 0.0;      ///< u . (B_coils + B_earth) at hover.
  Eigen::Matrix<double, 5, 5> stiffness;  ///< dW / d(p, theta), N/m, N, N m/m, N m/rad.
  int delay_slots = 1;                   ///< n + 1 delayed inputs in the augmented state.
  Eigen::MatrixXd K;                     ///< 5 x (10 + 5 delay_slots): v = -K z.
  Eigen::VectorXcd open_loop_eigenvalues;    ///< Continuous, frozen currents (1/s).
  Eigen::VectorXcd closed_loop_eigenvalues;  ///< Discrete (per period), augmented.
  double max_closed_loop_magnitude = 0.0;
};

/// Designs the gain at `pose`. Not real-time (allocates; a few milliseconds).
LqrDesign DesignLqr(const physics::CoilArrayField& coils, const MagnetSpec& magnet,
                    const CurrentAllocator& allocator, const MagnetPose& pose,
                    const LqrSpec& spec);

/// exp(M) by scaling and squaring of a Taylor series (small dense matrices).
Eigen::MatrixXd MatrixExp(const Eigen::MatrixXd& M);

/// Stabilizing solution P of the discrete algebraic Riccati equation and the gain
/// K = (R + B^T P B)^-1 B^T P A; false if the iteration did not converge.
bool SolveDare(const Eigen::MatrixXd& A, const Eigen::MatrixXd& B, const Eigen::MatrixXd& Q,
               const Eigen::MatrixXd& R, Eigen::MatrixXd* P, Eigen::MatrixXd* K);

}  // namespace magloc::control
