#include "magloc/sensors/sensor_spec.h"

#include <cmath>
#include <stdexcept>

#include "magloc/core/units.h"

namespace magloc::sensors {

double SensorSpec::QuantizationSigma_T() const { return lsb_T / std::sqrt(12.0); }

SensorSpec Hmc5983Gain7() {
  SensorSpec s;
  s.name = "hmc5983";
  s.range_T = 8.1 * kTeslaPerGauss;
  s.lsb_T = kTeslaPerGauss / 230.0;  // 230 LSB/G at gain code 7.
  s.max_count = 2047;
  s.overflow_code = -4096;
  s.noise_floor_T = 2e-3 * kTeslaPerGauss;  // ~2 mG.
  s.rate_Hz = 160.0;
  return s;
}

SensorSpec FutureSensor() {
  SensorSpec s;
  s.name = "future";
  s.range_T = 100.0 * kTeslaPerGauss;
  s.lsb_T = 0.05e-3 * kTeslaPerGauss;  // 0.05 mG: a 22-bit converter over +-100 G.
  s.max_count = static_cast<int>(std::floor(s.range_T / s.lsb_T));
  s.overflow_code = -s.max_count - 2;
  s.noise_floor_T = 1e-3 * kTeslaPerGauss;  // 1 mG.
  s.rate_Hz = 1000.0;
  return s;
}

SensorSpec IdealSensor() {
  SensorSpec s;
  s.name = "ideal";
  s.rate_Hz = 1000.0;
  return s;
}

std::vector<std::string> SensorSpecNames() { return {"hmc5983", "future", "ideal"}; }

SensorSpec SensorSpecByName(const std::string& name) {
  if (name == "hmc5983") return Hmc5983Gain7();
  if (name == "future") return FutureSensor();
  if (name == "ideal") return IdealSensor();
  throw std::invalid_argument("unknown sensor '" + name + "' (known: hmc5983, future, ideal)");
}

Eigen::Vector3d EarthField_T() { return Eigen::Vector3d(0.2, 0.0, -0.45) * kTeslaPerGauss; }

double ReadingSigma_T(const SensorSpec& spec, const NoiseModel& noise, double b_T,
                      double min_sigma_T) {
  const double q = spec.QuantizationSigma_T();
  const double prop = noise.percent * std::abs(b_T) / std::sqrt(3.0);
  const double s = std::sqrt(spec.noise_floor_T * spec.noise_floor_T + q * q + prop * prop);
  return s > min_sigma_T ? s : min_sigma_T;
}

}  // namespace magloc::sensors
