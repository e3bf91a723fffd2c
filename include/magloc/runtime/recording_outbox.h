// A lossless recorder of a run: runtime::Outbox calls (and the world's truth and measured
// currents) written to an LCM log (bus::LiveLog: a temporary file beside the target, renamed
// onto it by a clean Stop()), and passed on to an optional bus outbox for a viewer.
//
// Why not a recorder on the bus: udpm is lossy by design, and on a loaded machine a receiver
// starved of CPU lost a fifth of the frames and of the 8 kHz measured currents, after which
// `magloc replay` cannot reproduce the live estimates. Here every call is encoded on the
// calling thread and queued; a writer thread of its own does the disk I/O, so no stage waits
// for the disk (a stage waits only for the queue's lock, held for a swap). Safe to call from
// every runtime thread at once. Event times are the messages' own times (sample times for
// frames and poses), so a recording of a run on the simulated clock is the same as one in
// real time.
#pragma once

#include <condition_variable>
#include <cstdint>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "magloc/bus/live_log.h"
#include "magloc/runtime/lcm_devices.h"
#include "magloc/runtime/runtime.h"

namespace magloc::runtime {

class RecordingOutbox final : public Outbox {
 public:
  /// Records to `path` (`what` names it in messages, e.g. "--record"); `bus` (may be null) gets
  /// every call as well. @throws io::FileError, std::runtime_error (the log cannot be opened).
  RecordingOutbox(const std::string& path, LcmOutbox* bus, std::string what = "--record");
  /// Without Stop(): the writer thread ends and the unfinished log is kept as PATH.partial.
  ~RecordingOutbox() override;
  RecordingOutbox(const RecordingOutbox&) = delete;
  RecordingOutbox& operator=(const RecordingOutbox&) = delete;

  void Frame(const sensors::SensorFrame& calibrated, const std::string& source) override;
  void Pose(const std::string& source, const localize::PoseEstimate& e) override;
  void Commanded(const control::CoilVector& currents_A, std::int64_t utime, bool feasible) override;
  void PublishStatus(const Status& s) override;
  /// The world's truth and the currents that flowed (the plant bridge's messages).
  void Truth(const MagnetPose& pose, std::int64_t utime);
  void Measured(const control::CoilVector& currents_A, std::int64_t utime);

  /// Writes what is queued, ends the log and renames it onto the target.
  /// @throws std::runtime_error "WHAT: why" on a write error (then PATH.partial is kept).
  void Stop();
  /// Events queued so far (every one is written by a successful Stop()).
  std::int64_t events() const;

 private:
  struct Item {
    std::string channel;
    std::int64_t utime = 0;
    std::vector<std::uint8_t> bytes;
  };
  template <typename T>
  void Enqueue(const std::string& channel, std::int64_t utime, const T& msg);
  void WriterLoop();
  void Join();

  LcmOutbox* bus_;
  std::string what_;
  bus::LiveLog log_;
  mutable std::mutex mutex_;
  std::condition_variable cv_;
  std::vector<Item> queue_;
  std::int64_t events_ = 0;
  bool closing_ = false;
  std::string error_;  ///< Set by the writer thread when a write failed.
  std::thread thread_;
};

}  // namespace magloc::runtime
