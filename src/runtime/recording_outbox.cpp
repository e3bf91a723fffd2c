#include "magloc/runtime/recording_outbox.h"

#include <chrono>
#include <exception>
#include <stdexcept>
#include <utility>

#include "magloc/bus/channels.h"
#include "magloc/lcmt_coil_currents.hpp"
#include "magloc/lcmt_magnet_pose.hpp"
#include "magloc/lcmt_sensor_frame.hpp"

namespace magloc::runtime {

RecordingOutbox::RecordingOutbox(const std::string& path, LcmOutbox* bus, std::string what)
    : bus_(bus), what_(std::move(what)), log_(path, {}, what_) {
  thread_ = std::thread([this] { WriterLoop(); });
}

RecordingOutbox::~RecordingOutbox() { Join(); }

void RecordingOutbox::WriterLoop() {
  std::vector<Item> batch;
  std::unique_lock<std::mutex> lock(mutex_);
  for (;;) {
    // An idle run still reaches the disk once a second (the writer flushes itself while
    // events come).
    cv_.wait_for(lock, std::chrono::milliseconds(200), [&] { return closing_ || !queue_.empty(); });
    const bool closing = closing_;
    batch.swap(queue_);
    lock.unlock();
    try {
      for (const Item& it : batch) {
        log_.writer().WriteRaw(it.channel, it.utime, it.bytes.data(),
                               static_cast<int>(it.bytes.size()));
      }
      if (batch.empty()) log_.writer().Flush();
    } catch (const std::exception& e) {
      lock.lock();
      error_ = e.what();
      queue_.clear();
      return;
    }
    batch.clear();
    lock.lock();
    if (closing && queue_.empty()) return;
  }
}

void RecordingOutbox::Join() {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    closing_ = true;
  }
  cv_.notify_all();
  if (thread_.joinable()) thread_.join();
}

void RecordingOutbox::Stop() {
  Join();
  if (!error_.empty()) throw std::runtime_error(what_ + ": " + error_);
  try {
    log_.Finish();
  } catch (const std::exception& e) {
    throw std::runtime_error(what_ + ": " + e.what());
  }
}

std::int64_t RecordingOutbox::events() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return events_;
}

template <typename T>
void RecordingOutbox::Enqueue(const std::string& channel, std::int64_t utime, const T& msg) {
  Item item;
  item.channel = channel;
  item.utime = utime;
  item.bytes.resize(static_cast<std::size_t>(msg.getEncodedSize()));
  msg.encode(item.bytes.data(), 0, static_cast<int>(item.bytes.size()));
  {
    std::lock_guard<std::mutex> lock(mutex_);
    if (closing_ || !error_.empty()) return;
    queue_.push_back(std::move(item));
    ++events_;
  }
  cv_.notify_one();
}

void RecordingOutbox::Frame(const sensors::SensorFrame& f, const std::string& source) {
  if (bus_ != nullptr) bus_->Frame(f, source);
  magloc::lcmt_sensor_frame m;
  bus::FrameToLcm(f, f.utime_sample, source, 0, &m);
  Enqueue(bus::channels::kFrame, f.utime_sample, m);
}

void RecordingOutbox::Pose(const std::string& source, const localize::PoseEstimate& e) {
  if (bus_ != nullptr) bus_->Pose(source, e);
  magloc::lcmt_magnet_pose m;
  bus::EstimateToLcm(e, e.utime_sample, source, 0.0, &m);
  Enqueue(bus::channels::PoseChannel(source), e.utime_sample, m);
}

void RecordingOutbox::Commanded(const control::CoilVector& currents_A, std::int64_t utime,
                                bool feasible) {
  if (bus_ != nullptr) bus_->Commanded(currents_A, utime, feasible);
  magloc::lcmt_coil_currents m;
  bus::CurrentsToLcm(Eigen::VectorXd(currents_A), utime, feasible, &m);
  Enqueue(bus::channels::kCurrents, utime, m);
}

void RecordingOutbox::PublishStatus(const Status& s) {
  if (bus_ != nullptr) bus_->PublishStatus(s);
  magloc::lcmt_controller_status m;
  StatusToLcm(s, &m);
  Enqueue(bus::channels::kStatus, s.utime, m);
}

void RecordingOutbox::Truth(const MagnetPose& pose, std::int64_t utime) {
  if (bus_ != nullptr) bus_->Truth(pose, utime);
  magloc::lcmt_magnet_pose m;
  bus::PoseToLcm(pose, utime, utime, "truth", &m);
  Enqueue(bus::channels::kTruth, utime, m);
}

void RecordingOutbox::Measured(const control::CoilVector& currents_A, std::int64_t utime) {
  if (bus_ != nullptr) bus_->Measured(currents_A, utime);
  magloc::lcmt_coil_currents m;
  bus::CurrentsToLcm(Eigen::VectorXd(currents_A), utime, true, &m);
  Enqueue(bus::channels::kCurrentsMeasured, utime, m);
}

}  // namespace magloc::runtime
