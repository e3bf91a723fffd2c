#include "magloc/calib/calibrated_sensor_array.h"

#include <algorithm>
#include <utility>

namespace magloc::calib {

FrameCalibration::FrameCalibration(std::shared_ptr<const ArrayCalibration> array,
                                   Eigen::VectorXd offset_T)
    : array_(std::move(array)), offset_T_(std::move(offset_T)) {}

FrameCalibration::FrameCalibration(const ArrayCalibration& array)
    : array_(std::make_shared<const ArrayCalibration>(array)) {}

int FrameCalibration::Apply(sensors::SensorFrame* frame) const {
  const int invalidated = array_ != nullptr ? ApplyCalibration(*array_, frame) : 0;
  const Eigen::Index n = std::min<Eigen::Index>(offset_T_.size(), frame->num_axes());
  for (Eigen::Index i = 0; i < n; ++i) {
    if (frame->valid[static_cast<std::size_t>(i)]) frame->field_T(i) -= offset_T_(i);
  }
  return invalidated;
}

void FrameCalibration::AddOffset(const Eigen::VectorXd& offset_T) {
  if (offset_T.size() == 0) return;
  if (offset_T_.size() < offset_T.size()) {
    const Eigen::Index old = offset_T_.size();
    offset_T_.conservativeResize(offset_T.size());
    offset_T_.tail(offset_T.size() - old).setZero();
  }
  offset_T_.head(offset_T.size()) += offset_T;
}

Eigen::VectorXd UniformFieldOnAxes(const Rig& rig, const Eigen::Vector3d& field_T) {
  Eigen::VectorXd out(3 * rig.num_sensors());
  for (int s = 0; s < rig.num_sensors(); ++s) {
    out.segment<3>(3 * s) = rig.sensors[static_cast<std::size_t>(s)].axes * field_T;
  }
  return out;
}

sensors::ReadStatus CalibratedSensorArray::Read(sensors::SensorFrame* frame, double timeout_s) {
  const sensors::ReadStatus st = raw_->Read(frame, timeout_s);
  if (st == sensors::ReadStatus::kOk) calibration_.Apply(frame);
  return st;
}

std::string CalibratedSensorArray::Describe() const {
  if (calibration_.is_identity()) return raw_->Describe();
  std::string what = calibration_.array() != nullptr ? "array calibration" : "";
  if (calibration_.offset_T().size() > 0) what += what.empty() ? "offsets" : " and offsets";
  return raw_->Describe() + " (" + what + " applied)";
}

}  // namespace magloc::calib
