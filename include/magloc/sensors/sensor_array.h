// SensorArray: the one interface every source of magnetometer frames implements — the real
// board (serial/USB), the simulated array, and replay of a recording. Localizers consume
// SensorFrames and never know which kind produced them.
//
// A frame holds every axis of every sensor in the board frame, in tesla, as projected on that
// sensor's axes (rig SensorSite::axes). Saturated (overflow code) or missing axes are marked
// invalid and must be left out of any fit. Fixed capacity: no allocation per frame.
#pragma once

#include <array>
#include <cstdint>
#include <string>

#include <Eigen/Core>

namespace magloc::sensors {

constexpr int kMaxSensors = 64;
constexpr int kMaxAxes = 3 * kMaxSensors;

struct SensorFrame {
  /// Time of the measurement, microseconds: the centre of the conversion window.
  std::int64_t utime_sample = 0;
  /// Conversion window (microseconds): the reading averages the field over
  /// [utime_sample - window_us / 2, utime_sample + window_us / 2]; 0 = an instant (or unknown).
  std::int64_t window_us = 0;
  std::uint32_t sequence = 0;     ///< Source frame counter.
  int num_sensors = 0;
  /// field_T(3 s + a): sensor s, axis a. Entries past 3 num_sensors are unused.
  Eigen::Matrix<double, kMaxAxes, 1> field_T = Eigen::Matrix<double, kMaxAxes, 1>::Zero();
  /// valid[3 s + a] is false for a saturated or missing axis.
  std::array<bool, kMaxAxes> valid{};

  int num_axes() const { return 3 * num_sensors; }
  int num_valid() const;
  /// Marks every axis of the first `n` sensors valid with zero field.
  void Reset(int n, std::int64_t utime = 0);
};

enum class ReadStatus {
  kOk,        ///< A new frame was written.
  kTimeout,   ///< No frame within the timeout; try again.
  kEnd,       ///< The source is exhausted (end of a replay).
  kFault,     ///< The device failed (lost, unplugged); `Describe()` says why. May recover.
};

class SensorArray {
 public:
  virtual ~SensorArray() = default;
  virtual int num_sensors() const = 0;
  /// Waits up to `timeout_s` for the next frame and writes it to `frame`.
  virtual ReadStatus Read(SensorFrame* frame, double timeout_s) = 0;
  /// A one-line description of the source and its health ("sim hmc5983 seed 1", "serial ...").
  virtual std::string Describe() const = 0;
};

}  // namespace magloc::sensors
