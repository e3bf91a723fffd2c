// RigidBodyEstimator: an extended Kalman filter on the levitated magnet's rigid-body state, with
// force and torque bias states, fed by the wrench the coils actually applied.
//
// In:  each control cycle, Predict(t, input): `input` is the wrench model's answer for the
//      currents MEASURED at t - the coil field B and its gradient G at the estimated magnet
//      position (the caller evaluates its coil model there). Pose estimates from a localizer,
//      AddMeasurement(z): position, direction, their covariance, and the time the sensors were
//      SAMPLED (z.t_s), which may lie in the past (late estimates).
// Out: the state at the time of the last Predict, its covariance, and faults with a reason.
//
// Design note.
// - Why an EKF and not a steady-state filter: the plant is linear only at one pose. The tilt
//   stiffness is M (B . u) (unstable at ~193 /s with the 5-row allocation, stable with a field
//   along the axis), the force depends on the direction through the gradient, and both change
//   along a 15 mm circle and in coil-quiet windows, where the only torque is Earth's field
//   (~470 rad/s^2). The filter predicts with the wrench model evaluated at its own estimate,
//   so the same code covers every allocation, every window and every operating point, and the
//   covariance stays honest when the rate of estimates changes (800 Hz Optotrak, 50 Hz
//   alternation). The cost is one 18 x 18 covariance propagation per cycle (~5 us).
// - Model (continuous time, SI, board frame; m_kg mass, J transverse inertia, M moment):
//     dp/dt = v,   m_kg dv/dt = G^T (M u) + b_F + m_kg g,
//     du/dt = w x u,   J dw/dt = P_u [ M u x (B + G (p - p_ref) + B_earth) + b_T ],
//     db_F/dt = white,   db_T/dt = white (random walks),
//   with P_u = 1 - u u^T (a cylinder has no torque about its axis; w and b_T are kept
//   perpendicular to u). B, G are the coil field and gradient for the measured currents at
//   p_ref (the estimate when the caller evaluated them); the input over a cycle is the mean of
//   its two ends (currents move during a cycle). The force's change with position (the field's
//   curvature, ~10-30 /s^2 lateral stiffness) is left to the force bias.
// - States (error state, 18): dp, dv (3+3), dtheta (rotation vector of u, 3), dw (3), b_F (3),
//   b_T (3). A non-finite input is counted and replaced by the last good one. The components of dtheta, dw and b_T along u carry no information and are projected
//   out after every step, so the covariance has rank 15.
// - Bias states: b_F and b_T are the wrench the model does not explain (coil gain, centre and
//   tilt errors: 1-22 % of the weight and 1-3e-5 N m with "realistic" coil error, from
//   DESIGN.md). The controller subtracts them: that is its integral action.
// - Noise (spectral densities, defaults in EstimatorConfig): force 2e-4 N/sqrt(Hz) and torque
//   2e-8 N m/sqrt(Hz), white (current ripple, amplifier error, the neglected curvature); bias
//   walks 2e-3 N/sqrt(s) and 2e-6 N m/sqrt(s) (the model error changes over a few seconds of
//   path). Measurement noise: the localizer's covariance, position block as given and the
//   direction block's mean tangent variance, times `measurement_inflation`^2, plus floors
//   (a covariance from sigma^2 (J^T J)^-1 knows nothing of coil-model error).
// - Discretization per step dt: Phi = 1 + A dt + A^2 dt^2 / 2, Q = Qc dt + (A Qc + Qc A^T)
//   dt^2/2 + (A^2 Qc + 2 A Qc A^T + Qc A^T^2) dt^3 / 6; the nominal state by Runge-Kutta 4.
// - Time: every cycle appends (t, state, covariance, input) to a ring history of
//   `history_s`. A measurement is fused at its sample time: one newer than the last Predict
//   waits for the Predict that covers it; an older one is inserted into the history and the
//   state is re-propagated from there through every later input and measurement, so a late
//   measurement gives exactly the state the same measurement would have given on time.
//   Measurements older than the history are rejected (kTooLate).
// - Faults (counted, reasons in FaultReason): a non-finite pose, one outside the workspace by
//   more than `workspace_margin_m`, a chi-square innovation beyond `gate_chi2` (5 dof), too
//   late, from the future. A rejected measurement never touches the state. After
//   `reinit_after_gated` consecutive gated measurements the prediction has lost the magnet and
//   the filter re-initializes from the measurement (kReinitialized). Any non-finite result of
//   an update is discarded (kDiverged); the state is never corrupted.
// No heap allocation after construction.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "magloc/core/rig.h"

