// Replay devices: a recorded log behind the runtime's device interfaces, so that `magloc
// replay` is the runtime (monitor mode, lockstep) over the log instead of a loop of its own.
//
//   ReplayEnvironment    devices::Environment, the replay clock: one step per recorded event
//                        (a frame becoming readable, a tracker pose), in time order; the
//                        runtime's SimClock is set to each event's time in turn
//   ReplaySensorArray    sensors::SensorArray: the log's frames (MAGLOC_FRAME_RAW, else the
//                        calibrated MAGLOC_FRAME), each readable once the clock reaches the end
//                        of its conversion window, stamped with the window the log's sensor had
//                        (lcmt_sensor_frame carries none)
//   ReplayCurrentMonitor devices::CurrentMonitor: the currents that flowed
//                        (MAGLOC_CURRENTS_MEASURED, linear between samples, as the live
//                        monitors), or, when a log has none, the commanded MAGLOC_CURRENTS held
//                        from one command to the next (with a warning: not what the sensors saw)
//   ReplayTracker        control::Tracker: MAGLOC_POSE_OPTOTRAK, each pose once the clock
//                        reaches its sample time
//   ReplayPoses          devices::TruthSource and devices::DirectionSource: a reference pose
//                        time line (MAGLOC_TRUTH, else MAGLOC_POSE_OPTOTRAK, else _VELMEX), the
//                        newest at or before a time (none before the first)
//   ReplaySession        all of them over one log, and the runtime in monitor mode over them
//
// Pure: no threads, no sleeping; everything is in memory, from one pass of one bus::LogReader
// (bus::LoadRecording for the frames, with ReplayStreamsReader as its tap for the rest; the
// viewer reads logs with the same LogReader). Single-threaded use (the lockstep scheduler).
#pragma once

#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include <Eigen/Core>

#include "magloc/bus/recording.h"
#include "magloc/control/tracker.h"
#include "magloc/core/pose.h"
#include "magloc/devices/devices.h"
#include "magloc/lcmt_coil_currents.hpp"
#include "magloc/lcmt_magnet_pose.hpp"
#include "magloc/localize/localizer.h"
#include "magloc/runtime/runtime.h"
#include "magloc/sensors/current_history.h"
#include "magloc/sensors/sensor_array.h"

namespace magloc::runtime {

struct StampedCurrents {
  std::int64_t utime = 0;
  Eigen::VectorXd currents_A;
};
struct StampedPose {
  std::int64_t utime = 0;  ///< Sample time.
  MagnetPose pose;
};

/// The streams of a log besides its frames (which bus::LoadRecording reads), in time order.
struct ReplayStreams {
  std::vector<StampedCurrents> measured;   ///< MAGLOC_CURRENTS_MEASURED (utime: when they flowed).
  std::vector<StampedCurrents> commanded;  ///< MAGLOC_CURRENTS (utime: publish time).
  std::vector<localize::PoseEstimate> optotrak;  ///< MAGLOC_POSE_OPTOTRAK.
  std::vector<StampedPose> truth;                ///< MAGLOC_TRUTH.
  std::vector<StampedPose> velmex;               ///< MAGLOC_POSE_VELMEX.
  long non_finite = 0;                           ///< Messages dropped for a non-finite value.
  bus::LogReadReport report;
  /// The reference time line: MAGLOC_TRUTH, else the Optotrak's, else the Velmex's; sets
  /// `channel` to its name ("" when there is none).
  std::vector<StampedPose> Reference(std::string* channel) const;
};

/// Collects the streams from the events of a pass over a log: give it as the tap of
/// bus::LoadRecording (one pass of one reader for the frames and the rest), then Finish().
class ReplayStreamsReader {
 public:
  /// Decode failures are counted (in `reader`'s report) only on MAGLOC_CURRENTS_MEASURED, the
  /// one channel here that LoadRecording does not decode itself.
  void Add(const bus::LogEventView& event, bus::LogReader* reader);
  bus::EventTap Tap() {
    return [this](const bus::LogEventView& e, bus::LogReader* r) { Add(e, r); };
  }
  /// The streams in time order, with `report`.
  ReplayStreams Finish(const bus::LogReadReport& report);

 private:
  ReplayStreams s_;
  magloc::lcmt_coil_currents cmsg_;
  magloc::lcmt_magnet_pose pmsg_;
};

/// Reads the streams of `reader` to its end on their own (decode failures all counted).
ReplayStreams ReadReplayStreams(bus::LogReader* reader);

/// The replay clock: one step per event time (duplicates kept: two frames readable at the
/// same time take two steps), from the first; after the last, one step to `last + 1 s`, past
/// any duration up to the span of the events (end_utime()).
class ReplayEnvironment final : public devices::Environment {
 public:
  /// `event_utimes` need not be sorted. @throws std::invalid_argument when empty.
  explicit ReplayEnvironment(std::vector<std::int64_t> event_utimes);
  /// Nominal (the lockstep's control-rate arithmetic; monitor mode does not use it).
  std::int64_t step_us() const override { return 125; }
  std::int64_t utime() const override { return now_; }
  void Sample() override {}
  void Integrate() override;
  void Resync(std::int64_t utime) override;
  std::int64_t first_utime() const { return events_.front(); }
  std::int64_t last_utime() const { return events_.back(); }
  /// Seconds from the first event to the last.
  double span_s() const;

