// A log recorded live (`magloc record`, `demo --record`, `levitate --record`): the events go to
// a temporary file beside the target (flushed at least once a second, so a crash loses at most
// about a second) and Finish() flushes, fsyncs and renames it onto the target. An existing
// recording is therefore only ever replaced by a complete one. A run that ends without
// Finish() (an error, an exception) keeps what it recorded as TARGET.partial, never over the
// target, and says so on stderr: nothing recorded is lost, nothing existing is destroyed.
#pragma once

#include <atomic>
#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include "magloc/bus/recording.h"
#include "magloc/core/io.h"

namespace magloc::bus {

class LiveLog {
 public:
  /// `what` names the output in messages ("--out", "--record"); `inputs` are files the run
  /// reads (an output that is one of them is refused). @throws io::FileError, std::runtime_error.
  LiveLog(const std::string& path, const std::vector<std::string>& inputs, std::string what);
  ~LiveLog();
  LiveLog(const LiveLog&) = delete;
  LiveLog& operator=(const LiveLog&) = delete;

  LogWriter& writer() { return writer_; }
  /// Closes the log and renames it onto the target. @throws io::WriteError (disk full, ...).
  void Finish();
  bool finished() const { return finished_; }
  /// Where an unfinished recording is kept: the target with ".partial" appended.
  static std::string PartialPath(const std::string& path) { return path + ".partial"; }

 private:
  io::AtomicOutput out_;
  LogWriter writer_;
  std::string what_;
  bool finished_ = false;
  int lock_fd_ = -1;  ///< flock on the temporary: a live recording's is not abandoned.
};

/// The temporary file of a recording that never ended (kill -9, a power cut): NAME.tmp-XXXXXX
/// beginning with an LCM event, that no live recording holds (LiveLog locks its own).
struct AbandonedRecording {
  std::string path;
  std::int64_t bytes = 0;
};
/// Those in `folder`. LiveLog names them on stderr when a recording starts beside them.
std::vector<AbandonedRecording> FindAbandonedRecordings(const std::string& folder);

/// What RecoverRecording did.
struct RecoveredRecording {
  std::string path;             ///< The log it is now.
  std::int64_t events = 0;      ///< Events that read.
  std::int64_t bytes = 0;       ///< Its size after the cut.
  std::int64_t torn_bytes = 0;  ///< Cut from the end (a torn last event).
  std::int64_t corrupt_regions = 0;
};
/// `magloc record --recover TMP [--out LOG]`: checks that TMP reads as an LCM log, cuts a torn
/// last event, and renames it to `out` ("": TMP without its .tmp-XXXXXX, which must not exist).
/// @throws io::FileError (not a log, a target that exists), io::WriteError (the cut or rename).
RecoveredRecording RecoverRecording(const std::string& tmp, const std::string& out);

class LcmReceiver;  // live_log.cpp: the recorder's LCM instance

/// Records every MAGLOC_* channel of an LCM provider into a LiveLog on its own thread, as
/// lcm-logger would (event time: the receive time), until Stop(). The writer flushes itself
/// every second while events come and on an idle bus, so a crash loses about a second. A write
/// or receive error on the thread ends the recording; Stop() reports it. A recorder destroyed
/// without Stop() keeps what it recorded as TARGET.partial (LiveLog).
class BusRecorder {
 public:
  /// `what` names the output in messages ("--out", "--record"); `inputs` as LiveLog's.
  /// @throws std::runtime_error when the provider cannot be opened; LiveLog's errors.
  BusRecorder(const std::string& url, const std::string& path,
              const std::vector<std::string>& inputs, std::string what);
  ~BusRecorder();
  BusRecorder(const BusRecorder&) = delete;
  BusRecorder& operator=(const BusRecorder&) = delete;
  /// Ends the recording and commits the log. @throws std::runtime_error ("WHAT: why") on a
  /// write or receive error.
  void Stop();
  /// Events recorded so far (any thread).
  std::int64_t events() const { return events_; }
  /// The recording ended on a write or receive error (any thread); Stop() reports it.
  bool failed() const { return failed_; }

 private:
  void Join();
  void Run();
  std::unique_ptr<LcmReceiver> receiver_;
  std::unique_ptr<LiveLog> log_;
  std::string what_;
  std::atomic<bool> stop_{false};
  std::atomic<std::int64_t> events_{0};
  std::atomic<bool> failed_{false};
  std::string error_;  ///< Set by the thread before it ends; read after the join.
  std::thread thread_;
};

/// What RecordArray() recorded.
struct ArrayRecording {
  std::int64_t frames = 0;  ///< Valid frames written.
  std::int64_t faults = 0;  ///< Reads that reported a fault.
};
/// Records the frames of `array` to `writer` (MAGLOC_FRAME_RAW, source `source`, stamped and
/// timed with the wall clock in microseconds since the epoch, with the faults so far) for
/// `duration_s` seconds of the steady clock or until `stop`; `progress(elapsed_s)` before each
/// read (reads wait at most 0.1 s).
ArrayRecording RecordArray(sensors::SensorArray* array, const std::string& source,
                           double duration_s, const std::atomic<bool>& stop, LogWriter* writer,
                           const std::function<void(double elapsed_s)>& progress = nullptr);

}  // namespace magloc::bus
