// Recording: runs as LCM log files (lcm-logger compatible), written with lcm::LogFile and read
// back offline by LogReader (which checks every event header itself); conversions between the
// in-process types and the lcmt_* messages.
//
// What a recording holds (one channel per stream, DESIGN.md "Bus"):
//   MAGLOC_FRAME_RAW        lcmt_sensor_frame  as read, before the array calibration
//   MAGLOC_FRAME            lcmt_sensor_frame  calibrated
//   MAGLOC_CURRENTS         lcmt_coil_currents coil currents in force
//   MAGLOC_TRUTH            lcmt_magnet_pose   the simulation's true pose
//   MAGLOC_POSE_<NAME>      lcmt_magnet_pose   estimates (DIPOLE, MAGLEV, ...) and trackers
//                                              (OPTOTRAK, VELMEX)
// LogWriter flushes the file at least once per second of wall time, so a crash loses at most
// the last second. LogReader reads the valid part of a truncated or corrupt file and reports
// where it stopped (byte offset, events skipped) instead of failing.
#pragma once

#include <chrono>
#include <cstdint>
#include <cstdio>
#include <functional>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "magloc/bus/channels.h"
#include "magloc/core/pose.h"
#include "magloc/localize/localizer.h"
#include "magloc/sensors/recorded_sample.h"
#include "magloc/sensors/sensor_array.h"

namespace lcm {
class LogFile;
}

namespace magloc {
class lcmt_sensor_frame;
class lcmt_magnet_pose;
class lcmt_coil_currents;
}  // namespace magloc

namespace magloc::bus {

// The recording's channels, from the one catalogue (bus/channels.h).
inline constexpr const char* kChannelFrameRaw = channels::kFrameRaw;
inline constexpr const char* kChannelFrame = channels::kFrame;
inline constexpr const char* kChannelCurrents = channels::kCurrents;
inline constexpr const char* kChannelTruth = channels::kTruth;
inline constexpr const char* kChannelPosePrefix = channels::kPosePrefix;
using channels::PoseChannel;

// ---- Conversions (no allocation beyond the message's own vectors) ----
void FrameToLcm(const sensors::SensorFrame& frame, std::int64_t utime, const std::string& source,
                std::int32_t faults_total, lcmt_sensor_frame* msg);
/// False (frame untouched) when the message is inconsistent (num_axes < 0, not a multiple of 3,
/// above kMaxAxes, or arrays of the wrong size).
bool FrameFromLcm(const lcmt_sensor_frame& msg, sensors::SensorFrame* frame);
void PoseToLcm(const MagnetPose& pose, std::int64_t utime, std::int64_t utime_sample,
               const std::string& source, lcmt_magnet_pose* msg);
void EstimateToLcm(const localize::PoseEstimate& estimate, std::int64_t utime,
                   const std::string& source, double rate_hz, lcmt_magnet_pose* msg);
localize::PoseEstimate EstimateFromLcm(const lcmt_magnet_pose& msg);
void CurrentsToLcm(const Eigen::VectorXd& currents_A, std::int64_t utime, bool feasible,
                   lcmt_coil_currents* msg);
Eigen::VectorXd CurrentsFromLcm(const lcmt_coil_currents& msg);

// ---- Writing ----
class LogWriter {
 public:
  /// Opens `path` for writing (truncates). @throws std::runtime_error "path: why".
  explicit LogWriter(const std::string& path, double flush_interval_s = 1.0);
  ~LogWriter();
  LogWriter(const LogWriter&) = delete;
  LogWriter& operator=(const LogWriter&) = delete;

  void Write(const std::string& channel, std::int64_t utime, const lcmt_sensor_frame& msg);
  void Write(const std::string& channel, std::int64_t utime, const lcmt_magnet_pose& msg);
  void Write(const std::string& channel, std::int64_t utime, const lcmt_coil_currents& msg);
  /// Raw bytes (already encoded).
  void WriteRaw(const std::string& channel, std::int64_t utime, const void* data, int size);
  void Flush();
  void Close();
  std::int64_t events_written() const { return events_; }
  const std::string& path() const { return path_; }