namespace magloc::estimate {

constexpr int kStates = 18;
using StateMatrix = Eigen::Matrix<double, kStates, kStates>;
using StateVector = Eigen::Matrix<double, kStates, 1>;
using Matrix5 = Eigen::Matrix<double, 5, 5>;

/// Error-state indices.
enum : int { kP = 0, kV = 3, kTheta = 6, kW = 9, kBF = 12, kBT = 15 };

struct EstimatorConfig {
  double mass_kg = 1.5e-3;
  double inertia_kgm2 = 8.9e-9;  ///< Transverse.
  double moment_Am2 = 0.21;
  Eigen::Vector3d gravity_mps2{0.0, 0.0, -9.80665};
  Eigen::Vector3d background_field_T{2.0e-5, 0.0, -4.5e-5};
  double force_noise_N = 2e-4;          ///< White force, N / sqrt(Hz).
  double torque_noise_Nm = 2e-8;        ///< White torque, N m / sqrt(Hz).
  double force_bias_walk_N = 2e-3;      ///< N / sqrt(s).
  double torque_bias_walk_Nm = 2e-6;    ///< N m / sqrt(s).
  double measurement_inflation = 1.0;   ///< Localizer sigmas are multiplied by this.
  double position_floor_m = 2e-6;       ///< Added in quadrature to the position sigma.
  double direction_floor_rad = 1e-4;    ///< Added in quadrature to the direction sigma.
  /// 5-dof chi-square gate. Not 40 (P(false reject) ~ 1e-7 for a Gaussian innovation): on a
  /// real-time loop a cycle comes up to ~1 ms late or is skipped and the unstable tilt (e-fold
  /// 4-5 ms) makes the true innovation heavier-tailed than the model's; at 40 the filter gated
  /// the poses that showed the real tilt and lost the magnet within 30-60 ms (demo, this VM).
  /// 200 still rejects a maglev solution ~1 mm off (chi2 ~ 400 at 0.05 mm sigma).
  double gate_chi2 = 200.0;
  int reinit_after_gated = 3;
  double history_s = 0.1;               ///< How late a measurement may arrive.
  double max_step_s = 2.5e-3;           ///< Longer prediction intervals are sub-stepped.
  double max_gap_s = 0.5;               ///< A longer gap without Predict drops the state.
  /// Initial 1-sigma of the states a pose does not measure.
  double initial_velocity_mps = 0.02;
  double initial_rate_radps = 2.0;
  double initial_force_bias_N = 5e-3;
  double initial_torque_bias_Nm = 3e-5;
  Workspace workspace;
  /// Poses farther than this outside the workspace are rejected.
  double workspace_margin_m = 0.010;
  double rate_hz = 800.0;  ///< Predict rate, sizes the history.
  /// @return "" if valid, else what is wrong.
  std::string Validate() const;
};

/// The wrench model's answer for the measured currents (coil field only, no background).
struct WrenchInput {
  Eigen::Vector3d field_T = Eigen::Vector3d::Zero();          ///< B at p_ref.
  Eigen::Matrix3d gradient_Tpm = Eigen::Matrix3d::Zero();     ///< dB_a/dx_b at p_ref.
  Eigen::Vector3d p_ref_m = Eigen::Vector3d::Zero();
};

struct Measurement {
  double t_s = 0.0;  ///< Sample time.
  Eigen::Vector3d position_m = Eigen::Vector3d::Zero();
  Eigen::Vector3d direction = Eigen::Vector3d::UnitZ();
  /// (x, y, z, two tangent angles), as localize::PoseEstimate::covariance.
  Matrix5 covariance = Matrix5::Identity() * 1e-10;
};

struct RigidBodyState {
  Eigen::Vector3d p = Eigen::Vector3d::Zero(), v = Eigen::Vector3d::Zero();
  Eigen::Vector3d u = Eigen::Vector3d::UnitZ(), w = Eigen::Vector3d::Zero();
  Eigen::Vector3d force_bias_N = Eigen::Vector3d::Zero();
  Eigen::Vector3d torque_bias_Nm = Eigen::Vector3d::Zero();
};

enum class Fault : std::uint8_t {
  kNone,
  kNonFinite,         ///< A non-finite number in a measurement or input.
  kOutsideWorkspace,  ///< Pose outside the workspace by more than the margin.
  kTooLate,           ///< Older than the history.
  kFromTheFuture,     ///< Sample time ahead of the last prediction by more than the history.
  kInnovationGated,   ///< Chi-square of the innovation beyond the gate.
  kReinitialized,     ///< Too many gated in a row: restarted from the measurement.
  kDiverged,          ///< An update produced a non-finite state (discarded).
  kStale,             ///< No prediction for longer than max_gap_s: state dropped.
};
constexpr int kNumFaults = 9;
const char* FaultReason(Fault f);

enum class FuseResult : std::uint8_t { kFused, kPending, kRejected, kInitialized };

class RigidBodyEstimator {
 public:
  /// @throws std::invalid_argument for an invalid config.
  explicit RigidBodyEstimator(const EstimatorConfig& config);

