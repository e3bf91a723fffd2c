// The coil test of section 4.2.2 driven on a live rig: the coils stepped through
// calib::CoilTestSequence by a coil driver (on the rig: MAGLOC_CURRENTS to the amplifier
// bridge), each step's frames read from the sensor array once the currents have settled, and,
// in the run with the magnet, each frame paired with the tracker's newest pose. The result is
// the samples calib::AnalyzeCoilTest takes (bus::WriteSamples logs them).
//
// One run per call: without the magnet (no tracker), or with it held still where the Optotrak
// sees it. The two runs' logs are analysed together (`magloc coil-test --analyze A --analyze B`).
// Over the device interfaces only, on any devices::Clock: the tests drive it on a simulated
// clock; `magloc coil-test --source serial:PATH` on the wall clock.
#pragma once

#include <atomic>
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "magloc/control/coil_driver.h"
#include "magloc/control/tracker.h"
#include "magloc/devices/devices.h"
#include "magloc/sensors/recorded_sample.h"
#include "magloc/sensors/sensor_array.h"

namespace magloc::runtime {

struct CoilTestDriveConfig {
  double max_A = 0.8;   ///< Each coil from -max_A to +max_A...
  double step_A = 0.1;  ///< ...in these steps (the thesis: 0.1 A, 17 levels).
  int frames_per_step = 8;
  /// Frames sampled sooner than this after a step's command are dropped: the amplifiers'
  /// latency, the coils' L/R rise and the chips' conversion window must be over.
  double settle_s = 0.03;
  /// No usable frame (or, with the magnet, no pose) for this long: the run stops, saying why.
  double timeout_s = 2.0;
  /// The run with the magnet: every frame carries the tracker's newest pose.
  bool with_magnet = false;
  /// With the magnet: a pose older than this (s, against the frame's time) stops the run.
  double pose_max_age_s = 0.5;
  /// With a current monitor: a frame is taken only when the currents measured at its time are
  /// the step's to within this (A, every coil); others are dropped and counted.
  double current_tolerance_A = 0.05;
  /// Repeat the step's command this often while it is held (s; 0: once per step). An
  /// amplifier bridge's watchdog ramps to zero without a command for 50 ms (README, "The
  /// amplifier bridge"), and a step is held longer than that.
  double resend_s = 0.0;
  /// @return "" when usable, else "key: what is wrong" (keys as the CLI's flags).
  std::string Validate() const;
};

struct CoilTestDriveResult {
  std::vector<sensors::RecordedSample> samples;  ///< In time order, with the step's currents.
  int steps_total = 0;
  int steps_done = 0;        ///< Steps with all their frames.
  long frames_settling = 0;  ///< Dropped: sampled before the step's currents had settled.
  long sensor_faults = 0;    ///< Reads that returned a fault (a resync, a lost device).
  /// With a current monitor: frames dropped because the measured currents were not the
  /// step's (yet), and the largest difference seen in a frame that was taken (A).
  long frames_off_current = 0;
  double worst_current_error_A = 0.0;
  bool completed = false;
  std::string stopped_why;  ///< Why not completed ("" when it completed).
};

/// Runs the sequence for `num_coils` coils. `tracker` is needed with the magnet (else it may
/// be null). `monitor` (may be null: no check) gives the currents that flowed, so a frame is
/// taken only once they are the step's, and a rig whose amplifiers do not follow (or do not
/// answer) stops with the reason instead of logging currents that never flowed. Every path out
/// (completed, stopped, timed out, an exception from a device) first commands zero currents.
/// `progress(done, total)` after each step.
/// @throws std::invalid_argument for an invalid config or a missing device.
CoilTestDriveResult DriveCoilTest(int num_coils, control::CoilDriver* coils,
                                  sensors::SensorArray* sensors, control::Tracker* tracker,
                                  devices::CurrentMonitor* monitor, devices::Clock* clock,
                                  const CoilTestDriveConfig& config,
                                  const std::atomic<bool>* stop = nullptr,
                                  const std::function<void(int, int)>& progress = nullptr);

}  // namespace magloc::runtime
