#include "magloc/runtime/lcm_devices.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <thread>

#include "magloc/bus/recording.h"
#include "magloc/lcmt_coil_currents.hpp"
#include "magloc/lcmt_controller_status.hpp"
#include "magloc/lcmt_magnet_pose.hpp"
#include "magloc/lcmt_sensor_frame.hpp"

namespace magloc::runtime {

// ---- LcmCoilDriver ---------------------------------------------------------------------------

LcmCoilDriver::LcmCoilDriver(const std::string& url, const Rig& rig, std::string channel)
    : bus_(url), channel_(std::move(channel)) {
  limits_.resize(rig.num_coils());
  for (int i = 0; i < rig.num_coils(); ++i) {
    limits_[i] = rig.coils[static_cast<std::size_t>(i)].current_limit_A;
  }
  work_.setZero(rig.num_coils());
}

void LcmCoilDriver::Command(const control::CoilVector& currents_A, std::int64_t utime) {
  work_ = currents_A;
  if (work_.size() != limits_.size()) work_.setZero(limits_.size());
  control::SanitizeCurrents(limits_, &work_, &faults_);
  magloc::lcmt_coil_currents msg;
  bus::CurrentsToLcm(Eigen::VectorXd(work_), utime, feasible_, &msg);
  bus_.Publish(channel_, msg);
  ++published_;
}

// ---- LcmTracker ------------------------------------------------------------------------------

LcmTracker::LcmTracker(const std::string& url, std::string channel)
    : bus_(url), channel_(std::move(channel)) {
  bus_.Subscribe<magloc::lcmt_magnet_pose>(channel_, [this](const magloc::lcmt_magnet_pose& m) {
    localize::PoseEstimate e = bus::EstimateFromLcm(m);
    if (!has_ || e.utime_sample >= latest_.utime_sample) latest_ = std::move(e);
    has_ = true;
    ++received_;
  });
}

bool LcmTracker::Read(localize::PoseEstimate* out, double timeout_s) {
  const auto deadline =
      std::chrono::steady_clock::now() + std::chrono::duration<double>(timeout_s);
  bus_.Handle(0.0);
  while (!has_) {
    const double left =
        std::chrono::duration<double>(deadline - std::chrono::steady_clock::now()).count();
    if (left <= 0.0) return false;
    bus_.Handle(left);
  }
  *out = latest_;
  has_ = false;
  return true;
}

// ---- LcmCurrentMonitor -----------------------------------------------------------------------

LcmCurrentMonitor::LcmCurrentMonitor(const std::string& url, int num_coils, double history_s,
                                     const std::string& channel, double max_wait_s,
                                     double max_rate_hz)
    : bus_(url),
      num_coils_(num_coils),
      max_wait_us_(std::llround(max_wait_s * 1e6)),
      history_(num_coils, std::max(16, static_cast<int>(std::lround(history_s * max_rate_hz)))) {
  bus_.Subscribe<magloc::lcmt_coil_currents>(channel, [this](const magloc::lcmt_coil_currents& m) {
    const Eigen::VectorXd c = bus::CurrentsFromLcm(m);
    if (c.size() != num_coils_ || !c.allFinite() || c.cwiseAbs().maxCoeff() > max_abs_A_) {
      ++rejected_;
      return;
    }
    if (history_.Push(m.utime, c)) ++received_;  // an out-of-order sample is ignored
  });
}

void LcmCurrentMonitor::PumpLocked() { bus_.Handle(0.0); }

bool LcmCurrentMonitor::Currents(std::int64_t from_utime, std::int64_t to_utime,
                                 Eigen::VectorXd* currents_A) {
  std::unique_lock<std::mutex> lock(mutex_);
  PumpLocked();
  if (history_.empty()) return false;
  constexpr std::int64_t kSilentUs = 50000;
  // Only a real window waits: an instant (a frame stamped when it arrived, the controller's
  // look at the currents now) takes the newest. The lock is released while waiting, so the
  // controller's calls never wait for a localizer's.
  if (to_utime > from_utime && to_utime > history_.newest_utime() &&
      history_.newest_utime() > to_utime - kSilentUs && max_wait_us_ > 0) {
    ++waits_.waits;
    const auto t0 = std::chrono::steady_clock::now();
    const auto limit = t0 + std::chrono::microseconds(max_wait_us_);
    while (to_utime > history_.newest_utime() && std::chrono::steady_clock::now() < limit) {
      lock.unlock();
      std::this_thread::sleep_for(std::chrono::microseconds(50));
      lock.lock();
      PumpLocked();
    }
    waits_.waited_s += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    if (to_utime > history_.newest_utime()) ++waits_.uncovered;
  }
  if (currents_A->size() != num_coils_) currents_A->resize(num_coils_);
  return history_.Average(from_utime, std::max(from_utime, to_utime), currents_A);
}

long LcmCurrentMonitor::received() const { return received_; }

long LcmCurrentMonitor::rejected() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return rejected_;
}

