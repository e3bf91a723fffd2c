#include "magloc/runtime/amplifier_bridge.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include <fmt/format.h>

namespace magloc::runtime {

std::string AmplifierBridgeConfig::Validate() const {
  if (limits_A.size() == 0) return "limits_A: no coils";
  if (!limits_A.allFinite() || limits_A.minCoeff() <= 0.0) return "limits_A: must be positive";
  auto pos = [](double v) { return std::isfinite(v) && v > 0.0; };
  if (!pos(watchdog_s) || watchdog_s > 10.0) return "watchdog: must be in (0, 10 s]";
  if (!std::isfinite(ramp_s) || ramp_s < 0.0 || ramp_s > 10.0) return "ramp: must be in [0, 10 s]";
  if (!std::isfinite(slew_A_per_s) || slew_A_per_s < 0.0) return "slew: must be >= 0 (0: none)";
  if (!pos(max_age_s)) return "max_age: must be positive";
  if (!pos(max_future_s)) return "max_future: must be positive";
  if (!pos(arm_tolerance_A)) return "arm_tolerance: must be positive";
  if (!pos(thermal_rms_A) || !pos(total_rms_A2) || !pos(thermal_tau_s)) {
    return "thermal: limits and time constant must be positive";
  }
  return "";
}

AmplifierBridge::AmplifierBridge(AmplifierBridgeConfig config) : config_(std::move(config)) {
  if (const std::string e = config_.Validate(); !e.empty()) {
    throw std::invalid_argument("amplifier bridge: " + e);
  }
  const Eigen::Index n = config_.limits_A.size();
  target_.setZero(n);
  out_.setZero(n);
  heat_A2_.setZero(n);
  ramp_rate_.setZero(n);
}

void AmplifierBridge::Shutdown(std::string reason) {
  shut_down_ = true;
  Trip(std::move(reason), 0);
}

const char* AmplifierBridge::state() const {
  if (shut_down_) return "stopped";
  if (armed_) return "armed";
  return ever_armed_ ? "tripped" : "disarmed";
}

const char* AmplifierBridge::ToString(Verdict v) {
  switch (v) {
    case Verdict::kAccepted:
      return "accepted";
    case Verdict::kArmed:
      return "armed";
    case Verdict::kSize:
      return "wrong number of coils";
    case Verdict::kNonFinite:
      return "non-finite current";
    case Verdict::kLimit:
      return "beyond the coil's limit";
    case Verdict::kStale:
      return "stale (older than the limit or than the last one taken)";
    case Verdict::kFuture:
      return "stamped in the future";
    case Verdict::kDisarmed:
      return "disarmed (command zero to arm)";
  }
  return "?";
}

AmplifierBridge::Verdict AmplifierBridge::OnCommand(const Eigen::VectorXd& c,
                                                    std::int64_t sender_utime,
                                                    std::int64_t now_us) {
  if (c.size() != config_.limits_A.size()) {
    ++counters_.rejected_size;
    return Verdict::kSize;
  }
  if (!c.allFinite()) {
    ++counters_.rejected_non_finite;
    return Verdict::kNonFinite;
  }
  if (!config_.unsafe_no_clamp &&
      (c.cwiseAbs().array() > config_.limits_A.array() * (1.0 + 1e-9)).any()) {
    ++counters_.rejected_limit;
    return Verdict::kLimit;
  }
  const std::int64_t max_age_us = std::llround(config_.max_age_s * 1e6);
  const std::int64_t max_future_us = std::llround(config_.max_future_s * 1e6);
  if (sender_utime > now_us + max_future_us) {
    ++counters_.rejected_future;
    return Verdict::kFuture;
  }
  if (sender_utime < now_us - max_age_us || sender_utime < last_sender_utime_) {
    ++counters_.rejected_stale;
    return Verdict::kStale;
  }
  Verdict v = Verdict::kAccepted;
  if (!armed_) {
    if (shut_down_ || c.cwiseAbs().maxCoeff() > config_.arm_tolerance_A) {
      ++counters_.rejected_disarmed;
      return Verdict::kDisarmed;
    }
    armed_ = ever_armed_ = true;
    ramping_ = false;
    reason_.clear();
    ++counters_.arms;
    v = Verdict::kArmed;
  } else {
    ++counters_.accepted;
  }
  last_sender_utime_ = sender_utime;
  last_valid_us_ = now_us;
  target_ = c;
  return v;
}

void AmplifierBridge::Trip(std::string reason, std::int64_t /*now_us*/) {
  armed_ = false;
  reason_ = std::move(reason);
  target_.setZero();
  ramping_ = true;
  const double ramp_s = std::max(config_.ramp_s, 1e-6);
  ramp_rate_ = out_.cwiseAbs() / ramp_s;
}

const control::CoilVector& AmplifierBridge::Tick(std::int64_t now_us) {
  const double dt =
      last_tick_us_ == INT64_MIN
          ? 0.0
          : 1e-6 * static_cast<double>(std::max<std::int64_t>(0, now_us - last_tick_us_));
  last_tick_us_ = std::max(last_tick_us_, now_us);
  // At zero (commanded and flowing) there is nothing to ramp: silence does not disarm then.
  const bool at_zero = target_.cwiseAbs().maxCoeff() <= config_.arm_tolerance_A &&
                       out_.cwiseAbs().maxCoeff() <= config_.arm_tolerance_A;
  if (armed_ && !at_zero && !config_.unsafe_no_watchdog &&
      now_us - last_valid_us_ > std::llround(config_.watchdog_s * 1e6)) {
    ++counters_.watchdog_trips;
    Trip(fmt::format("watchdog: no valid command for {:.0f} ms",
                     1e-3 * static_cast<double>(now_us - last_valid_us_)),
         now_us);
  }
  // Output toward the target: the trip's ramp, else the slew limit, else at once.
  for (Eigen::Index i = 0; i < out_.size(); ++i) {
    const double want = target_[i];
    double step = INFINITY;
    if (ramping_) {
      step = ramp_rate_[i] * dt;
    } else if (config_.slew_A_per_s > 0.0) {
      step = config_.slew_A_per_s * dt;
    }
    out_[i] += std::clamp(want - out_[i], -step, step);
  }
  if (ramping_ && out_.cwiseAbs().maxCoeff() == 0.0) ramping_ = false;
  // I^2 t: first-order filter of I^2 (exact for a held output over dt).
  if (dt > 0.0) {
    const double a = 1.0 - std::exp(-dt / config_.thermal_tau_s);
    heat_A2_ += a * (out_.array().square().matrix() - heat_A2_);
    peak_coil_A2_ = std::max(peak_coil_A2_, heat_A2_.maxCoeff());
    peak_total_A2_ = std::max(peak_total_A2_, heat_A2_.sum());
  }
  if (armed_ || ramping_) {
    const double lim = config_.thermal_rms_A * config_.thermal_rms_A;
    Eigen::Index worst = 0;
    const double peak = heat_A2_.maxCoeff(&worst);
    if (armed_ && peak > lim) {
      ++counters_.thermal_trips;
      Trip(fmt::format("thermal: coil {} at {:.2f} A rms over {:.0f} s (limit {:.2f} A)", worst,
                       std::sqrt(peak), config_.thermal_tau_s, config_.thermal_rms_A),
           now_us);
    } else if (armed_ && heat_A2_.sum() > config_.total_rms_A2) {
      ++counters_.thermal_trips;
      Trip(fmt::format("thermal: sum of I^2 {:.1f} A^2 over {:.0f} s (limit {:.1f} A^2)",
                       heat_A2_.sum(), config_.thermal_tau_s, config_.total_rms_A2),
           now_us);
    }
  }
  return out_;
}

double AmplifierBridge::thermal_fraction() const {
  const double lim = config_.thermal_rms_A * config_.thermal_rms_A;
  return std::max(heat_A2_.maxCoeff() / lim, heat_A2_.sum() / config_.total_rms_A2);
}

}  // namespace magloc::runtime
