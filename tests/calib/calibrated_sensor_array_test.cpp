// The one calibration wrapper: the array calibration first (readings -> field on the nominal
// axes), then the background offset, as a field; every frame a wrapped array reads gets both.
#include "magloc/calib/calibrated_sensor_array.h"

#include <gtest/gtest.h>

#include <cmath>
#include <vector>

#include "magloc/core/rig.h"

namespace magloc::calib {
namespace {

// Frames from a list, as any source would give them.
class ListArray final : public sensors::SensorArray {
 public:
  explicit ListArray(std::vector<sensors::SensorFrame> frames) : frames_(std::move(frames)) {}
  int num_sensors() const override { return 16; }
  sensors::ReadStatus Read(sensors::SensorFrame* frame, double) override {
    if (next_ >= frames_.size()) return sensors::ReadStatus::kEnd;
    *frame = frames_[next_++];
    return sensors::ReadStatus::kOk;
  }
  std::string Describe() const override { return "list"; }

 private:
  std::vector<sensors::SensorFrame> frames_;
  std::size_t next_ = 0;
};

TEST(CalibratedSensorArrayTest, CalibrationThenOffsetOnEveryFrameRead) {
  const Rig rig = LoadRig(DefaultRigPath());
  const ArrayCalibration err = DrawSensorErrors(16, 9);
  const Eigen::Vector3d background(2e-5, -1e-5, -4.5e-5);
  const Eigen::VectorXd offset = UniformFieldOnAxes(rig, background);
  ASSERT_EQ(offset.size(), 48);
  // Raw readings of a known field plus the background, through the injected errors.
  std::vector<sensors::SensorFrame> raw(3);
  std::vector<Eigen::VectorXd> truth(3, Eigen::VectorXd(48));
  for (std::size_t k = 0; k < raw.size(); ++k) {
    raw[k].Reset(16, static_cast<std::int64_t>(k));
    for (int s = 0; s < 16; ++s) {
      const Eigen::Matrix3d& A = rig.sensors[static_cast<std::size_t>(s)].axes;
      const Eigen::Vector3d b = 1e-4 * Eigen::Vector3d(std::sin(s + k), std::cos(0.7 * s), 0.3);
      truth[k].segment<3>(3 * s) = A * b;
      raw[k].field_T.segment<3>(3 * s) =
          SensorForward(err.sensors[static_cast<std::size_t>(s)], A, b + background);
    }
  }
  ListArray list(raw);
  CalibratedSensorArray array(
      &list, FrameCalibration(std::make_shared<const ArrayCalibration>(err), offset));
  EXPECT_EQ(array.num_sensors(), 16);
  EXPECT_NE(array.Describe().find("array calibration and offsets"), std::string::npos);
  sensors::SensorFrame f;
  for (std::size_t k = 0; k < raw.size(); ++k) {
    ASSERT_EQ(array.Read(&f, 0.0), sensors::ReadStatus::kOk);
    EXPECT_LT((f.field_T.head(48) - truth[k]).cwiseAbs().maxCoeff(), 1e-14) << k;
  }
  EXPECT_EQ(array.Read(&f, 0.0), sensors::ReadStatus::kEnd);
}

TEST(CalibratedSensorArrayTest, IdentityPassesFramesAndOffsetsSkipInvalidAxes) {
  sensors::SensorFrame f;
  f.Reset(16);
  for (int i = 0; i < 48; ++i) f.field_T(i) = 1e-6 * i;
  f.valid[4] = false;
  const sensors::SensorFrame before = f;
  const FrameCalibration identity;
  EXPECT_TRUE(identity.is_identity());
  identity.Apply(&f);
  EXPECT_EQ(f.field_T, before.field_T);

  FrameCalibration offsets(nullptr, Eigen::VectorXd::Constant(6, 1e-6));  // first 2 sensors only
  offsets.AddOffset(Eigen::VectorXd::Constant(3, 1e-6));
  offsets.Apply(&f);
  EXPECT_DOUBLE_EQ(f.field_T(0), before.field_T(0) - 2e-6);
  EXPECT_DOUBLE_EQ(f.field_T(3), before.field_T(3) - 1e-6);
  EXPECT_EQ(f.field_T(4), before.field_T(4));  // invalid: untouched
  EXPECT_EQ(f.field_T(6), before.field_T(6));  // beyond the offset vector
}

}  // namespace
}  // namespace magloc::calib
