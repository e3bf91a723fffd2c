// The rigid-body EKF: against a textbook Kalman filter on a linear-Gaussian case, late
// measurements fused at their sample time, rejection of absurd poses, gating and recovery.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "magloc/estimate/rigid_body_estimator.h"

namespace magloc::estimate {
namespace {

EstimatorConfig LinearConfig() {
  EstimatorConfig c;
  c.background_field_T.setZero();  // No torque: translation and rotation decouple.
  c.position_floor_m = 0.0;
  c.direction_floor_rad = 1e-4;
  c.gate_chi2 = 1e9;  // The textbook filter does not gate.
  c.workspace.z_min_m = -1.0;
  c.workspace.z_max_m = 1.0;
  c.workspace.xy_radius_m = 1.0;
  return c;
}

Measurement Meas(double t, const Eigen::Vector3d& p, double sigma_p) {
  Measurement z;
  z.t_s = t;
  z.position_m = p;
  z.direction = Eigen::Vector3d::UnitZ();
  z.covariance.setZero();
  z.covariance.diagonal() << sigma_p * sigma_p, sigma_p * sigma_p, sigma_p * sigma_p, 1e-6, 1e-6;
  return z;
}

// One axis of (p, v, b_F) with v' = b/m + g + white(qa), b' = white(qb), exact discretization.
struct AxisKf {
  Eigen::Vector3d x = Eigen::Vector3d::Zero();
  Eigen::Matrix3d P = Eigen::Matrix3d::Zero();
  double m, qa, qb, g;
  void Propagate(double dt) {
    if (!(dt > 0.0)) return;
    const double c = 1.0 / m;
    Eigen::Matrix3d F;
    F << 1, dt, c * dt * dt / 2, 0, 1, c * dt, 0, 0, 1;
    Eigen::Matrix3d Qa, Qb;
    Qa << qa * dt * dt * dt / 3, qa * dt * dt / 2, 0, qa * dt * dt / 2, qa * dt, 0, 0, 0, 0;
    const double d2 = dt * dt, d3 = d2 * dt, d4 = d3 * dt, d5 = d4 * dt;
    Qb << c * c * d5 / 20, c * c * d4 / 8, c * d3 / 6, c * c * d4 / 8, c * c * d3 / 3, c * d2 / 2,
        c * d3 / 6, c * d2 / 2, dt;
    x = F * x;
    x(0) += 0.5 * g * dt * dt;
    x(1) += g * dt;
    P = F * P * F.transpose() + Qa + qb * Qb;
  }
  void Update(double z, double r) {
    const double s = P(0, 0) + r;
    const Eigen::Vector3d k = P.col(0) / s;
    x += k * (z - x(0));
    P -= k * P.row(0);
  }
};

TEST(RigidBodyEstimatorTest, LinearGaussianCaseMatchesTheTextbookKalmanFilter) {
  const EstimatorConfig cfg = LinearConfig();
  RigidBodyEstimator est(cfg);
  std::mt19937_64 rng(7);
  std::normal_distribution<double> n01(0.0, 1.0);
  const double sigma = 2e-5, dt = 1.25e-3;
  const Eigen::Vector3d p0(0.001, -0.002, 0.08);
  AxisKf ref[3];
  for (int a = 0; a < 3; ++a) {
    ref[a].m = cfg.mass_kg;
    ref[a].qa = std::pow(cfg.force_noise_N / cfg.mass_kg, 2);
    ref[a].qb = std::pow(cfg.force_bias_walk_N, 2);
    ref[a].g = cfg.gravity_mps2(a);
    ref[a].x << p0(a), 0.0, 0.0;
    ref[a].P.diagonal() << sigma * sigma, std::pow(cfg.initial_velocity_mps, 2),
        std::pow(cfg.initial_force_bias_N, 2);
  }
  WrenchInput zero;  // No coil field: the model is linear.
  est.Predict(0.0, zero);
  ASSERT_EQ(est.AddMeasurement(Meas(0.0, p0, sigma)), FuseResult::kInitialized);
  double t_ref = 0.0;
  // A "true" magnet drifting under a constant unmodelled force; measurements every other cycle,
  // every fifth of them sampled between two cycles.
  Eigen::Vector3d truth = p0, vel = Eigen::Vector3d::Zero();
  // (The weight is part of it: there is no coil field.)
  const Eigen::Vector3d bias(3e-4, -2e-4, cfg.mass_kg * 9.80665 + 5e-4);
  for (int k = 1; k <= 1200; ++k) {
    const double t = k * dt;
    if (k % 2 == 0) {
      const double ts = (k % 10 == 0) ? t - 0.4 * dt : t;
      Eigen::Vector3d zp = truth;
      for (int a = 0; a < 3; ++a) zp(a) += sigma * n01(rng);
      est.AddMeasurement(Meas(ts, zp, sigma));
      for (int a = 0; a < 3; ++a) {
        ref[a].Propagate(ts - t_ref);
        ref[a].Update(zp(a), sigma * sigma);
      }
      t_ref = ts;
    }
    est.Predict(t, zero);
    for (int a = 0; a < 3; ++a) ref[a].Propagate(t - t_ref);
    t_ref = t;
    vel += dt * (bias / cfg.mass_kg + cfg.gravity_mps2);
    truth += dt * vel;
    // Compare every cycle: mean to a small fraction of its sigma, covariance to 0.1 %.
    for (int a = 0; a < 3; ++a) {
      const RigidBodyState& x = est.state();
      const StateMatrix& P = est.covariance();
      const double got[3] = {x.p(a), x.v(a), x.force_bias_N(a)};
      const int idx[3] = {kP + a, kV + a, kBF + a};
      for (int i = 0; i < 3; ++i) {
        ASSERT_NEAR(got[i], ref[a].x(i), 1e-3 * std::sqrt(ref[a].P(i, i))) << "k " << k;
        for (int j = 0; j < 3; ++j) {
          ASSERT_NEAR(P(idx[i], idx[j]), ref[a].P(i, j),
                      1e-3 * std::sqrt(ref[a].P(i, i) * ref[a].P(j, j)))
              << "k " << k << " axis " << a << " (" << i << "," << j << ")";
        }
      }
    }
  }
  // And it found the unmodelled force (the bias state is the integral action).
  for (int a = 0; a < 3; ++a) {
    EXPECT_NEAR(est.state().force_bias_N(a), bias(a),
                5.0 * std::sqrt(est.covariance()(kBF + a, kBF + a)));
  }
  EXPECT_EQ(est.fused(), 600);
}

// Issue 21 (5): the normalized innovation squared of the accepted measurements. A static magnet
// with no process noise (the model with Q = 0 is then exact), measurements with the noise they
// state: the NIS is chi-square with 5 dof, mean 5; a filter that inflates the stated sigmas
// k-fold sees 5 / k^2. Measurements on time (pending, fused by Predict) and late (inserted into
// the history) both count, once each.
double NisMean(double inflation, long* count) {
  EstimatorConfig cfg = LinearConfig();
  cfg.gravity_mps2.setZero();
  cfg.force_noise_N = cfg.torque_noise_Nm = 0.0;
  cfg.force_bias_walk_N = cfg.torque_bias_walk_Nm = 0.0;
  cfg.initial_velocity_mps = cfg.initial_rate_radps = 0.0;
  cfg.initial_force_bias_N = cfg.initial_torque_bias_Nm = 0.0;
  cfg.direction_floor_rad = 0.0;
  cfg.measurement_inflation = inflation;
  RigidBodyEstimator est(cfg);
  std::mt19937_64 rng(11);
  std::normal_distribution<double> n01(0.0, 1.0);
  const double sigma_p = 3e-5, sigma_d = 2e-3, dt = 1.25e-3;
  const Eigen::Vector3d p0(0.002, 0.001, 0.07);
  const Eigen::Vector3d u0 = Eigen::Vector3d(0.1, -0.05, 1.0).normalized();
  Eigen::Vector3d e1, e2;
  TangentBasis(u0, &e1, &e2);
  const auto draw = [&](double t) {
    Measurement z = Meas(t, p0, sigma_p);
    for (int a = 0; a < 3; ++a) z.position_m(a) += sigma_p * n01(rng);
    z.direction = Rotate(u0, sigma_d * (n01(rng) * e1 + n01(rng) * e2));
    z.covariance(3, 3) = z.covariance(4, 4) = sigma_d * sigma_d;
    return z;
  };
  WrenchInput zero;
  est.Predict(0.0, zero);
  EXPECT_EQ(est.AddMeasurement(draw(0.0)), FuseResult::kInitialized);
  EXPECT_EQ(est.nis_count(), 0) << "the first pose initializes; it has no innovation";
  double sum = 0.0;
  long n = 0;
  for (int k = 1; k <= 8000; ++k) {
    const double t = k * dt;
    if (k % 4 == 0) est.AddMeasurement(draw(t));  // pending until Predict(t)
    est.Predict(t, zero);
    if (k % 4 == 2) est.AddMeasurement(draw(t - 1.5 * dt));  // late
    for (; n < est.nis_count(); ++n) {
      const double v = est.nis(n);
      EXPECT_TRUE(std::isfinite(v)) << n;
      sum += v;
    }
  }
  EXPECT_EQ(est.nis_count(), est.fused());
  EXPECT_EQ(est.nis_count(), 4000);
  *count = n;
  return sum / static_cast<double>(n);
}

TEST(RigidBodyEstimatorTest, NisOfCorrectlyStatedNoiseIsItsDofAndInflationDividesItByKSquared) {
  long n = 0;
  const double mean1 = NisMean(1.0, &n);
  // Chi-square(5): variance 10, so the mean of 4000 has sigma 0.05.
  EXPECT_NEAR(mean1, RigidBodyEstimator::kNisDof, 0.25) << n << " updates";
  const double mean2 = NisMean(2.0, &n);
  EXPECT_NEAR(mean2, RigidBodyEstimator::kNisDof / 4.0, 0.0625);
  const double mean4 = NisMean(4.0, &n);
  EXPECT_NEAR(mean4, RigidBodyEstimator::kNisDof / 16.0, 0.016);
}

TEST(RigidBodyEstimatorTest, NisKeepsTheNewestAndSaysNanForTheRest) {
  RigidBodyEstimator est(LinearConfig());
  EXPECT_TRUE(std::isnan(est.nis(0)));
  EXPECT_TRUE(std::isnan(est.nis(-1)));
}

// Inputs like the rig's at hover with a sixth row: a gradient that carries the weight, a field
// along the magnet, small variations from cycle to cycle.
WrenchInput HoverInput(int k, const Eigen::Vector3d& p) {
  const EstimatorConfig c;
  WrenchInput in;
  in.field_T = Eigen::Vector3d(2e-6 * std::sin(0.01 * k), 0.0, 1.0e-3);
  const double gzz = c.mass_kg * 9.80665 / c.moment_Am2;
  in.gradient_Tpm << -0.5 * gzz, 0.001, 0.0, 0.001, -0.5 * gzz, 0.0, 0.0, 0.0, gzz;
  in.gradient_Tpm(2, 2) += 1e-4 * std::cos(0.02 * k);
  in.p_ref_m = p;
  return in;
}

TEST(RigidBodyEstimatorTest, LateMeasurementFusedAtItsTimeEqualsTheSameMeasurementOnTime) {
  EstimatorConfig cfg;
  RigidBodyEstimator on_time(cfg), late(cfg), never(cfg);
  const double dt = 1.25e-3;
  const Eigen::Vector3d p0(0.0, 0.0, 0.082);
  std::mt19937_64 rng(3);
  std::normal_distribution<double> n01(0.0, 1.0);
  auto pose = [&](double t) {
    Measurement z = Meas(t, p0 + Eigen::Vector3d(1e-5 * n01(rng), 1e-5 * n01(rng),
                                                   1e-5 * n01(rng)),
                         1e-5);
    z.direction = Eigen::Vector3d(1e-3 * n01(rng), 1e-3 * n01(rng), 1.0).normalized();
    return z;
  };
  for (RigidBodyEstimator* e : {&on_time, &late, &never}) {
    e->Predict(0.0, HoverInput(0, p0));
    e->AddMeasurement(Meas(0.0, p0, 1e-5));
  }
  Measurement held;
  bool holding = false;
  int held_until = -1;
  for (int k = 1; k <= 400; ++k) {
    const double t = k * dt;
    if (k % 8 == 0) {
      const Measurement z = pose(t - 0.3 * dt);  // Sampled inside the last cycle.
      ASSERT_EQ(on_time.AddMeasurement(z), FuseResult::kPending);
      if (k == 200) {
        held = z;  // `late` gets this one 5 cycles (6 ms) after its sample time; `never` never.
        holding = true;
        held_until = k + 5;
      } else {
        late.AddMeasurement(z);
        never.AddMeasurement(z);
      }
    }
    for (RigidBodyEstimator* e : {&on_time, &late, &never}) e->Predict(t, HoverInput(k, p0));
    if (holding && k == held_until) {
      ASSERT_EQ(late.AddMeasurement(held), FuseResult::kFused);
      holding = false;
    }
    if (k > held_until && held_until > 0) {
      const RigidBodyState& a = on_time.state();
      const RigidBodyState& b = late.state();
      ASSERT_LE((a.p - b.p).norm(), 1e-15) << k;
      ASSERT_LE((a.v - b.v).norm(), 1e-13) << k;
      ASSERT_LE((a.u - b.u).norm(), 1e-13) << k;
      ASSERT_LE((a.w - b.w).norm(), 1e-10) << k;
      ASSERT_LE((a.force_bias_N - b.force_bias_N).norm(), 1e-15) << k;
      ASSERT_LE((on_time.covariance() - late.covariance()).norm(),
                1e-12 * on_time.covariance().norm())
          << k;
    }
  }
  // The measurement mattered: without it the state is measurably different.
  EXPECT_GT((never.state().v - on_time.state().v).norm() +
                (never.state().w - on_time.state().w).norm(),
            1e-9);
  EXPECT_EQ(on_time.fused(), late.fused());
  EXPECT_EQ(on_time.fused(), never.fused() + 1);
  EXPECT_EQ(on_time.fault_count(Fault::kInnovationGated), 0);
}

TEST(RigidBodyEstimatorTest, MeasurementOlderThanTheHistoryIsRejectedAsTooLate) {
  EstimatorConfig cfg;
  cfg.history_s = 0.01;
  RigidBodyEstimator e(cfg);
  const Eigen::Vector3d p0(0.0, 0.0, 0.082);
  e.Predict(0.0, HoverInput(0, p0));
  e.AddMeasurement(Meas(0.0, p0, 1e-5));
  for (int k = 1; k <= 40; ++k) e.Predict(k * 1.25e-3, HoverInput(k, p0));
  const RigidBodyState before = e.state();
  EXPECT_EQ(e.AddMeasurement(Meas(0.01, p0, 1e-5)), FuseResult::kRejected);
  EXPECT_EQ(e.last_fault(), Fault::kTooLate);
  EXPECT_EQ(e.AddMeasurement(Meas(1.0, p0, 1e-5)), FuseResult::kRejected);
  EXPECT_EQ(e.last_fault(), Fault::kFromTheFuture);
  EXPECT_EQ((e.state().p - before.p).norm(), 0.0);
}

TEST(RigidBodyEstimatorTest, AbsurdPosesAreRejectedCountedAndNeverCorruptTheState) {
  EstimatorConfig cfg;
  RigidBodyEstimator e(cfg);
  const Eigen::Vector3d p0(0.0, 0.0, 0.082);
  const double dt = 1.25e-3;
  e.Predict(0.0, HoverInput(0, p0));
  e.AddMeasurement(Meas(0.0, p0, 1e-5));
  int k = 1;
  for (; k <= 80; ++k) {
    if (k % 2 == 0) e.AddMeasurement(Meas(k * dt, p0, 1e-5));
    e.Predict(k * dt, HoverInput(k, p0));
  }
  const Eigen::Vector3d p_before = e.state().p;
  // Finite but absurd, non-finite, just outside the margin.
  EXPECT_EQ(e.AddMeasurement(Meas(k * dt, Eigen::Vector3d(1e200, 0, 0.08), 1e-5)),
            FuseResult::kRejected);
  EXPECT_EQ(e.last_fault(), Fault::kOutsideWorkspace);
  EXPECT_EQ(e.AddMeasurement(Meas(k * dt, Eigen::Vector3d(0, 0, cfg.workspace.z_max_m + 0.011),
                                  1e-5)),
            FuseResult::kRejected);
  Measurement nan = Meas(k * dt, p0, 1e-5);
  nan.direction.x() = std::nan("");
  EXPECT_EQ(e.AddMeasurement(nan), FuseResult::kRejected);
  EXPECT_EQ(e.last_fault(), Fault::kNonFinite);
  Measurement huge_cov = Meas(k * dt, p0, 1e-5);
  huge_cov.covariance(0, 0) = std::numeric_limits<double>::infinity();
  EXPECT_EQ(e.AddMeasurement(huge_cov), FuseResult::kRejected);
  EXPECT_EQ(e.fault_count(Fault::kOutsideWorkspace), 2);
  EXPECT_EQ(e.fault_count(Fault::kNonFinite), 2);
  WrenchInput bad = HoverInput(k, p0);
  bad.field_T.x() = std::numeric_limits<double>::infinity();
  e.Predict(k * dt, bad);  // A non-finite input is counted and replaced by "no coil field".
  EXPECT_TRUE(e.state().p.allFinite());
  EXPECT_LT((e.state().p - p_before).norm(), 1e-4);
  // An outlier 5 mm off is gated (the state does not jump), and good poses keep working.
  ++k;
  e.AddMeasurement(Meas(k * dt, p0 + Eigen::Vector3d(0.005, 0, 0), 1e-5));
  e.Predict(k * dt, HoverInput(k, p0));
  EXPECT_EQ(e.last_fault(), Fault::kInnovationGated);
  EXPECT_LT(std::abs(e.state().p.x()), 1e-4);
  const long fused = e.fused();
  for (++k; k <= 120; ++k) {
    e.AddMeasurement(Meas(k * dt, p0, 1e-5));
    e.Predict(k * dt, HoverInput(k, p0));
  }
  EXPECT_EQ(e.fused(), fused + 38);
  EXPECT_TRUE(e.covariance().allFinite());
}

TEST(RigidBodyEstimatorTest, PosesThatKeepDisagreeingReinitializeTheFilter) {
  EstimatorConfig cfg;
  RigidBodyEstimator e(cfg);
  const Eigen::Vector3d p0(0.0, 0.0, 0.082), p1(0.004, 0.0, 0.082);
  const double dt = 1.25e-3;
  e.Predict(0.0, HoverInput(0, p0));
  e.AddMeasurement(Meas(0.0, p0, 1e-5));
  for (int k = 1; k <= 40; ++k) {
    e.AddMeasurement(Meas(k * dt, k <= 30 ? p0 : p1, 1e-5));
    e.Predict(k * dt, HoverInput(k, p0));
  }
  EXPECT_EQ(e.fault_count(Fault::kInnovationGated), cfg.reinit_after_gated);
  EXPECT_EQ(e.fault_count(Fault::kReinitialized), 1);
  EXPECT_NEAR(e.state().p.x(), p1.x(), 1e-4);
}

TEST(RigidBodyEstimatorTest, PredictsTheTiltInstabilityOfAFieldAntiAlignedWithTheMagnet) {
  // J theta'' = M |B| theta: the tilt grows as cosh(sqrt(M |B| / J) t).
  EstimatorConfig cfg;
  cfg.background_field_T.setZero();
  RigidBodyEstimator e(cfg);
  const Eigen::Vector3d p0(0.0, 0.0, 0.082);
  WrenchInput in;
  in.field_T = Eigen::Vector3d(0.0, 0.0, -1.6e-3);
  in.p_ref_m = p0;
  Measurement z = Meas(0.0, p0, 1e-5);
  const double theta0 = 1e-3;
  z.direction = Eigen::Vector3d(std::sin(theta0), 0.0, std::cos(theta0));
  e.Predict(0.0, in);
  e.AddMeasurement(z);
  const double rate = std::sqrt(cfg.moment_Am2 * 1.6e-3 / cfg.inertia_kgm2);
  const double T = 0.01;
  for (int k = 1; k <= 8; ++k) e.Predict(k * T / 8, in);
  const double theta = std::acos(std::clamp(e.state().u.z(), -1.0, 1.0));
  EXPECT_NEAR(theta, theta0 * std::cosh(rate * T), 0.01 * theta0 * std::cosh(rate * T));
  EXPECT_GT(rate, 150.0);
}

}  // namespace
}  // namespace magloc::estimate
