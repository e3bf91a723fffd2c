// A log recorded live (`magloc record`, `demo --record`, `levitate --record`): the events go to
// a temporary file beside the target (flushed at least once a second, so a crash loses at most
// about a second) and Finish() flushes, fsyncs and renames it onto the target. An existing
// recording is therefore only ever replaced by a complete one. A run that ends without
// Finish() (an error, an exception) keeps what it recorded as TARGET.partial, never over the
// target, and says so on stderr: nothing recorded is lost, nothing existing is destroyed.
#pragma once

#include <cstdint>
#include <string>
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
};

}  // namespace magloc::bus
