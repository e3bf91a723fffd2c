// Magnetometer specifications as data, and the noise models of the simulated array.
//
// A SensorSpec says what one three-axis magnetometer can measure: its range (beyond which an
// axis reads the overflow code and is marked invalid), its quantization step (one LSB), its
// additive noise floor (1 sigma, per axis) and its frame rate. Three shipped specs:
//   - "hmc5983": Honeywell HMC5983 at gain code 7: +-8.1 G, 230 LSB/G (LSB 4.35 mG), valid
//     output -2048..2047, overflow code -4096, ~2 mG noise floor, 160 Hz for 16 chips in
//     single-read mode (thesis section 3.6, datasheet).
//   - "future": the sensor section 6.1 asks for: +-100 G range, 1 kHz, 0.05 mG LSB, 1 mG noise.
//   - "ideal": no range limit, no quantization, no noise.
//
// NoiseModel describes the errors a simulated reading carries, in the order they are applied:
//   1. the thesis's percentError: each reading b becomes b (1 + e), e ~ U(-p, +p);
//   2. an additive Gaussian noise floor (spec.noise_floor_T, 1 sigma);
//   3. quantization at spec.lsb_T (round to nearest count);
//   4. saturation: |counts| beyond spec.max_count (or |b| beyond range) -> overflow code, axis
//      invalid.
// A uniform background field (Earth's, ~[0.2, 0, -0.45] G in the lab) is added to the truth
// before any of these.
#pragma once

#include <string>
#include <vector>

#include <Eigen/Core>

namespace magloc::sensors {

struct SensorSpec {
  std::string name = "ideal";
  /// Largest |field| per axis that reads correctly (T); 0 = unlimited.
  double range_T = 0.0;
  /// Quantization step, one LSB (T); 0 = no quantization.
  double lsb_T = 0.0;
  /// Valid raw output is -max_count-1 .. max_count (HMC5983: -2048..2047); used when lsb_T > 0.
  int max_count = 0;
  /// Raw value an overflowed axis reads (HMC5983: -4096).
  int overflow_code = 0;
  /// Additive noise floor, 1 sigma per axis (T).
  double noise_floor_T = 0.0;
  /// Frame rate of the whole array (Hz).
  double rate_Hz = 0.0;

  /// 1 sigma of the quantization error, lsb / sqrt(12) (T).
  double QuantizationSigma_T() const;
};

SensorSpec Hmc5983Gain7();
SensorSpec FutureSensor();
SensorSpec IdealSensor();
/// "hmc5983" | "future" | "ideal". @throws std::invalid_argument naming the known specs.
SensorSpec SensorSpecByName(const std::string& name);
std::vector<std::string> SensorSpecNames();

struct NoiseModel {
  /// Thesis percentError as a fraction: reading *= 1 + U(-p, p). 0 = off.
  double percent = 0.0;
  /// Apply percentError to the magnet's own field only (not to the coil and background field).
  /// One reading of the thesis's Table 4-2, where the maglev case came out *more* accurate:
  /// with percentError on the whole reading and coils ~160x the magnet, the magnet is lost.
  bool percent_of_magnet_only = false;
  /// Uniform background field added to every sensor (T, board frame).
  Eigen::Vector3d background_T = Eigen::Vector3d::Zero();
};

/// Earth's field in the lab, roughly (T, board frame): [0.2, 0, -0.45] G.
Eigen::Vector3d EarthField_T();

/// The per-axis noise 1 sigma a fit should expect for a reading `b_T` from a sensor with `spec`
/// under `noise`: sqrt(floor^2 + lsb^2/12 + (p |b| / sqrt 3)^2), never below `min_sigma_T`.
double ReadingSigma_T(const SensorSpec& spec, const NoiseModel& noise, double b_T,
                      double min_sigma_T = 1e-9);

}  // namespace magloc::sensors
