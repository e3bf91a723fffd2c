// The maglev driver: observer, PD law, allocation, watchdog, alternation windows.
#include "magloc/control/levitation_controller.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <stdexcept>

#include "magloc/core/units.h"

namespace magloc::control {

bool AlternationConfig::InWindow(double t_s) const {
  if (!enabled) return false;
  // The phase in integer microseconds: t - P floor(t / P) in doubles puts t = k P a whole
  // period late whenever t / P rounds just below k (1.16 / 0.02 = 57.999...: in 72 of every
  // 1500 periods the window opened a control cycle late). The world triggers the sensors on
  // the same microsecond grid (world.cpp).
  const std::int64_t period_us = std::max<std::int64_t>(1, std::llround(period_s * 1e6));
  const std::int64_t window_us = std::llround(window_s * 1e6);
  std::int64_t phase_us = std::llround(t_s * 1e6) % period_us;
  if (phase_us < 0) phase_us += period_us;
  return phase_us < window_us;
}

std::string ControllerConfig::Validate() const {
  if (!(rate_hz > 0.0 && rate_hz <= 1e5)) return "rate_hz must be in (0, 1e5]";
  if (!(position_natural_hz > 0.0) || !(direction_natural_hz > 0.0)) {
    return "natural frequencies must be positive";
  }
  if (!(position_damping > 0.0) || !(direction_damping > 0.0)) {
    return "damping ratios must be positive";
  }
  if (!(position_integral_hz >= 0.0) || !(direction_integral_hz >= 0.0) ||
      !(integral_limit >= 0.0)) {
    return "integral settings must be non-negative";
  }
  if (!(observer_alpha > 0.0 && observer_alpha <= 1.0)) return "observer_alpha must be in (0, 1]";
  if (!(observer_beta >= 0.0 && observer_beta < 2.0)) return "observer_beta must be in [0, 2)";
  if (!(watchdog_timeout_s > 0.0)) return "watchdog_timeout_s must be positive";
  if (!(watchdog_ramp_A_per_s > 0.0)) return "watchdog_ramp_A_per_s must be positive";
  if (!background_field_T.allFinite()) return "background_field_T must be finite";
  if (std::isinf(field_along_axis_T)) return "field_along_axis_T must be finite or NaN";
  if (!(actuation_delay_s >= 0.0 && actuation_delay_s * rate_hz < 7.0)) {
    return "actuation_delay_s must be in [0, 7 control periods)";
  }
  if (!(current_change_weight >= 0.0) || !std::isfinite(current_change_weight)) {
    return "current_change_weight must be >= 0";
  }
  if (!(lqr_position_ref_m > 0.0) || !(lqr_tilt_ref_rad > 0.0)) {
    return "LQR reference errors must be positive";
  }
  if (!(redesign_distance_m > 0.0) || !(redesign_angle_rad > 0.0)) {
    return "redesign thresholds must be positive";
  }
  if (alternation.enabled) {
    const AlternationConfig& a = alternation;
    if (!(a.period_s > 0.0 && a.window_s > 0.0 && a.window_s < a.period_s)) {
      return "alternation needs 0 < window < period";
    }
    if (!(a.settle_s >= 0.0 && a.settle_s < a.window_s)) {
      return "alternation needs 0 <= settle < window";
    }
  }
  return "";
}

EstimatorKind ParseEstimatorKind(const std::string& name) {
  if (name == "kalman") return EstimatorKind::kKalman;
  if (name == "alpha-beta") return EstimatorKind::kAlphaBeta;
  throw std::invalid_argument("unknown estimator '" + name + "' (kalman|alpha-beta)");
}

const char* ToString(EstimatorKind k) {
  return k == EstimatorKind::kKalman ? "kalman" : "alpha-beta";
}

const char* ToString(ControllerState s) {
  switch (s) {
    case ControllerState::kIdle: return "idle";
    case ControllerState::kLevitating: return "levitating";
    case ControllerState::kSensingWindow: return "sensing-window";
    case ControllerState::kWatchdog: return "watchdog";
  }
  return "?";
}

void FillWrenchMatrix(const physics::CoilArrayField& coils, const MagnetPose& pose,
                      double moment_Am2, WrenchMatrix6* A, CoilVector* field_row) {
  const int n = coils.num_coils();
  A->resize(6, n);
  if (field_row != nullptr) field_row->resize(n);
  const Eigen::Vector3d m = moment_Am2 * pose.direction;
  Eigen::Matrix3d G;
  for (int i = 0; i < n; ++i) {
    const Eigen::Vector3d B = coils.FieldPerAmpWithGradient(i, pose.position_m, &G);
    // F_b = d(m . B)/dx_b = sum_a m_a dB_a/dx_b = (G^T m)_b.
    A->col(i).head<3>() = G.transpose() * m;
    A->col(i).tail<3>() = m.cross(B);
    if (field_row != nullptr) (*field_row)[i] = pose.direction.dot(B);
  }
}

Eigen::Vector3d RotateDirection(const Eigen::Vector3d& u, const Eigen::Vector3d& theta) {
  return estimate::Rotate(u, theta);  // one Rodrigues rotation for the plant, tracker and EKF
}

namespace {
/// The watchdog's least timeout, in estimate periods.
constexpr double kWatchdogEstimatePeriods = 5.0;

estimate::EstimatorConfig EstimatorConfigFor(const Rig& rig, const ControllerConfig& c) {
  estimate::EstimatorConfig e = c.estimator_config;
  e.mass_kg = rig.magnet.Mass_kg();
  e.inertia_kgm2 = rig.magnet.TransverseInertia_kgm2();
  e.moment_Am2 = rig.magnet.Moment_Am2();
  e.gravity_mps2 = Eigen::Vector3d(0.0, 0.0, -kGravity_mps2);
  e.background_field_T = c.background_field_T;
  e.workspace = rig.workspace;
  e.rate_hz = c.rate_hz;
  return e;
}

/// Zero currents and wrench, in `state` for `reason`.
void CommandZero(ControlOutput* o, int n, ControllerState state, const char* reason,
                 bool feasible = true, double residual = 0.0) {
  o->state = state;
  o->reason = reason;
  o->currents_A.setZero(n);
  o->wrench.setZero();
  o->feasible = feasible;
  o->residual = residual;
}

Eigen::VectorXd Limits(const Rig& rig) {
  Eigen::VectorXd l(rig.num_coils());
  for (int i = 0; i < rig.num_coils(); ++i) l[i] = rig.coils[static_cast<std::size_t>(i)].current_limit_A;
  return l;
}
}  // namespace

LevitationController::LevitationController(
    const Rig& model_rig, std::shared_ptr<const physics::CoilArrayField> model_coils,
    const ControllerConfig& config)
    : model_rig_(model_rig),
      coils_(std::move(model_coils)),
      config_(config),
      allocator_(Limits(model_rig)),
      estimator_(EstimatorConfigFor(model_rig, config)) {
  if (const std::string e = config_.Validate(); !e.empty()) {
    throw std::invalid_argument("controller config: " + e);
  }
  // The watchdog allows at least kWatchdogEstimatePeriods estimate periods: with alternation
  // an estimate comes once a period (20 ms), and the configured 50 ms allowed 2.5 of them, so
  // three rejected frames in a row dropped the magnet (issue 21). config() states the timeout
  // in force.
  if (config_.alternation.enabled) {
    config_.watchdog_timeout_s = std::max(config_.watchdog_timeout_s,
                                          kWatchdogEstimatePeriods * config_.alternation.period_s);
  }
  if (!coils_ || coils_->num_coils() != model_rig.num_coils()) {
    throw std::invalid_argument("controller: coil model does not match the rig");
  }
  mass_kg_ = model_rig.magnet.Mass_kg();
  inertia_kgm2_ = model_rig.magnet.TransverseInertia_kgm2();
  moment_Am2_ = model_rig.magnet.Moment_Am2();
  const double wp = 2.0 * kPi * config_.position_natural_hz;
  const double wr = 2.0 * kPi * config_.direction_natural_hz;
  kp_ = mass_kg_ * wp * wp;
  kd_ = 2.0 * config_.position_damping * mass_kg_ * wp;
  kr_ = inertia_kgm2_ * wr * wr;
  kw_ = 2.0 * config_.direction_damping * inertia_kgm2_ * wr;
  out_.currents_A.setZero(model_rig.num_coils());
  alloc_.currents_A.setZero(model_rig.num_coils());
  A_.setZero(6, model_rig.num_coils());
  field_row_.setZero(model_rig.num_coils());
  coil_B_.setZero(3, model_rig.num_coils());
  coil_G_.setZero(9, model_rig.num_coils());
  past_inputs_.setZero();
  last_command_.setZero(model_rig.num_coils());
  if (config_.estimator == EstimatorKind::kKalman) {
    allocator_.set_change_weight(config_.current_change_weight);
  }
}

void LevitationController::Reset() {
  have_state_ = false;
  tripped_ = false;
  stepped_ = false;
  int_force_.setZero();
  int_torque_.setZero();
  accel_cmd_.setZero();
  alpha_cmd_.setZero();
  out_.currents_A.setZero();
  out_.state = ControllerState::kIdle;
  out_.reason = "";
  estimator_.Reset();
  past_inputs_.setZero();
  have_command_ = false;
}

void LevitationController::Propagate(double t_s) {
  const double dt = t_s - t_state_s_;
  if (!have_state_ || !(dt > 0.0)) return;
  p_ += v_ * dt + 0.5 * accel_cmd_ * dt * dt;
  v_ += accel_cmd_ * dt;
  u_ = RotateDirection(u_, w_ * dt + 0.5 * alpha_cmd_ * dt * dt);
  w_ += alpha_cmd_ * dt;
  w_ -= u_ * u_.dot(w_);
  t_state_s_ = t_s;
}

void LevitationController::OnPose(const localize::PoseEstimate& estimate) {
  const MagnetPose& z = estimate.pose;
  const bool usable = estimate.status == localize::EstimateStatus::kOk ||
                      estimate.status == localize::EstimateStatus::kColdStart;
  if (!usable || !z.position_m.allFinite() || !z.direction.allFinite() ||
      z.direction.norm() < 0.5) {
    ++rejected_estimates_;
    return;
  }
  const double t = 1e-6 * static_cast<double>(estimate.utime_sample);
  if (config_.estimator == EstimatorKind::kKalman) {
    estimate::Measurement m;
    m.t_s = t;
    m.position_m = z.position_m;
    m.direction = z.direction;
    m.covariance = estimate.covariance;
    if (estimator_.AddMeasurement(m) == estimate::FuseResult::kRejected) ++rejected_estimates_;
    return;
  }
  const Eigen::Vector3d uz = z.direction.normalized();
  if (!have_state_) {
    have_state_ = true;
    t_state_s_ = t;
    p_ = z.position_m;
    v_.setZero();
    u_ = uz;
    w_.setZero();
    t_last_pose_s_ = t;
    return;
  }
  // An estimate older than the state is corrected against the state as is (small lag).
  Propagate(t);
  const double dt_meas = std::max(t - t_last_pose_s_, 1e-4);
  t_last_pose_s_ = std::max(t_last_pose_s_, t);
  const double a = config_.observer_alpha, b = config_.observer_beta;
  const Eigen::Vector3d e = z.position_m - p_;
  p_ += a * e;
  v_ += (b / dt_meas) * e;
  const Eigen::Vector3d theta = u_.cross(uz);  // Rotation taking u_ towards uz (small angle).
  u_ = RotateDirection(u_, a * theta);
  w_ += (b / dt_meas) * theta;
  w_ -= u_ * u_.dot(w_);
}

void LevitationController::WatchdogRamp(ControlOutput* o) {
  const double step = config_.watchdog_ramp_A_per_s / config_.rate_hz;
  for (int i = 0; i < o->currents_A.size(); ++i) {
    const double c = o->currents_A[i];
    o->currents_A[i] = std::abs(c) <= step ? 0.0 : c - std::copysign(step, c);
  }
  o->state = ControllerState::kWatchdog;
  o->reason = "no fresh pose within the watchdog timeout";
  o->wrench.setZero();
}

const ControlOutput& LevitationController::Step(double t_s, const Setpoint& setpoint,
                                                const CoilVector* measured_A) {
  if (config_.estimator == EstimatorKind::kKalman) return StepKalman(t_s, setpoint, measured_A);
  const auto t0 = std::chrono::steady_clock::now();
  ControlOutput& o = out_;
  o.reason = "";
  const int n = model_rig_.num_coils();
  if (!have_state_) {
    CommandZero(&o, n, ControllerState::kIdle, "no pose yet");
    return o;
  }
  Propagate(t_s);
  o.estimate.position_m = p_;
  o.estimate.direction = u_;

  // Watchdog: latched once tripped; currents ramp to zero.
  if (!tripped_ && t_s - t_last_pose_s_ > config_.watchdog_timeout_s) {
    tripped_ = true;
    ++watchdog_trips_;
  }
  if (tripped_) {
    const double step = config_.watchdog_ramp_A_per_s / config_.rate_hz;
    for (int i = 0; i < n; ++i) {
      const double c = o.currents_A[i];
      o.currents_A[i] = std::abs(c) <= step ? 0.0 : c - std::copysign(step, c);
    }
    o.state = ControllerState::kWatchdog;
    o.reason = "no fresh pose within the watchdog timeout";
    o.wrench.setZero();
    accel_cmd_ = Eigen::Vector3d(0.0, 0.0, -kGravity_mps2);
    alpha_cmd_.setZero();
    return o;
  }
  if (config_.alternation.InWindow(t_s)) {
    CommandZero(&o, n, ControllerState::kSensingWindow, "coil-quiet sensing window");
    accel_cmd_ = Eigen::Vector3d(0.0, 0.0, -kGravity_mps2);
    alpha_cmd_.setZero();
    o.compute_time_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    return o;
  }

  // PD with feed-forward.
  const double duty = config_.alternation.duty();
  const double dt_step = stepped_ ? std::clamp(t_s - t_last_step_s_, 0.0, 0.1) : 0.0;
  stepped_ = true;
  t_last_step_s_ = t_s;
  const Eigen::Vector3d e_pos = setpoint.position_m - p_;
  const Eigen::Vector3d e_dir = u_.cross(setpoint.direction);
  if (config_.position_integral_hz > 0.0) {
    const double lim = config_.integral_limit * mass_kg_ * kGravity_mps2;
    int_force_ += (kp_ * 2.0 * kPi * config_.position_integral_hz * dt_step) * e_pos;
    int_force_ = int_force_.cwiseMax(-lim).cwiseMin(lim);
  }
  if (config_.direction_integral_hz > 0.0) {
    const double lim = config_.integral_limit * kr_;
    int_torque_ += (kr_ * 2.0 * kPi * config_.direction_integral_hz * dt_step) * e_dir;
    int_torque_ = int_torque_.cwiseMax(-lim).cwiseMin(lim);
  }
  Eigen::Vector3d F = int_force_ + kp_ * e_pos + kd_ * (setpoint.velocity_mps - v_) +
                      mass_kg_ * setpoint.acceleration_mps2 +
                      Eigen::Vector3d(0.0, 0.0, mass_kg_ * kGravity_mps2 / duty);
  const Eigen::Vector3d m_vec = moment_Am2_ * u_;
  Eigen::Vector3d T = int_torque_ + kr_ * e_dir - kw_ * w_ -
                      m_vec.cross(config_.background_field_T);
  o.wrench.head<3>() = F;
  o.wrench.tail<3>() = T;

  if (std::isnan(config_.field_along_axis_T)) {
    FillWrenchMatrix(*coils_, o.estimate, moment_Am2_, &A_);
    allocator_.Allocate(A_, u_, o.wrench, &alloc_);
  } else {
    FillWrenchMatrix(*coils_, o.estimate, moment_Am2_, &A_, &field_row_);
    const double b_target = config_.field_along_axis_T - u_.dot(config_.background_field_T);
    allocator_.Allocate(A_, u_, o.wrench, field_row_, b_target, &alloc_);
  }
  o.currents_A = alloc_.currents_A;
  o.feasible = alloc_.feasible;
  o.residual = alloc_.residual;
  o.state = ControllerState::kLevitating;
  if (!o.feasible) o.reason = "wrench infeasible within the current limits";

  // What the model says this command does (for the observer's prediction).
  Wrench achieved = A_ * o.currents_A;
  achieved.tail<3>() += m_vec.cross(config_.background_field_T);
  accel_cmd_ = achieved.head<3>() / mass_kg_ - Eigen::Vector3d(0.0, 0.0, kGravity_mps2);
  Eigen::Vector3d torque = achieved.tail<3>();
  torque -= u_ * u_.dot(torque);
  alpha_cmd_ = torque / inertia_kgm2_;
  o.compute_time_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return o;
}

const ControlOutput& LevitationController::StepKalman(double t_s, const Setpoint& sp,
                                                      const CoilVector* measured_A) {
  const auto t0 = std::chrono::steady_clock::now();
  ControlOutput& o = out_;
  o.reason = "";
  const int n = model_rig_.num_coils();
  const CoilVector& Im =
      (measured_A != nullptr && measured_A->size() == n) ? *measured_A : last_command_;

  // 1. The coil model at the estimate, the measured currents' wrench, the prediction.
  const Eigen::Vector3d p_ref =
      estimator_.initialized() ? estimator_.state().p : sp.position_m;
  Eigen::Matrix3d G;
  estimate::WrenchInput in;
  in.p_ref_m = p_ref;
  for (int i = 0; i < n; ++i) {
    coil_B_.col(i) = coils_->FieldPerAmpWithGradient(i, p_ref, &G);
    coil_G_.col(i) = Eigen::Map<const Eigen::Matrix<double, 9, 1>>(G.data());
  }
  if (Im.allFinite()) {
    in.field_T = coil_B_ * Im;
    const Eigen::Matrix<double, 9, 1> g = coil_G_ * Im;
    in.gradient_Tpm = Eigen::Map<const Eigen::Matrix3d>(g.data());
  }
  estimator_.Predict(t_s, in);
  long faults = 0;
  for (int f = 1; f < estimate::kNumFaults; ++f) {
    faults += estimator_.fault_count(static_cast<estimate::Fault>(f));
  }
  o.estimator_fault = faults > faults_seen_ ? estimate::FaultReason(estimator_.last_fault()) : "";
  faults_seen_ = faults;
  auto finish = [&]() -> const ControlOutput& {
    last_command_ = o.currents_A;
    o.compute_time_s =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    return o;
  };

  // 2. Watchdog (latched): no pose accepted for the timeout once levitating.
  if (!tripped_ && (have_command_ || estimator_.initialized()) &&
      t_s - estimator_.last_accepted_sample_s() > config_.watchdog_timeout_s) {
    tripped_ = true;
    ++watchdog_trips_;
  }
  if (tripped_) {
    WatchdogRamp(&o);
    return finish();
  }
  if (!estimator_.initialized()) {
    CommandZero(&o, n, ControllerState::kIdle, "no pose yet");
    return finish();
  }
  const estimate::RigidBodyState& x = estimator_.state();
  o.estimate.position_m = x.p;
  o.estimate.direction = x.u;

  // 3. The LQR at this operating point.
  const Eigen::Vector3d u_sp = sp.direction.normalized();
  if (!designed_ || (sp.position_m - design_.pose.position_m).norm() > config_.redesign_distance_m ||
      AngleBetween(u_sp, design_.pose.direction) > config_.redesign_angle_rad) {
    if (const LqrDesign* ready = PreparedFor(sp.position_m, u_sp)) {
      design_ = *ready;
    } else {
      MagnetPose op;
      op.position_m = sp.position_m;
      op.direction = u_sp;
      design_ = DesignLqr(*coils_, model_rig_.magnet, allocator_, op, DesignSpec());
    }
    designed_ = true;
    if (design_.ok && design_.delay_slots <= past_inputs_.cols()) {
      K_ = design_.K;
      z_.setZero(design_.K.cols());
    } else {
      design_.ok = false;
    }
  }
  if (!design_.ok) {
    CommandZero(&o, n, ControllerState::kLevitating, "no stabilizing LQR at this setpoint",
                /*feasible=*/false, /*residual=*/1.0);
    return finish();
  }
  Eigen::Vector3d e1, e2;
  PerpendicularBasis(u_sp, &e1, &e2);
  const Eigen::Vector3d c = u_sp.cross(x.u);
  Eigen::Matrix<double, 5, 1> q;  // (dp, theta)
  q << x.p - sp.position_m, e1.dot(c), e2.dot(c);
  z_.head<5>() = q;
  z_.segment<3>(5) = x.v - sp.velocity_mps;
  z_(8) = e1.dot(x.w);
  z_(9) = e2.dot(x.w);
  for (int s = 0; s < design_.delay_slots; ++s) z_.segment<5>(10 + 5 * s) = past_inputs_.col(s);
  const Eigen::Matrix<double, 5, 1> v = -(K_ * z_);
  const Eigen::Matrix<double, 5, 1> W5 = v + design_.stiffness * q;
  const double duty = config_.alternation.duty();
  const Eigen::Vector3d m_vec = moment_Am2_ * x.u;
  const Eigen::Vector3d F = W5.head<3>() + mass_kg_ * sp.acceleration_mps2 +
                            Eigen::Vector3d(0.0, 0.0, mass_kg_ * kGravity_mps2 / duty) -
                            x.force_bias_N;
  const Eigen::Vector3d T = W5(3) * e1 + W5(4) * e2 -
                            m_vec.cross(config_.background_field_T) - x.torque_bias_Nm;
  o.wrench.head<3>() = F;
  o.wrench.tail<3>() = T;
  Eigen::Matrix<double, 5, 1> req;
  req << F, e1.dot(T), e2.dot(T);

  // 4. Allocation at the estimated pose (the fields moved to it along their gradients).
  const Eigen::Vector3d dpos = x.p - p_ref;
  A_.resize(6, n);
  field_row_.resize(n);
  for (int i = 0; i < n; ++i) {
    const Eigen::Map<const Eigen::Matrix3d> Gi(coil_G_.col(i).data());
    const Eigen::Vector3d Bi = coil_B_.col(i) + Gi * dpos;
    A_.col(i).head<3>() = Gi.transpose() * m_vec;
    A_.col(i).tail<3>() = m_vec.cross(Bi);
    field_row_[i] = x.u.dot(Bi);
  }
  const CoilVector* prev = have_command_ ? &last_command_ : nullptr;
  if (std::isnan(config_.field_along_axis_T)) {
    allocator_.Allocate(A_, x.u, o.wrench, &alloc_, prev);
  } else {
    const double b_target = config_.field_along_axis_T - x.u.dot(config_.background_field_T);
    allocator_.Allocate(A_, x.u, o.wrench, field_row_, b_target, &alloc_, prev);
  }
  Eigen::Matrix<double, 5, 1> delivered = Eigen::Matrix<double, 5, 1>::Zero();
  if (config_.alternation.InWindow(t_s)) {
    o.state = ControllerState::kSensingWindow;
    o.reason = "coil-quiet sensing window";
    o.currents_A.setZero(n);
    o.feasible = true;
    o.residual = 0.0;
  } else {
    o.currents_A = alloc_.currents_A;
    o.feasible = alloc_.feasible;
    o.residual = alloc_.residual;
    o.state = ControllerState::kLevitating;
    if (!o.feasible) o.reason = "wrench infeasible within the current limits";
    const Wrench got = A_ * o.currents_A;
    delivered << got.head<3>(), e1.dot(got.tail<3>()), e2.dot(got.tail<3>());
  }
  have_command_ = true;
  // What reached the plant, for the delay states: the law's v plus what the allocation missed.
  for (int s = design_.delay_slots - 1; s > 0; --s) past_inputs_.col(s) = past_inputs_.col(s - 1);
  past_inputs_.col(0) = v + (delivered - req);
  if (!past_inputs_.allFinite()) past_inputs_.setZero();
  return finish();
}

LqrSpec LevitationController::DesignSpec() const {
  LqrSpec spec;
  spec.position_natural_hz = config_.position_natural_hz;
  spec.direction_natural_hz = config_.direction_natural_hz;
  spec.position_ref_m = config_.lqr_position_ref_m;
  spec.tilt_ref_rad = config_.lqr_tilt_ref_rad;
  spec.period_s = 1.0 / config_.rate_hz;
  spec.delay_s = config_.actuation_delay_s;
  spec.duty = config_.alternation.duty();
  spec.background_field_T = config_.background_field_T;
  spec.field_along_axis_T = config_.field_along_axis_T;
  return spec;
}

namespace {
/// The design nearest to (p, u) among `designs` within `max_distance_m` and `max_angle_rad`,
/// or nullptr.
const LqrDesign* NearestDesign(const std::vector<LqrDesign>& designs, const Eigen::Vector3d& p,
                               const Eigen::Vector3d& u, double max_distance_m,
                               double max_angle_rad) {
  const LqrDesign* best = nullptr;
  double best_d = 0.0;
  for (const LqrDesign& d : designs) {
    const double dist = (p - d.pose.position_m).norm();
    if (dist > max_distance_m || AngleBetween(u, d.pose.direction) > max_angle_rad) continue;
    if (best == nullptr || dist < best_d) {
      best = &d;
      best_d = dist;
    }
  }
  return best;
}
}  // namespace

const LqrDesign* LevitationController::PreparedFor(const Eigen::Vector3d& p,
                                                   const Eigen::Vector3d& u) const {
  return NearestDesign(prepared_, p, u, config_.redesign_distance_m, config_.redesign_angle_rad);
}

int LevitationController::PrepareDesigns(const SetpointPath& path, double duration_s) {
  if (config_.estimator != EstimatorKind::kKalman) return 0;
  // Prepared gains lie within half the redesign thresholds of every sampled setpoint, so the
  // loop always finds one within the full thresholds. At most 10 minutes of path are walked.
  const double horizon_s = std::min(std::isfinite(duration_s) ? duration_s : 0.0, 600.0);
  const double dt = 0.005;
  const LqrSpec spec = DesignSpec();
  int made = 0;
  for (double t = 0.0; t <= horizon_s + 0.5 * dt; t += dt) {
    const Setpoint sp = path.At(t);
    const Eigen::Vector3d u = sp.direction.normalized();
    if (NearestDesign(prepared_, sp.position_m, u, 0.5 * config_.redesign_distance_m,
                      0.5 * config_.redesign_angle_rad) != nullptr) {
      continue;  // covered
    }
    MagnetPose op;
    op.position_m = sp.position_m;
    op.direction = u;
    LqrDesign d = DesignLqr(*coils_, model_rig_.magnet, allocator_, op, spec);
    if (!d.ok || d.delay_slots > past_inputs_.cols()) continue;
    prepared_.push_back(std::move(d));
    ++made;
  }
  return made;
}

}  // namespace magloc::control
