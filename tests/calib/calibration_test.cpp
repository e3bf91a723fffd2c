// The calibration model: forward/inverse, application to frames, YAML, error draws.
#include "magloc/calib/calibration.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <fstream>

#include "magloc/core/units.h"

namespace magloc::calib {
namespace {

std::string TempPath(const std::string& name) {
  return "/tmp/magloc_calib_test_" + std::to_string(::getpid()) + "_" + name;
}

TEST(CalibrationTest, AngleAxisMatrixIsARotationAboutItsAxis) {
  const Eigen::Vector3d w(0.0, 0.0, kPi / 2);
  const Eigen::Matrix3d R = AngleAxisMatrix<double>(w);
  EXPECT_NEAR((R * Eigen::Vector3d::UnitX() - Eigen::Vector3d::UnitY()).norm(), 0.0, 1e-15);
  const Eigen::Vector3d w2(0.03, -0.02, 0.05);
  const Eigen::Matrix3d R2 = AngleAxisMatrix<double>(w2);
  EXPECT_NEAR((R2.transpose() * R2 - Eigen::Matrix3d::Identity()).norm(), 0.0, 1e-14);
  EXPECT_NEAR((R2 * w2 - w2).norm(), 0.0, 1e-15);  // the axis is fixed
}

TEST(CalibrationTest, IdentityLeavesAFrameUntouched) {
  sensors::SensorFrame f;
  f.Reset(16);
  for (int i = 0; i < 48; ++i) f.field_T(i) = 1e-6 * (i - 20);
  const sensors::SensorFrame before = f;
  EXPECT_EQ(ApplyCalibration(ArrayCalibration::Identity(16), &f), 0);
  for (int i = 0; i < 48; ++i) EXPECT_NEAR(f.field_T(i), before.field_T(i), 1e-18);
}

TEST(CalibrationTest, ApplyInvertsTheForwardModel) {
  const ArrayCalibration err = DrawSensorErrors(16, 42);
  sensors::SensorFrame f;
  f.Reset(16);
  std::vector<Eigen::Vector3d> truth(16);
  for (int s = 0; s < 16; ++s) {
    // Fields up to ~3 G on each axis (nominal axes frame = identity here).
    truth[static_cast<std::size_t>(s)] = 1e-4 * Eigen::Vector3d(std::sin(s), 3.0 * std::cos(1.3 * s), 0.5 - 0.1 * s);
    f.field_T.segment<3>(3 * s) =
        SensorForward(err.sensors[static_cast<std::size_t>(s)], Eigen::Matrix3d::Identity(),
                      truth[static_cast<std::size_t>(s)]);
  }
  f.valid[7] = false;  // sensor 2 loses an axis -> all three of its axes become invalid
  EXPECT_EQ(ApplyCalibration(err, &f), 2);
  for (int s = 0; s < 16; ++s) {
    if (s == 2) {
      EXPECT_FALSE(f.valid[6] || f.valid[7] || f.valid[8]);
      continue;
    }
    EXPECT_NEAR((f.field_T.segment<3>(3 * s) - truth[static_cast<std::size_t>(s)]).norm(), 0.0, 1e-15)
        << "sensor " << s;
  }
}

TEST(CalibrationTest, AxisInverseMatchesAClosedFormLinearCase) {
  AxisCalibration c{2e-6, 1.1, 0.0, 0.0};
  double x = 0.0;
  ASSERT_TRUE(AxisInverse(c, 2e-6 + 1.1 * 3e-5, &x));
  EXPECT_NEAR(x, 3e-5, 1e-18);
}

TEST(CalibrationTest, DrawnErrorsHaveTheRequestedSizeAndAreReproducible) {
  const ArrayCalibration a = DrawSensorErrors(64, 7);
  const ArrayCalibration b = DrawSensorErrors(64, 7);
  double ss_rot = 0.0, ss_pos = 0.0, ss_gain = 0.0;
  for (int s = 0; s < 64; ++s) {
    const auto& sa = a.sensors[static_cast<std::size_t>(s)];
    EXPECT_EQ(sa.rotation, b.sensors[static_cast<std::size_t>(s)].rotation);
    ss_rot += sa.rotation.squaredNorm();
    ss_pos += sa.position_offset_m.squaredNorm();
    for (const auto& ax : sa.axes) ss_gain += (ax.gain - 1.0) * (ax.gain - 1.0);
  }
  EXPECT_NEAR(std::sqrt(ss_rot / 192), 0.05, 0.01);
  EXPECT_NEAR(std::sqrt(ss_pos / 192), 1e-3, 2e-4);
  EXPECT_NEAR(std::sqrt(ss_gain / 192), 0.05, 0.01);
}

TEST(CalibrationTest, YamlRoundTrip) {
  const ArrayCalibration a = DrawSensorErrors(16, 3);
  const std::string path = TempPath("cal.yaml");
  SaveCalibration(a, path);
  const ArrayCalibration b = LoadCalibration(path);
  ASSERT_EQ(b.num_sensors(), 16);
  for (int s = 0; s < 16; ++s) {
    const auto& x = a.sensors[static_cast<std::size_t>(s)];
    const auto& y = b.sensors[static_cast<std::size_t>(s)];
    EXPECT_NEAR((x.rotation - y.rotation).norm(), 0.0, 1e-12);
    EXPECT_NEAR((x.position_offset_m - y.position_offset_m).norm(), 0.0, 1e-12);
    for (int k = 0; k < 3; ++k) {
      EXPECT_NEAR(x.axes[static_cast<std::size_t>(k)].offset_T, y.axes[static_cast<std::size_t>(k)].offset_T, 1e-15);
      EXPECT_NEAR(x.axes[static_cast<std::size_t>(k)].cubic, y.axes[static_cast<std::size_t>(k)].cubic, 1e-12);
    }
  }
  std::remove(path.c_str());
}

TEST(CalibrationTest, MalformedYamlSaysWhatIsWrong) {
  const std::string path = TempPath("bad.yaml");
  {
    std::ofstream(path) << "format: magloc-array-calibration-1\nsensors:\n  - {rotation_deg: [1, 2]}\n";
  }
  try {
    LoadCalibration(path);
    FAIL() << "no exception";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("sensors[0].rotation_deg"), std::string::npos) << e.what();
  }
  {
    std::ofstream(path) << "this: [is not: closed\n";
  }
  EXPECT_THROW(LoadCalibration(path), std::runtime_error);
  EXPECT_THROW(LoadCalibration(TempPath("missing.yaml")), std::runtime_error);
  std::remove(path.c_str());
}

}  // namespace
}  // namespace magloc::calib
