// The rigid-body EKF with bias states and a re-propagated history (see the header's note).
#include "magloc/estimate/rigid_body_estimator.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

#include <Eigen/Cholesky>

namespace magloc::estimate {

namespace {

Eigen::Matrix3d Skew(const Eigen::Vector3d& a) {
  Eigen::Matrix3d s;
  s << 0.0, -a.z(), a.y(), a.z(), 0.0, -a.x(), -a.y(), a.x(), 0.0;
  return s;
}

bool Finite(const RigidBodyState& x) {
  return x.p.allFinite() && x.v.allFinite() && x.u.allFinite() && x.w.allFinite() &&
         x.force_bias_N.allFinite() && x.torque_bias_Nm.allFinite();
}

}  // namespace

Eigen::Vector3d Rotate(const Eigen::Vector3d& u, const Eigen::Vector3d& theta) {
  const double angle = theta.norm();
  if (angle < 1e-15) return u;
  const Eigen::Vector3d k = theta / angle;
  const double c = std::cos(angle), s = std::sin(angle);
  const Eigen::Vector3d r = u * c + k.cross(u) * s + k * k.dot(u) * (1.0 - c);
  return r.normalized();
}

void TangentBasis(const Eigen::Vector3d& u, Eigen::Vector3d* e1, Eigen::Vector3d* e2) {
  const Eigen::Vector3d a = std::abs(u.x()) < 0.6 ? Eigen::Vector3d::UnitX()
                            : std::abs(u.y()) < 0.6 ? Eigen::Vector3d::UnitY()
                                                    : Eigen::Vector3d::UnitZ();
  *e1 = a.cross(u).normalized();
  *e2 = u.cross(*e1);
}

const char* FaultReason(Fault f) {
  switch (f) {
    case Fault::kNone: return "";
    case Fault::kNonFinite: return "pose or input not finite";
    case Fault::kOutsideWorkspace: return "pose outside the workspace by more than the margin";
    case Fault::kTooLate: return "pose sampled before the estimator's history";
    case Fault::kFromTheFuture: return "pose sampled after the estimator's clock";
    case Fault::kInnovationGated: return "pose disagrees with the prediction (innovation gate)";
    case Fault::kReinitialized:
      return "poses kept disagreeing with the prediction: re-initialized from the pose";
    case Fault::kDiverged: return "update gave a non-finite state (discarded)";
    case Fault::kStale: return "no prediction for too long: state dropped";
  }
  return "?";
}

std::string EstimatorConfig::Validate() const {
  if (!(mass_kg > 0.0) || !(inertia_kgm2 > 0.0) || !(moment_Am2 > 0.0) ||
      !std::isfinite(mass_kg) || !std::isfinite(inertia_kgm2) || !std::isfinite(moment_Am2)) {
    return "mass, inertia and moment must be positive and finite";
  }
  if (!gravity_mps2.allFinite() || !background_field_T.allFinite()) {
    return "gravity and background field must be finite";
  }
  for (double q : {force_noise_N, torque_noise_Nm, force_bias_walk_N, torque_bias_walk_Nm,
                   position_floor_m, direction_floor_rad, initial_velocity_mps,
                   initial_rate_radps, initial_force_bias_N, initial_torque_bias_Nm,
                   workspace_margin_m}) {
    if (!(q >= 0.0) || !std::isfinite(q)) return "noise, floors and margins must be >= 0";
  }
  if (!(measurement_inflation > 0.0) || !std::isfinite(measurement_inflation)) {
    return "measurement_inflation must be positive";
  }
  if (!(gate_chi2 > 0.0)) return "gate_chi2 must be positive";
  if (reinit_after_gated < 1) return "reinit_after_gated must be >= 1";
  if (!(history_s > 0.0 && history_s <= 2.0)) return "history_s must be in (0, 2]";
  if (!(max_step_s > 0.0) || !(max_gap_s > 0.0)) return "max_step_s, max_gap_s must be > 0";
  if (!(rate_hz > 0.0 && rate_hz <= 1e5)) return "rate_hz must be in (0, 1e5]";
  return "";
}

RigidBodyEstimator::RigidBodyEstimator(const EstimatorConfig& config) : config_(config) {
  if (const std::string e = config_.Validate(); !e.empty()) {
    throw std::invalid_argument("estimator config: " + e);
  }
  capacity_ = static_cast<int>(std::ceil(config_.history_s * config_.rate_hz)) + 4;
  ring_.resize(static_cast<std::size_t>(capacity_));
  P_.setZero();
}

void RigidBodyEstimator::Reset() {
  initialized_ = false;
  count_ = head_ = 0;
  n_pending_ = 0;
  gated_in_a_row_ = 0;
  have_input_ = false;
}

double RigidBodyEstimator::nis(long k) const {
  if (k < 0 || k >= nis_count_ || nis_count_ - k > kNisKept) {
    return std::numeric_limits<double>::quiet_NaN();
  }
  return nis_[k % kNisKept];
}

void RigidBodyEstimator::RecordNis(double chi2) { nis_[nis_count_++ % kNisKept] = chi2; }

void RigidBodyEstimator::Count(Fault f) {
  last_fault_ = f;
  ++fault_counts_[static_cast<int>(f)];
}

void RigidBodyEstimator::Accelerations(const RigidBodyState& x, const WrenchInput& in,
                                       Eigen::Vector3d* a, Eigen::Vector3d* alpha) const {
  const Eigen::Vector3d B =
      in.field_T + in.gradient_Tpm * (x.p - in.p_ref_m) + config_.background_field_T;
  const Eigen::Vector3d m = config_.moment_Am2 * x.u;
  *a = (in.gradient_Tpm.transpose() * m + x.force_bias_N) / config_.mass_kg +
       config_.gravity_mps2;
  Eigen::Vector3d T = m.cross(B) + x.torque_bias_Nm;
  T -= x.u * x.u.dot(T);
  *alpha = T / config_.inertia_kgm2;
}

WrenchInput RigidBodyEstimator::Mean(const WrenchInput& a, const WrenchInput& b) const {
  WrenchInput m;
  m.p_ref_m = b.p_ref_m;
  m.field_T = 0.5 * (a.field_T + a.gradient_Tpm * (b.p_ref_m - a.p_ref_m) + b.field_T);
  m.gradient_Tpm = 0.5 * (a.gradient_Tpm + b.gradient_Tpm);
  return m;
}

void RigidBodyEstimator::Project(const Eigen::Vector3d& u, StateMatrix* P) const {
  // P <- (1 - N N^T) P (1 - N N^T), N = u in the dtheta, dw and b_T blocks.
  Eigen::Matrix<double, kStates, 3> N = Eigen::Matrix<double, kStates, 3>::Zero();
  N.block<3, 1>(kTheta, 0) = u;
  N.block<3, 1>(kW, 1) = u;
  N.block<3, 1>(kBT, 2) = u;
  const Eigen::Matrix<double, kStates, 3> PN = (*P) * N;
  const Eigen::Matrix3d NtPN = N.transpose() * PN;
  *P -= N * PN.transpose() + PN * N.transpose();
  *P += N * NtPN * N.transpose();
}

void RigidBodyEstimator::Step(RigidBodyState* xp, StateMatrix* P, double dt,
                              const WrenchInput& in) const {
  RigidBodyState& x = *xp;
  // Jacobian at the start of the step.
  const double M = config_.moment_Am2, mk = config_.mass_kg, J = config_.inertia_kgm2;
  const Eigen::Vector3d B =
      in.field_T + in.gradient_Tpm * (x.p - in.p_ref_m) + config_.background_field_T;
  const Eigen::Matrix3d Pu = Eigen::Matrix3d::Identity() - x.u * x.u.transpose();
  const Eigen::Matrix3d Su = Skew(x.u);
  StateMatrix A = StateMatrix::Zero();
  A.block<3, 3>(kP, kV).setIdentity();
  A.block<3, 3>(kV, kTheta) = (-M / mk) * in.gradient_Tpm.transpose() * Su;
  A.block<3, 3>(kV, kBF) = Eigen::Matrix3d::Identity() / mk;
  A.block<3, 3>(kTheta, kTheta) = Skew(x.w);
  A.block<3, 3>(kTheta, kW).setIdentity();
  A.block<3, 3>(kW, kP) = (M / J) * Pu * Su * in.gradient_Tpm;
  A.block<3, 3>(kW, kTheta) = (M / J) * Pu * Skew(B) * Su;
  A.block<3, 3>(kW, kBT) = Pu / J;
  StateMatrix Qc = StateMatrix::Zero();
  const double qf = config_.force_noise_N / mk, qt = config_.torque_noise_Nm / J;
  Qc.block<3, 3>(kV, kV) = Eigen::Matrix3d::Identity() * (qf * qf);
  Qc.block<3, 3>(kW, kW) = Pu * (qt * qt);
  Qc.block<3, 3>(kBF, kBF) =
      Eigen::Matrix3d::Identity() * (config_.force_bias_walk_N * config_.force_bias_walk_N);
  Qc.block<3, 3>(kBT, kBT) = Pu * (config_.torque_bias_walk_Nm * config_.torque_bias_walk_Nm);

  const StateMatrix A2 = A * A;
  const StateMatrix Phi = StateMatrix::Identity() + dt * A + (0.5 * dt * dt) * A2;
  const StateMatrix M1 = A * Qc;
  const StateMatrix M2 = A * M1;
  const StateMatrix M3 = M1 * A.transpose();
  StateMatrix Qd = dt * Qc + (0.5 * dt * dt) * (M1 + M1.transpose()) +
                   (dt * dt * dt / 6.0) * (M2 + M2.transpose() + 2.0 * M3);
  const StateMatrix PhiP = Phi * (*P);
  *P = PhiP * Phi.transpose() + Qd;

  // Nominal state: classical Runge-Kutta on (p, v, u, w), u renormalized at the end (the
  // tilt mode moves by up to ~0.3 e-foldings per cycle; RK4 keeps that to ~1e-5 relative).
  struct D {
    Eigen::Vector3d p, v, u, w;
  };
  auto deriv = [&](const RigidBodyState& s) {
    D d;
    Eigen::Vector3d a, al;
    Accelerations(s, in, &a, &al);
    d.p = s.v;
    d.v = a;
    d.u = s.w.cross(s.u);
    d.w = al;
    return d;
  };
  auto advance = [&](const D& d, double h) {
    RigidBodyState s = x;
    s.p += h * d.p;
    s.v += h * d.v;
    s.u = (s.u + h * d.u).normalized();
    s.w += h * d.w;
    return s;
  };
  const D k1 = deriv(x);
  const D k2 = deriv(advance(k1, 0.5 * dt));
  const D k3 = deriv(advance(k2, 0.5 * dt));
  const D k4 = deriv(advance(k3, dt));
  D sum;
  sum.p = (k1.p + 2.0 * k2.p + 2.0 * k3.p + k4.p) / 6.0;
  sum.v = (k1.v + 2.0 * k2.v + 2.0 * k3.v + k4.v) / 6.0;
  sum.u = (k1.u + 2.0 * k2.u + 2.0 * k3.u + k4.u) / 6.0;
  sum.w = (k1.w + 2.0 * k2.w + 2.0 * k3.w + k4.w) / 6.0;
  x = advance(sum, dt);
  x.w -= x.u * x.u.dot(x.w);
  x.torque_bias_Nm -= x.u * x.u.dot(x.torque_bias_Nm);
  Project(x.u, P);
  *P = 0.5 * (*P + P->transpose());
}

void RigidBodyEstimator::PropagateTo(RigidBodyState* x, StateMatrix* P, double t0, double t1,
                                     const WrenchInput& in) const {
  const double dt = t1 - t0;
  if (!(dt > 0.0)) return;
  const int n = std::max(1, static_cast<int>(std::ceil(dt / config_.max_step_s - 1e-9)));
  for (int i = 0; i < n; ++i) Step(x, P, dt / n, in);
}

bool RigidBodyEstimator::Update(RigidBodyState* xp, StateMatrix* P, const Measurement& z,
                                bool gate) {
  RigidBodyState& x = *xp;
  Eigen::Vector3d e1, e2;
  TangentBasis(x.u, &e1, &e2);
  const Eigen::Vector3d uz = z.direction.normalized();
  Eigen::Vector3d c = x.u.cross(uz);
  const double s = c.norm();
  if (s > 1e-12) c *= std::atan2(s, x.u.dot(uz)) / s;
  Eigen::Matrix<double, 5, 1> r;
  r.head<3>() = z.position_m - x.p;
  r(3) = e1.dot(c);
  r(4) = e2.dot(c);
  const double k2 = config_.measurement_inflation * config_.measurement_inflation;
  Matrix5 R = Matrix5::Zero();
  R.topLeftCorner<3, 3>() = k2 * 0.5 * (z.covariance.topLeftCorner<3, 3>() +
                                        z.covariance.topLeftCorner<3, 3>().transpose());
  R.topLeftCorner<3, 3>().diagonal().array() += config_.position_floor_m * config_.position_floor_m;
  const double rd = k2 * 0.5 * std::max(0.0, z.covariance(3, 3) + z.covariance(4, 4)) +
                    config_.direction_floor_rad * config_.direction_floor_rad;
  R(3, 3) = R(4, 4) = rd;
  Eigen::Matrix<double, kStates, 5> PHt;
  PHt.leftCols<3>() = P->middleCols<3>(kP);
  PHt.col(3) = P->middleCols<3>(kTheta) * e1;
  PHt.col(4) = P->middleCols<3>(kTheta) * e2;
  Matrix5 S;
  S.topRows<3>() = PHt.middleRows<3>(kP);
  S.row(3) = e1.transpose() * PHt.middleRows<3>(kTheta);
  S.row(4) = e2.transpose() * PHt.middleRows<3>(kTheta);
  S = 0.5 * (S + S.transpose()) + R;
  const Eigen::LDLT<Matrix5> ldlt(S);
  if (ldlt.info() != Eigen::Success || !r.allFinite()) {
    Count(Fault::kDiverged);
    return false;
  }
  const Eigen::Matrix<double, 5, 1> Sr = ldlt.solve(r);
  const double chi2 = r.dot(Sr);
  last_chi2_ = chi2;
  if (!std::isfinite(chi2)) {
    Count(Fault::kDiverged);
    return false;
  }
  if (gate && chi2 > config_.gate_chi2) {
    Count(Fault::kInnovationGated);
    return false;
  }
  const Eigen::Matrix<double, kStates, 5> K = ldlt.solve(PHt.transpose()).transpose();
  const StateVector dx = PHt * Sr;
  RigidBodyState nx = x;
  nx.p += dx.segment<3>(kP);
  nx.v += dx.segment<3>(kV);
  nx.u = Rotate(x.u, dx.segment<3>(kTheta));
  nx.w += dx.segment<3>(kW);
  nx.w -= nx.u * nx.u.dot(nx.w);
  nx.force_bias_N += dx.segment<3>(kBF);
  nx.torque_bias_Nm += dx.segment<3>(kBT);
  nx.torque_bias_Nm -= nx.u * nx.u.dot(nx.torque_bias_Nm);
  // Joseph form with the optimal gain: P - K H P - P H^T K^T + K S K^T.
  StateMatrix nP = *P - K * PHt.transpose() - PHt * K.transpose() + K * S * K.transpose();
  Project(nx.u, &nP);
  nP = 0.5 * (nP + nP.transpose());
  if (!Finite(nx) || !nP.allFinite()) {
    Count(Fault::kDiverged);
    return false;
  }
  x = nx;
  *P = nP;
  return true;
}

void RigidBodyEstimator::Initialize(const Measurement& z) {
  x_ = RigidBodyState();
  x_.p = z.position_m;
  x_.u = z.direction.normalized();
  const Eigen::Matrix3d Pu = Eigen::Matrix3d::Identity() - x_.u * x_.u.transpose();
  const double k2 = config_.measurement_inflation * config_.measurement_inflation;
  P_.setZero();
  P_.block<3, 3>(kP, kP) =
      k2 * z.covariance.topLeftCorner<3, 3>() +
      Eigen::Matrix3d::Identity() * (config_.position_floor_m * config_.position_floor_m);
  P_.block<3, 3>(kP, kP) = 0.5 * (P_.block<3, 3>(kP, kP) + P_.block<3, 3>(kP, kP).transpose());
  const double rd = k2 * 0.5 * std::max(0.0, z.covariance(3, 3) + z.covariance(4, 4)) +
                    config_.direction_floor_rad * config_.direction_floor_rad;
  P_.block<3, 3>(kTheta, kTheta) = Pu * rd;
  const double sv = config_.initial_velocity_mps, sw = config_.initial_rate_radps;
  const double sf = config_.initial_force_bias_N, st = config_.initial_torque_bias_Nm;
  P_.block<3, 3>(kV, kV) = Eigen::Matrix3d::Identity() * (sv * sv);
  P_.block<3, 3>(kW, kW) = Pu * (sw * sw);
  P_.block<3, 3>(kBF, kBF) = Eigen::Matrix3d::Identity() * (sf * sf);
  P_.block<3, 3>(kBT, kBT) = Pu * (st * st);
  t_now_ = z.t_s;
  if (!have_input_) {
    last_input_ = WrenchInput();
    last_input_.p_ref_m = z.position_m;
    have_input_ = true;
  }
  head_ = 0;
  count_ = 1;
  Entry& e = At(0);
  e.t = t_now_;
  e.x = x_;
  e.P = P_;
  e.in = last_input_;
  e.n_meas = 0;
  n_pending_ = 0;
  gated_in_a_row_ = 0;
  t_last_accepted_ = z.t_s;
  initialized_ = true;
}

FuseResult RigidBodyEstimator::AddMeasurement(const Measurement& z) {
  if (!std::isfinite(z.t_s) || !z.position_m.allFinite() || !z.direction.allFinite() ||
      !z.covariance.allFinite() || !(z.direction.norm() > 0.5 && z.direction.norm() < 2.0)) {
    Count(Fault::kNonFinite);
    return FuseResult::kRejected;
  }
  const Workspace& ws = config_.workspace;
  const double mg = config_.workspace_margin_m;
  const Eigen::Vector3d& p = z.position_m;
  if (p.z() < ws.z_min_m - mg || p.z() > ws.z_max_m + mg ||
      p.head<2>().norm() > ws.xy_radius_m + mg) {
    Count(Fault::kOutsideWorkspace);
    return FuseResult::kRejected;
  }
  if (!initialized_) {
    Initialize(z);
    return FuseResult::kInitialized;
  }
  if (z.t_s > t_now_) {
    if (z.t_s - t_now_ > config_.history_s || n_pending_ >= 16) {
      Count(Fault::kFromTheFuture);
      return FuseResult::kRejected;
    }
    pending_[n_pending_++] = z;
    return FuseResult::kPending;
  }
  if (count_ < 2 || !(z.t_s > At(0).t)) {
    Count(Fault::kTooLate);
    return FuseResult::kRejected;
  }
  // Entry j with t_{j-1} < z.t <= t_j.
  int j = count_ - 1;
  while (j > 1 && !(At(j - 1).t < z.t_s)) --j;
  Entry& e = At(j);
  if (e.n_meas >= kMaxMeasPerEntry) {
    Count(Fault::kTooLate);
    return FuseResult::kRejected;
  }
  // Re-run entry j's interval with z inserted (gated); nothing is written unless it passes.
  Measurement merged[kMaxMeasPerEntry + 1];
  int n = 0, fresh = -1;
  for (int k = 0; k < e.n_meas; ++k) {
    if (fresh < 0 && z.t_s < e.meas[k].t_s) merged[fresh = n++] = z;
    merged[n++] = e.meas[k];
  }
  if (fresh < 0) merged[fresh = n++] = z;
  const Entry& prev = At(j - 1);
  RigidBodyState x = prev.x;
  StateMatrix P = prev.P;
  const WrenchInput in = Mean(prev.in, e.in);
  double t = prev.t;
  bool ok = true;
  double fresh_chi2 = 0.0;
  for (int k = 0; k < n && ok; ++k) {
    PropagateTo(&x, &P, t, merged[k].t_s, in);
    t = std::max(t, merged[k].t_s);
    if (k == fresh) {
      ok = Update(&x, &P, merged[k], /*gate=*/true);
      fresh_chi2 = last_chi2_;
    } else {
      Update(&x, &P, merged[k], /*gate=*/false);
    }
  }
  if (!ok) {
    if (++gated_in_a_row_ >= config_.reinit_after_gated) {
      const double t_keep = t_now_;
      const WrenchInput keep = last_input_;
      Initialize(z);
      Count(Fault::kReinitialized);
      // Bring the new state to the filter's clock with the last input.
      PropagateTo(&x_, &P_, t_now_, t_keep, keep);
      t_now_ = t_keep;
      At(0).t = t_now_;
      At(0).x = x_;
      At(0).P = P_;
      last_input_ = keep;
      At(0).in = keep;
    }
    return FuseResult::kRejected;
  }
  gated_in_a_row_ = 0;
  PropagateTo(&x, &P, t, e.t, in);
  // Commit: the entry's measurements with z, its new state, then replay the rest.
  for (int k = 0; k < n; ++k) e.meas[k] = merged[k];
  e.n_meas = n;
  e.x = x;
  e.P = P;
  Replay(j + 1);
  RecordNis(fresh_chi2);
  ++fused_;
  t_last_accepted_ = std::max(t_last_accepted_, z.t_s);
  return FuseResult::kFused;
}

void RigidBodyEstimator::Replay(int from) {
  for (int j = from; j < count_; ++j) {
    const Entry& prev = At(j - 1);
    Entry& e = At(j);
    RigidBodyState x = prev.x;
    StateMatrix P = prev.P;
    const WrenchInput in = Mean(prev.in, e.in);
    double t = prev.t;
    for (int k = 0; k < e.n_meas; ++k) {
      PropagateTo(&x, &P, t, e.meas[k].t_s, in);
      t = std::max(t, e.meas[k].t_s);
      Update(&x, &P, e.meas[k], /*gate=*/false);
    }
    PropagateTo(&x, &P, t, e.t, in);
    e.x = x;
    e.P = P;
  }
  x_ = At(count_ - 1).x;
  P_ = At(count_ - 1).P;
}

void RigidBodyEstimator::Predict(double t_s, const WrenchInput& input_raw) {
  WrenchInput input = input_raw;
  if (!input.field_T.allFinite() || !input.gradient_Tpm.allFinite() ||
      !input.p_ref_m.allFinite()) {
    Count(Fault::kNonFinite);
    if (have_input_) {
      input = last_input_;
    } else {
      input = WrenchInput();
      input.p_ref_m = initialized_ ? x_.p : Eigen::Vector3d::Zero();
    }
  }
  if (!std::isfinite(t_s)) {
    Count(Fault::kNonFinite);
    return;
  }
  if (!initialized_ || !(t_s > t_now_)) {
    last_input_ = input;
    have_input_ = true;
    return;
  }
  if (t_s - t_now_ > config_.max_gap_s) {
    Count(Fault::kStale);
    Reset();
    last_input_ = input;
    have_input_ = true;
    return;
  }
  // The new entry: propagate over (t_now, t_s] through the pending measurements due by then.
  std::sort(pending_, pending_ + n_pending_,
            [](const Measurement& a, const Measurement& b) { return a.t_s < b.t_s; });
  Entry& prev = At(count_ - 1);
  const WrenchInput in = Mean(prev.in, input);
  RigidBodyState x = prev.x;
  StateMatrix P = prev.P;
  double t = prev.t;
  int due = 0;
  while (due < n_pending_ && pending_[due].t_s <= t_s) ++due;
  Measurement accepted[kMaxMeasPerEntry];
  int n_acc = 0;
  const Measurement* reinit = nullptr;
  for (int k = 0; k < due; ++k) {
    const Measurement& m = pending_[k];
    PropagateTo(&x, &P, t, m.t_s, in);
    t = std::max(t, m.t_s);
    if (n_acc < kMaxMeasPerEntry && Update(&x, &P, m, /*gate=*/true)) {
      accepted[n_acc++] = m;
      gated_in_a_row_ = 0;
      RecordNis(last_chi2_);
      ++fused_;
      t_last_accepted_ = std::max(t_last_accepted_, m.t_s);
    } else if (++gated_in_a_row_ >= config_.reinit_after_gated) {
      reinit = &m;
    }
  }
  PropagateTo(&x, &P, t, t_s, in);
  if (reinit != nullptr) {
    const Measurement z = *reinit;
    for (int k = due; k < n_pending_; ++k) pending_[k - due] = pending_[k];
    n_pending_ -= due;
    Initialize(z);
    Count(Fault::kReinitialized);
    PropagateTo(&x_, &P_, t_now_, t_s, input);
    t_now_ = t_s;
    At(0).t = t_s;
    At(0).x = x_;
    At(0).P = P_;
    At(0).in = input;
    last_input_ = input;
    return;
  }
  // Push the entry (the oldest falls off a full ring).
  if (count_ == capacity_) {
    head_ = (head_ + 1) % capacity_;
    --count_;
  }
  ++count_;
  Entry& e = At(count_ - 1);
  e.t = t_s;
  e.x = x;
  e.P = P;
  e.in = input;
  e.n_meas = n_acc;
  for (int k = 0; k < n_acc; ++k) e.meas[k] = accepted[k];
  for (int k = due; k < n_pending_; ++k) pending_[k - due] = pending_[k];
  n_pending_ -= due;
  x_ = x;
  P_ = P;
  t_now_ = t_s;
  last_input_ = input;
}

}  // namespace magloc::estimate
