// LQR from the frozen-current linearization at the operating point (see lqr_design.h).
#include "magloc/control/lqr_design.h"

#include <cmath>

#include <Eigen/Eigenvalues>
#include <Eigen/LU>

#include "magloc/control/levitation_controller.h"
#include "magloc/core/units.h"

namespace magloc::control {

Eigen::MatrixXd MatrixExp(const Eigen::MatrixXd& M) {
  const double norm = M.cwiseAbs().colwise().sum().maxCoeff();
  int s = 0;
  if (norm > 0.5) s = static_cast<int>(std::ceil(std::log2(norm / 0.5)));
  const Eigen::MatrixXd X = M / std::ldexp(1.0, s);
  Eigen::MatrixXd term = Eigen::MatrixXd::Identity(M.rows(), M.cols());
  Eigen::MatrixXd E = term;
  for (int k = 1; k <= 18; ++k) {
    term = term * X / static_cast<double>(k);
    E += term;
  }
  for (int i = 0; i < s; ++i) E = E * E;
  return E;
}

bool SolveDare(const Eigen::MatrixXd& A, const Eigen::MatrixXd& B, const Eigen::MatrixXd& Q,
               const Eigen::MatrixXd& R, Eigen::MatrixXd* P_out, Eigen::MatrixXd* K_out) {
  Eigen::MatrixXd P = Q;
  Eigen::MatrixXd K;
  for (int it = 0; it < 50000; ++it) {
    const Eigen::MatrixXd BtP = B.transpose() * P;
    K = (R + BtP * B).ldlt().solve(BtP * A);
    Eigen::MatrixXd Pn = Q + A.transpose() * P * (A - B * K);
    Pn = 0.5 * (Pn + Pn.transpose());
    const double change = (Pn - P).norm();
    P = Pn;
    if (!P.allFinite()) return false;
    if (change <= 1e-11 * P.norm()) {
      const Eigen::MatrixXd BtP2 = B.transpose() * P;
      *K_out = (R + BtP2 * B).ldlt().solve(BtP2 * A);
      *P_out = P;
      return K_out->allFinite();
    }
  }
  return false;
}

namespace {

/// Coil wrench (force, torque in (e1, e2)) of currents I at (p, u), plus Earth's field torque.
Eigen::Matrix<double, 5, 1> FrozenWrench(const physics::CoilArrayField& coils, double moment,
                                         const CoilVector& I, const Eigen::Vector3d& p,
                                         const Eigen::Vector3d& u, const Eigen::Vector3d& bg,
                                         const Eigen::Vector3d& e1, const Eigen::Vector3d& e2) {
  const Eigen::Vector3d m = moment * u;
  Eigen::Vector3d F = Eigen::Vector3d::Zero(), B = bg;
  Eigen::Matrix3d G;
  for (int i = 0; i < coils.num_coils(); ++i) {
    const Eigen::Vector3d Bi = coils.FieldPerAmpWithGradient(i, p, &G);
    F += I[i] * (G.transpose() * m);
    B += I[i] * Bi;
  }
  const Eigen::Vector3d T = m.cross(B);
  Eigen::Matrix<double, 5, 1> w;
  w << F, e1.dot(T), e2.dot(T);
  return w;
}

}  // namespace

LqrDesign DesignLqr(const physics::CoilArrayField& coils, const MagnetSpec& magnet,
                    const CurrentAllocator& allocator, const MagnetPose& pose,
                    const LqrSpec& spec) {
  LqrDesign d;
  d.pose = pose;
  d.pose.direction.normalize();
  const Eigen::Vector3d u0 = d.pose.direction;
  PerpendicularBasis(u0, &d.e1, &d.e2);
  const double mass = magnet.Mass_kg(), J = magnet.TransverseInertia_kgm2();
  const double M = magnet.Moment_Am2();
  if (!(spec.period_s > 0.0) || !(spec.delay_s >= 0.0) || !(spec.duty > 0.0)) {
    d.error = "period, delay and duty must be positive";
    return d;
  }

  // Hover currents: the weight (over the duty) and Earth's torque cancelled.
  WrenchMatrix6 A;
  CoilVector field_row;
  FillWrenchMatrix(coils, d.pose, M, &A, &field_row);
  Wrench w0 = Wrench::Zero();
  w0(2) = mass * kGravity_mps2 / spec.duty;
  w0.tail<3>() = -(M * u0).cross(spec.background_field_T);
  AllocationResult r;
  if (std::isnan(spec.field_along_axis_T)) {
    allocator.Allocate(A, u0, w0, &r);
  } else {
    allocator.Allocate(A, u0, w0, field_row, spec.field_along_axis_T -
                                                  u0.dot(spec.background_field_T), &r);
  }
  d.hover_currents_A = r.currents_A;
  d.hover_feasible = r.feasible;
  d.field_along_axis_T = field_row.dot(r.currents_A) + u0.dot(spec.background_field_T);

  // Stiffness by central differences, currents frozen.
  const double hp = 1e-5, ht = 1e-4;
  for (int j = 0; j < 5; ++j) {
    Eigen::Vector3d pp = d.pose.position_m, pm = pp, up = u0, um = u0;
    double h = hp;
    if (j < 3) {
      pp(j) += hp;
      pm(j) -= hp;
    } else {
      h = ht;
      const Eigen::Vector3d axis = j == 3 ? d.e1 : d.e2;
      up = RotateDirection(u0, ht * axis);
      um = RotateDirection(u0, -ht * axis);
    }
    const auto wp = FrozenWrench(coils, M, d.hover_currents_A, pp, up, spec.background_field_T,
                                 d.e1, d.e2);
    const auto wm = FrozenWrench(coils, M, d.hover_currents_A, pm, um, spec.background_field_T,
                                 d.e1, d.e2);
    d.stiffness.col(j) = (wp - wm) / (2.0 * h);
  }

  // Continuous model, scaled so that the Riccati iteration is well conditioned.
  const double wp_ = 2.0 * kPi * spec.position_natural_hz;
  const double wr_ = 2.0 * kPi * spec.direction_natural_hz;
  Eigen::Matrix<double, 5, 1> Dinv, eref, uref;
  Dinv << 1.0 / mass, 1.0 / mass, 1.0 / mass, 1.0 / J, 1.0 / J;
  eref << spec.position_ref_m, spec.position_ref_m, spec.position_ref_m, spec.tilt_ref_rad,
      spec.tilt_ref_rad;
  for (int i = 0; i < 5; ++i) {
    const double w = i < 3 ? wp_ : wr_;
    uref(i) = eref(i) * w * w / Dinv(i);
  }
  Eigen::MatrixXd Ac = Eigen::MatrixXd::Zero(10, 10), Bc = Eigen::MatrixXd::Zero(10, 5);
  Ac.topRightCorner(5, 5).setIdentity();
  Ac.bottomLeftCorner(5, 5) = Dinv.asDiagonal() * d.stiffness;
  Bc.bottomRows(5) = Dinv.asDiagonal();
  d.open_loop_eigenvalues = Ac.eigenvalues();

  const double Ts = spec.period_s;
  const int n = static_cast<int>(std::floor(spec.delay_s / Ts + 1e-12));
  const double dfrac = spec.delay_s - n * Ts;
  d.delay_slots = n + 1;
  auto integral = [&](double t, Eigen::MatrixXd* Phi) {
    Eigen::MatrixXd Mb = Eigen::MatrixXd::Zero(15, 15);
    Mb.topLeftCorner(10, 10) = Ac * t;
    Mb.topRightCorner(10, 5) = Bc * t;
    const Eigen::MatrixXd E = MatrixExp(Mb);
    if (Phi != nullptr) *Phi = E.topLeftCorner(10, 10);
    return Eigen::MatrixXd(E.topRightCorner(10, 5));
  };
  Eigen::MatrixXd Phi, Phi_rest, Phi_d;
  integral(Ts, &Phi);
  const Eigen::MatrixXd Gamma0 = integral(Ts - dfrac, &Phi_rest);
  const Eigen::MatrixXd Gamma1 = Phi_rest * integral(dfrac, &Phi_d);
  const int nz = 10 + 5 * d.delay_slots;
  Eigen::MatrixXd Ad = Eigen::MatrixXd::Zero(nz, nz), Bd = Eigen::MatrixXd::Zero(nz, 5);
  Ad.topLeftCorner(10, 10) = Phi;
  // Slot s holds v_{k-1-s}; e_{k+1} gets Gamma0 v_{k-n} and Gamma1 v_{k-n-1}.
  if (n == 0) {
    Bd.topRows(10) = Gamma0;
  } else {
    Ad.block(0, 10 + 5 * (n - 1), 10, 5) = Gamma0;
  }
  Ad.block(0, 10 + 5 * n, 10, 5) = Gamma1;
  Bd.block(10, 0, 5, 5).setIdentity();
  for (int s = 1; s < d.delay_slots; ++s) {
    Ad.block(10 + 5 * s, 10 + 5 * (s - 1), 5, 5).setIdentity();
  }
  // Scaling: z = Sx zs, v = Su vs.
  Eigen::VectorXd sx(nz);
  sx.head(5) = eref;
  for (int i = 0; i < 5; ++i) sx(5 + i) = eref(i) * (i < 3 ? wp_ : wr_);
  for (int s = 0; s < d.delay_slots; ++s) sx.segment(10 + 5 * s, 5) = uref;
  const Eigen::MatrixXd As = sx.cwiseInverse().asDiagonal() * Ad * sx.asDiagonal();
  const Eigen::MatrixXd Bs = sx.cwiseInverse().asDiagonal() * Bd * uref.asDiagonal();
  Eigen::MatrixXd Q = Eigen::MatrixXd::Zero(nz, nz);
  Q.topLeftCorner(5, 5).setIdentity();
  Q.block(5, 5, 5, 5) = 1e-4 * Eigen::MatrixXd::Identity(5, 5);
  const Eigen::MatrixXd R = Eigen::MatrixXd::Identity(5, 5);
  Eigen::MatrixXd P, Ks;
  if (!SolveDare(As, Bs, Q, R, &P, &Ks)) {
    d.error = "the Riccati iteration did not converge (plant not stabilizable at this pose?)";
    return d;
  }
  d.K = uref.asDiagonal() * Ks * sx.cwiseInverse().asDiagonal();
  d.closed_loop_eigenvalues = (Ad - Bd * d.K).eigenvalues();
  d.max_closed_loop_magnitude = d.closed_loop_eigenvalues.cwiseAbs().maxCoeff();
  d.ok = d.K.allFinite() && d.max_closed_loop_magnitude < 1.0;
  if (!d.ok) d.error = "closed loop not stable";
  return d;
}

}  // namespace magloc::control
