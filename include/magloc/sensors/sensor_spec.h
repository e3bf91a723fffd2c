// Magnetometer specifications as data, and the noise models of the simulated array.
//
// A SensorSpec says what one three-axis magnetometer can measure and when: its rated range
// (beyond which a reading is masked: the axis is marked invalid although the ADC may still
// report a number), its ADC limits (beyond which the axis reads the overflow code), its
// quantization step (one LSB), its additive noise floor (1 sigma, per axis), its conversion
// window and sample schedule. Three shipped specs:
//   - "hmc5983": Honeywell HMC5983 at the thesis's settings (section 3.6.1): gain code 7,
//     +-8.1 G rated, 230 LSB/G (LSB 4.35 mG), valid ADC output -2048..2047 (= +-8.9 G), overflow
//     code -4096, ~2 mG noise floor, single-measurement mode with one sample per measurement.
//     Datasheet timing: a single measurement takes the "measurement period" of ~6 ms from the
//     command to data ready; the output rate is at most 160 Hz in single-measurement mode and
//     220 Hz in continuous mode. The firmware triggers all 16 chips together, waits for DRDY,
//     reads them over SPI and triggers again: one frame every 6.25 ms (160 Hz), each reading the
//     field averaged over a 6 ms conversion window that opens at the trigger (DESIGN.md: board
//     frame, tesla, utime in microseconds).
//   - "future": the sensor section 6.1 asks for: +-100 G range, 1 kHz, 0.05 mG LSB, 1 mG noise,
//     a 1 ms conversion window (back to back).
//   - "ideal": no range limit, no quantization, no noise, instantaneous, 1 kHz.
//
// NoiseModel describes the errors a simulated reading carries, in the order they are applied:
//   1. the thesis's percentError: each reading b becomes b (1 + e), e ~ U(-p, +p);
//   2. an additive Gaussian noise floor (spec.noise_floor_T, 1 sigma);
//   3. quantization at spec.lsb_T (round to nearest count);
//   4. ADC overflow: counts beyond spec.max_count -> overflow code, axis invalid;
//   5. rated-range masking: |reading| > spec.range_T -> axis invalid (value kept, not used).
// A uniform background field (Earth's, ~[0.2, 0, -0.45] G in the lab) is added to the truth
// before any of these.
#pragma once

#include <string>
#include <vector>

#include <Eigen/Core>

namespace magloc::sensors {

struct SensorSpec {
  std::string name = "ideal";
  /// Rated range at the configured gain (T): a reading beyond it is masked; 0 = unlimited.
  double range_T = 0.0;
  /// Quantization step, one LSB (T); 0 = no quantization.
  double lsb_T = 0.0;
  /// Valid raw output is -max_count-1 .. max_count (HMC5983: -2048..2047); used when lsb_T > 0.
  int max_count = 0;
  /// Raw value an overflowed axis reads (HMC5983: -4096).
  int overflow_code = 0;
  /// Additive noise floor, 1 sigma per axis (T).
  double noise_floor_T = 0.0;
  /// Frame rate of the whole array (Hz): one conversion starts every 1 / rate_Hz.
  double rate_Hz = 0.0;
  /// Conversion window (s): a reading is the field averaged over this long from its trigger;
  /// 0 = an instantaneous sample. Must not exceed the frame period.
  double conversion_window_s = 0.0;
  /// Highest output rate the chip supports in the mode used (Hz); 0 = no limit.
  double max_rate_Hz = 0.0;
  /// Per-chip offset that appears after the chip saw a field beyond `range_T` on any axis and
  /// lasts until its next set/reset pulse (AMR behaviour; the datasheet's set/reset straps
  /// restore the sensor after a disturbing field): 1 sigma per axis (T), drawn afresh at each
  /// exposure, so it never repeats. 0 = off.
  double overload_offset_sigma_T = 0.0;
  /// Time between set/reset pulses that clear that offset (s); 0 = never during a run.
  double set_reset_period_s = 0.0;

  /// 1 sigma of the quantization error, lsb / sqrt(12) (T).
  double QuantizationSigma_T() const;
  /// Frame period, 1 / rate_Hz (s); 1 ms when no rate is set.
  double Period_s() const;
  /// "" when consistent, else "field: what is wrong" (window longer than the period, a rate
  /// above the chip's limit, negative values).
  std::string Validate() const;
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
