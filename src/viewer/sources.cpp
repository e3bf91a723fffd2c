#include "magloc/viewer/sources.h"

#include <algorithm>
#include <chrono>
#include <cstring>
#include <limits>
#include <string>

#include <lcm/lcm-cpp.hpp>

#include "magloc/bus/recording.h"

namespace magloc::viewer {

std::int64_t WallClockMicros() {
  return std::chrono::duration_cast<std::chrono::microseconds>(
             std::chrono::system_clock::now().time_since_epoch())
      .count();
}

// ---------------------------------------------------------------------------------- replay --

LogReplay::LogReplay(const std::string& path) : path_(path) {
  {
    std::unique_ptr<bus::LogReader> scan;
    try {
      scan = std::make_unique<bus::LogReader>(path);
    } catch (const std::runtime_error& e) {
      throw SourceError(std::string("cannot open log: ") + e.what());
    }
    bool first = true;
    bus::LogEventView e;
    while (scan->Next(&e)) {
      if (first) {
        first_utime_ = e.utime;
        first = false;
      }
      last_utime_ = std::max(last_utime_, e.utime);
      ++event_count_;
    }
    if (event_count_ == 0) throw SourceError("log '" + path + "' holds no readable events");
  }
  Rewind();
}

LogReplay::~LogReplay() = default;

double LogReplay::duration_s() const { return bus::SecondsBetween(first_utime_, last_utime_); }

void LogReplay::Rewind() {
  try {
    log_ = std::make_unique<bus::LogReader>(path_);
  } catch (const std::runtime_error& e) {
    throw SourceError(std::string("cannot reopen log: ") + e.what());
  }
  state_ = ViewerState();
  state_.source_label = "replay " + path_;
  have_pending_ = false;
  at_end_ = false;
  time_s_ = 0.0;
  ReadPending();
}

bool LogReplay::ReadPending() {
  if (have_pending_) return true;
  if (at_end_) return false;
  bus::LogEventView e;
  if (!log_->Next(&e)) {  // end of log, or a truncated/corrupt tail: stop there
    at_end_ = true;
    return false;
  }
  pending_channel_ = e.channel;
  const auto* bytes = static_cast<const std::uint8_t*>(e.data);
  pending_data_.assign(bytes, bytes + std::max(0, e.size));
  pending_utime_ = e.utime;
  have_pending_ = true;
  return true;
}

void LogReplay::SeekTo(double t_s) {
  t_s = std::max(0.0, std::min(t_s, duration_s()));
  if (t_s < time_s_) Rewind();
  // Saturating: the log's times are data, first + offset may not fit.
  const auto offset_us = static_cast<std::int64_t>(std::min(t_s * 1e6 + 0.5, 9.0e18));
  std::int64_t target = 0;
  if (__builtin_add_overflow(first_utime_, offset_us, &target)) {
    target = std::numeric_limits<std::int64_t>::max();
  }
  while (ReadPending() && pending_utime_ <= target) {
    ApplyMessage(&state_, pending_channel_, pending_data_.data(),
                 static_cast<int>(pending_data_.size()), pending_utime_);
    have_pending_ = false;
  }
  time_s_ = t_s;
}

bool LogReplay::Step() {
  while (ReadPending()) {
    const bool frame = pending_channel_ == kChannelFrame || pending_channel_ == kChannelFrameRaw;
    ApplyMessage(&state_, pending_channel_, pending_data_.data(),
                 static_cast<int>(pending_data_.size()), pending_utime_);
    time_s_ = bus::SecondsBetween(first_utime_, pending_utime_);
    have_pending_ = false;
    if (frame || !state_.frame.have) return true;
  }
  return false;
}

// ------------------------------------------------------------------------------------ live --

class LiveHandler {
 public:
  explicit LiveHandler(SharedState* shared) : shared_(shared) {}
  void OnMessage(const lcm::ReceiveBuffer* rbuf, const std::string& channel) {
    shared_->Apply(channel, rbuf->data, static_cast<int>(rbuf->data_size), WallClockMicros());
  }

 private:
  SharedState* shared_;
};

LiveReceiver::LiveReceiver(const std::string& url) : url_(url) {
  lcm_ = std::make_unique<lcm::LCM>(url);
  if (!lcm_->good()) throw SourceError("cannot open LCM provider '" + url + "'");
  shared_.SetSourceLabel("live " + url);
  // Subscribe before the thread starts, so nothing published after construction is missed.
  handler_ = std::make_unique<LiveHandler>(&shared_);
  // Small queues: a message waiting behind a newer one of its kind is worthless to a viewer.
  struct Sub {
    std::string channel;  ///< A channel, or a regular expression of channels.
    int capacity;
  };
  const Sub subs[] = {
      {kChannelFrame, 2}, {kChannelFrameRaw, 2}, {std::string(kChannelPosePrefix) + ".*", 16},
      {kChannelTruth, 2}, {kChannelCurrents, 2}, {kChannelStatus, 2}};
  for (const Sub& s : subs) {
    lcm::Subscription* sub = lcm_->subscribe(s.channel, &LiveHandler::OnMessage, handler_.get());
    if (sub != nullptr) sub->setQueueCapacity(s.capacity);
  }
  thread_ = std::thread([this] { Run(); });
}

LiveReceiver::~LiveReceiver() {
  stop_ = true;
  if (thread_.joinable()) thread_.join();
}

void LiveReceiver::Run() {
  while (!stop_) {
    if (lcm_->handleTimeout(50) < 0) break;
  }
}

}  // namespace magloc::viewer