 private:
  std::vector<std::int64_t> events_;
  std::size_t next_ = 1;
  std::int64_t now_ = 0;
};

class ReplaySensorArray final : public sensors::SensorArray {
 public:
  /// `frames` in log order; a frame with window_us == 0 gets `window_us`. `clock` decides
  /// when each is readable (utime_sample + window / 2).
  ReplaySensorArray(std::vector<sensors::SensorFrame> frames, std::int64_t window_us,
                    devices::Clock* clock, std::string description);
  int num_sensors() const override;
  /// kOk for the next frame whose window has ended by now; kTimeout before; kEnd after the last.
  sensors::ReadStatus Read(sensors::SensorFrame* frame, double timeout_s) override;
  std::string Describe() const override { return description_; }
  /// When frame k becomes readable (the end of its window).
  std::int64_t ReadyUtime(std::size_t k) const;
  std::size_t size() const { return frames_.size(); }
  const std::vector<sensors::SensorFrame>& frames() const { return frames_; }

 private:
  std::vector<sensors::SensorFrame> frames_;
  devices::Clock* clock_;
  std::string description_;
  std::size_t next_ = 0;
};

/// The replay clock's events for `array` and `tracker` (may be null): each frame's readable
/// time, each pose's sample time, and the start of the earliest frame's window (so the run's
/// epoch, its first event, precedes every sample: nothing is dropped as sampled before it).
std::vector<std::int64_t> ReplayEvents(const ReplaySensorArray& array,
                                       const class ReplayTracker* tracker);

class ReplayCurrentMonitor final : public devices::CurrentMonitor {
 public:
  enum class Model {
    kLinear,  ///< Measured currents: linear between samples, held beyond the ends.
    kHold,    ///< Commanded currents: each holds until the next; 0 A before the first.
  };
  /// `samples` in time order (later duplicates of a time replace earlier ones).
  /// @throws std::invalid_argument for an empty or ragged set.
  ReplayCurrentMonitor(const std::vector<StampedCurrents>& samples, Model model);
  bool Currents(std::int64_t from_utime, std::int64_t to_utime,
                Eigen::VectorXd* currents_A) override;
  Model model() const { return model_; }

 private:
  Model model_;
  std::vector<std::int64_t> t_;
  std::vector<Eigen::VectorXd> i_;
  std::unique_ptr<sensors::CurrentHistory> linear_;
};

class ReplayTracker final : public control::Tracker {
 public:
  ReplayTracker(std::vector<localize::PoseEstimate> poses, devices::Clock* clock);
  /// The next pose sampled at or before now (never waits); false when there is none yet.
  bool Read(localize::PoseEstimate* out, double timeout_s) override;
  std::string Describe() const override { return "replay MAGLOC_POSE_OPTOTRAK"; }
  const std::vector<localize::PoseEstimate>& poses() const { return poses_; }

 private:
  std::vector<localize::PoseEstimate> poses_;
  devices::Clock* clock_;
  std::size_t next_ = 0;
};

class ReplayPoses final : public devices::TruthSource, public devices::DirectionSource {
 public:
  explicit ReplayPoses(std::vector<StampedPose> poses);
  bool TruthAt(std::int64_t utime, MagnetPose* pose) override;
  bool DirectionAt(std::int64_t utime, Eigen::Vector3d* direction) override;
  bool empty() const { return poses_.empty(); }

 private:
  const StampedPose* At(std::int64_t utime) const;
  std::vector<StampedPose> poses_;
};

/// The frames a live localizer solved, in order: those with an estimate of the same sample time
/// in `live`. A real-time localizer thread solves the newest frame and skips the others while it
/// is busy, and a warm-started solve depends on the frame solved before it, so a replay
/// reproduces a real-time run's estimates only over the same frames. `skipped` (may be null):
/// how many frames were left out.
std::vector<sensors::SensorFrame> FramesSolvedLive(std::vector<sensors::SensorFrame> frames,
                                                   const std::vector<localize::PoseEstimate>& live,
                                                   long* skipped);

/// A replay of one log: the devices over its streams, built once (the reference poses, the
/// current monitor, the tracker), and Run(): the runtime in monitor mode over them and the
/// log's frames, on the replay clock. The caller brings the localizers, the array calibration
/// and the outbox (where the estimates go).
class ReplaySession {
 public:
  /// `num_coils`: zero currents of this size when the log has none.
  ReplaySession(const ReplayStreams& streams, int num_coils);
  /// MAGLOC_CURRENTS_MEASURED, MAGLOC_CURRENTS (the commanded ones: a fallback, held) or "none".
  const std::string& currents_channel() const { return currents_channel_; }
  bool currents_are_commanded() const;
  /// The reference time line's channel ("" none) and the poses (null when none).
  const std::string& reference_channel() const { return reference_channel_; }
  ReplayPoses* reference() { return reference_.empty() ? nullptr : &reference_; }
  ReplayCurrentMonitor& currents() { return *currents_; }

  struct RunOptions {
    std::int64_t window_us = 0;  ///< Stamped on frames without a window (ReplaySensorArray).
    double eddy_model_tau_s = 0.0;
    /// Calibration applied to every frame (Devices::calibration; the log's frames are raw).
    calib::FrameCalibration calibration;
    Outbox* outbox = nullptr;
    CycleHook hook;  ///< After every frame solved (pacing, progress).
    std::string description = "replay";
  };
  /// Replays `frames` (in log order) through `localizers`: every frame is solved, with the
  /// currents of its window; the Optotrak poses are a pose source; everything is scored
  /// against the reference. @throws std::invalid_argument for a bad set-up.
  RunResult Run(const Rig& rig, std::vector<sensors::SensorFrame> frames,
                std::vector<NamedLocalizer> localizers, const RunOptions& options);

 private:
  std::string currents_channel_ = "none", reference_channel_;
  ReplayPoses reference_;
  std::unique_ptr<ReplayCurrentMonitor> currents_;
  std::vector<localize::PoseEstimate> optotrak_;
};

}  // namespace magloc::runtime