 private:
  std::string path_;
  std::unique_ptr<lcm::LogFile> log_;
  std::vector<std::uint8_t> buffer_;
  std::chrono::steady_clock::time_point last_flush_;
  double flush_interval_s_;
  std::int64_t events_ = 0;
};

/// Writes samples (calibration sessions, the coil test: calib's simulators) to a log at log
/// time = frame time: MAGLOC_CURRENTS when a sample's currents differ from the last written,
/// MAGLOC_POSE_<TRACKER> with its truth when that differs from the last written (`tracker`:
/// "optotrak" or "velmex"), MAGLOC_FRAME_RAW (source `source`) with every frame, and, when
/// `calibrate` is given, MAGLOC_FRAME with the frame it calibrates. LoadRecording gives the
/// same samples back.
void WriteSamples(const std::vector<sensors::RecordedSample>& samples, const std::string& source,
                  const std::string& tracker, LogWriter* writer,
                  const std::function<void(sensors::SensorFrame*)>& calibrate = nullptr);

// ---- Reading ----
/// How far a log could be read.
struct LogReadReport {
  std::string path;
  std::int64_t file_size = 0;
  std::int64_t bytes_read = 0;      ///< Offset after the last good event.
  std::int64_t events_read = 0;     ///< Events returned by the log reader.
  /// Events lost in corrupt regions: per region the gap in event numbers across it, at least 1
  /// and at most what the region's bytes could hold.
  std::int64_t events_skipped = 0;
  std::int64_t decode_failures = 0; ///< Events on a known channel whose payload did not decode.
  std::int64_t resyncs = 0;         ///< Corrupt regions after which reading resumed.
  std::int64_t bytes_skipped = 0;   ///< Bytes in those regions.
  bool complete = true;             ///< False: the file did not end on an event boundary.
  /// "" when complete; else "stopped at byte N of M (truncated or corrupt event)".
  std::string Describe() const;
};

struct LogEventView {
  std::int64_t utime = 0;
  std::int64_t eventnum = 0;
  std::string channel;
  const void* data = nullptr;
  int size = 0;
};

/// Reads the LCM log event format itself (lcm-proj "LCM Log File format"): each event is a
/// 28-byte big-endian header - sync word 0xEDA1DA01, event number (int64), timestamp (int64, us),
/// channel length (int32), data length (int32) - then the channel name and the data. liblcm's
/// reader is not used: it trusts the header's lengths (a data length of 0x7fffffff overflows
/// its allocation). An event is accepted only when its sync word is right, 0 < channel length
/// <= kMaxChannelLength, 0 <= data length, the whole event lies inside the file, and the event
/// is followed by the end of the file or another sync word (as liblcm checks too). Anything
/// else is a corrupt region: reading resumes at the next sync word that starts a valid event,
/// and the region is counted (events_skipped, bytes_skipped, resyncs); a region that reaches
/// the end of the file ends the readable part (complete = false). Memory is bounded by the
/// largest valid event; no byte is read twice except while scanning a corrupt region.
class LogReader {
 public:
  /// LCM's limit on channel names (LCM_MAX_CHANNEL_NAME_LENGTH).
  static constexpr int kMaxChannelLength = 63;
  static constexpr int kHeaderBytes = 28;

  /// @throws std::runtime_error "path: why" when the file cannot be opened or is not a regular
  /// file (a directory, a FIFO or a device: a log has a size).
  explicit LogReader(const std::string& path);
  /// Reads `size` bytes of log already in memory (no copy; `bytes` must outlive the reader);
  /// `name` stands for the path in the report. Used by the fuzzer and the tests.
  LogReader(const void* bytes, std::size_t size, const std::string& name);
  ~LogReader();
  LogReader(const LogReader&) = delete;
  LogReader& operator=(const LogReader&) = delete;
  /// Next event (valid until the next call); false at the end or where the file stops making
  /// sense (see report()).
  bool Next(LogEventView* event);
  /// Call after a decode failure on the current event.
  void CountDecodeFailure() { ++report_.decode_failures; }
  const LogReadReport& report() const { return report_; }

