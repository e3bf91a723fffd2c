// Regression of the LM localizers on simulated arrays. Seeded; each bound is
// stated with where it comes from. Truths are independent of the localizer: the simulated
// array computes the field with the physics module, the localizer only ever sees frames.
#include <cmath>
#include <random>

#include <gtest/gtest.h>

#include "magloc/core/rig.h"
#include "magloc/core/units.h"
#include "magloc/localize/dipole_fit.h"
#include "magloc/localize/experiment.h"
#include "magloc/localize/lm_localizer.h"
#include "magloc/physics/coil_field.h"
#include "magloc/physics/dipole.h"
#include "magloc/sensors/sim_paths.h"
#include "magloc/sensors/simulated_array.h"

namespace magloc::localize {
namespace {

const Rig& DefaultRig() {
  static const Rig rig = LoadRig(DefaultRigPath());
  return rig;
}
const Rig& Rig64() {
  static const Rig rig = LoadRig(ModelsDir() + "/rig_64_sensors.yaml");
  return rig;
}
const physics::CoilArrayField& Coils() {
  static const physics::CoilArrayField coils =
      physics::MakeCoilArray(DefaultRig(), physics::CoilModelKind::kExact);
  return coils;
}
const Eigen::MatrixXd& G() {
  static const Eigen::MatrixXd g = physics::GainMatrix(DefaultRig(), Coils());
  return g;
}

ExperimentConfig Config(LocalizerKind kind, double noise, sensors::TruthModel truth,
                        int frames) {
  ExperimentConfig c;
  c.localizer.kind = kind;
  c.localizer.noise.percent = noise;
  c.array.noise.percent = noise;
  c.array.truth = truth;
  c.frames = frames;
  c.seed = 7;
  return c;
}

// The analytic Jacobian of the residual against central differences (all 8 parameters).
TEST(DipoleResidual, JacobianMatchesFiniteDifferences) {
  const Rig& rig = DefaultRig();
  FitGeometry g;
  g.num_sensors = rig.num_sensors();
  g.moment_Am2 = rig.magnet.Moment_Am2();
  for (int s = 0; s < g.num_sensors; ++s) {
    g.position_m[static_cast<std::size_t>(s)] = rig.sensors[static_cast<std::size_t>(s)].position_m;
    g.axes[static_cast<std::size_t>(s)] = Eigen::Matrix3d::Identity();
  }
  FitData data;
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<double> u(-1, 1);
  for (int i = 0; i < 48; ++i) {
    data.target_T[i] = 1e-5 * u(rng);
    data.weight[i] = 1e4 * (1.0 + 0.5 * u(rng));
  }
  DipoleResidual<48, 8> fn;
  fn.geometry = &g;
  fn.data = &data;
  fn.num_residuals = 48;
  fn.u0 = Eigen::Vector3d(0.3, -0.2, 0.9).normalized();
  TangentBasis(fn.u0, &fn.e1, &fn.e2);
  Eigen::Matrix<double, 8, 1> x;
  x << 10, -20, 80, 0.1, -0.2, 0.3, 0.1, -0.4;
  Eigen::Matrix<double, 48, 1> r;
  Eigen::Matrix<double, 48, 8> J;
  ASSERT_TRUE(fn(x.data(), r.data(), J.data()));
  for (int c = 0; c < 8; ++c) {
    const double h = 1e-5;
    Eigen::Matrix<double, 8, 1> xp = x, xm = x;
    xp[c] += h;
    xm[c] -= h;
    Eigen::Matrix<double, 48, 1> rp, rm;
    fn(xp.data(), rp.data(), nullptr);
    fn(xm.data(), rm.data(), nullptr);
    const Eigen::Matrix<double, 48, 1> fd = (rp - rm) / (2 * h);
    EXPECT_LT((fd - J.col(c)).norm(), 1e-6 * (1.0 + fd.norm())) << "column " << c;
  }
}

// Noise-free dipole truth: the fit model is exact, so LM must land on the truth to the
// solver's tolerance (1e-10 relative steps -> ~1e-8 mm); bound 1e-6 mm.
TEST(Localizer, ZeroNoiseRecoversPoseColdAndWarm) {
  for (const PathKind path : {PathKind::kRandom, PathKind::kTrajectory}) {
    ExperimentConfig c = Config(LocalizerKind::kDipole, 0.0, sensors::TruthModel::kDipole, 200);
    c.path = path;
    const ExperimentResult r = RunLocalizeExperiment(DefaultRig(), c, Eigen::MatrixXd(), nullptr);
    EXPECT_LT(r.position_error_mm.max, 1e-6) << "path " << static_cast<int>(path);
    EXPECT_LT(r.orientation_error_rad.max, 1e-7);
    EXPECT_EQ(r.failure_rate, 0.0);
  }
}

// Thesis percentError: the error scales linearly with the noise amplitude for small noise
// (first-order perturbation of the least-squares solution): 10% gives ~2x the 5% error.
TEST(Localizer, ErrorGrowsWithNoise) {
  double prev = 0;
  double e5 = 0, e10 = 0;
  for (const double p : {0.01, 0.05, 0.10}) {
    ExperimentConfig c = Config(LocalizerKind::kDipole, p, sensors::TruthModel::kDipole, 400);
    c.localizer.weighting = Weighting::kNone;
    const ExperimentResult r = RunLocalizeExperiment(DefaultRig(), c, Eigen::MatrixXd(), nullptr);
    EXPECT_GT(r.position_error_mm.mean, prev) << "noise " << p;
    prev = r.position_error_mm.mean;
    if (p == 0.05) e5 = r.position_error_mm.mean;
    if (p == 0.10) e10 = r.position_error_mm.mean;
  }
  EXPECT_GT(e10 / e5, 1.6);
  EXPECT_LT(e10 / e5, 2.6);
}

// With 27 coils at random +-4 A the readings carry ~50 G of coil field against < 2 G of magnet
// (DESIGN.md): the dipole-only fit cannot explain them (nearly every frame lost or flagged);
// removing G I makes the problem the coil-free one again (exact with dipole truth).
TEST(Localizer, CoilsOnDipoleFailsMaglevRecovers) {
  ExperimentConfig c = Config(LocalizerKind::kDipole, 0.0, sensors::TruthModel::kDipole, 100);
  c.coils = CoilPattern::kRandom;
  const ExperimentResult dip = RunLocalizeExperiment(DefaultRig(), c, G(), &Coils());
  EXPECT_GT(dip.failure_rate, 0.5);
  EXPECT_EQ(dip.status_counts[static_cast<int>(EstimateStatus::kOk)], 0)
      << "no dipole-only estimate may pass the residual gate with coils on";
  c.localizer.kind = LocalizerKind::kMaglev;
  const ExperimentResult mag = RunLocalizeExperiment(DefaultRig(), c, G(), &Coils());
  EXPECT_EQ(mag.failure_rate, 0.0);
  EXPECT_LT(mag.position_error_mm.max, 1e-5);
}

// Levitation currents (the hold-against-gravity pattern) with the future sensor (+-100 G):
// the maglev localizer tracks at the sensor's noise level.
TEST(Localizer, LevitationCurrentsFutureSensor) {
  ExperimentConfig c = Config(LocalizerKind::kMaglev, 0.0, sensors::TruthModel::kCylinder, 100);
  c.coils = CoilPattern::kLevitation;
  c.array.spec = sensors::FutureSensor();
  c.localizer.sensor = c.array.spec;
  const ExperimentResult r = RunLocalizeExperiment(DefaultRig(), c, G(), &Coils());
  EXPECT_EQ(r.failure_rate, 0.0);
  EXPECT_LT(r.position_error_mm.mean, 0.5);
}

// Knowing the direction removes 2 of 5 unknowns and their correlation with position.
TEST(Localizer, GivenOrientationBeatsFull) {
  ExperimentConfig c = Config(LocalizerKind::kDipole, 0.05, sensors::TruthModel::kDipole, 400);
  const ExperimentResult full = RunLocalizeExperiment(DefaultRig(), c, Eigen::MatrixXd(), nullptr);
  c.localizer.kind = LocalizerKind::kGivenOrientation;
  const ExperimentResult given = RunLocalizeExperiment(DefaultRig(), c, Eigen::MatrixXd(), nullptr);
  EXPECT_LT(given.position_error_mm.mean, 0.8 * full.position_error_mm.mean);
  EXPECT_LT(given.orientation_error_rad.max, 1e-12) << "the given direction is used as is";
}

// Proportional noise: unweighted LS lets the few large readings dominate the noise; weighting by
// 1/sigma is the maximum-likelihood-like fit. Reference run: ~2.5x better; bound 1.5x.
TEST(Localizer, NoiseWeightingBeatsUnweighted) {
  ExperimentConfig c = Config(LocalizerKind::kDipole, 0.05, sensors::TruthModel::kDipole, 400);
  c.localizer.weighting = Weighting::kNone;
  const ExperimentResult none = RunLocalizeExperiment(DefaultRig(), c, Eigen::MatrixXd(), nullptr);
  c.localizer.weighting = Weighting::kNoise;
  const ExperimentResult noise = RunLocalizeExperiment(DefaultRig(), c, Eigen::MatrixXd(), nullptr);
  EXPECT_LT(noise.position_error_mm.mean, none.position_error_mm.mean / 1.5);
  EXPECT_LT(noise.orientation_error_rad.mean, none.orientation_error_rad.mean);
}

// Table 4-5: 16 and 64 sensors both localize; noise-free recovery is exact on both.
TEST(Localizer, SixteenAndSixtyFourSensorsBothRun) {
  for (const Rig* rig : {&DefaultRig(), &Rig64()}) {
    ExperimentConfig c = Config(LocalizerKind::kDipole, 0.0, sensors::TruthModel::kDipole, 100);
    ExperimentResult r = RunLocalizeExperiment(*rig, c, Eigen::MatrixXd(), nullptr);
    EXPECT_LT(r.position_error_mm.max, 1e-6) << rig->name;
    c.array.noise.percent = c.localizer.noise.percent = 0.05;
    r = RunLocalizeExperiment(*rig, c, Eigen::MatrixXd(), nullptr);
    EXPECT_EQ(r.failure_rate, 0.0) << rig->name;
    EXPECT_LT(r.position_error_mm.mean, 3.0) << rig->name;
  }
}

// The realistic HMC5983 (noise floor, 4.35 mG quantization, cylinder truth), cold start from
// nothing at every frame over the whole workspace: no frame may be lost (0 of 10,000 in
// the CLI run; 1,500 here for test time).
TEST(Localizer, ColdStartLosesNoFrame) {
  ExperimentConfig c = Config(LocalizerKind::kDipole, 0.0, sensors::TruthModel::kCylinder, 1500);
  c.path = PathKind::kRandom;
  c.array.spec = sensors::Hmc5983Gain7();
  c.localizer.sensor = c.array.spec;
  const ExperimentResult r = RunLocalizeExperiment(DefaultRig(), c, Eigen::MatrixXd(), nullptr);
  EXPECT_EQ(r.failure_rate, 0.0);
  EXPECT_EQ(r.status_counts[static_cast<int>(EstimateStatus::kImplausible)], 0);
}

sensors::SensorFrame FrameFor(const MagnetPose& pose, const sensors::SimulatedArrayConfig& cfg,
                              const Eigen::MatrixXd& g = Eigen::MatrixXd(),
                              const Eigen::VectorXd& currents = Eigen::VectorXd()) {
  sensors::SimulatedSensorArray array(DefaultRig(), cfg, g);
  array.SetTruth(pose, currents);
  sensors::SensorFrame f;
  array.Read(&f, 0);
  return f;
}

MagnetPose SomePose() {
  MagnetPose p;
  p.position_m = Eigen::Vector3d(0.012, -0.02, 0.08);
  p.direction = Eigen::Vector3d(0.2, 0.3, 0.9).normalized();
  return p;
}

// Invalid axes are left out: garbage in them must not move the estimate.
TEST(Localizer, InvalidAxesAreLeftOut) {
  sensors::SimulatedArrayConfig cfg;
  cfg.truth = sensors::TruthModel::kDipole;
  sensors::SensorFrame f = FrameFor(SomePose(), cfg);
  for (int i : {0, 5, 17, 30, 47}) {
    f.field_T[i] = -4096 / 230.0 * kTeslaPerGauss;
    f.valid[static_cast<std::size_t>(i)] = false;
  }
  LocalizerOptions opt;
  opt.kind = LocalizerKind::kDipole;
  LmLocalizer loc(DefaultRig(), opt);
  LocalizerInput in;
  in.frame = &f;
  const PoseEstimate e = loc.Solve(in);
  EXPECT_EQ(e.status, EstimateStatus::kColdStart);
  EXPECT_LT((e.pose.position_m - SomePose().position_m).norm(), 1e-9);
  // Too few axes left: no estimate, a reason.
  for (int i = 0; i < 48; ++i) f.valid[static_cast<std::size_t>(i)] = i < 6;
  const PoseEstimate none = loc.Solve(in);
  EXPECT_EQ(none.status, EstimateStatus::kNoData);
  EXPECT_EQ(none.reason, "few axes");
}

// With coils on, the HMC5983 saturates on many axes; the maglev localizer fits the rest.
TEST(Localizer, SaturatedAxesExcludedMaglevStillLocalizes) {
  sensors::SimulatedArrayConfig cfg;
  cfg.truth = sensors::TruthModel::kDipole;
  cfg.spec = sensors::Hmc5983Gain7();
  Eigen::VectorXd I = Eigen::VectorXd::Constant(27, 0.15);
  I[9] = -0.3;
  const sensors::SensorFrame f = FrameFor(SomePose(), cfg, G(), I);
  LocalizerOptions opt;
  opt.kind = LocalizerKind::kMaglev;
  opt.sensor = cfg.spec;
  LmLocalizer loc(DefaultRig(), opt, G());
  LocalizerInput in;
  in.frame = &f;
  in.currents_A = &I;
  const PoseEstimate e = loc.Solve(in);
  EXPECT_TRUE(e.status == EstimateStatus::kColdStart) << ToString(e.status) << " " << e.reason;
  // HMC5983 noise (2 mG + 4.35 mG LSB) against ~1 G of magnet field: sub-mm.
  EXPECT_LT((e.pose.position_m - SomePose().position_m).norm(), 1e-3);
}

// Plausibility gates: a magnet far outside the workspace, and readings no dipole can explain.
TEST(Localizer, ImplausibleEstimatesAreFlagged) {
  sensors::SimulatedArrayConfig cfg;
  cfg.truth = sensors::TruthModel::kDipole;
  cfg.spec = sensors::Hmc5983Gain7();
  MagnetPose low = SomePose();
  low.position_m.z() = 0.035;  // 27 mm below the workspace.
  sensors::SensorFrame f = FrameFor(low, cfg);
  LocalizerOptions opt;
  opt.kind = LocalizerKind::kDipole;
  opt.sensor = cfg.spec;
  LmLocalizer loc(DefaultRig(), opt);
  LocalizerInput in;
  in.frame = &f;
  PoseEstimate e = loc.Solve(in);
  EXPECT_EQ(e.status, EstimateStatus::kImplausible);
  EXPECT_FALSE(e.good());
  EXPECT_FALSE(e.reason.empty());
  // Random readings of +-1 G.
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> u(-1e-4, 1e-4);
  for (int i = 0; i < 48; ++i) f.field_T[i] = u(rng);
  e = loc.Solve(in);
  EXPECT_EQ(e.status, EstimateStatus::kImplausible);
}

// Earth's field (~0.5 G) in the readings: fitted as 3 more unknowns, the pose comes back exact;
// ignored, it biases the fit by millimetres.
TEST(Localizer, BackgroundFieldAsUnknowns) {
  sensors::SimulatedArrayConfig cfg;
  cfg.truth = sensors::TruthModel::kDipole;
  cfg.noise.background_T = sensors::EarthField_T();
  const sensors::SensorFrame f = FrameFor(SomePose(), cfg);
  LocalizerOptions opt;
  opt.kind = LocalizerKind::kDipole;
  opt.fit_background = true;
  LmLocalizer loc(DefaultRig(), opt);
  LocalizerInput in;
  in.frame = &f;
  const PoseEstimate e = loc.Solve(in);
  EXPECT_LT((e.pose.position_m - SomePose().position_m).norm(), 1e-9);
  EXPECT_LT((loc.background_T() - sensors::EarthField_T()).norm(), 1e-12);
  opt.fit_background = false;
  LmLocalizer plain(DefaultRig(), opt);
  const PoseEstimate b = plain.Solve(in);
  EXPECT_GT((b.pose.position_m - SomePose().position_m).norm(), 1e-3);
}

// The covariance from J^T J predicts the scatter of repeated noisy solves at one pose
// (Gaussian floor noise, weighted): per-axis variance ratio within [0.6, 1.6] over 400 solves.
TEST(Localizer, CovarianceMatchesScatter) {
  sensors::SimulatedArrayConfig cfg;
  cfg.truth = sensors::TruthModel::kDipole;
  cfg.spec = sensors::IdealSensor();
  cfg.spec.noise_floor_T = 5e-3 * kTeslaPerGauss;
  sensors::SimulatedSensorArray array(DefaultRig(), cfg);
  array.SetTruth(SomePose());
  LocalizerOptions opt;
  opt.kind = LocalizerKind::kDipole;
  opt.sensor = cfg.spec;
  LmLocalizer loc(DefaultRig(), opt);
  Eigen::Matrix3d scatter = Eigen::Matrix3d::Zero();
  Eigen::Matrix3d predicted = Eigen::Matrix3d::Zero();
  const int n = 400;
  sensors::SensorFrame f;
  for (int k = 0; k < n; ++k) {
    array.Read(&f, 0);
    LocalizerInput in;
    in.frame = &f;
    const PoseEstimate e = loc.Solve(in);
    const Eigen::Vector3d d = e.pose.position_m - SomePose().position_m;
    scatter += d * d.transpose() / n;
    predicted += e.covariance.topLeftCorner<3, 3>() / n;
  }
  for (int a = 0; a < 3; ++a) {
    EXPECT_GT(scatter(a, a) / predicted(a, a), 0.6) << "axis " << a;
    EXPECT_LT(scatter(a, a) / predicted(a, a), 1.6) << "axis " << a;
  }
}

// Warm start: along a trajectory, consecutive frames confirm (kOk) and need few iterations.
TEST(Localizer, WarmStartConfirmsAndIsCheap) {
  ExperimentConfig c = Config(LocalizerKind::kDipole, 0.0, sensors::TruthModel::kCylinder, 300);
  c.array.spec = sensors::Hmc5983Gain7();
  c.localizer.sensor = c.array.spec;
  const ExperimentResult r = RunLocalizeExperiment(DefaultRig(), c, Eigen::MatrixXd(), nullptr);
  EXPECT_EQ(r.status_counts[static_cast<int>(EstimateStatus::kOk)], 299);
  EXPECT_EQ(r.status_counts[static_cast<int>(EstimateStatus::kColdStart)], 1);
  EXPECT_LT(r.mean_iterations, 8.0);
}

TEST(Localizer, MissingInputsAreNoData) {
  LocalizerOptions opt;
  opt.kind = LocalizerKind::kMaglev;
  LmLocalizer loc(DefaultRig(), opt, G());
  sensors::SensorFrame f;
  f.Reset(16);
  LocalizerInput in;
  in.frame = &f;
  EXPECT_EQ(loc.Solve(in).status, EstimateStatus::kNoData);
  opt.kind = LocalizerKind::kGivenOrientation;
  LmLocalizer given(DefaultRig(), opt);
  EXPECT_EQ(given.Solve(in).reason, "no direction");
  EXPECT_THROW(LmLocalizer(DefaultRig(), LocalizerOptions{}), std::invalid_argument)
      << "maglev without G";
}

}  // namespace
}  // namespace magloc::localize
