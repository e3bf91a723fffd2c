#include "magloc/sensors/sensor_array.h"

namespace magloc::sensors {

int SensorFrame::num_valid() const {
  int n = 0;
  for (int i = 0; i < num_axes(); ++i) n += valid[static_cast<std::size_t>(i)] ? 1 : 0;
  return n;
}

void SensorFrame::Reset(int n, std::int64_t utime) {
  num_sensors = n;
  utime_sample = utime;
  window_us = 0;
  field_T.setZero();
  valid.fill(false);
  for (int i = 0; i < 3 * n; ++i) valid[static_cast<std::size_t>(i)] = true;
}

}  // namespace magloc::sensors
