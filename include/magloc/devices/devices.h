// The device interfaces the runtime takes besides sensors::SensorArray (frames),
// localize::Localizer (poses from frames), control::CoilDriver (current commands) and
// control::Tracker (external poses, the Optotrak):
//
//   Clock            time for every stage, in microseconds of one shared time base (the bus
//                    time: on the rig, CLOCK_REALTIME microseconds, which every process on the
//                    host shares; in a lockstep simulation, simulated microseconds from 0).
//   CurrentMonitor   the coil currents actually flowing (the amplifiers' measurement, over
//                    MAGLOC_CURRENTS_MEASURED, or the simulated coils), looked up at a frame's
//                    sample time: the maglev localizer subtracts G times these.
//   DirectionSource  a known magnet direction at a sample time (an IMU in the magnet, for the
//                    given-orientation localizer). Without one, the runtime gives that
//                    localizer the setpoint direction.
//   TruthSource      the true pose (only a simulation has it): scores and the stability
//                    envelope. Never read by a localizer or the controller.
//   Environment      what a lockstep scheduler advances in step with its simulated clock (the
//                    simulated world), and what the real-time scheduler paces in a thread.
//
// Every implementation must be safe to call from any one thread at a time per method group;
// the ones used by the threaded scheduler (see runtime.h) are called from several threads and
// say so.
#pragma once

#include <chrono>
#include <cstdint>
#include <thread>

#include <Eigen/Core>

#include "magloc/core/pose.h"

namespace magloc::devices {

class Clock {
 public:
  virtual ~Clock() = default;
  /// Now, in microseconds of the shared time base.
  virtual std::int64_t NowMicros() = 0;
  /// Blocks until NowMicros() >= utime (returns at once if it already is).
  virtual void SleepUntilMicros(std::int64_t utime) = 0;
};

/// CLOCK_REALTIME microseconds (what HardwareSensorArray stamps frames with, and what every
/// process on the host agrees on); sleeps with the OS.
class WallClock final : public Clock {
 public:
  std::int64_t NowMicros() override {
    return std::chrono::duration_cast<std::chrono::microseconds>(
               std::chrono::system_clock::now().time_since_epoch())
        .count();
  }
  void SleepUntilMicros(std::int64_t utime) override {
    std::this_thread::sleep_until(std::chrono::system_clock::time_point(
        std::chrono::duration_cast<std::chrono::system_clock::duration>(
            std::chrono::microseconds(utime))));
  }
};

/// Simulated time: advances only when the scheduler sets it; sleeping jumps to the target.
class SimClock final : public Clock {
 public:
  std::int64_t NowMicros() override { return now_; }
  void SleepUntilMicros(std::int64_t utime) override {
    if (utime > now_) now_ = utime;
  }
  void Set(std::int64_t utime) { now_ = utime; }

 private:
  std::int64_t now_ = 0;
};

class CurrentMonitor {
 public:
  virtual ~CurrentMonitor() = default;
  /// The mean coil currents (A) over [from_utime, to_utime] (from == to: the currents at that
  /// instant; the newest known before it when the history has a gap). False when nothing is
  /// known yet. Thread-safe.
  virtual bool Currents(std::int64_t from_utime, std::int64_t to_utime,
                        Eigen::VectorXd* currents_A) = 0;
};

class DirectionSource {
 public:
  virtual ~DirectionSource() = default;
  /// The measured magnet direction (unit) at `utime`. False when there is none. Thread-safe.
  virtual bool DirectionAt(std::int64_t utime, Eigen::Vector3d* direction) = 0;
};

class TruthSource {
 public:
  virtual ~TruthSource() = default;
  /// The true pose at `utime` (the nearest known). False when unknown. Thread-safe.
  virtual bool TruthAt(std::int64_t utime, MagnetPose* pose) = 0;
};

/// A simulated environment on a fixed step. One step = Sample() (whatever its devices measure
/// at the step's start becomes readable), then Integrate() (the physics to the next step).
/// The caller serializes the calls; the devices it exposes may be read concurrently.
class Environment {
 public:
  virtual ~Environment() = default;
  virtual std::int64_t step_us() const = 0;
  /// Time of the current step (microseconds, the shared time base).
  virtual std::int64_t utime() const = 0;
  virtual void Sample() = 0;
  virtual void Integrate() = 0;
  /// Moves the time line forward to `utime` without integrating: for a real-time scheduler
  /// whose machine stalled the simulator itself (no physics ran, so none is owed). No-op when
  /// `utime` is not ahead.
  virtual void Resync(std::int64_t utime) = 0;
};

}  // namespace magloc::devices
