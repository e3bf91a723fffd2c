#include "magloc/viewer/sources.h"

#include <chrono>
#include <cstring>

#include <lcm/lcm-cpp.hpp>

namespace magloc::viewer {

std::int64_t WallClockMicros() {
  return std::chrono::duration_cast<std::chrono::microseconds>(
             std::chrono::system_clock::now().time_since_epoch())
      .count();
}

// ---------------------------------------------------------------------------------- replay --

LogReplay::LogReplay(const std::string& path) : path_(path) {
  {
    lcm::LogFile scan(path, "r");
    if (!scan.good()) throw SourceError("cannot open log '" + path + "'");
    bool first = true;
    for (const lcm::LogEvent* e = scan.readNextEvent(); e != nullptr; e = scan.readNextEvent()) {
      if (first) {
        first_utime_ = e->timestamp;
        first = false;
      }
      last_utime_ = std::max(last_utime_, e->timestamp);
      ++event_count_;
    }
    if (event_count_ == 0) throw SourceError("log '" + path + "' holds no readable events");
  }
  Rewind();
}

LogReplay::~LogReplay() = default;

void LogReplay::Rewind() {
  log_ = std::make_unique<lcm::LogFile>(path_, "r");
  if (!log_->good()) throw SourceError("cannot reopen log '" + path_ + "'");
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
  const lcm::LogEvent* e = log_->readNextEvent();
  if (e == nullptr) {  // end of log, or a truncated/corrupt tail: stop there
    at_end_ = true;
    return false;
  }
  pending_channel_ = e->channel;
  const auto* bytes = static_cast<const std::uint8_t*>(e->data);
  pending_data_.assign(bytes, bytes + std::max(0, e->datalen));
  pending_utime_ = e->timestamp;
  have_pending_ = true;
  return true;
}

void LogReplay::SeekTo(double t_s) {
  t_s = std::max(0.0, std::min(t_s, duration_s()));
  if (t_s < time_s_) Rewind();
  const std::int64_t target = first_utime_ + static_cast<std::int64_t>(t_s * 1e6 + 0.5);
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
    time_s_ = 1e-6 * static_cast<double>(pending_utime_ - first_utime_);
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
    const char* channel;
    int capacity;
  };
  const Sub subs[] = {{"MAGLOC_FRAME", 2},  {"MAGLOC_FRAME_RAW", 2}, {"MAGLOC_POSE_.*", 16},
                      {"MAGLOC_TRUTH", 2},  {"MAGLOC_CURRENTS", 2},  {"MAGLOC_STATUS", 2}};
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
