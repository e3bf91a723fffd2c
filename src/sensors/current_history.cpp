#include "magloc/sensors/current_history.h"

#include <cmath>
#include <stdexcept>

namespace magloc::sensors {

CurrentHistory::CurrentHistory(int num_coils, int capacity) {
  if (num_coils < 1 || capacity < 2) {
    throw std::invalid_argument("current history: need >= 1 coil and a capacity >= 2");
  }
  data_ = Eigen::MatrixXd::Zero(num_coils, capacity);
  t_.assign(static_cast<std::size_t>(capacity), 0);
}

bool CurrentHistory::Push(std::int64_t utime, const Eigen::Ref<const Eigen::VectorXd>& currents_A) {
  if (size_ > 0) {
    const std::int64_t newest = newest_utime();
    if (utime < newest) return false;
    if (utime == newest) {
      data_.col(Slot(size_ - 1)) = currents_A;
      return true;
    }
  }
  int slot;
  if (size_ < capacity()) {
    slot = Slot(size_);
    ++size_;
  } else {
    slot = head_;
    head_ = (head_ + 1) % capacity();
  }
  t_[static_cast<std::size_t>(slot)] = utime;
  data_.col(slot) = currents_A;
  return true;
}

bool CurrentHistory::Covers(std::int64_t t0_us, std::int64_t t1_us) const {
  return size_ > 0 && t0_us >= oldest_utime() && t1_us <= newest_utime();
}

int CurrentHistory::UpperBound(std::int64_t utime) const {
  int lo = 0, hi = size_;
  while (lo < hi) {
    const int mid = (lo + hi) / 2;
    if (Time(mid) <= utime) {
      lo = mid + 1;
    } else {
      hi = mid;
    }
  }
  return lo;
}

bool CurrentHistory::At(std::int64_t utime, Eigen::VectorXd* out) const {
  if (size_ == 0) return false;
  const int k = UpperBound(utime);
  if (k == 0) {
    *out = data_.col(Slot(0));
  } else if (k == size_) {
    *out = data_.col(Slot(size_ - 1));
  } else {
    const double ta = static_cast<double>(Time(k - 1)), tb = static_cast<double>(Time(k));
    const double f = (static_cast<double>(utime) - ta) / (tb - ta);
    *out = (1.0 - f) * data_.col(Slot(k - 1)) + f * data_.col(Slot(k));
  }
  return true;
}

bool CurrentHistory::Average(std::int64_t t0_us, std::int64_t t1_us, Eigen::VectorXd* out) const {
  if (size_ == 0) return false;
  if (t1_us <= t0_us) return At(t0_us, out);
  out->setZero();
  const double t0 = static_cast<double>(t0_us), t1 = static_cast<double>(t1_us);
  // Held before the oldest sample.
  const double first = static_cast<double>(oldest_utime());
  if (t0 < first) *out += (std::min(t1, first) - t0) * data_.col(Slot(0));
  // Held after the newest.
  const double last = static_cast<double>(newest_utime());
  if (t1 > last) *out += (t1 - std::max(t0, last)) * data_.col(Slot(size_ - 1));
  // Linear segments overlapping [t0, t1]: trapezoids of the clipped segment.
  int k = UpperBound(t0_us);
  if (k == 0) k = 1;
  for (; k < size_; ++k) {
    const double ta = static_cast<double>(Time(k - 1)), tb = static_cast<double>(Time(k));
    if (ta >= t1) break;
    const double a = std::max(ta, t0), b = std::min(tb, t1);
    if (b <= a) continue;
    const double fa = (a - ta) / (tb - ta), fb = (b - ta) / (tb - ta);
    const auto ya = data_.col(Slot(k - 1));
    const auto yb = data_.col(Slot(k));
    // Mean of the two interpolated end values times the clipped length.
    *out += (b - a) * (0.5 * (2.0 - fa - fb)) * ya;
    *out += (b - a) * (0.5 * (fa + fb)) * yb;
  }
  *out /= (t1 - t0);
  return true;
}

FirstOrderLag::FirstOrderLag(int num, double tau_s) : tau_s_(tau_s) {
  if (num < 1 || !(tau_s >= 0.0) || !std::isfinite(tau_s)) {
    throw std::invalid_argument("first-order lag: need >= 1 channel and a finite tau >= 0");
  }
  u_ = Eigen::VectorXd::Zero(num);
  y_ = Eigen::VectorXd::Zero(num);
}

const Eigen::VectorXd& FirstOrderLag::Push(std::int64_t utime,
                                           const Eigen::Ref<const Eigen::VectorXd>& u) {
  if (!started_ || tau_s_ <= 0.0) {
    y_ = u;
  } else if (utime > t_) {
    const double dt = 1e-6 * static_cast<double>(utime - t_);
    const double e = std::exp(-dt / tau_s_);
    const double ramp = 1.0 - tau_s_ / dt * (1.0 - e);
    y_ = e * y_ + (1.0 - e) * u_ + ramp * (u - u_);
  }
  started_ = true;
  t_ = utime;
  u_ = u;
  return y_;
}

}  // namespace magloc::sensors
