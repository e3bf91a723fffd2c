// Replay devices (see replay_devices.h).
#include "magloc/runtime/replay_devices.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "magloc/bus/channels.h"
#include "magloc/lcmt_coil_currents.hpp"
#include "magloc/lcmt_magnet_pose.hpp"

namespace magloc::runtime {

namespace {

bool Finite(const MagnetPose& p) { return p.position_m.allFinite() && p.direction.allFinite(); }

template <typename T, typename Time>
void SortByTime(std::vector<T>* v, Time time) {
  std::stable_sort(v->begin(), v->end(), [&](const T& a, const T& b) { return time(a) < time(b); });
}

}  // namespace

std::vector<StampedPose> ReplayStreams::Reference(std::string* channel) const {
  if (!truth.empty()) {
    *channel = bus::channels::kTruth;
    return truth;
  }
  if (!optotrak.empty()) {
    *channel = bus::channels::PoseChannel("optotrak");
    std::vector<StampedPose> out;
    out.reserve(optotrak.size());
    for (const auto& e : optotrak) out.push_back({e.utime_sample, e.pose});
    return out;
  }
  if (!velmex.empty()) {
    *channel = bus::channels::PoseChannel("velmex");
    return velmex;
  }
  channel->clear();
  return {};
}

void ReplayStreamsReader::Add(const bus::LogEventView& ev, bus::LogReader* reader) {
  const bool measured = ev.channel == bus::channels::kCurrentsMeasured;
  const bool commanded = ev.channel == bus::channels::kCurrents;
  const bool optotrak = ev.channel == bus::channels::PoseChannel("optotrak");
  const bool velmex = ev.channel == bus::channels::PoseChannel("velmex");
  if (measured || commanded) {
    if (!bus::DecodeEvent(ev, &cmsg_)) {
      if (measured && reader != nullptr) reader->CountDecodeFailure();
      return;
    }
    StampedCurrents c{cmsg_.utime, bus::CurrentsFromLcm(cmsg_)};
    if (!c.currents_A.allFinite()) {
      ++s_.non_finite;
      return;
    }
    (measured ? s_.measured : s_.commanded).push_back(std::move(c));
  } else if (ev.channel == bus::channels::kTruth || optotrak || velmex) {
    if (!bus::DecodeEvent(ev, &pmsg_)) return;  // counted by LoadRecording
    const localize::PoseEstimate e = bus::EstimateFromLcm(pmsg_);
    if (!Finite(e.pose)) {
      ++s_.non_finite;
      return;
    }
    if (optotrak) {
      s_.optotrak.push_back(e);
    } else {
      (velmex ? s_.velmex : s_.truth).push_back({e.utime_sample, e.pose});
    }
  }
}

ReplayStreams ReplayStreamsReader::Finish(const bus::LogReadReport& report) {
  ReplayStreams s = std::move(s_);
  s_ = ReplayStreams();
  s.report = report;
  const auto by_utime = [](const auto& x) { return x.utime; };
  SortByTime(&s.measured, by_utime);
  SortByTime(&s.commanded, by_utime);
  SortByTime(&s.truth, by_utime);
  SortByTime(&s.velmex, by_utime);
  SortByTime(&s.optotrak, [](const localize::PoseEstimate& e) { return e.utime_sample; });
  return s;
}

ReplayStreams ReadReplayStreams(bus::LogReader* reader) {
  ReplayStreamsReader r;
  bus::LogEventView ev;
  while (reader->Next(&ev)) r.Add(ev, reader);
  return r.Finish(reader->report());
}

// ---- ReplayEnvironment -------------------------------------------------------------------------

ReplayEnvironment::ReplayEnvironment(std::vector<std::int64_t> event_utimes)
    : events_(std::move(event_utimes)) {
  if (events_.empty()) throw std::invalid_argument("replay: no events to replay");
  std::sort(events_.begin(), events_.end());
  now_ = events_.front();
}

void ReplayEnvironment::Integrate() {
  if (next_ < events_.size()) {
    now_ = events_[next_++];
  } else if (now_ <= events_.back()) {
    now_ = events_.back() + 1000000;  // past the end
  }
}

void ReplayEnvironment::Resync(std::int64_t utime) {
  if (utime <= now_) return;
  now_ = utime;
  while (next_ < events_.size() && events_[next_] < utime) ++next_;
}

double ReplayEnvironment::span_s() const {
  return bus::SecondsBetween(events_.front(), events_.back());
}

// ---- ReplaySensorArray -------------------------------------------------------------------------

ReplaySensorArray::ReplaySensorArray(std::vector<sensors::SensorFrame> frames,
                                     std::int64_t window_us, devices::Clock* clock,
                                     std::string description)
    : frames_(std::move(frames)), clock_(clock), description_(std::move(description)) {
  if (clock_ == nullptr) throw std::invalid_argument("replay sensor array: no clock");
  for (sensors::SensorFrame& f : frames_) {
    if (f.window_us <= 0) f.window_us = std::max<std::int64_t>(0, window_us);
  }
}

int ReplaySensorArray::num_sensors() const {
  return frames_.empty() ? 0 : frames_.front().num_sensors;
}

std::int64_t ReplaySensorArray::ReadyUtime(std::size_t k) const {
  const sensors::SensorFrame& f = frames_[k];
  // The window's end as the runtime computes it: utime_sample - w / 2 + w.
  return f.utime_sample - f.window_us / 2 + f.window_us;
}

sensors::ReadStatus ReplaySensorArray::Read(sensors::SensorFrame* frame, double /*timeout_s*/) {
  if (next_ >= frames_.size()) return sensors::ReadStatus::kEnd;
  if (ReadyUtime(next_) > clock_->NowMicros()) return sensors::ReadStatus::kTimeout;
  *frame = frames_[next_++];
  return sensors::ReadStatus::kOk;
}

std::vector<std::int64_t> ReplayEvents(const ReplaySensorArray& array,
                                       const ReplayTracker* tracker) {
  std::vector<std::int64_t> events;
  events.reserve(array.size() + 1 + (tracker != nullptr ? tracker->poses().size() : 0));
  for (std::size_t k = 0; k < array.size(); ++k) {
    const sensors::SensorFrame& f = array.frames()[k];
    if (k == 0 || f.utime_sample - f.window_us / 2 < events.front()) {
      events.insert(events.begin(), f.utime_sample - f.window_us / 2);
    }
    events.push_back(array.ReadyUtime(k));
  }
  if (tracker != nullptr) {
    for (const auto& e : tracker->poses()) events.push_back(e.utime_sample);
  }
  return events;
}

// ---- ReplayCurrentMonitor ----------------------------------------------------------------------

ReplayCurrentMonitor::ReplayCurrentMonitor(const std::vector<StampedCurrents>& samples, Model model)
    : model_(model) {
  if (samples.empty()) throw std::invalid_argument("replay current monitor: no currents");
  const Eigen::Index n = samples.front().currents_A.size();
  for (const StampedCurrents& s : samples) {
    if (s.currents_A.size() != n || n == 0) {
      throw std::invalid_argument("replay current monitor: messages of different sizes");
    }
    if (!t_.empty() && s.utime == t_.back()) {
      i_.back() = s.currents_A;
    } else {
      t_.push_back(s.utime);
      i_.push_back(s.currents_A);
    }
  }
  if (model_ == Model::kLinear) {
    // The same history (and arithmetic) the live monitors keep, holding the whole log.
    linear_ = std::make_unique<sensors::CurrentHistory>(
        static_cast<int>(n), std::max<int>(2, static_cast<int>(t_.size())));
    for (std::size_t k = 0; k < t_.size(); ++k) linear_->Push(t_[k], i_[k]);
  }
}

bool ReplayCurrentMonitor::Currents(std::int64_t from_utime, std::int64_t to_utime,
                                    Eigen::VectorXd* currents_A) {
  const Eigen::Index n = i_.front().size();
  currents_A->resize(n);
  if (model_ == Model::kLinear) {
    return to_utime <= from_utime ? linear_->At(to_utime, currents_A)
                                  : linear_->Average(from_utime, to_utime, currents_A);
  }
  // Hold: the command in force at t is the newest published at or before t (0 A before any).
  const auto in_force = [&](std::int64_t t) -> std::size_t {  // index + 1; 0 = none
    return static_cast<std::size_t>(std::upper_bound(t_.begin(), t_.end(), t) - t_.begin());
  };
  if (to_utime <= from_utime) {
    const std::size_t k = in_force(to_utime);
    if (k == 0) {
      currents_A->setZero();
    } else {
      *currents_A = i_[k - 1];
    }
    return true;
  }
  currents_A->setZero();
  std::size_t k = in_force(from_utime);
  std::int64_t a = from_utime;
  while (a < to_utime) {
    const std::int64_t b = k < t_.size() ? std::min(t_[k], to_utime) : to_utime;
    if (k > 0 && b > a) *currents_A += static_cast<double>(b - a) * i_[k - 1];
    a = b;
    ++k;
  }
  *currents_A /= static_cast<double>(to_utime - from_utime);
  return true;
}

// ---- ReplayTracker -----------------------------------------------------------------------------

ReplayTracker::ReplayTracker(std::vector<localize::PoseEstimate> poses, devices::Clock* clock)
    : poses_(std::move(poses)), clock_(clock) {
  if (clock_ == nullptr) throw std::invalid_argument("replay tracker: no clock");
  SortByTime(&poses_, [](const localize::PoseEstimate& e) { return e.utime_sample; });
}

bool ReplayTracker::Read(localize::PoseEstimate* out, double /*timeout_s*/) {
  if (next_ >= poses_.size() || poses_[next_].utime_sample > clock_->NowMicros()) return false;
  *out = poses_[next_++];
  return true;
}

// ---- ReplayPoses -------------------------------------------------------------------------------

ReplayPoses::ReplayPoses(std::vector<StampedPose> poses) : poses_(std::move(poses)) {
  SortByTime(&poses_, [](const StampedPose& p) { return p.utime; });
}

const StampedPose* ReplayPoses::At(std::int64_t utime) const {
  auto it = std::upper_bound(poses_.begin(), poses_.end(), utime,
                             [](std::int64_t t, const StampedPose& p) { return t < p.utime; });
  return it == poses_.begin() ? nullptr : &*std::prev(it);
}

bool ReplayPoses::TruthAt(std::int64_t utime, MagnetPose* pose) {
  const StampedPose* p = At(utime);
  if (p == nullptr) return false;
  *pose = p->pose;
  return true;
}

bool ReplayPoses::DirectionAt(std::int64_t utime, Eigen::Vector3d* direction) {
  const StampedPose* p = At(utime);
  if (p == nullptr || !(p->pose.direction.norm() > 0.0)) return false;
  *direction = p->pose.direction;
  return true;
}

// ---- ReplaySession -----------------------------------------------------------------------------

ReplaySession::ReplaySession(const ReplayStreams& streams, int num_coils)
    : reference_(streams.Reference(&reference_channel_)), optotrak_(streams.optotrak) {
  if (!streams.measured.empty()) {
    currents_ = std::make_unique<ReplayCurrentMonitor>(streams.measured,
                                                       ReplayCurrentMonitor::Model::kLinear);
    currents_channel_ = bus::channels::kCurrentsMeasured;
  } else if (!streams.commanded.empty()) {
    currents_ = std::make_unique<ReplayCurrentMonitor>(streams.commanded,
                                                       ReplayCurrentMonitor::Model::kHold);
    currents_channel_ = bus::channels::kCurrents;
  } else {
    currents_ = std::make_unique<ReplayCurrentMonitor>(
        std::vector<StampedCurrents>{{0, Eigen::VectorXd::Zero(std::max(1, num_coils))}},
        ReplayCurrentMonitor::Model::kHold);
  }
}

bool ReplaySession::currents_are_commanded() const {
  return currents_channel_ == bus::channels::kCurrents;
}

RunResult ReplaySession::Run(const Rig& rig, std::vector<sensors::SensorFrame> frames,
                             std::vector<NamedLocalizer> localizers, const RunOptions& o) {
  devices::SimClock clock;
  ReplaySensorArray array(std::move(frames), o.window_us, &clock, o.description);
  std::unique_ptr<ReplayTracker> tracker;
  if (!optotrak_.empty()) tracker = std::make_unique<ReplayTracker>(optotrak_, &clock);
  ReplayEnvironment env(ReplayEvents(array, tracker.get()));
  Devices d;
  d.clock = &clock;
  d.sensors = &array;
  d.currents = currents_.get();
  d.imu = reference();
  d.tracker = tracker.get();
  d.truth = reference();
  d.outbox = o.outbox;
  d.publish_tracker = false;
  d.frame_source = o.description;
  d.calibration = o.calibration;
  RuntimeConfig rc;
  rc.monitor_only = true;
  rc.duration_s = env.span_s() + 0.5;  // the environment steps past the last event
  rc.score_after_s = 0.0;
  rc.subtract_background = false;  // the frames as the log has them (+ o.calibration)
  rc.eddy_model_tau_s = o.eddy_model_tau_s;
  Runtime rt(rig, nullptr, rc, d, std::move(localizers));
  return rt.RunLockstep(&env, &clock, o.hook);
}

std::vector<sensors::SensorFrame> FramesSolvedLive(std::vector<sensors::SensorFrame> frames,
                                                   const std::vector<localize::PoseEstimate>& live,
                                                   long* skipped) {
  std::vector<std::int64_t> solved;
  solved.reserve(live.size());
  for (const localize::PoseEstimate& e : live) solved.push_back(e.utime_sample);
  std::sort(solved.begin(), solved.end());
  std::vector<sensors::SensorFrame> kept;
  kept.reserve(frames.size());
  long left = 0;
  for (sensors::SensorFrame& f : frames) {
    if (std::binary_search(solved.begin(), solved.end(), f.utime_sample)) {
      kept.push_back(std::move(f));
    } else {
      ++left;
    }
  }
  if (skipped != nullptr) *skipped = left;
  return kept;
}

}  // namespace magloc::runtime
