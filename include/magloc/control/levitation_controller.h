// LevitationController: the maglev driver (section 3.4.3 and "The Maglev Driver", 3.8.2).
//
// In:  pose estimates from ONE localizer (OnPose, publisher-subscriber as in the thesis), the
//      setpoint, the clock (Step is called at the control rate, 800 Hz by default).
// Out: coil current commands (A), the wrench asked for, and a status (state + reason).
//
// The controller only ever sees the MODEL of the rig (nominal coils, nominal magnet, a modelled
// background field) and the ESTIMATED pose — never the plant's truth.
//
// Two designs, chosen by `estimator`:
//
// kKalman (default): the rigid-body EKF of estimate/rigid_body_estimator.h and an LQR.
//  1. Estimator: each cycle the coil model is evaluated once at the estimated position
//     (B_i, G_i per coil); the wrench of the MEASURED currents (Step's argument; the last
//     command when none is given) drives the prediction; pose estimates are fused at their
//     sample time (late ones re-propagated), gated, and rejected when outside the workspace by
//     more than `estimator_config.workspace_margin_m` (default 10 mm).
//  2. LQR (control/lqr_design.h): designed at the setpoint from the model linearized with the
//     currents frozen (so the 5-row tilt instability and the 6-row passive stiffness are in the
//     design), sampled at the control rate with the actuation delay `actuation_delay_s`;
//     redesigned when the setpoint has moved `redesign_distance_m` / `redesign_angle_rad`.
//     Wrench asked for at the estimated pose: W = -K z + Ks e + feed-forward (weight / duty,
//     m a_sp, Earth's torque) - the estimated force and torque biases (the integral action).
//  3. Allocation with the change penalty `current_change_weight` (see allocator.h).
//  The alpha-beta gains and the PD gains below are not used; the natural frequencies set the
//  LQR's Bryson weights.
//
// kAlphaBeta (the thesis's PD with a fixed-gain observer), each control cycle:
//  1. Observer: the last pose estimate is propagated to "now" with the model dynamics
//     (commanded force / mass - g, commanded torque / inertia) and corrected by each new
//     estimate with fixed alpha-beta gains (a steady-state Kalman filter), giving position,
//     velocity, direction and angular rate. With a slow localizer or in alternation mode the
//     controller still runs at its own rate on the predicted state.
//  2. PD law with feed-forward:
//       F = kp (p_sp - p) + kd (v_sp - v) + m a_sp + m g z / duty  [+ ki int(p_sp - p)]
//       T = kr (u x u_sp) - kw w - m_vec x B_background           [+ kri int(u x u_sp)]
//     kp = m w_n^2, kd = 2 zeta m w_n (and likewise with the transverse inertia), so the gains
//     are given as natural frequency and damping ratio. `duty` is the actuation duty cycle
//     (1 without alternation).
//  3. Allocation: A(pose) of the model coils, minimum-norm currents within the limits
//     (CurrentAllocator).
//  4. Safety: watchdog (no fresh good pose for `watchdog_timeout_s` -> currents ramp to zero
//     at `watchdog_ramp_A_per_s`, state kWatchdog, latched); alternation windows (currents zero
//     for `window_s` every `period_s`, state kSensingWindow).
// No heap allocation in OnPose/Step.
#pragma once

#include <cstdint>
#include <limits>
#include <memory>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "magloc/control/allocator.h"
#include "magloc/control/lqr_design.h"
#include "magloc/control/setpoint_path.h"
#include "magloc/core/pose.h"
#include "magloc/core/rig.h"
#include "magloc/estimate/rigid_body_estimator.h"
#include "magloc/localize/localizer.h"
#include "magloc/physics/coil_field.h"

