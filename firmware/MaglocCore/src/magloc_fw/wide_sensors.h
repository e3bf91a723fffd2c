// The sensors of a wide-frame board (magloc_fw/frame.h): sixteen three-axis magnetometers whose
// counts need more than 16 bits and that convert back to back, each reading the field averaged
// over a conversion window the sensor itself times. The interface is what the firmware needs
// from such a board; a driver for a real part implements it over SPI/GPIO, the host build
// implements it over simulated chips (src/hw/sim_wide_sensors.h).
//
// C++11, no heap, no exceptions (as hal.h).
#pragma once

#include <stdint.h>

#include "magloc_fw/frame.h"

namespace magloc {
namespace fw {

/// One completed conversion of all sixteen sensors.
struct WideReading {
  int32_t counts[kFrameSensors][3];  ///< Sensor axes x, y, z.
  uint32_t sequence;                 ///< Conversion counter since Begin().
  uint32_t window_end_us;            ///< Clock::Micros() when the window ended.
  uint32_t window_us;                ///< Window length (us).
};

/// What every reading of the board shares.
struct WideSensorInfo {
  WideSensorKind kind;
  uint32_t lsb_pT;     ///< One count (pT).
  int32_t max_count;   ///< Valid counts are -max_count-1 .. max_count.
  uint32_t period_us;  ///< Nominal conversion period (us).
};

class WideSensors {
 public:
  virtual ~WideSensors() = default;
  virtual WideSensorInfo Info() const = 0;
  /// Starts back-to-back conversions (and restarts the sequence at 0).
  virtual void Begin() = 0;
  /// The newest completed conversion not taken yet: writes it and returns true; false when
  /// there is none. Conversions completed and superseded before a Take are lost (their
  /// sequence numbers are skipped).
  virtual bool Take(WideReading* out) = 0;
};

}  // namespace fw
}  // namespace magloc