void LcmCurrentMonitor::set_max_abs_A(double max_abs_A) {
  std::lock_guard<std::mutex> lock(mutex_);
  max_abs_A_ = max_abs_A;
}

std::int64_t LcmCurrentMonitor::newest_utime() {
  std::lock_guard<std::mutex> lock(mutex_);
  PumpLocked();
  return history_.empty() ? INT64_MIN : history_.newest_utime();
}

LcmCurrentMonitor::WaitCounters LcmCurrentMonitor::wait_counters() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return waits_;
}

// ---- LcmTruthSource --------------------------------------------------------------------------

LcmTruthSource::LcmTruthSource(const std::string& url, double history_s)
    : bus_(url), history_us_(std::llround(history_s * 1e6)) {
  bus_.Subscribe<magloc::lcmt_magnet_pose>(bus::channels::kTruth,
                                           [this](const magloc::lcmt_magnet_pose& m) {
    const localize::PoseEstimate e = bus::EstimateFromLcm(m);
    if (!history_.empty() && e.utime_sample < history_.back().first) return;
    history_.emplace_back(e.utime_sample, e.pose);
    while (!history_.empty() && history_.back().first - history_.front().first > history_us_) {
      history_.pop_front();
    }
    ++received_;
  });
}

void LcmTruthSource::PumpLocked() { bus_.Handle(0.0); }

bool LcmTruthSource::TruthAt(std::int64_t utime, MagnetPose* pose) {
  std::lock_guard<std::mutex> lock(mutex_);
  PumpLocked();
  if (history_.empty()) return false;
  // Nearest sample in time.
  const auto* best = &history_.back();
  for (auto it = history_.rbegin(); it != history_.rend(); ++it) {
    if (std::llabs(it->first - utime) < std::llabs(best->first - utime)) best = &*it;
    if (it->first < utime) break;
  }
  *pose = best->second;
  return true;
}

long LcmTruthSource::received() {
  std::lock_guard<std::mutex> lock(mutex_);
  PumpLocked();
  return received_;
}

// ---- LcmOutbox -------------------------------------------------------------------------------

namespace {
constexpr std::size_t kMaxQueue = 4096;
}

LcmOutbox::LcmOutbox(const std::string& url, int realtime_priority) : bus_(url) {
  thread_ = std::thread([this, realtime_priority] {
    if (realtime_priority > 0) SetThreadFifo(realtime_priority, nullptr);
    std::unique_lock<std::mutex> lock(mutex_);
    for (;;) {
      cv_.wait(lock, [&] { return closed_ || !queue_.empty(); });
      while (!queue_.empty()) {
        Item item = std::move(queue_.front());
        queue_.pop_front();
        lock.unlock();
        bus_.raw().publish(item.channel, item.bytes.data(), static_cast<unsigned>(item.bytes.size()));
        lock.lock();
      }
      if (closed_) return;
    }
  });
}