namespace magloc::control {

/// Coil-quiet sensing windows (Table 3-5 item 19): every `period_s` the currents go to zero for
/// `window_s`; the sensors are sampled `settle_s` after the window opens, once the coil field
/// has decayed; actuation resumes at the end of the window from the new estimate.
struct AlternationConfig {
  bool enabled = false;
  double period_s = 0.020;
  double window_s = 0.004;
  double settle_s = 0.002;
  /// True if `t_s` lies inside a sensing window (windows open at k * period_s).
  bool InWindow(double t_s) const;
  double duty() const { return enabled ? 1.0 - window_s / period_s : 1.0; }
};

enum class EstimatorKind : std::uint8_t { kKalman, kAlphaBeta };
/// "kalman" / "alpha-beta"; @throws std::invalid_argument for anything else.
EstimatorKind ParseEstimatorKind(const std::string& name);
const char* ToString(EstimatorKind k);

struct ControllerConfig {
  EstimatorKind estimator = EstimatorKind::kKalman;
  double rate_hz = 800.0;              ///< Control cycles per second.
  double position_natural_hz = 12.0;   ///< Closed-loop natural frequency, translation.
  double position_damping = 0.9;       ///< Damping ratio, translation.
  /// Tilt loop: must be stiff, because the field that lifts the magnet is anti-aligned with it
  /// (repulsion), so the magnet is a compass pointing the wrong way: any transverse field the
  /// model gets wrong is a torque the loop has to hold against.
  double direction_natural_hz = 40.0;
  double direction_damping = 0.9;
  /// Optional integral action (0 = pure PD, the thesis's controller): ki = kp * 2 pi f_i,
  /// the integral force clamped to `integral_limit` x weight, the torque to `integral_limit`
  /// rad x kr (anti-windup).
  double position_integral_hz = 0.0;
  double direction_integral_hz = 0.0;
  double integral_limit = 0.3;
  double observer_alpha = 0.5;         ///< Position correction gain per estimate (0..1].
  double observer_beta = 0.12;         ///< Velocity correction gain per estimate.
  double watchdog_timeout_s = 0.05;    ///< Max age of the last good pose.
  double watchdog_ramp_A_per_s = 40.0; ///< Current ramp-down rate once tripped.
  /// Background (Earth's) field as the controller believes it (T, board frame).
  Eigen::Vector3d background_field_T{2.0e-5, 0.0, -4.5e-5};
  AlternationConfig alternation;
  /// Field along the magnet axis the allocation also asks for (T), as a sixth row; NaN = the
  /// thesis's 5-row allocation. The field that lifts the magnet by repulsion is anti-aligned
  /// with it, which makes the tilt unstable (e-folding ~4 ms at 40 mm): fine for an 800 Hz
  /// loop, fatal for a 50 Hz one (alternation). A positive target turns the magnet into a
  /// compass pointing the right way, at the price of more current.
  double field_along_axis_T = std::numeric_limits<double>::quiet_NaN();
  /// Kalman design only. Command -> current delay the LQR designs for (amplifier latency plus
  /// the current loop's time constant).
  double actuation_delay_s = 6e-4;
  /// rho of the allocation's change penalty (allocator.h): 4 keeps 80 % of the last currents
  /// in the null space. 0 = minimum norm.
  double current_change_weight = 4.0;
  double lqr_position_ref_m = 1e-4;   ///< Bryson: acceptable position error.
  double lqr_tilt_ref_rad = 5e-3;     ///< Bryson: acceptable tilt.
  double redesign_distance_m = 0.004;
  double redesign_angle_rad = 0.05;
  /// Noise and gates (mass, inertia, moment, background, workspace and rate are filled in
  /// from the model rig and this config).
  estimate::EstimatorConfig estimator_config;
  /// @return "" if valid, else what is wrong.
  std::string Validate() const;
};

enum class ControllerState : std::uint8_t { kIdle, kLevitating, kSensingWindow, kWatchdog };
const char* ToString(ControllerState s);

struct ControlOutput {
  CoilVector currents_A;
  Wrench wrench = Wrench::Zero();  ///< Requested (F, T).
  bool feasible = true;
  double residual = 0.0;
  ControllerState state = ControllerState::kIdle;
  const char* reason = "";   ///< Static string: why the state is not nominal.
  /// Static string: the estimator's last fault ("" when none since the last cycle).
  const char* estimator_fault = "";
  MagnetPose estimate;       ///< Observer pose used this cycle.
  double compute_time_s = 0.0;
};

/// Fills A (6 x N) for the coils at `pose` for a point dipole of moment `moment_Am2`:
/// column i = (G_i^T m, m x B_i) with B_i, G_i the field per ampere and its gradient.
/// No allocation.
/// If `field_row` is given, it receives u . B_i (T/A) per coil.
void FillWrenchMatrix(const physics::CoilArrayField& coils, const MagnetPose& pose,
                      double moment_Am2, WrenchMatrix6* A, CoilVector* field_row = nullptr);

class LevitationController {
 public:
  /// `model_rig` gives the nominal magnet and the current limits; `model_coils` the coil model.
  /// @throws std::invalid_argument for an invalid config.
  LevitationController(const Rig& model_rig,
                       std::shared_ptr<const physics::CoilArrayField> model_coils,
                       const ControllerConfig& config);

