#include "magloc/hw/sim_wide_sensors.h"

#include <cmath>
#include <stdexcept>
#include <string>

namespace magloc::hw {

namespace {
using Vec48 = Eigen::Matrix<double, 3 * fw::kFrameSensors, 1>;
// Windows behind the clock after which a starved caller skips ahead instead of finishing each.
constexpr double kMaxBacklogPeriods = 100.0;
}  // namespace

std::string SimWideOptions::Validate() const {
  if (const std::string e = spec.Validate(); !e.empty()) return "spec: " + e;
  if (!(spec.lsb_T > 0.0) || std::llround(spec.lsb_T * 1e12) < 1) {
    return "spec.lsb_T: a wide frame carries the LSB in whole picotesla (>= 1 pT)";
  }
  if (spec.max_count <= 0) return "spec.max_count: must be > 0";
  if (!(spec.rate_Hz > 0.0)) return "spec.rate_Hz: the sensors convert back to back at a rate";
  if (!(spec.conversion_window_s > 0.0)) return "spec.conversion_window_s: must be > 0";
  if (!(sample_interval_s > 0.0) || !std::isfinite(sample_interval_s)) {
    return "sample_interval_s: must be > 0";
  }
  if (!std::isfinite(time_offset_s)) return "time_offset_s: must be finite";
  if (!(view_delay_s >= 0.0) || !std::isfinite(view_delay_s)) return "view_delay_s: must be >= 0";
  return "";
}

SimWideSensors::SimWideSensors(SimClock* clock, std::function<Eigen::Vector3d(int, double)> field,
                               SimWideOptions options)
    : clock_(clock), field_(std::move(field)), options_(std::move(options)), rng_(options_.seed) {
  if (const std::string e = options_.Validate(); !e.empty()) {
    throw std::invalid_argument("SimWideSensors: " + e);
  }
  const sensors::SensorSpec& s = options_.spec;
  period_s_ = s.Period_s();
  window_s_ = s.conversion_window_s;
  info_.kind = s.name == "future" ? fw::WideSensorKind::kFuture : fw::WideSensorKind::kUnknown;
  info_.lsb_pT = static_cast<std::uint32_t>(std::llround(s.lsb_T * 1e12));
  info_.max_count = s.max_count;
  info_.period_us = static_cast<std::uint32_t>(std::llround(period_s_ * 1e6));
  scratch_.Reset(fw::kFrameSensors);
}

fw::WideSensorInfo SimWideSensors::Info() const { return info_; }

void SimWideSensors::Sample(double t_s, Vec48* b) const {
  for (int s = 0; s < fw::kFrameSensors; ++s) b->segment<3>(3 * s) = field_(s, t_s);
}

void SimWideSensors::Begin() {
  const double t = Now_s();
  window_start_s_ = t;
  last_t_s_ = t;
  Sample(t, &last_b_);
  ++samples_;
  acc_.setZero();
  next_sequence_ = 0;
  have_ready_ = false;
  running_ = true;
}

void SimWideSensors::Update() {
  if (!running_) return;
  const double t = Now_s();
  const double end = window_start_s_ + window_s_;
  if (t - last_t_s_ < options_.sample_interval_s && t < end) return;
  if (options_.window_mean) {
    // The means come whole from the callback: only the window ends matter.
    while (t >= window_start_s_ + window_s_) Finish();
    last_t_s_ = t;
    return;
  }
  if (t - window_start_s_ > kMaxBacklogPeriods * period_s_) {
    // Starved for a long time: the conversions in between are lost, the next one starts now.
    const double skipped = std::floor((t - window_start_s_) / period_s_);
    next_sequence_ += static_cast<std::uint32_t>(skipped);
    window_start_s_ += skipped * period_s_;
    acc_.setZero();
    last_t_s_ = std::max(last_t_s_, window_start_s_);
  }
  Vec48 b;
  Sample(t, &b);
  ++samples_;
  Integrate(last_t_s_, t, last_b_, b);
  last_t_s_ = t;
  last_b_ = b;
}

void SimWideSensors::Integrate(double t0, double t1, const Vec48& b0, const Vec48& b1) {
  const double span = t1 - t0;
  const auto at = [&](double t) -> Vec48 {
    if (span <= 0.0) return b1;
    return b0 + (b1 - b0) * ((t - t0) / span);
  };
  for (;;) {
    const double ws = window_start_s_, we = ws + window_s_;
    const double a = std::max(t0, ws), c = std::min(t1, we);
    if (c > a) acc_ += (c - a) * 0.5 * (at(a) + at(c));
    if (t1 < we) break;
    Finish();
  }
}

void SimWideSensors::Finish() {
  const double we = window_start_s_ + window_s_;
  Vec48 mean = acc_ / window_s_;
  if (options_.window_mean) {
    Eigen::VectorXd m;
    options_.window_mean(window_start_s_, we, &m);
    if (m.size() == mean.size()) mean = m;
  }
  const sensors::SensorSpec& spec = options_.spec;
  sensors::ApplyReadingErrors(spec, sensors::NoiseModel{}, mean, mean, &rng_, &scratch_, &counts_);
  static const int kSign[3] = {1, -1, -1};  // chip axes = (x, -y, -z) of the board (eq. 3-3)
  for (int s = 0; s < fw::kFrameSensors; ++s) {
    for (int a = 0; a < 3; ++a) {
      const auto c =
          static_cast<std::int32_t>(std::llround(scratch_.field_T[3 * s + a] / spec.lsb_T));
      ready_.counts[s][a] = c == spec.overflow_code ? c : kSign[a] * c;
    }
  }
  ready_.sequence = next_sequence_++;
  ready_.window_end_us =
      static_cast<std::uint32_t>(static_cast<std::uint64_t>(std::llround(we * 1e6)));
  ready_.window_us = static_cast<std::uint32_t>(std::llround(window_s_ * 1e6));
  have_ready_ = true;
  acc_.setZero();
  window_start_s_ += period_s_;
}

bool SimWideSensors::Take(fw::WideReading* out) {
  Update();
  if (!have_ready_) return false;
  *out = ready_;
  have_ready_ = false;
  return true;
}

}  // namespace magloc::hw
