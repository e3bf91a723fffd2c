// Plant, amplifiers and coil errors against closed forms.
#include <cmath>

#include <gtest/gtest.h>

#include "magloc/control/coil_driver.h"
#include "magloc/control/coil_model_error.h"
#include "magloc/control/plant.h"
#include "magloc/core/units.h"
#include "magloc/physics/coil_field.h"

namespace magloc::control {
namespace {

TEST(CoilDriverTest, WheelerInductanceOfTheDefaultCoilIsAboutEightMillihenry) {
  const Rig rig = LoadRig(DefaultRigPath());
  const double L = WheelerInductance_H(rig.coils[0]);
  // By hand: r = 9.375 mm, l = 27 mm, d = 6.25 mm, N = 1000:
  // 31.6 * 1e6 * 8.789e-5 / (0.05625 + 0.243 + 0.0625) uH = 7.68 mH.
  EXPECT_NEAR(L, 7.68e-3, 0.05e-3);
}

TEST(CoilDriverTest, VoltageModeStepIsTheRLExponential) {
  // Loop gain 0 and a huge supply: V = R I_cmd, so I(t) = I_cmd (1 - exp(-t R / L)).
  const Rig rig = LoadRig(DefaultRigPath());
  AmplifierConfig cfg;
  cfg.loop_gain_ohm = 0.0;
  cfg.supply_V = 1e6;
  cfg.latency_s = 0.0;
  SimulatedCoilDriver drv(rig, cfg);
  CoilVector cmd = CoilVector::Zero(rig.num_coils());
  cmd[0] = 2.0;
  drv.Command(cmd, 0);
  const double dt = 1e-6, L = drv.inductance_H(0), R = rig.coils[0].resistance_ohm;
  for (int k = 0; k < 1000; ++k) drv.Advance(k, dt);  // utime in us == k.
  const double t = 1000 * dt;
  EXPECT_NEAR(drv.currents_A()[0], 2.0 * (1.0 - std::exp(-t * R / L)), 2e-3);
  EXPECT_EQ(drv.currents_A()[1], 0.0);
}

TEST(CoilDriverTest, SupplyLimitsTheSlewRate) {
  const Rig rig = LoadRig(DefaultRigPath());
  AmplifierConfig cfg;
  cfg.loop_gain_ohm = 1e4;  // Saturates the supply immediately.
  cfg.supply_V = 48.0;
  cfg.latency_s = 0.0;
  SimulatedCoilDriver drv(rig, cfg);
  CoilVector cmd = CoilVector::Constant(rig.num_coils(), 4.0);
  drv.Command(cmd, 0);
  const double dt = 1e-6;
  for (int k = 0; k < 100; ++k) drv.Advance(k, dt);
  // Pinned at +Vs: I(t) = (Vs / R) (1 - exp(-t R / L)).
  const double R = rig.coils[0].resistance_ohm, L = drv.inductance_H(0);
  EXPECT_NEAR(drv.currents_A()[0], 48.0 / R * (1.0 - std::exp(-1e-4 * R / L)), 2e-3);
  // Settles at the command.
  for (int k = 100; k < 20000; ++k) drv.Advance(k, dt);
  EXPECT_NEAR(drv.currents_A()[0], 4.0, 1e-3);
}

TEST(CoilDriverTest, LimitsAreEnforcedAtTheBoundary) {
  const Rig rig = LoadRig(DefaultRigPath());
  AmplifierConfig cfg;
  cfg.latency_s = 0.0;
  SimulatedCoilDriver drv(rig, cfg);
  CoilVector cmd = CoilVector::Zero(rig.num_coils());
  cmd[0] = 100.0;
  cmd[1] = std::nan("");
  cmd[2] = -std::numeric_limits<double>::infinity();
  drv.Command(cmd, 0);
  drv.Advance(0, 1e-4);
  EXPECT_DOUBLE_EQ(drv.applied_command_A()[0], 4.0);
  EXPECT_DOUBLE_EQ(drv.applied_command_A()[1], 0.0);
  EXPECT_DOUBLE_EQ(drv.applied_command_A()[2], 0.0);
  EXPECT_EQ(drv.faults().clamped, 1);
  EXPECT_EQ(drv.faults().non_finite, 2);
}

TEST(CoilDriverTest, LatencyDelaysTheCommand) {
  const Rig rig = LoadRig(DefaultRigPath());
  AmplifierConfig cfg;
  cfg.latency_s = 1e-3;
  SimulatedCoilDriver drv(rig, cfg);
  CoilVector cmd = CoilVector::Constant(rig.num_coils(), 1.0);
  drv.Command(cmd, 0);
  drv.Advance(999, 1e-4);
  EXPECT_EQ(drv.applied_command_A()[0], 0.0);
  drv.Advance(1000, 1e-4);
  EXPECT_EQ(drv.applied_command_A()[0], 1.0);
}

TEST(PlantTest, FreeFallWithoutCurrent) {
  const Rig rig = LoadRig(DefaultRigPath());
  auto coils = std::make_shared<const physics::CoilArrayField>(physics::MakeCoilArray(rig));
  PlantConfig cfg;
  cfg.linear_damping_Nspm = 0.0;
  cfg.background_field_T.setZero();
  PlantState s;
  s.pose.position_m = Eigen::Vector3d(0, 0, 0.08);
  MagnetPlant plant(rig.magnet, coils, cfg, s);
  const CoilVector zero = CoilVector::Zero(rig.num_coils());
  const double dt = 1e-4;
  for (int k = 0; k < 60; ++k) plant.Step(zero, dt);  // 6 ms
  const double t = 60 * dt;
  // Semi-implicit Euler: z = z0 - g dt^2 n(n+1)/2, within dt of the closed form.
  EXPECT_NEAR(plant.state().pose.position_m.z(), 0.08 - 0.5 * kGravity_mps2 * t * t, 5e-6);
  EXPECT_NEAR(0.08 - plant.state().pose.position_m.z(), 0.18e-3, 0.01e-3);  // "~0.2 mm in 6 ms"
}

TEST(PlantTest, EarthFieldTorqueTurnsTheMagnetTowardsIt) {
  const Rig rig = LoadRig(DefaultRigPath());
  auto coils = std::make_shared<const physics::CoilArrayField>(physics::MakeCoilArray(rig));
  PlantConfig cfg;
  cfg.background_field_T = Eigen::Vector3d(5e-5, 0.0, 0.0);
  PlantState s;
  s.pose.position_m = Eigen::Vector3d(0, 0, 0.08);
  s.pose.direction = Eigen::Vector3d::UnitZ();
  MagnetPlant plant(rig.magnet, coils, cfg, s);
  const CoilVector zero = CoilVector::Zero(rig.num_coils());
  for (int k = 0; k < 50; ++k) plant.Step(zero, 1e-4);
  // Torque m x B about +y tips u towards +x: angle ~ 0.5 (mB/J) t^2.
  const double a = rig.magnet.Moment_Am2() * 5e-5 / rig.magnet.TransverseInertia_kgm2();
  EXPECT_GT(plant.state().pose.direction.x(), 0.0);
  EXPECT_NEAR(plant.state().pose.direction.x(), 0.5 * a * 0.005 * 0.005, 0.1 * 0.5 * a * 2.5e-5);
}

TEST(CoilModelErrorTest, ParsesAndPerturbsDeterministically) {
  EXPECT_EQ(ParseCoilModelError("none").gain_sigma, 0.0);
  EXPECT_DOUBLE_EQ(ParseCoilModelError("0.1%").gain_sigma, 0.001);
  EXPECT_DOUBLE_EQ(ParseCoilModelError("0.0001").gain_sigma, 1e-4);
  EXPECT_DOUBLE_EQ(ParseCoilModelError("realistic").gain_sigma, 0.02);
  EXPECT_THROW(ParseCoilModelError("lots"), std::invalid_argument);
  EXPECT_THROW(ParseCoilModelError("-1"), std::invalid_argument);
  EXPECT_THROW(ParseCoilModelError("2"), std::invalid_argument);
  const Rig rig = LoadRig(DefaultRigPath());
  const auto same = PerturbCoils(rig.coils, ParseCoilModelError("none"), 3);
  for (std::size_t i = 0; i < same.size(); ++i) {
    EXPECT_EQ(same[i].gain, 1.0);
    EXPECT_EQ(same[i].centre_m, rig.coils[i].centre_m);
  }
  const auto a = PerturbCoils(rig.coils, ParseCoilModelError("realistic"), 3);
  const auto b = PerturbCoils(rig.coils, ParseCoilModelError("realistic"), 3);
  const auto c = PerturbCoils(rig.coils, ParseCoilModelError("realistic"), 4);
  double sum_sq = 0.0;
  for (std::size_t i = 0; i < a.size(); ++i) {
    EXPECT_EQ(a[i].gain, b[i].gain);
    EXPECT_NE(a[i].gain, c[i].gain);
    EXPECT_NEAR(a[i].axis.norm(), 1.0, 1e-12);
    EXPECT_LT((a[i].centre_m - rig.coils[i].centre_m).norm(), 3e-3);
    sum_sq += (a[i].gain - 1.0) * (a[i].gain - 1.0);
  }
  const double sigma = std::sqrt(sum_sq / static_cast<double>(a.size()));
  EXPECT_GT(sigma, 0.01);
  EXPECT_LT(sigma, 0.03);
}

}  // namespace
}  // namespace magloc::control