 private:
  // The bytes [pos, pos + n) of the file, or nullptr when they are not all there.
  const std::uint8_t* Bytes(std::int64_t pos, std::int64_t n);
  // Length of the valid event starting at pos, or 0 when none starts there.
  std::int64_t ValidEventAt(std::int64_t pos);
  std::int64_t FindSync(std::int64_t from);

  std::FILE* file_ = nullptr;             // From a path; else memory_ holds the bytes.
  const std::uint8_t* memory_ = nullptr;
  std::vector<std::uint8_t> buffer_;      // The bytes last returned by Bytes() (file only).
  std::int64_t file_pos_ = 0;             // Where file_ stands.
  LogReadReport report_;
  std::int64_t pos_ = 0;                  // Where the next event should start.
  std::int64_t last_eventnum_ = -1;
};

// ---- A recording loaded into memory ----
struct Recording {
  /// One per frame: MAGLOC_FRAME_RAW, else MAGLOC_FRAME.
  std::vector<sensors::RecordedSample> samples;
  /// Estimates recorded live, per channel (MAGLOC_POSE_DIPOLE, ...), in log order.
  std::map<std::string, std::vector<localize::PoseEstimate>> estimates;
  std::string frame_channel;        ///< Channel the frames came from.
  std::string truth_channel;        ///< Channel the reference poses came from ("" none).
  std::string source;               ///< lcmt_sensor_frame::source of the first frame.
  std::int64_t frames_total = 0;
  LogReadReport report;
  bool has_currents() const;
  bool has_truth() const;
};

/// Reads a whole log. Reference poses: MAGLOC_POSE_OPTOTRAK, else MAGLOC_POSE_VELMEX, else
/// MAGLOC_TRUTH; each frame gets the latest reference pose and currents with
/// utime_sample <= its own. A truncated/corrupt file yields its valid part (see report).
/// @throws std::runtime_error when the file cannot be opened.
Recording LoadRecording(const std::string& path);
/// The same from an open reader (read to its end).
Recording LoadRecording(LogReader* reader);
/// Called with every event LoadRecording reads, before it uses it: for a consumer of the
/// channels a Recording does not keep (the replay devices' measured currents), so that one
/// pass of one reader serves both. A tap counts decode failures only on channels LoadRecording
/// does not decode itself.
using EventTap = std::function<void(const LogEventView& event, LogReader* reader)>;
Recording LoadRecording(LogReader* reader, const EventTap& tap);

/// Decodes an lcm-gen message from a log event: false when the payload is not a whole message
/// of this type (wrong fingerprint, short, trailing bytes, or a negative array or string length,
/// which makes lcm-gen's decoder throw).
bool DecodeEvent(const LogEventView& event, lcmt_sensor_frame* msg);
bool DecodeEvent(const LogEventView& event, lcmt_magnet_pose* msg);
bool DecodeEvent(const LogEventView& event, lcmt_coil_currents* msg);

/// (to - from) microseconds in seconds without signed overflow, for any two int64 times.
double SecondsBetween(std::int64_t from_us, std::int64_t to_us);

/// Writes a tidy CSV: one row per frame, columns t_s, sequence, num_valid, truth (mm, unit
/// vector), each recorded estimate (mm, unit vector, status), every axis in gauss (empty when
/// invalid) and every coil current (A). Returns the number of rows.
/// @throws std::runtime_error when the file cannot be written.
std::int64_t ExportCsv(const Recording& recording, const std::string& csv_path);

}  // namespace magloc::bus
