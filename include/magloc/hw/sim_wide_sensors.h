// Sixteen simulated wide-frame sensors (magloc_fw/wide_sensors.h) for the virtual board: the
// "future" sensor of section 6.1 by default (sensors::FutureSensor: +-100 G, 0.05 mG LSB,
// 1 mG noise, 1 ms windows back to back).
//
// In:  the field (T, board frame, on each sensor's ideal axes) at sensor s now, from a callback
//      (the virtual board's scene, or the plant behind it), and the shared clock.
// Out: conversion k averages the field over its window [t0 + k P, t0 + k P + W] (P the
//      period, W the window, t0 = Begin()), by the trapezoid rule over samples taken whenever
//      Update() runs and a sample is due (every `sample_interval_s`, and at each window end;
//      the field between samples is interpolated linearly, so a window's ends need no sample
//      of their own), or exactly from SimWideOptions::window_mean when one is given (a plant
//      with a history). The mean then gets the spec's noise floor, quantization, ADC overflow and
//      rated-range masking (sensors::ApplyReadingErrors, the one reading model) and becomes
//      counts on the chip's axes (x, -y, -z of the board: eq. 3-3); an overflowed axis reads
//      the spec's overflow code.
// Take() returns the newest finished conversion once; conversions finished while nobody took
// them are lost (their sequence numbers are skipped), as on a sensor that overwrites its
// output registers. Seeded; deterministic on a ManualClock.
#pragma once

#include <cstdint>
#include <functional>
#include <random>
#include <string>

#include <Eigen/Core>

#include "magloc/hw/sim_hmc5983.h"
#include "magloc/sensors/sensor_array.h"
#include "magloc/sensors/sensor_spec.h"
#include "magloc/sensors/simulated_array.h"
#include "magloc_fw/wide_sensors.h"

namespace magloc::hw {

struct SimWideOptions {
  sensors::SensorSpec spec = sensors::FutureSensor();
  /// Longest time between two field samples (s).
  double sample_interval_s = 250e-6;
  std::uint64_t seed = 1;
  /// The sensors' time (s) = the clock's Now_s() + time_offset_s - view_delay_s: the windows,
  /// the field callback's time and the window ends in the frames are all on it. An offset
  /// puts the sensors on another time base (the host's CLOCK_REALTIME, so the plant's history
  /// can be read at exact times); a delay makes them read a field that is already known.
  double time_offset_s = 0.0;
  double view_delay_s = 0.0;
  /// Optional: the exact mean field (T, 3 x 16, board frame, sensor axes) over a window
  /// [t0_s, t1_s] of the sensors' time. When set, a finished window takes it instead of the
  /// trapezoid over samples (a plant with a history knows the mean better than samples do).
  std::function<void(double t0_s, double t1_s, Eigen::VectorXd* mean_T)> window_mean;
  /// "" or "field: what is wrong" (a spec the wide frame cannot carry: no LSB, no count
  /// limit, no rate, a window longer than the period; a non-positive sample interval).
  std::string Validate() const;
};

class SimWideSensors final : public fw::WideSensors {
 public:
  /// `field(s, t_s)`: the field (T, board frame, sensor s's axes). @throws
  /// std::invalid_argument with the message of SimWideOptions::Validate.
  SimWideSensors(SimClock* clock, std::function<Eigen::Vector3d(int, double)> field,
                 SimWideOptions options = {});

  fw::WideSensorInfo Info() const override;
  void Begin() override;
  bool Take(fw::WideReading* out) override;
  /// Samples the field now if a sample is due and finishes the windows that have ended.
  void Update();

  std::uint32_t conversions() const { return next_sequence_; }
  long samples() const { return samples_; }
  const sensors::ReadingCounts& reading_counts() const { return counts_; }

 private:
  double Now_s() const { return clock_->Now_s() + options_.time_offset_s - options_.view_delay_s; }
  void Sample(double t_s, Eigen::Matrix<double, 3 * fw::kFrameSensors, 1>* b) const;
  void Integrate(double t0, double t1, const Eigen::Matrix<double, 3 * fw::kFrameSensors, 1>& b0,
                 const Eigen::Matrix<double, 3 * fw::kFrameSensors, 1>& b1);
  void Finish();

  SimClock* clock_;
  std::function<Eigen::Vector3d(int, double)> field_;
  SimWideOptions options_;
  fw::WideSensorInfo info_{};
  std::mt19937_64 rng_;
  bool running_ = false;
  double period_s_ = 1e-3, window_s_ = 1e-3;
  double window_start_s_ = 0.0;  // of conversion next_sequence_
  double last_t_s_ = 0.0;
  Eigen::Matrix<double, 3 * fw::kFrameSensors, 1> last_b_ =
      Eigen::Matrix<double, 3 * fw::kFrameSensors, 1>::Zero();
  Eigen::Matrix<double, 3 * fw::kFrameSensors, 1> acc_ =
      Eigen::Matrix<double, 3 * fw::kFrameSensors, 1>::Zero();  // T s
  std::uint32_t next_sequence_ = 0;
  bool have_ready_ = false;
  fw::WideReading ready_{};
  sensors::SensorFrame scratch_;
  sensors::ReadingCounts counts_;
  long samples_ = 0;
};

}  // namespace magloc::hw
