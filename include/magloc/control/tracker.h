// Tracker: an external pose source (the Optotrak, used as ground truth and, as in the thesis's
// earlier work, as the localizer the controller follows). Implementations: the simulated
// Optotrak below, and an LCM tracker in the bus module (reads MAGLOC_POSE_OPTOTRAK, as an NDI
// bridge would publish it).
#pragma once

#include <cstdint>
#include <random>
#include <string>

#include "magloc/core/pose.h"
#include "magloc/localize/localizer.h"

namespace magloc::control {

class Tracker {
 public:
  virtual ~Tracker() = default;
  /// Waits up to `timeout_s` for the next pose; false on timeout.
  virtual bool Read(localize::PoseEstimate* out, double timeout_s) = 0;
  virtual std::string Describe() const = 0;
};

struct OptotrakConfig {
  double rate_hz = 800.0;
  double position_noise_m = 1e-5;     ///< 0.01 mm (1-sigma per axis).
  double direction_noise_rad = 5e-4;  ///< Markers ~20 mm apart at 0.01 mm.
  /// Line of sight lost from this time on (s; negative = never): for watchdog tests.
  double dropout_after_s = -1.0;
};

/// Truth plus seeded Gaussian noise. In lockstep, call Measure(); in a threaded pipeline,
/// Observe() from the plant thread and Read() from the tracker's consumer (single slot).
class SimulatedOptotrak final : public Tracker {
 public:
  SimulatedOptotrak(const OptotrakConfig& config, std::uint64_t seed);
  localize::PoseEstimate Measure(const MagnetPose& truth, std::int64_t utime_sample);
  void Observe(const MagnetPose& truth, std::int64_t utime_sample);
  bool Read(localize::PoseEstimate* out, double timeout_s) override;
  std::string Describe() const override;
  const OptotrakConfig& config() const { return config_; }

 private:
  OptotrakConfig config_;
  std::mt19937_64 rng_;
  std::normal_distribution<double> normal_{0.0, 1.0};
  bool has_pending_ = false;
  localize::PoseEstimate pending_;
};

}  // namespace magloc::control
