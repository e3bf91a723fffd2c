#include "magloc/bus/live_log.h"

#include <cerrno>
#include <chrono>
#include <cstdio>
#include <exception>
#include <utility>

#include <fmt/format.h>
#include <lcm/lcm-cpp.hpp>

#include "magloc/lcmt_sensor_frame.hpp"

namespace magloc::bus {

LiveLog::LiveLog(const std::string& path, const std::vector<std::string>& inputs, std::string what)
    : out_(path, inputs, what), writer_(out_.temp_path()), what_(std::move(what)) {}

void LiveLog::Finish() {
  if (finished_) return;
  writer_.Close();
  out_.Commit();
  finished_ = true;
}

LiveLog::~LiveLog() {
  if (finished_) return;
  // The run ended early. Keep what was recorded beside the target, never over it.
  try {
    writer_.Close();
  } catch (const std::exception& e) {
    fmt::print(stderr, "{} {}: {}\n", what_, out_.path(), e.what());
  }
  if (out_.temp_path() == out_.path()) return;  // written in place (/dev/null, a FIFO)
  const std::string partial = PartialPath(out_.path());
  if (writer_.events_written() > 0 && std::rename(out_.temp_path().c_str(), partial.c_str()) == 0) {
    fmt::print(stderr, "{} {}: the run ended early; the {} event(s) recorded so far are in {}\n",
               what_, out_.path(), writer_.events_written(), partial);
  }
  // Otherwise ~AtomicOutput removes the (empty) temporary; the target is untouched.
}

/// The LCM instance of a BusRecorder and its one subscription (MAGLOC_.*), writing raw events.
class LcmReceiver {
 public:
  LcmReceiver(const std::string& url, std::atomic<std::int64_t>* events)
      : lcm_(url), events_(events) {}
  bool good() { return lcm_.good(); }
  void Start(LogWriter* writer) {
    writer_ = writer;
    lcm_.subscribe("MAGLOC_.*", &LcmReceiver::On, this);
  }
  int Handle(int timeout_ms) { return lcm_.handleTimeout(timeout_ms); }

 private:
  void On(const lcm::ReceiveBuffer* rbuf, const std::string& channel) {
    writer_->WriteRaw(channel, rbuf->recv_utime, rbuf->data, static_cast<int>(rbuf->data_size));
    ++*events_;
  }
  lcm::LCM lcm_;
  std::atomic<std::int64_t>* events_;
  LogWriter* writer_ = nullptr;
};

BusRecorder::BusRecorder(const std::string& url, const std::string& path,
                         const std::vector<std::string>& inputs, std::string what)
    : receiver_(std::make_unique<LcmReceiver>(url, &events_)), what_(std::move(what)) {
  if (!receiver_->good()) throw std::runtime_error(what_ + ": cannot open the LCM provider " + url);
  log_ = std::make_unique<LiveLog>(path, inputs, what_);
  receiver_->Start(&log_->writer());
  thread_ = std::thread([this] { Run(); });
}

BusRecorder::~BusRecorder() { Join(); }

void BusRecorder::Run() {
  try {
    // The writer flushes itself every second while events come; an idle bus flushes here.
    // (A flush per event costs a write(2) each: at the 8 kHz of the measured currents the
    // socket overflowed and a quarter of the events were lost.)
    while (!stop_) {
      const int n = receiver_->Handle(100);
      if (n == 0) log_->writer().Flush();
      // A signal interrupts the wait (EINTR): the stop, not a receive failure.
      if (n < 0 && errno != EINTR) {
        error_ = "LCM receive failed";
        return;
      }
    }
    while (receiver_->Handle(0) > 0) {
    }
    log_->writer().Close();
  } catch (const std::exception& e) {
    error_ = e.what();
  }
}

void BusRecorder::Join() {
  stop_ = true;
  if (thread_.joinable()) thread_.join();
}

void BusRecorder::Stop() {
  Join();
  if (!error_.empty()) throw std::runtime_error(what_ + ": " + error_);
  try {
    log_->Finish();
  } catch (const std::exception& e) {
    throw std::runtime_error(what_ + ": " + e.what());
  }
}

ArrayRecording RecordArray(sensors::SensorArray* array, const std::string& source,
                           double duration_s, const std::atomic<bool>& stop, LogWriter* writer,
                           const std::function<void(double elapsed_s)>& progress) {
  ArrayRecording out;
  lcmt_sensor_frame msg;
  sensors::SensorFrame frame;
  const auto t0 = std::chrono::steady_clock::now();
  for (;;) {
    const double elapsed =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    if (elapsed >= duration_s || stop.load()) break;
    if (progress) progress(elapsed);
    const sensors::ReadStatus st = array->Read(&frame, 0.1);
    if (st == sensors::ReadStatus::kOk) {
      const auto utime = std::chrono::duration_cast<std::chrono::microseconds>(
                             std::chrono::system_clock::now().time_since_epoch())
                             .count();
      FrameToLcm(frame, utime, source, static_cast<std::int32_t>(out.faults), &msg);
      writer->Write(kChannelFrameRaw, utime, msg);
      ++out.frames;
    } else if (st == sensors::ReadStatus::kFault) {
      ++out.faults;
    }
  }
  return out;
}

}  // namespace magloc::bus
