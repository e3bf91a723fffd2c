// CurrentHistory: timestamped coil currents and their mean over a time window; FirstOrderLag:
// the same currents seen through a first-order lag (eddy currents).
//
// A magnetometer reading is the field averaged over its conversion window, and the coil part of
// that field is G times the currents averaged over the same window. Both the simulated sensor
// (with the plant's actual currents) and the localizer (with the amplifiers' measured currents,
// MAGLOC_CURRENTS_MEASURED) keep one of these and ask it for Average(t0, t1).
//
// Model of the signal between samples: linear in time (an amplifier's current is continuous;
// samples come every plant step or every measured-current message). Before the oldest sample
// the oldest value holds, after the newest the newest holds. So
//
//   Average(t0, t1) = 1 / (t1 - t0) * integral_{t0}^{t1} I(t) dt      (exact for that model),
//   Average(t, t)   = I(t).
//
// Fixed capacity ring buffer: memory is reserved at construction; Push, At and Average never
// allocate (the output vector must already have num_coils() entries). Times are integer
// microseconds (utime), as on the bus.
#pragma once

#include <cstdint>
#include <vector>

#include <Eigen/Core>

namespace magloc::sensors {

class CurrentHistory {
 public:
  /// @throws std::invalid_argument for num_coils < 1 or capacity < 2.
  CurrentHistory(int num_coils, int capacity);

  int num_coils() const { return static_cast<int>(data_.rows()); }
  int capacity() const { return static_cast<int>(data_.cols()); }
  int size() const { return size_; }
  bool empty() const { return size_ == 0; }
  void Clear() { size_ = 0; }

  /// Appends a sample (currents_A has num_coils() entries). A sample with the newest sample's
  /// time replaces it; an older one is ignored (returns false; the bus may deliver late). When
  /// full the oldest sample is dropped.
  bool Push(std::int64_t utime, const Eigen::Ref<const Eigen::VectorXd>& currents_A);

  std::int64_t oldest_utime() const { return Time(0); }
  std::int64_t newest_utime() const { return Time(size_ - 1); }
  /// True when [t0_us, t1_us] lies within [oldest, newest] (no held extrapolation used).
  bool Covers(std::int64_t t0_us, std::int64_t t1_us) const;

  /// The currents at `utime` (interpolated, held beyond the ends). False (out untouched) when
  /// empty. Precondition: out->size() == num_coils().
  bool At(std::int64_t utime, Eigen::VectorXd* out) const;
  /// The mean over [t0_us, t1_us] (t1 >= t0; equal gives At(t0)). False when empty.
  /// Precondition: out->size() == num_coils().
  bool Average(std::int64_t t0_us, std::int64_t t1_us, Eigen::VectorXd* out) const;

 private:
  int Slot(int k) const { return (head_ + k) % capacity(); }  // k-th oldest sample's column.
  std::int64_t Time(int k) const { return t_[static_cast<std::size_t>(Slot(k))]; }
  /// First logical index whose time is > utime (size_ if none).
  int UpperBound(std::int64_t utime) const;

  Eigen::MatrixXd data_;          // num_coils x capacity
  std::vector<std::int64_t> t_;   // capacity
  int head_ = 0, size_ = 0;
};

/// A first-order lag y of a piecewise-linear input u:  tau dy/dt = u - y, integrated exactly for
/// u linear between pushes:
///   y1 = e y0 + (1 - e) u0 + (u1 - u0) (1 - tau/dt (1 - e)),  e = exp(-dt / tau).
/// tau = 0 passes u through. The first push sets y = u (the lag starts settled).
class FirstOrderLag {
 public:
  /// @throws std::invalid_argument for num < 1 or tau_s < 0 or non-finite.
  FirstOrderLag(int num, double tau_s);
  double tau_s() const { return tau_s_; }
  /// Advances to `utime` with input `u` there; returns the lagged output (size num).
  const Eigen::VectorXd& Push(std::int64_t utime, const Eigen::Ref<const Eigen::VectorXd>& u);
  const Eigen::VectorXd& output() const { return y_; }
  /// Forgets the state: the next push starts settled again (y = u).
  void Reset() { started_ = false; }

 private:
  double tau_s_;
  bool started_ = false;
  std::int64_t t_ = 0;
  Eigen::VectorXd u_, y_;
};

}  // namespace magloc::sensors
