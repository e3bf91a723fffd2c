// The one place a raw frame becomes a calibrated one, for every source (the runtime's
// calibration stage over hardware, simulated and replayed arrays; `magloc sensors
// --calibration`; calibration validation; `record --localizer`; the calibrated frames a
// recording carries).
//
// FrameCalibration, in this order:
//   1. the array calibration (calibration.h), when there is one: each axis's polynomial
//      inverted and the sensor's rotation undone, so the frame holds the field on the rig's
//      nominal axes (a sensor with an invalid axis becomes invalid on all three);
//   2. the background offset: a per-axis field (T) removed from every valid axis - Earth's
//      field as the model believes it, on each sensor's axes (UniformFieldOnAxes), and the
//      field of the amplifiers' zero-current offsets (the lab's offset calibration: coils on at
//      0 A, no magnet). It is a field, so it comes off after the calibration has turned the
//      readings into fields.
// The sensor positions an array calibration moves are not a property of a frame: the rig the
// localizer uses moves instead (ApplyCalibration(cal, Rig*)).
//
// CalibratedSensorArray is any SensorArray seen through a FrameCalibration.
#pragma once

#include <memory>
#include <string>

#include <Eigen/Core>

#include "magloc/calib/calibration.h"
#include "magloc/core/rig.h"
#include "magloc/sensors/sensor_array.h"

namespace magloc::calib {

class FrameCalibration {
 public:
  /// The identity: frames pass unchanged.
  FrameCalibration() = default;
  /// `array` may be null (no array calibration); `offset_T` may be empty (no offset) or shorter
  /// than a frame (axes beyond it get none).
  FrameCalibration(std::shared_ptr<const ArrayCalibration> array, Eigen::VectorXd offset_T);
  explicit FrameCalibration(const ArrayCalibration& array);

  /// Calibrates a raw frame in place. No allocation. Returns the axes the array calibration
  /// made invalid.
  int Apply(sensors::SensorFrame* frame) const;
  /// Adds `offset_T` (per axis) to the background offset.
  void AddOffset(const Eigen::VectorXd& offset_T);

  bool is_identity() const { return array_ == nullptr && offset_T_.size() == 0; }
  const ArrayCalibration* array() const { return array_.get(); }
  const Eigen::VectorXd& offset_T() const { return offset_T_; }

 private:
  std::shared_ptr<const ArrayCalibration> array_;
  Eigen::VectorXd offset_T_;
};

/// A uniform field (T, board frame) as each sensor of `rig` reads it: axes_s * field, per axis.
Eigen::VectorXd UniformFieldOnAxes(const Rig& rig, const Eigen::Vector3d& field_T);

class CalibratedSensorArray final : public sensors::SensorArray {
 public:
  /// `raw` must outlive this wrapper.
  CalibratedSensorArray(sensors::SensorArray* raw, FrameCalibration calibration)
      : raw_(raw), calibration_(std::move(calibration)) {}
  int num_sensors() const override { return raw_->num_sensors(); }
  /// The raw array's frame, calibrated (only frames actually read: kOk).
  sensors::ReadStatus Read(sensors::SensorFrame* frame, double timeout_s) override;
  std::string Describe() const override;
  const FrameCalibration& calibration() const { return calibration_; }

 private:
  sensors::SensorArray* raw_;
  FrameCalibration calibration_;
};

}  // namespace magloc::calib
