#include "magloc/control/coil_driver.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace magloc::control {

void SanitizeCurrents(const CoilVector& limits_A, CoilVector* currents_A, DriverFaults* faults) {
  for (Eigen::Index i = 0; i < currents_A->size(); ++i) {
    double& c = (*currents_A)[i];
    if (!std::isfinite(c)) {
      c = 0.0;
      ++faults->non_finite;
    } else if (std::abs(c) > limits_A[i]) {
      c = std::copysign(limits_A[i], c);
      ++faults->clamped;
    }
  }
}

double WheelerInductance_H(const CoilSpec& coil) {
  const double r = 0.5 * (coil.inner_radius_m + coil.outer_radius_m);
  const double l = coil.height_m;
  const double d = coil.outer_radius_m - coil.inner_radius_m;
  const double n = coil.turns;
  // Wheeler's formula is stated in inches: L[uH] = 0.8 N^2 a^2 / (6a + 9b + 10c). With metres
  // (1 in = 0.0254 m) the constant is 0.8 / 0.0254 = 31.5 (31.6 as usually quoted).
  const double L_uH = 31.6 * n * n * r * r / (6.0 * r + 9.0 * l + 10.0 * d);
  return L_uH * 1e-6;
}

SimulatedCoilDriver::SimulatedCoilDriver(const Rig& rig, const AmplifierConfig& config)
    : config_(config) {
  const int n = rig.num_coils();
  if (n <= 0 || n > kMaxCoils) throw std::invalid_argument("coil driver: bad number of coils");
  if (!(config.supply_V > 0.0) || !(config.loop_gain_ohm >= 0.0) || !(config.latency_s >= 0.0)) {
    throw std::invalid_argument("amplifier config: supply > 0, gain >= 0, latency >= 0");
  }
  R_.resize(n);
  L_.resize(n);
  limits_.resize(n);
  for (int i = 0; i < n; ++i) {
    const CoilSpec& c = rig.coils[static_cast<std::size_t>(i)];
    R_[i] = c.resistance_ohm;
    L_[i] = config.inductance_H > 0.0 ? config.inductance_H : WheelerInductance_H(c);
    limits_[i] = c.current_limit_A;
  }
  I_.setZero(n);
  applied_.setZero(n);
  queue_.resize(kQueue);
  for (Pending& p : queue_) p.currents_A.setZero(n);
}

void SimulatedCoilDriver::Command(const CoilVector& currents_A, std::int64_t utime) {
  Pending& slot = queue_[static_cast<std::size_t>((head_ + count_) % kQueue)];
  slot.apply_utime = utime + static_cast<std::int64_t>(std::llround(config_.latency_s * 1e6));
  slot.currents_A = currents_A;
  if (slot.currents_A.size() != num_coils()) slot.currents_A.setZero(num_coils());
  SanitizeCurrents(limits_, &slot.currents_A, &faults_);
  if (count_ < kQueue) {
    ++count_;
  } else {
    head_ = (head_ + 1) % kQueue;  // Overflow: drop the oldest.
  }
}

void SimulatedCoilDriver::Advance(std::int64_t utime, double dt_s) {
  while (count_ > 0 && queue_[static_cast<std::size_t>(head_)].apply_utime <= utime) {
    applied_ = queue_[static_cast<std::size_t>(head_)].currents_A;
    head_ = (head_ + 1) % kQueue;
    --count_;
  }
  const double Vs = config_.supply_V, K = config_.loop_gain_ohm;
  for (int i = 0; i < num_coils(); ++i) {
    const double R = R_[i], L = L_[i], ic = applied_[i];
    // Implicit Euler on L (I' - I)/dt = R ic + K (ic - I') - R I'.
    double next = (L / dt_s * I_[i] + (R + K) * ic) / (L / dt_s + R + K);
    const double V = R * ic + K * (ic - next);
    if (std::abs(V) > Vs) {
      const double v = std::copysign(Vs, V);
      next = (L / dt_s * I_[i] + v) / (L / dt_s + R);
    }
    I_[i] = next;
  }
}

}  // namespace magloc::control
