#include "magloc/control/tracker.h"

#include <fmt/format.h>

#include "magloc/control/allocator.h"
#include "magloc/control/levitation_controller.h"

namespace magloc::control {

SimulatedOptotrak::SimulatedOptotrak(const OptotrakConfig& config, std::uint64_t seed)
    : config_(config), rng_(seed ^ 0x0971ULL) {}

localize::PoseEstimate SimulatedOptotrak::Measure(const MagnetPose& truth,
                                                  std::int64_t utime_sample) {
  localize::PoseEstimate e;
  e.utime_sample = utime_sample;
  const double sp = config_.position_noise_m;
  e.pose.position_m =
      truth.position_m + sp * Eigen::Vector3d(normal_(rng_), normal_(rng_), normal_(rng_));
  Eigen::Vector3d e1, e2;
  PerpendicularBasis(truth.direction, &e1, &e2);
  const double sr = config_.direction_noise_rad;
  e.pose.direction =
      RotateDirection(truth.direction, sr * (normal_(rng_) * e1 + normal_(rng_) * e2));
  e.status = localize::EstimateStatus::kOk;
  e.iterations = 0;
  e.covariance.setZero();
  e.covariance.diagonal() << sp * sp, sp * sp, sp * sp, sr * sr, sr * sr;
  return e;
}

void SimulatedOptotrak::Observe(const MagnetPose& truth, std::int64_t utime_sample) {
  pending_ = Measure(truth, utime_sample);
  has_pending_ = true;
}

bool SimulatedOptotrak::Read(localize::PoseEstimate* out, double /*timeout_s*/) {
  if (!has_pending_) return false;
  *out = pending_;
  has_pending_ = false;
  return true;
}

std::string SimulatedOptotrak::Describe() const {
  return fmt::format("sim optotrak {:.0f} Hz, {:.3f} mm", config_.rate_hz,
                     config_.position_noise_m * 1e3);
}

}  // namespace magloc::control
