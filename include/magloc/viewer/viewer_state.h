// What the viewer knows: the latest message on each bus channel, nothing older.
//
// In:  LCM messages (channel, encoded bytes, receive time) from a live bus or a log.
// Out: ViewerState, a plain value the renderer draws. Applying a message overwrites the previous
//      one of its kind (the viewer drops, never queues) and updates per-channel counters and
//      rates. Channels (DESIGN.md, lcm/*.lcm):
//        MAGLOC_FRAME (calibrated, preferred) / MAGLOC_FRAME_RAW   lcmt_sensor_frame
//        MAGLOC_POSE_<NAME>                                         lcmt_magnet_pose
//        MAGLOC_TRUTH                                               lcmt_magnet_pose
//        MAGLOC_CURRENTS                                            lcmt_coil_currents
//        MAGLOC_STATUS                                              lcmt_controller_status
#pragma once

#include <cstdint>
#include <map>
#include <mutex>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "magloc/bus/channels.h"

namespace magloc::viewer {

// The channels the viewer shows, from the bus's one catalogue (bus/channels.h).
inline constexpr const char* kChannelFrame = bus::channels::kFrame;
inline constexpr const char* kChannelFrameRaw = bus::channels::kFrameRaw;
inline constexpr const char* kChannelPosePrefix = bus::channels::kPosePrefix;
inline constexpr const char* kChannelTruth = bus::channels::kTruth;
inline constexpr const char* kChannelCurrents = bus::channels::kCurrents;
inline constexpr const char* kChannelStatus = bus::channels::kStatus;

/// Messages per second on one channel, measured from receive times over windows of >= 1 s.
class RateMeter {
 public:
  void Tick(std::int64_t utime);
  double rate_hz() const { return rate_hz_; }
  std::int64_t count() const { return count_; }

 private:
  std::int64_t window_start_ = -1;
  std::int64_t window_count_ = 0;
  std::int64_t count_ = 0;
  double rate_hz_ = 0.0;
};

struct FrameState {
  bool have = false;
  std::string channel;             ///< MAGLOC_FRAME or MAGLOC_FRAME_RAW.
  std::int64_t utime = 0;
  std::int64_t receive_utime = 0;
  std::int32_t sequence = 0;
  std::vector<double> field_T;     ///< 3 per sensor, board frame [T].
  std::vector<bool> valid;         ///< false: saturated or missing axis.
  std::int32_t faults_total = 0;
  std::string source;
  RateMeter rate;
};

struct CurrentsState {
  bool have = false;
  std::int64_t utime = 0;
  std::vector<double> current_A;
  bool feasible = true;
  RateMeter rate;
};

struct PoseState {
  std::string name;                ///< Channel suffix: DIPOLE, MAGLEV, ..., or TRUTH.
  std::string source;              ///< The message's own source string.
  std::int64_t utime = 0;
  std::int64_t receive_utime = 0;
  Eigen::Vector3d position_m = Eigen::Vector3d::Zero();
  Eigen::Vector3d direction = Eigen::Vector3d::UnitZ();
  int status = 0;                  ///< 0 ok, 1 not converged, 2 implausible, 3 no data, 4 cold.
  std::string reason;
  std::int32_t iterations = 0;     ///< Solver iterations of the last estimate.
  double cost = 0.0;
  double solve_time_s = 0.0;
  double published_rate_hz = 0.0;  ///< The localizer's own rate field.
  RateMeter rate;                  ///< Rate seen by the viewer (count = estimates received).
};

struct StatusState {
  bool have = false;
  std::int64_t utime = 0;
  std::string state;
  std::string message;
  std::string localizer;
  double tracking_error_m = 0.0;
  std::int32_t watchdog_trips = 0;
  double control_rate_hz = 0.0;
};

struct ViewerState {
  std::int64_t first_receive_utime = -1;  ///< Receive time of the first message.
  std::int64_t last_receive_utime = -1;
  FrameState frame;
  CurrentsState currents;
  std::map<std::string, PoseState> poses;  ///< Localizers by name (not the truth).
  PoseState truth;
  bool have_truth = false;
  StatusState status;
  std::int64_t messages = 0;
  std::int64_t decode_errors = 0;          ///< Undecodable or inconsistent messages (dropped).
  std::string source_label;                ///< "live udpm://..." or "replay run.lcmlog".

  /// Seconds between the first and the last message received.
  double ElapsedSeconds() const;
};

/// Decodes one message and folds it into `state`. Unknown channels are ignored; undecodable
/// or inconsistent ones are counted in decode_errors. Returns true if the state changed.
bool ApplyMessage(ViewerState* state, const std::string& channel, const void* data,
                  int data_length, std::int64_t receive_utime);

/// A ViewerState shared between a receiving thread and the render thread.
class SharedState {
 public:
  /// Called from the receiving thread: decode and overwrite under the lock (short).
  void Apply(const std::string& channel, const void* data, int data_length,
             std::int64_t receive_utime);
  /// Called from the render thread: a copy of the latest state.
  ViewerState Snapshot() const;
  void SetSourceLabel(const std::string& label);

 private:
  mutable std::mutex mutex_;
  ViewerState state_;
};

}  // namespace magloc::viewer
