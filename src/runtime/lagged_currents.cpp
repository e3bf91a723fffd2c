#include "magloc/runtime/lagged_currents.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace magloc::runtime {

LaggedCurrents::LaggedCurrents(int num_coils, double tau_s)
    : num_coils_(num_coils),
      tau_s_(tau_s),
      lag_(std::max(1, num_coils), std::isfinite(tau_s) && tau_s > 0.0 ? tau_s : 1.0),
      kept_(lag_) {
  if (num_coils < 1 || !std::isfinite(tau_s) || !(tau_s > 0.0)) {
    throw std::invalid_argument("lagged currents: need >= 1 coil and a finite tau > 0");
  }
  const double tau_us = tau_s * 1e6;
  step_us_ = tau_us >= 500.0 ? 125 : 25;
  // The fresh start lies on the grid of t0 (a whole number of steps before it).
  const auto steps =
      static_cast<std::int64_t>(std::ceil(kMemoryTaus * tau_us / static_cast<double>(step_us_)));
  memory_us_ = steps * step_us_;
  sample_ = Eigen::VectorXd::Zero(num_coils);
  y0_ = Eigen::VectorXd::Zero(num_coils);
  mean_u_ = Eigen::VectorXd::Zero(num_coils);
}

bool LaggedCurrents::Advance(devices::CurrentMonitor& monitor, std::int64_t* t, std::int64_t to) {
  while (*t < to) {
    *t = std::min(*t + step_us_, to);
    if (!monitor.Currents(*t, *t, &sample_) || sample_.size() != num_coils_) return false;
    lag_.Push(*t, sample_);
  }
  return true;
}

bool LaggedCurrents::WindowMean(devices::CurrentMonitor& monitor, std::int64_t t0_us,
                                std::int64_t t1_us, Eigen::VectorXd* out) {
  if (t1_us < t0_us) t1_us = t0_us;
  std::int64_t t;
  if (have_kept_ && kept_utime_ <= t0_us && t0_us - kept_utime_ <= memory_us_) {
    lag_ = kept_;
    t = kept_utime_;
  } else {
    t = t0_us - memory_us_;
    if (!monitor.Currents(t, t, &sample_) || sample_.size() != num_coils_) return false;
    lag_.Reset();
    lag_.Push(t, sample_);  // settled: y = u
  }
  if (!Advance(monitor, &t, t0_us)) return false;
  y0_ = lag_.output();
  kept_ = lag_;
  kept_utime_ = t0_us;
  have_kept_ = true;
  if (t1_us == t0_us) {
    *out = y0_;
    return true;
  }
  if (!Advance(monitor, &t, t1_us)) return false;
  if (!monitor.Currents(t0_us, t1_us, &mean_u_) || mean_u_.size() != num_coils_) return false;
  const double k = tau_s_ * 1e6 / static_cast<double>(t1_us - t0_us);
  *out = mean_u_ - k * (lag_.output() - y0_);
  return true;
}

}  // namespace magloc::runtime
