// The product localizer (localize::LmLocalizer, with the options the runtime flies with)
// against an independent oracle: the same dipole fit by Ceres automatic differentiation
// (tests/support/autodiff_pose_fit.h), on the same simulated frames. The residual and the
// analytic Jacobian agree with autodiff at any pose; the solutions agree to well under a
// micrometre; and a fit that stops at its iteration limit is reported as not converged.
#include <gtest/gtest.h>

#include <cmath>

#include "../support/autodiff_pose_fit.h"
#include "magloc/calib/array_fit.h"
#include "magloc/calib/sim_session.h"
#include "magloc/core/rig.h"
#include "magloc/localize/dipole_fit.h"
#include "magloc/localize/lm_localizer.h"
#include "magloc/physics/coil_field.h"
#include "magloc/sensors/sensor_spec.h"

namespace magloc::calib {
namespace {

using localize::LocalizerKind;

Rig TestRig() { return LoadRig(DefaultRigPath()); }

std::vector<sensors::RecordedSample> Session(const Rig& rig, double duration_s) {
  SessionOptions o;
  o.duration_s = duration_s;
  o.rate_hz = 20.0;
  o.seed = 4;
  o.tracker_noise_m = 0.0;
  return SimulateSession(rig, o, ArrayCalibration::Identity(rig.num_sensors()));
}

TEST(LocalizerOracleTest, ResidualAndJacobianMatchAutodiff) {
  const Rig rig = TestRig();
  const auto samples = Session(rig, 1.0);
  localize::FitGeometry g;
  g.num_sensors = rig.num_sensors();
  g.moment_Am2 = rig.magnet.Moment_Am2();
  g.identity_axes = false;  // the general path, with the rig's axes
  for (int s = 0; s < g.num_sensors; ++s) {
    g.position_m[static_cast<std::size_t>(s)] = rig.sensors[static_cast<std::size_t>(s)].position_m;
    g.axes[static_cast<std::size_t>(s)] = rig.sensors[static_cast<std::size_t>(s)].axes;
  }
  int checked = 0;
  for (std::size_t k = 0; k < samples.size(); k += 5) {
    const sensors::SensorFrame& frame = samples[k].frame;
    localize::FitData data;
    for (int i = 0; i < frame.num_axes(); ++i) {
      const bool v = frame.valid[static_cast<std::size_t>(i)];
      data.target_T[i] = v ? frame.field_T(i) : 0.0;
      data.weight[i] = v ? 1.0 : 0.0;  // residuals in tesla, as the oracle's (scaled back)
      data.inv_sigma[i] = v ? 1.0 : 0.0;
    }
    // A pose off the truth, so that residuals and Jacobian are not trivially small.
    MagnetPose pose = samples[k].truth;
    pose.position_m += Eigen::Vector3d(2e-3, -1e-3, 3e-3);
    pose.direction = (pose.direction + Eigen::Vector3d(0.1, -0.05, 0.0)).normalized();
    localize::DipoleResidual<48, 5> fn;
    fn.geometry = &g;
    fn.data = &data;
    fn.num_residuals = 48;
    fn.u0 = pose.direction;
    localize::TangentBasis(fn.u0, &fn.e1, &fn.e2);
    double x[5] = {pose.position_m(0) / localize::kPositionScale_m,
                   pose.position_m(1) / localize::kPositionScale_m,
                   pose.position_m(2) / localize::kPositionScale_m, 0.0, 0.0};
    Eigen::Matrix<double, 48, 1> r;
    Eigen::Matrix<double, 48, 5> J;  // column-major, as TinySolver asks
    ASSERT_TRUE(fn(x, r.data(), J.data()));
    Eigen::VectorXd r_ad;
    Eigen::MatrixXd J_ad;
    testing::AutodiffResidualAndJacobian(rig, frame, nullptr, pose, &r_ad, &J_ad);
    ASSERT_EQ(r_ad.size(), 48);
    const double scale_r = r_ad.cwiseAbs().maxCoeff();
    EXPECT_LT((r - r_ad).cwiseAbs().maxCoeff(), 1e-12 * scale_r + 1e-18) << "frame " << k;
    // d r / d x: position columns are per millimetre; the tangent columns are d r / d u times
    // d u / d x = (I - u u^T) [e1 e2] at x = 0, which is [e1 e2].
    Eigen::Matrix<double, 48, 5> J_expected;
    J_expected.leftCols<3>() = localize::kPositionScale_m * J_ad.leftCols(3);
    J_expected.col(3) = J_ad.rightCols(3) * fn.e1;
    J_expected.col(4) = J_ad.rightCols(3) * fn.e2;
    const double scale_j = J_expected.cwiseAbs().maxCoeff();
    EXPECT_LT((J - J_expected).cwiseAbs().maxCoeff(), 1e-10 * scale_j) << "frame " << k;
    ++checked;
  }
  EXPECT_GE(checked, 4);
}

// Each estimate the runtime's localizer accepts is the minimum the oracle finds from the
// truth: the same least-squares problem (HMC5983 noise weighting is one sigma for every axis),
// solved independently.
void ExpectSameSolutions(const Rig& rig, const std::vector<sensors::RecordedSample>& samples,
                         const localize::LocalizerOptions& options, const Eigen::MatrixXd& G) {
  localize::LmLocalizer localizer(rig, options, G);
  int compared = 0;
  double worst_m = 0.0, worst_rad = 0.0;
  for (const sensors::RecordedSample& s : samples) {
    localize::LocalizerInput in;
    in.frame = &s.frame;
    if (G.size() > 0) in.currents_A = &s.currents_A;
    const localize::PoseEstimate e = localizer.Solve(in);
    ASSERT_TRUE(e.good() || e.status == localize::EstimateStatus::kColdStart)
        << localize::ToString(e.status) << " " << e.reason;
    Eigen::VectorXd coil;
    if (G.size() > 0) coil = G * s.currents_A;
    const testing::AutodiffFitResult o =
        testing::AutodiffFitPose(rig, s.frame, G.size() > 0 ? &coil : nullptr, s.truth);
    ASSERT_TRUE(o.converged);
    worst_m = std::max(worst_m, (e.pose.position_m - o.pose.position_m).norm());
    worst_rad = std::max(worst_rad, AngleBetween(e.pose.direction, o.pose.direction));
    ++compared;
  }
  std::printf("%s: %d frames, worst difference from the autodiff oracle %.3g um, %.3g rad\n",
              localize::ToString(options.kind), compared, 1e6 * worst_m, worst_rad);
  EXPECT_GT(compared, 20);
  EXPECT_LT(worst_m, 1e-8);
  EXPECT_LT(worst_rad, 1e-6);
}

TEST(LocalizerOracleTest, DipoleSolutionsMatchTheAutodiffFit) {
  const Rig rig = TestRig();
  ExpectSameSolutions(
      rig, Session(rig, 2.0),
      localize::RuntimeLocalizerOptions(LocalizerKind::kDipole, sensors::Hmc5983Gain7(), 0.0),
      Eigen::MatrixXd());
}

TEST(LocalizerOracleTest, MaglevSolutionsMatchTheAutodiffFit) {
  const Rig rig = TestRig();
  const Eigen::MatrixXd G = physics::GainMatrix(rig, physics::MakeCoilArray(rig));
  const int nc = rig.num_coils();
  auto currents = [nc](double t) {
    Eigen::VectorXd I(nc);
    for (int i = 0; i < nc; ++i) I(i) = 0.15 * std::sin(1.3 * t + 0.4 * i);
    return I;
  };
  // The coil field added as G I: exactly what the maglev localizer subtracts (no model error).
  std::vector<sensors::RecordedSample> samples = Session(rig, 2.0);
  for (auto& s : samples) {
    s.currents_A = currents(1e-6 * static_cast<double>(s.frame.utime_sample));
    const Eigen::VectorXd c = G * s.currents_A;
    for (int i = 0; i < s.frame.num_axes(); ++i) {
      if (s.frame.valid[static_cast<std::size_t>(i)]) s.frame.field_T(i) += c(i);
    }
  }
  ExpectSameSolutions(
      rig, samples,
      localize::RuntimeLocalizerOptions(LocalizerKind::kMaglev, sensors::Hmc5983Gain7(), 0.0), G);
}

// ChainedPoseFit (the calibration tools' fit this oracle came from) counted Ceres's
// NO_CONVERGENCE - the iteration limit - as converged. The runtime's localizer does not, and
// neither do the calibration figures built on it.
TEST(LocalizerOracleTest, HittingTheIterationLimitIsNotConvergence) {
  const Rig rig = TestRig();
  const auto samples = Session(rig, 1.0);
  localize::LocalizerOptions o =
      localize::RuntimeLocalizerOptions(LocalizerKind::kDipole, sensors::Hmc5983Gain7(), 0.0);
  o.fit.max_iterations = 1;  // TinySolver stops before its first step
  localize::LmLocalizer localizer(rig, o);
  for (const sensors::RecordedSample& s : samples) {
    localize::LocalizerInput in;
    in.frame = &s.frame;
    EXPECT_EQ(localizer.Solve(in).status, localize::EstimateStatus::kNotConverged);
  }
  const ErrorSummary e = Summarize(LocalizeAndCompare(rig, samples, nullptr, nullptr, o));
  EXPECT_EQ(e.frames, static_cast<int>(samples.size()));
  EXPECT_EQ(e.failed, e.frames);
  // The oracle with the same limit reports the same (from 10 mm off the truth).
  MagnetPose start = samples.front().truth;
  start.position_m.z() += 0.01;
  EXPECT_FALSE(
      testing::AutodiffFitPose(rig, samples.front().frame, nullptr, start, false, 1).converged);
}

}  // namespace
}  // namespace magloc::calib
