#include "magloc/runtime/safe_stop.h"

#include <algorithm>
#include <cmath>

#include <fmt/format.h>

namespace magloc::runtime {

std::string SafeStopOptions::Validate() const {
  if (!std::isfinite(ramp_s) || ramp_s < 0.0 || ramp_s > 10.0)
    return "ramp_s: must be in [0, 10] s";
  if (!std::isfinite(zero_tolerance_A) || zero_tolerance_A <= 0.0) {
    return "zero_tolerance_A: must be positive";
  }
  if (!std::isfinite(timeout_s) || timeout_s <= ramp_s) return "timeout_s: must exceed ramp_s";
  if (!std::isfinite(period_s) || period_s <= 0.0 || period_s > 0.1) {
    return "period_s: must be in (0, 0.1] s";
  }
  return "";
}

SafeStopResult RampToZero(control::CoilDriver& coils, devices::CurrentMonitor* monitor,
                          devices::Clock& clock, const control::CoilVector& last_command_A,
                          const SafeStopOptions& o) {
  SafeStopResult r;
  r.ran = true;
  r.monitored = monitor != nullptr;
  const int n = coils.num_coils();
  control::CoilVector from = control::CoilVector::Zero(n);
  if (last_command_A.size() == n && last_command_A.allFinite()) from = last_command_A;
  const std::int64_t t0 = clock.NowMicros();
  const std::int64_t period_us = std::max<std::int64_t>(1, std::llround(o.period_s * 1e6));
  const std::int64_t ramp_us = std::llround(o.ramp_s * 1e6);
  const std::int64_t end_us = t0 + std::llround(o.timeout_s * 1e6);
  std::int64_t zero_since = -1;  // when zero was first commanded
  control::CoilVector cmd(n);
  Eigen::VectorXd measured;
  std::int64_t next = t0;
  for (;;) {
    clock.SleepUntilMicros(next);
    const std::int64_t now = clock.NowMicros();
    const double left =
        ramp_us > 0 ? std::clamp(1.0 - static_cast<double>(now - t0) / static_cast<double>(ramp_us),
                                 0.0, 1.0)
                    : 0.0;
    cmd = from * left;
    coils.Command(cmd, now);
    ++r.commands;
    if (left == 0.0 && zero_since < 0) zero_since = now;
    if (monitor != nullptr && monitor->Currents(now, now, &measured) && measured.size() == n) {
      const bool finite = measured.allFinite();
      r.max_abs_measured_A = finite ? measured.cwiseAbs().maxCoeff() : INFINITY;
      const bool fresh =
          !o.newest_sample_utime || (zero_since >= 0 && o.newest_sample_utime() >= zero_since);
      if (zero_since >= 0 && fresh && finite && r.max_abs_measured_A < o.zero_tolerance_A) {
        r.confirmed_zero = true;
        r.took_s = 1e-6 * static_cast<double>(now - t0);
        r.message = fmt::format(
            "coils at zero: every coil below {:.0f} mA ({:.1f} mA) {:.0f} ms "
            "after the stop began",
            o.zero_tolerance_A * 1e3, r.max_abs_measured_A * 1e3, r.took_s * 1e3);
        return r;
      }
    }
    if (now >= end_us && zero_since >= 0) break;
    next += period_us;
    if (next <= now) next = now + period_us;  // no catch-up bursts after a stall
  }
  r.took_s = 1e-6 * static_cast<double>(clock.NowMicros() - t0);
  if (monitor == nullptr) {
    r.message = fmt::format("zero commanded for {:.0f} ms; not confirmed (no current monitor)",
                            r.took_s * 1e3);
  } else if (r.max_abs_measured_A < 0.0) {
    r.message = fmt::format(
        "zero commanded for {:.0f} ms; not confirmed: no measured currents "
        "(MAGLOC_CURRENTS_MEASURED)",
        r.took_s * 1e3);
  } else {
    r.message = fmt::format(
        "zero commanded for {:.0f} ms; not confirmed: {:.3f} A still measured"
        "{}",
        r.took_s * 1e3, r.max_abs_measured_A,
        o.newest_sample_utime && o.newest_sample_utime() < zero_since
            ? " (no sample since zero was commanded)"
            : "");
  }
  return r;
}

SafeStopDriver::SafeStopDriver(control::CoilDriver* inner, devices::CurrentMonitor* monitor,
                               devices::Clock* clock, SafeStopOptions options)
    : inner_(inner), monitor_(monitor), clock_(clock), options_(std::move(options)) {
  last_.setZero(inner_->num_coils());
}

SafeStopDriver::~SafeStopDriver() {
  try {
    Stop();
  } catch (...) {  // a destructor must not throw; the coils got what could be sent
  }
}

void SafeStopDriver::Command(const control::CoilVector& currents_A, std::int64_t utime) {
  if (stopping_.load()) return;
  inner_->Command(currents_A, utime);
  if (currents_A.size() == last_.size()) last_ = currents_A;
}

const SafeStopResult& SafeStopDriver::Stop() {
  if (stopping_.exchange(true)) return result_;
  result_ = RampToZero(*inner_, monitor_, *clock_, last_, options_);
  return result_;
}

}  // namespace magloc::runtime
