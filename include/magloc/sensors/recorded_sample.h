// RecordedSample: one sensor frame with what was in force when it was sampled (the reference
// pose of a tracker or the simulation, the coil currents). The calibration simulators produce
// samples, the calibration analyses take them, and a loaded recording (bus/recording.h) holds
// one per frame.
#pragma once

#include <cstdint>

#include <Eigen/Core>

#include "magloc/core/pose.h"
#include "magloc/sensors/sensor_array.h"

namespace magloc::sensors {

struct RecordedSample {
  std::int64_t utime = 0;  ///< Log time of the frame (microseconds).
  SensorFrame frame;       ///< Raw frame, before any array calibration.
  bool has_truth = false;
  MagnetPose truth;            ///< Reference pose (tracker if present, else sim truth).
  Eigen::VectorXd currents_A;  ///< Empty when no currents were recorded.
};

}  // namespace magloc::sensors