  /// Advances to `t_s` with the input measured at `t_s`, fusing pending measurements.
  void Predict(double t_s, const WrenchInput& input);
  /// Queues or fuses one measurement (see the header note for timing).
  FuseResult AddMeasurement(const Measurement& z);
  void Reset();

  bool initialized() const { return initialized_; }
  double time_s() const { return t_now_; }
  const RigidBodyState& state() const { return x_; }
  const StateMatrix& covariance() const { return P_; }
  /// Sample time of the last measurement the filter accepted (-inf before any).
  double last_accepted_sample_s() const { return t_last_accepted_; }
  Fault last_fault() const { return last_fault_; }
  long fault_count(Fault f) const { return fault_counts_[static_cast<int>(f)]; }
  long fused() const { return fused_; }
  double last_chi2() const { return last_chi2_; }
  /// Normalized innovation squared r^T S^-1 r (kNisDof dof) of each accepted measurement, at
  /// its first update (not its replays): a filter whose stated noise is right has mean kNisDof;
  /// one whose noise is inflated k-fold, kNisDof / k^2. The newest kNisKept are kept.
  static constexpr int kNisDof = 5;
  static constexpr int kNisKept = 64;
  long nis_count() const { return nis_count_; }
  /// The k-th NIS of the run (0-based); NaN if it fell out of the newest kNisKept or is not
  /// there yet.
  double nis(long k) const;
  const EstimatorConfig& config() const { return config_; }

  /// The acceleration and angular acceleration the model predicts at state `x` (for tests and
  /// the controller's design).
  void Accelerations(const RigidBodyState& x, const WrenchInput& in, Eigen::Vector3d* a,
                     Eigen::Vector3d* alpha) const;

 private:
  static constexpr int kMaxMeasPerEntry = 4;
  struct Entry {
    double t = 0.0;
    RigidBodyState x;
    StateMatrix P;
    WrenchInput in;  ///< Input measured at t.
    int n_meas = 0;  ///< Accepted measurements in (t_prev, t], by time.
    Measurement meas[kMaxMeasPerEntry];
  };

  void Initialize(const Measurement& z);
  void PropagateTo(RigidBodyState* x, StateMatrix* P, double t0, double t1,
                   const WrenchInput& in) const;
  void Step(RigidBodyState* x, StateMatrix* P, double dt, const WrenchInput& in) const;
  /// Kalman update of (x, P) with z; false (nothing changed) if gated or non-finite.
  bool Update(RigidBodyState* x, StateMatrix* P, const Measurement& z, bool gate);
  void Project(const Eigen::Vector3d& u, StateMatrix* P) const;
  WrenchInput Mean(const WrenchInput& a, const WrenchInput& b) const;
  /// Re-runs the history from entry index `from` (ring offset) to the newest.
  void Replay(int from);
  bool InsertIntoEntry(Entry* e, const Measurement& z);
  Entry& At(int k) { return ring_[static_cast<std::size_t>((head_ + k) % capacity_)]; }
  void Count(Fault f);
  void RecordNis(double chi2);

  EstimatorConfig config_;
  bool initialized_ = false;
  double t_now_ = 0.0;
  RigidBodyState x_;
  StateMatrix P_;
  WrenchInput last_input_;
  bool have_input_ = false;
  std::vector<Entry> ring_;
  int capacity_ = 0, head_ = 0, count_ = 0;
  Measurement pending_[16];
  int n_pending_ = 0;
  int gated_in_a_row_ = 0;
  double t_last_accepted_ = -1e300;
  Fault last_fault_ = Fault::kNone;
  long fault_counts_[kNumFaults] = {};
  long fused_ = 0;
  double last_chi2_ = 0.0;
  double nis_[kNisKept] = {};
  long nis_count_ = 0;
};

/// Rotates unit `u` by rotation vector `theta` (Rodrigues) and renormalizes.
Eigen::Vector3d Rotate(const Eigen::Vector3d& u, const Eigen::Vector3d& theta);
/// Two unit vectors e1, e2 with (e1, e2, u) right-handed and orthonormal (u unit).
void TangentBasis(const Eigen::Vector3d& u, Eigen::Vector3d* e1, Eigen::Vector3d* e2);

}  // namespace magloc::estimate
