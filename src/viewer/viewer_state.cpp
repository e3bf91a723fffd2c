#include "magloc/viewer/viewer_state.h"

#include <cmath>
#include <cstring>

#include "magloc/lcmt_coil_currents.hpp"
#include "magloc/lcmt_controller_status.hpp"
#include "magloc/lcmt_magnet_pose.hpp"
#include "magloc/lcmt_sensor_frame.hpp"

namespace magloc::viewer {

namespace {

constexpr std::int64_t kRateWindow_us = 1000000;
/// A raw frame replaces a calibrated one only when no calibrated frame came for this long.
constexpr std::int64_t kRawFallback_us = 500000;

bool AllFinite(const double* v, std::size_t n) {
  for (std::size_t i = 0; i < n; ++i) {
    if (!std::isfinite(v[i])) return false;
  }
  return true;
}

bool ApplyPose(PoseState* pose, const std::string& name, const lcmt_magnet_pose& m,
               std::int64_t receive_utime) {
  if (!AllFinite(m.position_m, 3) || !AllFinite(m.direction, 3)) return false;
  pose->name = name;
  pose->source = m.source;
  pose->utime = m.utime;
  pose->receive_utime = receive_utime;
  pose->position_m = Eigen::Vector3d(m.position_m[0], m.position_m[1], m.position_m[2]);
  Eigen::Vector3d d(m.direction[0], m.direction[1], m.direction[2]);
  const double n = d.norm();
  pose->direction = n > 1e-12 ? Eigen::Vector3d(d / n) : Eigen::Vector3d::Zero();
  pose->status = m.status;
  pose->reason = m.reason;
  pose->iterations = m.iterations;
  pose->cost = m.cost;
  pose->solve_time_s = m.solve_time_s;
  pose->published_rate_hz = m.rate_hz;
  pose->rate.Tick(receive_utime);
  return true;
}

}  // namespace

void RateMeter::Tick(std::int64_t utime) {
  ++count_;
  if (window_start_ < 0 || utime < window_start_) {  // first message, or time went backwards
    window_start_ = utime;
    window_count_ = 0;
    return;
  }
  ++window_count_;
  const std::int64_t dt = utime - window_start_;
  if (dt >= kRateWindow_us) {
    rate_hz_ = static_cast<double>(window_count_) * 1e6 / static_cast<double>(dt);
    window_start_ = utime;
    window_count_ = 0;
  }
}

double ViewerState::ElapsedSeconds() const {
  if (first_receive_utime < 0) return 0.0;
  return 1e-6 * static_cast<double>(last_receive_utime - first_receive_utime);
}

namespace {
// lcm-gen's decoders throw (std::length_error) on a negative array or string length.
template <typename Msg>
bool Decoded(Msg* m, const void* data, int data_length) {
  try {
    return m->decode(data, 0, data_length) >= 0;
  } catch (const std::exception&) {
    return false;
  }
}
}  // namespace

bool ApplyMessage(ViewerState* state, const std::string& channel, const void* data,
                  int data_length, std::int64_t receive_utime) {
  const bool is_frame = channel == kChannelFrame;
  const bool is_raw = channel == kChannelFrameRaw;
  const bool is_pose = channel.rfind(kChannelPosePrefix, 0) == 0;
  const bool is_truth = channel == kChannelTruth;
  const bool is_currents = channel == kChannelCurrents;
  const bool is_status = channel == kChannelStatus;
  if (!(is_frame || is_raw || is_pose || is_truth || is_currents || is_status)) return false;

  if (state->first_receive_utime < 0) state->first_receive_utime = receive_utime;
  state->last_receive_utime = std::max(state->last_receive_utime, receive_utime);
  ++state->messages;

  if (is_frame || is_raw) {
    lcmt_sensor_frame m;
    if (!Decoded(&m, data, data_length) || m.num_axes < 0 ||
        m.field_T.size() != static_cast<std::size_t>(m.num_axes)) {
      ++state->decode_errors;
      return false;
    }
    FrameState& f = state->frame;
    std::int64_t since_calibrated_us = 0;  // log times are data: the difference may overflow
    if (is_raw && f.have && f.channel == kChannelFrame &&
        !__builtin_sub_overflow(receive_utime, f.receive_utime, &since_calibrated_us) &&
        since_calibrated_us < kRawFallback_us) {
      return false;  // the calibrated stream is alive: prefer it
    }
    f.have = true;
    f.channel = channel;
    f.utime = m.utime;
    f.receive_utime = receive_utime;
    f.sequence = m.sequence;
    f.field_T = m.field_T;
    f.valid.assign(m.field_T.size(), true);
    for (std::size_t i = 0; i < m.valid.size() && i < f.valid.size(); ++i) {
      f.valid[i] = m.valid[i] != 0 && std::isfinite(m.field_T[i]);
    }
    f.faults_total = m.faults_total;
    f.source = m.source;
    f.rate.Tick(receive_utime);
    return true;
  }
  if (is_pose || is_truth) {
    lcmt_magnet_pose m;
    if (!Decoded(&m, data, data_length)) {
      ++state->decode_errors;
      return false;
    }
    if (is_truth) {
      if (!ApplyPose(&state->truth, "TRUTH", m, receive_utime)) {
        ++state->decode_errors;
        return false;
      }
      state->have_truth = true;
      return true;
    }
    const std::string name = channel.substr(std::strlen(kChannelPosePrefix));
    if (name.empty() || !ApplyPose(&state->poses[name], name, m, receive_utime)) {
      if (name.empty() || state->poses[name].name.empty()) state->poses.erase(name);
      ++state->decode_errors;
      return false;
    }
    return true;
  }
  if (is_currents) {
    lcmt_coil_currents m;
    if (!Decoded(&m, data, data_length) ||
        m.current_A.size() != static_cast<std::size_t>(std::max<int>(0, m.num_coils))) {
      ++state->decode_errors;
      return false;
    }
    CurrentsState& c = state->currents;
    c.have = true;
    c.utime = m.utime;
    c.current_A = m.current_A;
    c.feasible = m.feasible;
    c.rate.Tick(receive_utime);
    return true;
  }
  // is_status
  lcmt_controller_status m;
  if (!Decoded(&m, data, data_length)) {
    ++state->decode_errors;
    return false;
  }
  StatusState& s = state->status;
  s.have = true;
  s.utime = m.utime;
  s.state = m.state;
  s.message = m.message;
  s.localizer = m.localizer;
  s.tracking_error_m = m.tracking_error_m;
  s.watchdog_trips = m.watchdog_trips;
  s.control_rate_hz = m.control_rate_hz;
  return true;
}

void SharedState::Apply(const std::string& channel, const void* data, int data_length,
                        std::int64_t receive_utime) {
  std::lock_guard<std::mutex> lock(mutex_);
  ApplyMessage(&state_, channel, data, data_length, receive_utime);
}

ViewerState SharedState::Snapshot() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return state_;
}

void SharedState::SetSourceLabel(const std::string& label) {
  std::lock_guard<std::mutex> lock(mutex_);
  state_.source_label = label;
}

}  // namespace magloc::viewer