LcmOutbox::~LcmOutbox() { Close(); }

void LcmOutbox::Close() {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    closed_ = true;
  }
  cv_.notify_all();
  if (thread_.joinable()) thread_.join();
}

long LcmOutbox::dropped() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return dropped_ + contended_.load();
}

template <typename T>
void LcmOutbox::Enqueue(const std::string& channel, const T& msg) {
  Item item;
  item.channel = channel;
  item.bytes.resize(static_cast<std::size_t>(msg.getEncodedSize()));
  msg.encode(item.bytes.data(), 0, static_cast<int>(item.bytes.size()));
  {
    // Never block a stage: the publisher thread may hold the lock while preempted by the
    // stages (no priority inheritance), so a contended enqueue drops the message instead.
    std::unique_lock<std::mutex> lock(mutex_, std::try_to_lock);
    if (!lock.owns_lock()) {
      ++contended_;
      return;
    }
    if (closed_) return;
    if (queue_.size() >= kMaxQueue) {
      queue_.pop_front();
      ++dropped_;
    }
    queue_.push_back(std::move(item));
  }
  cv_.notify_one();
}

void LcmOutbox::Frame(const sensors::SensorFrame& calibrated, const std::string& source) {
  magloc::lcmt_sensor_frame m;
  bus::FrameToLcm(calibrated, calibrated.utime_sample, source, 0, &m);
  Enqueue(bus::channels::kFrame, m);
}

void LcmOutbox::Pose(const std::string& source, const localize::PoseEstimate& e) {
  magloc::lcmt_magnet_pose m;
  bus::EstimateToLcm(e, e.utime_sample, source, 0.0, &m);
  Enqueue(bus::channels::PoseChannel(source), m);
}

void LcmOutbox::Commanded(const control::CoilVector& currents_A, std::int64_t utime,
                          bool feasible) {
  magloc::lcmt_coil_currents m;
  bus::CurrentsToLcm(Eigen::VectorXd(currents_A), utime, feasible, &m);
  Enqueue(bus::channels::kCurrents, m);
}

void LcmOutbox::Truth(const MagnetPose& pose, std::int64_t utime) {
  magloc::lcmt_magnet_pose m;
  bus::PoseToLcm(pose, utime, utime, "truth", &m);
  Enqueue(bus::channels::kTruth, m);
}

void LcmOutbox::Measured(const control::CoilVector& currents_A, std::int64_t utime) {
  magloc::lcmt_coil_currents m;
  bus::CurrentsToLcm(Eigen::VectorXd(currents_A), utime, true, &m);
  Enqueue(bus::channels::kCurrentsMeasured, m);
}

void StatusToLcm(const Outbox::Status& s, magloc::lcmt_controller_status* out) {
  magloc::lcmt_controller_status& m = *out;
  m.utime = s.utime;
  m.state = s.state;
  m.message = s.message;
  m.localizer = s.localizer;
  for (int i = 0; i < 3; ++i) {
    m.setpoint_m[i] = s.setpoint.position_m[i];
    m.setpoint_direction[i] = s.setpoint.direction[i];
  }
  m.tracking_error_m = s.tracking_error_m;
  m.wrench_residual = s.residual;
  m.watchdog_trips = s.watchdog_trips;
  m.cycle_time_s = s.cycle_time_s;
  m.control_rate_hz = s.deadlines.measured_rate_hz;
  m.late_cycles = s.deadlines.late_cycles;
  m.skipped_cycles = s.deadlines.skipped_cycles;
  m.worst_lateness_s = s.deadlines.worst_lateness_s;
  m.late_threshold_s = s.deadlines.late_threshold_s;
}

void LcmOutbox::PublishStatus(const Status& s) {
  magloc::lcmt_controller_status m;
  StatusToLcm(s, &m);
  Enqueue(bus::channels::kStatus, m);
}

}  // namespace magloc::runtime
