// Sensor specs, noise models and the simulated array against independent truths: the
// datasheet numbers, the noise bounds of each model, superposition of the coil term.
#include <cmath>

#include <gtest/gtest.h>

#include "magloc/core/rig.h"
#include "magloc/core/units.h"
#include "magloc/physics/coil_field.h"
#include "magloc/physics/dipole.h"
#include "magloc/sensors/sensor_spec.h"
#include "magloc/sensors/sim_paths.h"
#include "magloc/sensors/simulated_array.h"

namespace magloc::sensors {
namespace {

const Rig& DefaultRig() {
  static const Rig rig = LoadRig(DefaultRigPath());
  return rig;
}

MagnetPose SomePose() {
  MagnetPose p;
  p.position_m = Eigen::Vector3d(0.01, 0.02, 0.075);
  p.direction = Eigen::Vector3d(0.1, -0.3, 0.95).normalized();
  return p;
}

TEST(SensorSpec, Hmc5983Gain7IsTheDatasheet) {
  const SensorSpec s = Hmc5983Gain7();
  EXPECT_DOUBLE_EQ(s.range_T, 8.1e-4);
  EXPECT_DOUBLE_EQ(s.lsb_T * 230.0, 1e-4);  // 230 LSB/G.
  EXPECT_EQ(s.max_count, 2047);
  EXPECT_EQ(s.overflow_code, -4096);
  EXPECT_DOUBLE_EQ(s.rate_Hz, 160.0);
  EXPECT_NEAR(s.noise_floor_T, 2e-7, 1e-12);  // ~2 mG
  // 2047 counts / 230 = 8.9 G >= the rated 8.1 G range.
  EXPECT_GE(s.max_count * s.lsb_T, s.range_T);
  EXPECT_GE(FutureSensor().range_T, 100.0 * kTeslaPerGauss);
  EXPECT_GE(FutureSensor().rate_Hz, 1000.0);
  EXPECT_THROW(SensorSpecByName("hmc5883"), std::invalid_argument);
}

TEST(SensorSpec, SigmaCombinesFloorQuantizationAndProportional) {
  NoiseModel n;
  n.percent = 0.05;
  const SensorSpec s = Hmc5983Gain7();
  const double b = 1e-4;
  const double expect = std::sqrt(std::pow(2e-7, 2) + std::pow(s.lsb_T, 2) / 12 +
                                  std::pow(0.05 * b / std::sqrt(3.0), 2));
  EXPECT_NEAR(ReadingSigma_T(s, n, b), expect, 1e-15);
  EXPECT_DOUBLE_EQ(ReadingSigma_T(IdealSensor(), NoiseModel{}, 0.0, 1e-9), 1e-9);
}

// The noise-free dipole-truth reading is the dipole field at each sensor, the cylinder truth is
// within the dipole-model error (DESIGN.md: <= 0.25% in the workspace, here 1%).
TEST(SimulatedArray, TruthIsThePhysics) {
  const Rig& rig = DefaultRig();
  SimulatedArrayConfig cfg;
  cfg.truth = TruthModel::kDipole;
  SimulatedSensorArray dip(rig, cfg);
  cfg.truth = TruthModel::kCylinder;
  SimulatedSensorArray cyl(rig, cfg);
  dip.SetTruth(SomePose());
  cyl.SetTruth(SomePose());
  SensorFrame f;
  ASSERT_EQ(dip.Read(&f, 0), ReadStatus::kOk);
  EXPECT_EQ(f.num_valid(), 48);
  for (int s = 0; s < 16; ++s) {
    const Eigen::Vector3d b = physics::DipoleField(
        rig.magnet.Moment_Am2() * SomePose().direction, SomePose().position_m,
        rig.sensors[static_cast<std::size_t>(s)].position_m);
    EXPECT_LT((f.field_T.segment<3>(3 * s) - b).norm(), 1e-15);
    EXPECT_LT((cyl.true_readings().segment<3>(3 * s) - b).norm(), 1e-2 * b.norm()) << s;
  }
}

// percentError: every reading stays within +-p of itself, the errors are uniform (variance
// p^2 b^2 / 3) and zero-mean.
TEST(SimulatedArray, PercentErrorIsUniformWithinBound) {
  SimulatedArrayConfig cfg;
  cfg.truth = TruthModel::kDipole;
  cfg.noise.percent = 0.1;
  SimulatedSensorArray a(DefaultRig(), cfg);
  a.SetTruth(SomePose());
  const Eigen::VectorXd t = a.true_readings();
  SensorFrame f;
  double sum = 0, sum2 = 0;
  int n = 0;
  for (int k = 0; k < 500; ++k) {
    a.Read(&f, 0);
    for (int i = 0; i < 48; ++i) {
      const double e = (f.field_T[i] - t[i]) / t[i];
      ASSERT_LE(std::abs(e), 0.1 + 1e-12);
      sum += e;
      sum2 += e * e;
      ++n;
    }
  }
  EXPECT_NEAR(sum / n, 0.0, 0.003);
  EXPECT_NEAR(sum2 / n, 0.01 / 3, 0.0003);
}

// --noise-of magnet: the percent error scales with the magnet's own field, not with the coil
// field riding on top of it (the coils make ~160x the magnet's field at the sensors).
TEST(SimulatedArray, PercentErrorOfMagnetOnlyIgnoresTheCoilField) {
  const Rig& rig = DefaultRig();
  const Eigen::MatrixXd G =
      physics::GainMatrix(rig, physics::MakeCoilArray(rig, physics::CoilModelKind::kTable));
  Eigen::VectorXd I(27);
  for (int i = 0; i < 27; ++i) I[i] = 3.0 * std::sin(1.0 + i);
  SimulatedArrayConfig cfg;
  cfg.truth = TruthModel::kDipole;
  cfg.noise.percent = 0.1;
  cfg.noise.percent_of_magnet_only = true;
  SimulatedSensorArray magnet_only(rig, cfg, G);
  magnet_only.SetTruth(SomePose());
  const Eigen::VectorXd magnet = magnet_only.true_readings();
  magnet_only.SetTruth(SomePose(), I);
  const Eigen::VectorXd total = magnet_only.true_readings();
  cfg.noise.percent_of_magnet_only = false;
  SimulatedSensorArray whole(rig, cfg, G);
  whole.SetTruth(SomePose(), I);
  SensorFrame f, g;
  double worst_ratio = 0.0, whole_max = 0.0;
  for (int k = 0; k < 50; ++k) {
    magnet_only.Read(&f, 0);
    whole.Read(&g, 0);
    for (int i = 0; i < 48; ++i) {
      ASSERT_LE(std::abs(f.field_T[i] - total[i]), 0.1 * std::abs(magnet[i]) + 1e-15) << i;
      worst_ratio = std::max(worst_ratio, std::abs(f.field_T[i] - total[i]) / std::abs(magnet[i]));
      whole_max = std::max(whole_max, std::abs(g.field_T[i] - total[i]) / std::abs(magnet[i]));
    }
  }
  EXPECT_GT(worst_ratio, 0.09) << "the bound is reached: the noise is really there";
  EXPECT_GT(whole_max, 1.0) << "noise on the whole reading dwarfs the magnet (coils ~100x)";
}

// Realistic HMC5983: values are whole counts of 1/230 G, ADC saturation marks the axis invalid
// with the overflow code as its value, a reading beyond the rated 8.1 G is masked (invalid,
// value kept); the background field is added to every sensor.
TEST(SimulatedArray, QuantizationSaturationBackground) {
  const Rig& rig = DefaultRig();
  const Eigen::MatrixXd G =
      physics::GainMatrix(rig, physics::MakeCoilArray(rig, physics::CoilModelKind::kExact));
  SimulatedArrayConfig cfg;
  cfg.spec = Hmc5983Gain7();
  cfg.truth = TruthModel::kDipole;
  cfg.noise.background_T = EarthField_T();
  SimulatedSensorArray a(rig, cfg, G);
  Eigen::VectorXd I = Eigen::VectorXd::Constant(27, 4.0);
  a.SetTruth(SomePose(), I);
  SensorFrame f;
  a.Read(&f, 0);
  int saturated = 0;
  for (int i = 0; i < 48; ++i) {
    const double counts = f.field_T[i] / cfg.spec.lsb_T;
    EXPECT_NEAR(counts, std::round(counts), 1e-6);
    const bool should_saturate = std::abs(a.true_readings()[i]) > 9.0e-4;  // > 2047 counts + 5 sigma
    if (should_saturate) {
      EXPECT_FALSE(f.valid[static_cast<std::size_t>(i)]) << i;
    }
    if (!f.valid[static_cast<std::size_t>(i)]) {
      ++saturated;
      if (std::abs(counts + 4096) < 1e-6) {
        EXPECT_GT(std::abs(a.true_readings()[i]), 8.8e-4) << "only beyond-ADC readings overflow";
      } else {
        // Masked: within the ADC's 8.9 G but beyond the rated 8.1 G; the value is kept.
        EXPECT_GT(std::abs(f.field_T[i]), cfg.spec.range_T) << i;
        EXPECT_LE(std::abs(counts), 2048.0) << i;
      }
    }
  }
  EXPECT_GT(saturated, 10) << "27 coils at 4 A drive the +-8.1 G sensor far past its range";
  // Background: coils off, magnet far away -> every reading is the Earth field (to noise).
  MagnetPose far = SomePose();
  far.position_m.z() = 50.0;
  a.SetTruth(far);
  a.Read(&f, 0);
  for (int s = 0; s < 16; ++s) {
    EXPECT_LT((f.field_T.segment<3>(3 * s) - EarthField_T()).norm(), 2e-6) << s;
  }
}

// Superposition (eq. 3-6): readings with currents minus readings without = G I exactly.
TEST(SimulatedArray, CoilTermIsGTimesI) {
  const Rig& rig = DefaultRig();
  const Eigen::MatrixXd G =
      physics::GainMatrix(rig, physics::MakeCoilArray(rig, physics::CoilModelKind::kExact));
  SimulatedArrayConfig cfg;
  SimulatedSensorArray a(rig, cfg, G);
  Eigen::VectorXd I(27);
  for (int i = 0; i < 27; ++i) I[i] = std::sin(1.0 + i);
  a.SetTruth(SomePose());
  const Eigen::VectorXd off = a.true_readings();
  a.SetTruth(SomePose(), I);
  EXPECT_LT((a.true_readings() - off - G * I).norm(), 1e-15);
  EXPECT_THROW(a.SetTruth(SomePose(), Eigen::VectorXd::Zero(3)), std::invalid_argument);
}

TEST(SimulatedArray, SeededAndTimed) {
  SimulatedArrayConfig cfg;
  cfg.spec = FutureSensor();
  cfg.seed = 11;
  SimulatedSensorArray a(DefaultRig(), cfg), b(DefaultRig(), cfg);
  SensorFrame fa, fb;
  a.Read(&fa, 0);
  b.Read(&fb, 0);
  EXPECT_EQ(fa.field_T, fb.field_T);
  a.Read(&fa, 0);
  EXPECT_EQ(fa.sequence, 1u);
  EXPECT_EQ(fa.utime_sample, 1000);  // 1 kHz.
}

TEST(SimPaths, InsideWorkspaceAndSmooth) {
  const Workspace ws = DefaultRig().workspace;
  std::mt19937_64 rng(2);
  for (int k = 0; k < 1000; ++k) {
    const MagnetPose p = RandomWorkspacePose(ws, &rng);
    EXPECT_TRUE(ws.Contains(p.position_m));
    EXPECT_NEAR(p.direction.norm(), 1.0, 1e-12);
  }
  const auto path = HandTrajectory(ws, 10000, 0.002, 1);
  ASSERT_EQ(path.size(), 10000u);
  for (std::size_t k = 0; k < path.size(); ++k) {
    EXPECT_TRUE(ws.Contains(path[k].position_m)) << k;
    if (k > 0) {
      // Hand speed: < 0.5 m/s -> < 1 mm per 2 ms step.
      EXPECT_LT((path[k].position_m - path[k - 1].position_m).norm(), 1e-3);
    }
  }
}

}  // namespace
}  // namespace magloc::sensors