  /// A new pose estimate, sampled at estimate.utime_sample, with estimate.covariance. kOk and
  /// kColdStart (a cold start that passed the localizer's gates) are used; others are counted
  /// and ignored (they do not feed the watchdog), as are poses the estimator rejects.
  void OnPose(const localize::PoseEstimate& estimate);
  /// One control cycle at time `t_s` (s, same clock as utime_sample / 1e6). `measured_A`: the
  /// coil currents measured now (null: the last command is taken as applied).
  const ControlOutput& Step(double t_s, const Setpoint& setpoint,
                            const CoilVector* measured_A = nullptr);

  /// Re-arms after a watchdog trip (forgets the observer state).
  void Reset();

  /// Kalman design: designs the LQR gains along `path` for its first `duration_s` seconds
  /// ahead of the run (a design takes milliseconds, far beyond one control period). A cycle
  /// that needs a redesign then takes the nearest prepared gain; only a setpoint outside every
  /// prepared one designs in the loop. Returns the number of designs prepared. Not real-time.
  int PrepareDesigns(const SetpointPath& path, double duration_s);

  const ControllerConfig& config() const { return config_; }
  int watchdog_trips() const { return watchdog_trips_; }
  long rejected_estimates() const { return rejected_estimates_; }
  const CurrentAllocator& allocator() const { return allocator_; }
  const estimate::RigidBodyEstimator& estimator() const { return estimator_; }
  /// The LQR in use (Kalman design; ok == false before the first cycle).
  const LqrDesign& design() const { return design_; }

 private:
  void Propagate(double t_s);
  LqrSpec DesignSpec() const;
  /// The prepared design usable at `sp` (nearest within the redesign thresholds), or null.
  const LqrDesign* PreparedFor(const Eigen::Vector3d& p, const Eigen::Vector3d& u) const;
  const ControlOutput& StepKalman(double t_s, const Setpoint& setpoint,
                                  const CoilVector* measured_A);
  void WatchdogRamp(ControlOutput* o);

  Rig model_rig_;
  std::shared_ptr<const physics::CoilArrayField> coils_;
  ControllerConfig config_;
  CurrentAllocator allocator_;
  double mass_kg_, inertia_kgm2_, moment_Am2_;
  double kp_, kd_, kr_, kw_;
  Eigen::Vector3d int_force_ = Eigen::Vector3d::Zero(), int_torque_ = Eigen::Vector3d::Zero();
  double t_last_step_s_ = 0.0;
  bool stepped_ = false;

  // Observer state.
  bool have_state_ = false;
  double t_state_s_ = 0.0;
  double t_last_pose_s_ = -1e9;
  Eigen::Vector3d p_ = Eigen::Vector3d::Zero(), v_ = Eigen::Vector3d::Zero();
  Eigen::Vector3d u_ = Eigen::Vector3d::UnitZ(), w_ = Eigen::Vector3d::Zero();
  Eigen::Vector3d accel_cmd_ = Eigen::Vector3d::Zero();   ///< Model acceleration applied.
  Eigen::Vector3d alpha_cmd_ = Eigen::Vector3d::Zero();   ///< Model angular acceleration.

  bool tripped_ = false;
  int watchdog_trips_ = 0;
  long rejected_estimates_ = 0;
  WrenchMatrix6 A_;
  CoilVector field_row_;
  AllocationResult alloc_;
  ControlOutput out_;

  // Kalman design.
  estimate::RigidBodyEstimator estimator_;
  LqrDesign design_;
  std::vector<LqrDesign> prepared_;  ///< PrepareDesigns' gains (searched before designing).
  Eigen::Matrix<double, 3, Eigen::Dynamic, 0, 3, kMaxCoils> coil_B_;  ///< B_i at the estimate.
  Eigen::Matrix<double, 9, Eigen::Dynamic, 0, 9, kMaxCoils> coil_G_;  ///< G_i, column-major.
  Eigen::Matrix<double, 5, 8> past_inputs_;  ///< v_{k-1}, v_{k-2}, ... (delay slots).
  CoilVector last_command_;
  bool have_command_ = false;
  bool designed_ = false;
  long faults_seen_ = 0;
  Eigen::Matrix<double, 5, Eigen::Dynamic, 0, 5, 50> K_;  ///< design_.K without heap use.
  Eigen::Matrix<double, Eigen::Dynamic, 1, 0, 50, 1> z_;
};

/// Rotates unit `u` by rotation vector `theta` (Rodrigues) and renormalizes.
Eigen::Vector3d RotateDirection(const Eigen::Vector3d& u, const Eigen::Vector3d& theta);

}  // namespace magloc::control
