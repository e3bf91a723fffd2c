// Where the viewer's messages come from: a log file in replay, or a live LCM bus.
//
// LogReplay reads an LCM log (lcm-logger format, bus::LogReader) forward to any time and
// rebuilds the state there (seeking back re-reads from the start, so the state is exactly what a
// live viewer would have shown). LiveReceiver runs lcm::LCM::handleTimeout in its own thread and
// overwrites a SharedState: the bus side keeps only the latest message of each kind, with small
// LCM queue capacities so a slow viewer drops messages rather than queueing them.
#pragma once

#include <atomic>
#include <cstdint>
#include <memory>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

#include "magloc/viewer/viewer_state.h"

namespace lcm {
class LCM;
}  // namespace lcm
namespace magloc::bus {
class LogReader;
}  // namespace magloc::bus

namespace magloc::viewer {

/// Thrown when a log cannot be opened or holds no events.
class SourceError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

class LogReplay {
 public:
  /// Opens `path` and scans it once for its time span. @throws SourceError.
  explicit LogReplay(const std::string& path);
  ~LogReplay();
  LogReplay(const LogReplay&) = delete;
  LogReplay& operator=(const LogReplay&) = delete;

  /// Length of the log in seconds (last event time - first event time).
  double duration_s() const;
  std::int64_t event_count() const { return event_count_; }
  /// Log time of the state in `state()`: seconds since the first event.
  double time_s() const { return time_s_; }
  const ViewerState& state() const { return state_; }
  const std::string& path() const { return path_; }

  /// Brings the state to log time t_s (clamped to [0, duration]): forward by reading on,
  /// backward by re-reading from the start.
  void SeekTo(double t_s);
  /// Applies events up to and including the next sensor frame (or the next event when the log
  /// has no frames). Returns false at the end of the log.
  bool Step();
  bool AtEnd() const { return at_end_ && !have_pending_; }

 private:
  void Rewind();
  bool ReadPending();

  std::string path_;
  std::unique_ptr<bus::LogReader> log_;
  std::int64_t first_utime_ = 0;
  std::int64_t last_utime_ = 0;
  std::int64_t event_count_ = 0;
  double time_s_ = 0.0;
  ViewerState state_;
  // The next unread event, read ahead so we know its time.
  bool have_pending_ = false;
  bool at_end_ = false;
  std::string pending_channel_;
  std::vector<std::uint8_t> pending_data_;
  std::int64_t pending_utime_ = 0;
};

class LiveHandler;

class LiveReceiver {
 public:
  /// Connects to `url` (e.g. udpm://239.255.76.67:7667?ttl=0) and starts the receiving thread.
  /// @throws SourceError if the LCM provider cannot be created.
  explicit LiveReceiver(const std::string& url);
  ~LiveReceiver();
  LiveReceiver(const LiveReceiver&) = delete;
  LiveReceiver& operator=(const LiveReceiver&) = delete;

  ViewerState Snapshot() const { return shared_.Snapshot(); }
  const std::string& url() const { return url_; }

 private:
  void Run();

  std::string url_;
  std::unique_ptr<lcm::LCM> lcm_;
  SharedState shared_;
  std::unique_ptr<LiveHandler> handler_;
  std::atomic<bool> stop_{false};
  std::thread thread_;
};

/// Microseconds on the wall clock (for live receive times).
std::int64_t WallClockMicros();

}  // namespace magloc::viewer
