// Coil calibration test (section 4.2.2): sequence, simulation, empirical model, analysis.
#include "magloc/calib/coil_test.h"
#include "magloc/core/coil_model_error.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <cstdio>

#include "magloc/physics/coil_field.h"

namespace magloc::calib {
namespace {

std::string TempPath(const std::string& name) {
  return "/tmp/magloc_coil_test_" + std::to_string(::getpid()) + "_" + name;
}

TEST(CoilTestTest, SequenceStepsEachCoilThenAdjacentPairs) {
  const auto steps = CoilTestSequence(27);
  ASSERT_EQ(steps.size(), 2u * 27u * 17u);
  EXPECT_DOUBLE_EQ(steps[0].currents_A(0), -0.8);
  EXPECT_DOUBLE_EQ(steps[16].currents_A(0), 0.8);
  EXPECT_NEAR(steps[8].currents_A.norm(), 0.0, 1e-12);  // passes through zero
  const auto& pair = steps[27 * 17 + 17 * 26];        // last pair: coils 26 and 0
  EXPECT_EQ(pair.coil_a, 26);
  EXPECT_EQ(pair.coil_b, 0);
  EXPECT_DOUBLE_EQ(pair.currents_A(26), pair.currents_A(0));
}

struct Fixture {
  Rig rig = LoadRig(DefaultRigPath());
  Eigen::MatrixXd model_G = physics::GainMatrix(rig, physics::MakeCoilArray(rig));
};

CoilTestAnalysis RunAndAnalyze(const Rig& rig, const Eigen::MatrixXd& true_G,
                               const Eigen::MatrixXd& model_G, const CoilTestSimOptions& o) {
  return AnalyzeCoilTest(rig, SimulateCoilTest(rig, true_G, o), model_G, sensors::Hmc5983Gain7());
}

// A build's coils: gain and centre errors (no tilt), the one perturbation model.
Rig Perturbed(const Rig& nominal, double gain_sigma, double centre_sigma_m, std::uint64_t seed) {
  CoilModelError e;
  e.gain_sigma = gain_sigma;
  e.centre_sigma_m = centre_sigma_m;
  Rig r = nominal;
  r.coils = PerturbCoils(nominal.coils, e, seed);
  return r;
}

TEST(CoilTestTest, NoiseFreeDataGiveTheTrueGainsExactly) {
  Fixture fx;
  const Rig truth = Perturbed(fx.rig, 0.03, 0.5e-3, 3);
  const Eigen::MatrixXd true_G = physics::GainMatrix(truth, physics::MakeCoilArray(truth));
  CoilTestSimOptions o;
  o.frames_per_step = 1;
  o.noise_T = 0.0;
  o.lsb_T = 0.0;
  const CoilTestAnalysis a = RunAndAnalyze(fx.rig, true_G, fx.model_G, o);
  EXPECT_EQ(a.fallback_entries, 0);
  EXPECT_LT(GainMatrixRelativeError(a.empirical_G, true_G), 1e-12);
  EXPECT_LT(a.empirical_without.overall, 1e-12);
  // The physical model is off by roughly the injected coil errors (3 % gain, 0.5 mm).
  EXPECT_GT(a.physical_without.overall, 0.01);
  EXPECT_LT(a.physical_without.overall, 0.2);
  EXPECT_LT(a.localize_empirical.mean_position_error_m, 1e-6);
  // The runtime's localizer accepts every step of an exact coil model.
  EXPECT_EQ(a.localize_empirical.failed, 0);
  EXPECT_EQ(a.localize_empirical.rejected, 0);
}

TEST(CoilTestTest, PerfectCoilsMakeThePhysicalModelAgreeToNoise) {
  Fixture fx;
  CoilTestSimOptions o;
  o.frames_per_step = 2;
  const CoilTestAnalysis a = RunAndAnalyze(fx.rig, fx.model_G, fx.model_G, o);
  EXPECT_LT(a.physical_without.coil_part_overall, 3e-3);  // noise only
  EXPECT_NEAR(a.physical_without.overall, a.empirical_without.overall, 2e-3);
}

TEST(CoilTestTest, EmpiricalModelBeatsThePhysicalOneWithImperfectCoils) {
  Fixture fx;
  const Rig truth = Perturbed(fx.rig, 0.03, 0.5e-3, 1);
  const Eigen::MatrixXd true_G = physics::GainMatrix(truth, physics::MakeCoilArray(truth));
  CoilTestSimOptions o;
  o.frames_per_step = 4;
  const CoilTestAnalysis a = RunAndAnalyze(fx.rig, true_G, fx.model_G, o);
  EXPECT_GT(a.physical_without.overall, 20.0 * a.empirical_without.overall);
  EXPECT_GT(a.physical_with.overall, 20.0 * a.empirical_with.overall);
  // Noise-limited: the gain error is close to the predicted sigma (well under 3x).
  const double emp = GainMatrixRelativeError(a.empirical_G, true_G);
  EXPECT_LT(emp, 1.5e-3);
  EXPECT_GT(a.predicted_gain_sigma_TpA, 0.0);
  EXPECT_LT(a.localize_empirical.mean_position_error_m, 1e-3);
  EXPECT_GT(a.localize_physical.mean_position_error_m, 2e-3);
  // A coil model 3 % off leaves residuals its gates reject (a localizer that flies on it would
  // be told so).
  EXPECT_GT(a.localize_physical.rejected, a.localize_physical.steps / 2);
}

TEST(CoilTestTest, CoilModelYamlRoundTrip) {
  Fixture fx;
  const std::string path = TempPath("model.yaml");
  const Eigen::VectorXd b = Eigen::VectorXd::LinSpaced(fx.model_G.rows(), -1e-6, 1e-6);
  SaveCoilModel(fx.model_G, b, "test", path);
  Eigen::VectorXd b2;
  const Eigen::MatrixXd G2 = LoadCoilModel(path, &b2);
  EXPECT_LT((G2 - fx.model_G).norm() / fx.model_G.norm(), 1e-12);
  EXPECT_LT((b2 - b).norm(), 1e-15);
  std::remove(path.c_str());
  EXPECT_THROW(LoadCoilModel(TempPath("missing.yaml")), std::runtime_error);
}

TEST(CoilTestTest, SamplesWithoutCurrentsAreAClearError) {
  Fixture fx;
  std::vector<sensors::RecordedSample> no_currents(3);
  for (auto& s : no_currents) s.frame.Reset(fx.rig.num_sensors());
  EXPECT_THROW(AnalyzeCoilTest(fx.rig, no_currents, fx.model_G, sensors::Hmc5983Gain7()),
               std::invalid_argument);
  EXPECT_THROW(AnalyzeCoilTest(fx.rig, {}, fx.model_G, sensors::Hmc5983Gain7()),
               std::invalid_argument);
}

}  // namespace
}  // namespace magloc::calib
