// sim::RunInPlaceCoilTest: the in-place coil test on a perturbed plant brings the lab's coil
// model closer to the plant than the nominal coils, by identification or by the measured gain
// matrix; with an unperturbed plant the nominal model is the plant's.
#include "magloc/sim/in_place_coil_test.h"

#include <gtest/gtest.h>

#include <stdexcept>

#include "magloc/core/rig.h"

namespace magloc::sim {
namespace {

InPlaceCoilTestConfig Config(const std::string& error, bool empirical) {
  InPlaceCoilTestConfig c;
  c.frames_per_step = 8;
  c.empirical = empirical;
  c.sensor = "future";
  c.coil_error = ParseCoilModelError(error);
  c.seed = 3;
  return c;
}

TEST(InPlaceCoilTest, IdentifiedCoilsAreCloserToThePlantThanTheNominalOnes) {
  const Rig rig = LoadRig(DefaultRigPath());
  const InPlaceCoilTestResult r = RunInPlaceCoilTest(rig, Config("realistic", false));
  ASSERT_EQ(r.identified_coils.size(), rig.coils.size());
  EXPECT_EQ(r.failed_coils, 0);
  EXPECT_EQ(r.identified_vs_plant.coils, rig.num_coils());
  // realistic: gain 2 %, centre 0.5 mm per axis; the test recovers both to a fraction.
  EXPECT_GT(r.nominal_vs_plant.gain_rms, 0.01);
  EXPECT_LT(r.identified_vs_plant.gain_rms, 0.2 * r.nominal_vs_plant.gain_rms);
  EXPECT_LT(r.identified_vs_plant.centre_rms_m, 0.2 * r.nominal_vs_plant.centre_rms_m);
  EXPECT_LT(r.identified_G_error, 0.2 * r.physical_G_error);
  EXPECT_LT(r.empirical_G_error, r.physical_G_error);
}

TEST(InPlaceCoilTest, EmpiricalModelIsTheMeasuredGainMatrix) {
  const Rig rig = LoadRig(DefaultRigPath());
  const InPlaceCoilTestResult r = RunInPlaceCoilTest(rig, Config("realistic", true));
  ASSERT_NE(r.empirical_G, nullptr);
  EXPECT_EQ(r.empirical_G->rows(), rig.num_axes());
  EXPECT_EQ(r.empirical_G->cols(), rig.num_coils());
  EXPECT_TRUE(r.identified_coils.empty());
  EXPECT_LT(r.empirical_G_error, 0.5 * r.physical_G_error);
}

TEST(InPlaceCoilTest, UnperturbedPlantMakesTheNominalModelExact) {
  const Rig rig = LoadRig(DefaultRigPath());
  const InPlaceCoilTestResult r = RunInPlaceCoilTest(rig, Config("none", true));
  EXPECT_EQ(r.physical_G_error, 0.0);  // the same coils through the same field model
  EXPECT_EQ(r.nominal_vs_plant.gain_max, 0.0);
  EXPECT_GT(r.empirical_G_error, 0.0);  // the measured matrix carries the sensor's noise
}

TEST(InPlaceCoilTest, BadConfigIsRefused) {
  const Rig rig = LoadRig(DefaultRigPath());
  InPlaceCoilTestConfig c = Config("none", true);
  c.frames_per_step = 0;
  EXPECT_NE(c.Validate().find("frames_per_step"), std::string::npos);
  EXPECT_THROW(RunInPlaceCoilTest(rig, c), std::invalid_argument);
  c.frames_per_step = 8;
  c.sensor = "hmc9999";
  EXPECT_THROW(RunInPlaceCoilTest(rig, c), std::invalid_argument);
}

}  // namespace
}  // namespace magloc::sim
