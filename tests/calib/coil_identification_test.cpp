// Coil identification from the coil test: the identified gain, centre and tilt converge to the
// plant's coils (the same perturbation model, so exactly representable), within their own
// covariance; a fit without tilt cannot reach them.
#include "magloc/calib/coil_identification.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <cstdio>

#include "magloc/core/coil_model_error.h"
#include "magloc/core/units.h"
#include "magloc/physics/coil_field.h"

namespace magloc::calib {
namespace {

struct Identified {
  std::vector<CoilSpec> truth;
  CoilTestAnalysis analysis;
};

// The coil test of section 4.2.2 on coils with realistic errors (2 % gain, 0.5 mm, 1 deg),
// read by HMC5983-like sensors (2 mG noise, 4.35 mG LSB, +-8.9 G ADC).
const Identified& RealisticCoilTest() {
  static const Identified id = [] {
    Identified out;
    const Rig rig = LoadRig(DefaultRigPath());
    Rig plant = rig;
    plant.coils = PerturbCoils(rig.coils, ParseCoilModelError("realistic"), 3);
    out.truth = plant.coils;
    const Eigen::MatrixXd true_G = physics::GainMatrix(plant, physics::MakeCoilArray(plant));
    const Eigen::MatrixXd model_G = physics::GainMatrix(rig, physics::MakeCoilArray(rig));
    CoilTestSimOptions o;
    o.frames_per_step = 4;
    out.analysis =
        AnalyzeCoilTest(rig, SimulateCoilTest(rig, true_G, o), model_G, sensors::Hmc5983Gain7());
    return out;
  }();
  return id;
}

TEST(CoilIdentification, ConvergesToThePlantsCoilsWithinTheirCovariance) {
  const Rig rig = LoadRig(DefaultRigPath());
  const Identified& t = RealisticCoilTest();
  const CoilIdentification id = IdentifyCoils(rig, t.analysis);
  ASSERT_EQ(id.coils.size(), rig.coils.size());
  EXPECT_EQ(id.failed, 0);
  const CoilParameterError before = CompareCoils(rig.coils, t.truth);
  const CoilParameterError after = CompareCoils(id, t.truth);
  // The nominal model is off by the injected errors...
  EXPECT_GT(before.gain_rms, 0.01);
  EXPECT_GT(before.centre_rms_m, 0.4e-3);
  EXPECT_GT(before.tilt_rms_rad, 0.01);
  // ...the identified one by noise only: 50x better or more on every parameter.
  EXPECT_LT(after.gain_rms, 2e-4) << "gain";
  EXPECT_LT(after.centre_rms_m, 10e-6) << "centre";
  EXPECT_LT(after.tilt_rms_rad, 0.2e-3) << "tilt";
  // The covariance is honest: ~98 % of coils have all six parameters within 3 sigma.
  EXPECT_GE(after.within_3_sigma, 24) << "of " << after.coils;
  for (const IdentifiedCoil& c : id.coils) {
    EXPECT_TRUE(c.ok) << c.message;
    EXPECT_GT(c.sigma(kGain), 0.0);
    EXPECT_LT(c.rms_residual_sigma, 2.0) << "the fit explains the data to noise";
  }
}

// Chips quieter than an LSB (the virtual board's: every frame of a step reads the same count)
// show no spread, but each step's mean is still quantized. The gain sigma is floored at the
// quantization (lsb / sqrt 12): with the spread's ~0 every residual was an outlier of the
// robust loss and the covariance blew up (seen on a live run on the virtual board: gain sigma
// 12.5, centre 459 mm). The identified coils still reach the plant's, within their sigmas.
TEST(CoilIdentification, NoiseFreeQuantizedReadingsGiveHonestSigmas) {
  const Rig rig = LoadRig(DefaultRigPath());
  Rig plant = rig;
  plant.coils = PerturbCoils(rig.coils, ParseCoilModelError("realistic"), 3);
  const Eigen::MatrixXd true_G = physics::GainMatrix(plant, physics::MakeCoilArray(plant));
  const Eigen::MatrixXd model_G = physics::GainMatrix(rig, physics::MakeCoilArray(rig));
  CoilTestSimOptions o;
  o.frames_per_step = 3;
  o.noise_T = 0.0;
  const sensors::SensorSpec hmc = sensors::Hmc5983Gain7();
  const CoilTestAnalysis a = AnalyzeCoilTest(rig, SimulateCoilTest(rig, true_G, o), model_G, hmc);
  EXPECT_LT(a.frame_noise_T, 1e-12);  // the frames of a step agree exactly
  EXPECT_NEAR(a.predicted_gain_sigma_TpA, hmc.QuantizationSigma_T() / std::sqrt(3.0 * 4.08),
              1e-6 * a.predicted_gain_sigma_TpA);
  const CoilIdentification id = IdentifyCoils(rig, a);
  EXPECT_EQ(id.failed, 0);
  const CoilParameterError after = CompareCoils(id, plant.coils);
  EXPECT_LT(after.gain_rms, 2e-3);
  EXPECT_LT(after.centre_rms_m, 0.1e-3);
  double gain_sigma_rms = 0.0;
  for (const IdentifiedCoil& c : id.coils) gain_sigma_rms += c.sigma(kGain) * c.sigma(kGain);
  gain_sigma_rms = std::sqrt(gain_sigma_rms / static_cast<double>(id.coils.size()));
  EXPECT_LT(gain_sigma_rms, 0.01);
  EXPECT_GT(gain_sigma_rms, 1e-5);
  EXPECT_GE(after.within_3_sigma, 20) << "of " << after.coils;
}

TEST(CoilIdentification, WithoutTiltTheFitCannotReachTheCoils) {
  const Rig rig = LoadRig(DefaultRigPath());
  const Identified& t = RealisticCoilTest();
  CoilIdentificationOptions o;
  o.fit_tilt = false;
  const CoilIdentification id = IdentifyCoils(rig, t.analysis, o);
  const CoilParameterError after = CompareCoils(id, t.truth);
  EXPECT_GT(after.tilt_rms_rad, 0.01) << "tilt stays at the nominal axis";
  double rms = 0.0;
  for (const IdentifiedCoil& c : id.coils) rms += c.rms_residual_sigma / id.coils.size();
  EXPECT_GT(rms, 3.0) << "and the residuals say so";
}

TEST(CoilIdentification, SavedCoilsLoadBackAndBadFilesSayWhy) {
  const Rig rig = LoadRig(DefaultRigPath());
  const Identified& t = RealisticCoilTest();
  const CoilIdentification id = IdentifyCoils(rig, t.analysis);
  const std::string path = "/tmp/magloc_coils_" + std::to_string(::getpid()) + ".yaml";
  SaveIdentifiedCoils(id, "test", path);
  EXPECT_TRUE(IsIdentifiedCoilsFile(path));
  const std::vector<CoilSpec> back = LoadIdentifiedCoils(path, rig);
  ASSERT_EQ(back.size(), id.coils.size());
  for (std::size_t i = 0; i < back.size(); ++i) {
    EXPECT_NEAR((back[i].centre_m - id.coils[i].coil.centre_m).norm(), 0.0, 1e-9);
    EXPECT_NEAR(back[i].gain, id.coils[i].coil.gain, 1e-9);
  }
  {
    std::FILE* f = std::fopen(path.c_str(), "w");
    std::fputs("format: magloc-coils-1\ncoils: [{centre_mm: [0, 0], axis: [0, 0, 1], gain: 1}]\n", f);
    std::fclose(f);
  }
  try {
    LoadIdentifiedCoils(path, rig);
    ADD_FAILURE() << "a one-coil file for a 27-coil rig must be refused";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("coils: expected a list of 27"), std::string::npos)
        << e.what();
  }
  std::remove(path.c_str());
}

}  // namespace
}  // namespace magloc::calib
