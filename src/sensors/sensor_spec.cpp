#include "magloc/sensors/sensor_spec.h"

#include <cmath>
#include <stdexcept>
#include <string>

#include "magloc/core/units.h"

namespace magloc::sensors {

double SensorSpec::QuantizationSigma_T() const { return lsb_T / std::sqrt(12.0); }

double SensorSpec::Period_s() const { return rate_Hz > 0.0 ? 1.0 / rate_Hz : 1e-3; }

std::string SensorSpec::Validate() const {
  const auto bad = [](double v) { return !std::isfinite(v) || v < 0.0; };
  if (bad(range_T) || bad(lsb_T) || bad(noise_floor_T) || bad(rate_Hz)) {
    return name + ": range, lsb, noise floor and rate must be finite and >= 0";
  }
  if (bad(conversion_window_s) || conversion_window_s > Period_s() + 1e-12) {
    return name + ": conversion_window_s: must be in [0, frame period " +
           std::to_string(Period_s()) + " s]";
  }
  if (max_rate_Hz > 0.0 && rate_Hz > max_rate_Hz + 1e-9) {
    return name + ": rate_Hz: " + std::to_string(rate_Hz) + " above the chip's " +
           std::to_string(max_rate_Hz) + " Hz";
  }
  if (bad(overload_offset_sigma_T) || bad(set_reset_period_s)) {
    return name + ": overload offset and set/reset period must be finite and >= 0";
  }
  return "";
}

SensorSpec Hmc5983Gain7() {
  SensorSpec s;
  s.name = "hmc5983";
  s.range_T = 8.1 * kTeslaPerGauss;
  s.lsb_T = kTeslaPerGauss / 230.0;  // 230 LSB/G at gain code 7.
  s.max_count = 2047;
  s.overflow_code = -4096;
  s.noise_floor_T = 2e-3 * kTeslaPerGauss;  // ~2 mG.
  s.rate_Hz = 160.0;               // Single-measurement mode, 16 chips triggered together.
  s.conversion_window_s = 6e-3;    // Datasheet measurement period, command to data ready.
  s.max_rate_Hz = 160.0;           // Datasheet: single-measurement mode (continuous: 220 Hz).
  // 20 mG per axis after an overload (an assumption: the datasheet gives no number), cleared by
  // the set/reset pulses the ASIC sends before every measurement (the HMC5883L-family
  // datasheet: "for each measurement, the ASIC sends a Set pulse ... a Reset pulse", which
  // "remove the past magnetic history"): one pulse per frame period. An exposure between two
  // frames is then gone by the next reading; it was kept for a second, which made every
  // alternation run's quiet-window readings carry the drive's overload offsets.
  s.overload_offset_sigma_T = 20e-3 * kTeslaPerGauss;
  s.set_reset_period_s = 1.0 / s.rate_Hz;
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
  s.conversion_window_s = 1e-3;  // Back to back: each reading averages the whole period.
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
