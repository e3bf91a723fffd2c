#include "magloc/sensors/sensor_model.h"

#include <algorithm>
#include <climits>
#include <cmath>
#include <cstdint>
#include <stdexcept>

#include <fmt/format.h>

#include "magloc/core/units.h"
#include "magloc/physics/coil_field.h"
#include "magloc/physics/dipole.h"

namespace magloc::sensors {

namespace {

// Per axis, the largest |base + G (I(t) + offset_I)| over [t0_us, t1_us], I(t) the history's
// currents. They are linear between the history's samples, so each axis's extreme lies on a
// sample or an end: evaluated at the ends and at the samples between (at most ~2000 points; a
// longer stretch is strided). I and b are scratch (num coils, 3S); peak gets 3S entries.
void PeakAbsField(const CurrentHistory& h, const Eigen::MatrixXd& G, const Eigen::VectorXd& base,
                  const Eigen::VectorXd& offset_I, std::int64_t t0_us, std::int64_t t1_us,
                  Eigen::VectorXd* I, Eigen::VectorXd* b, Eigen::VectorXd* peak) {
  const auto eval = [&](std::int64_t t, bool first) {
    h.At(t, I);
    *I += offset_I;
    b->noalias() = G * *I;
    *b += base;
    if (first) {
      *peak = b->cwiseAbs();
    } else {
      *peak = peak->cwiseMax(b->cwiseAbs());
    }
  };
  eval(t0_us, true);
  if (t1_us <= t0_us) return;
  std::int64_t step = h.size() >= 2 ? std::max<std::int64_t>(
                                          1, (h.newest_utime() - h.oldest_utime()) / (h.size() - 1))
                                    : t1_us - t0_us;
  constexpr std::int64_t kMaxPoints = 2000;
  step = std::max(step, (t1_us - t0_us) / kMaxPoints + 1);
  // The first sample after t0 (the history's samples are evenly spaced: the plant's steps).
  std::int64_t t = h.oldest_utime();
  if (t <= t0_us) t += ((t0_us - t) / step + 1) * step;
  for (; t < t1_us; t += step) eval(t, false);
  eval(t1_us, false);
}

}  // namespace

SensorTiming SensorTimingByName(const std::string& name) {
  if (name == "window") return SensorTiming::kWindow;
  if (name == "instant") return SensorTiming::kInstant;
  throw std::invalid_argument("unknown sensor timing '" + name + "' (known: window, instant)");
}

const char* ToString(SensorTiming t) { return t == SensorTiming::kWindow ? "window" : "instant"; }

std::string AmplifierErrorModel::Validate() const {
  if (!std::isfinite(zero_offset_sigma_A) || zero_offset_sigma_A < 0.0) {
    return "amplifier.zero_offset_sigma_A: must be finite and >= 0";
  }
  if (!std::isfinite(ripple_A) || ripple_A < 0.0) return "amplifier.ripple_A: must be >= 0";
  if (!std::isfinite(ripple_hz) || ripple_hz <= 0.0) return "amplifier.ripple_hz: must be > 0";
  return "";
}

AmplifierErrors AmplifierErrors::Draw(const AmplifierErrorModel& model, int num_coils,
                                      std::uint64_t seed) {
  AmplifierErrors e;
  e.ripple_hz = model.ripple_hz;
  e.offset_A = Eigen::VectorXd::Zero(num_coils);
  e.ripple_A = Eigen::VectorXd::Zero(num_coils);
  e.phase_rad = Eigen::VectorXd::Zero(num_coils);
  std::mt19937_64 rng(seed ^ 0xA3D1F00DULL);
  std::normal_distribution<double> normal(0.0, 1.0);
  std::uniform_real_distribution<double> uniform(0.0, 1.0);
  for (int i = 0; i < num_coils; ++i) {
    // Draw every number for every coil so that one setting does not reshuffle the others.
    const double o = normal(rng), a = uniform(rng), ph = uniform(rng);
    e.offset_A(i) = model.zero_offset_sigma_A * o;
    e.ripple_A(i) = model.ripple_A * (0.5 + a);
    e.phase_rad(i) = 2.0 * kPi * ph;
  }
  return e;
}

void AmplifierErrors::Mean(double t0_s, double t1_s, double tau_s, Eigen::VectorXd* out) const {
  *out = offset_A;
  const double w = 2.0 * kPi * ripple_hz;
  const double gain = 1.0 / std::sqrt(1.0 + (w * tau_s) * (w * tau_s));
  const double lag = std::atan(w * tau_s);
  const double T = t1_s - t0_s;
  for (int i = 0; i < out->size(); ++i) {
    if (ripple_A(i) == 0.0) continue;
    const double ph = phase_rad(i) - lag;
    const double r = T > 0.0 ? (std::cos(w * t0_s + ph) - std::cos(w * t1_s + ph)) / (w * T)
                             : std::sin(w * t0_s + ph);
    (*out)(i) += gain * ripple_A(i) * r;
  }
}

std::string SensorModelOptions::Validate() const {
  if (std::string e = spec.Validate(); !e.empty()) return e;
  if (!std::isfinite(eddy_tau_s) || eddy_tau_s < 0.0) return "eddy_tau_s: must be >= 0";
  if (std::string e = amplifier.Validate(); !e.empty()) return e;
  if (history_capacity < 8) return "history_capacity: must be >= 8";
  return "";
}

namespace {

int CoilsOf(const Eigen::MatrixXd& G) { return G.size() == 0 ? 1 : static_cast<int>(G.cols()); }

}  // namespace

SensorModel::SensorModel(const Rig& plant_rig, const Eigen::MatrixXd& plant_G,
                         SensorModelOptions options)
    : sites_(plant_rig.sensors),
      magnet_(plant_rig.magnet),
      G_(plant_G),
      options_(std::move(options)),
      raw_(CoilsOf(plant_G), std::max(8, options_.history_capacity)),
      lagged_(CoilsOf(plant_G), std::max(8, options_.history_capacity)),
      lag_(CoilsOf(plant_G), std::max(0.0, options_.eddy_tau_s)),
      rng_(options_.seed) {
  if (const std::string e = options_.Validate(); !e.empty()) {
    throw std::invalid_argument("sensor model: " + e);
  }
  if (num_sensors() == 0 || num_sensors() > kMaxSensors) {
    throw std::invalid_argument(
        fmt::format("sensor model: {} sensors (need 1..{})", num_sensors(), kMaxSensors));
  }
  const int na = 3 * num_sensors();
  if (G_.size() != 0 && G_.rows() != na) {
    throw std::invalid_argument(
        fmt::format("sensor model: gain matrix has {} rows, need {}", G_.rows(), na));
  }
  const int nc = CoilsOf(G_);
  amp_ = AmplifierErrors::Draw(options_.amplifier, nc, options_.seed);
  truth_ = Eigen::VectorXd::Zero(na);
  coil_ = Eigen::VectorXd::Zero(na);
  magnet_part_ = Eigen::VectorXd::Zero(na);
  scratch_ = Eigen::VectorXd::Zero(na);
  background_ = Eigen::VectorXd::Zero(na);
  for (int s = 0; s < num_sensors(); ++s) {
    background_.segment<3>(3 * s) =
        sites_[static_cast<std::size_t>(s)].axes * options_.noise.background_T;
  }
  peak_ = Eigen::VectorXd::Zero(na);
  instant_ = Eigen::VectorXd::Zero(na);
  mean_I_ = Eigen::VectorXd::Zero(nc);
  err_I_ = Eigen::VectorXd::Zero(nc);
  chip_offset_T_.assign(static_cast<std::size_t>(num_sensors()), Eigen::Vector3d::Zero());
  last_set_reset_us_.assign(static_cast<std::size_t>(num_sensors()), 0);
}

void SensorModel::PushCurrents(std::int64_t utime,
                               const Eigen::Ref<const Eigen::VectorXd>& currents_A) {
  if (G_.size() == 0) return;
  if (!lagged_.empty() && utime < lagged_.newest_utime()) return;
  raw_.Push(utime, currents_A);
  lagged_.Push(utime, lag_.Push(utime, currents_A));
}

std::int64_t SensorModel::ReadyAt(std::int64_t t_start_us) const {
  if (options_.timing == SensorTiming::kInstant) return t_start_us;
  return t_start_us + std::llround(options_.spec.conversion_window_s * 1e6);
}

void SensorModel::MagnetReadings(const MagnetPose& pose, Eigen::VectorXd* out) const {
  const double moment = magnet_.Moment_Am2();
  for (int s = 0; s < num_sensors(); ++s) {
    const SensorSite& site = sites_[static_cast<std::size_t>(s)];
    const Eigen::Vector3d b =
        options_.truth == TruthModel::kCylinder
            ? physics::CylinderMagnetField(magnet_, pose, site.position_m)
            : physics::DipoleField(moment * pose.direction, pose.position_m, site.position_m);
    out->segment<3>(3 * s) = site.axes * b;
  }
}

void SensorModel::Read(std::int64_t t_start_us, const PoseAt& pose_at, SensorFrame* frame) {
  const SensorSpec& spec = options_.spec;
  const std::int64_t w_us = ReadyAt(t_start_us) - t_start_us;
  const std::int64_t t1_us = t_start_us + w_us;

  // Set/reset pulses clear the overload offsets (one schedule for the whole board).
  std::int64_t last_pulse_us = INT64_MIN;
  if (spec.set_reset_period_s > 0.0) {
    const auto period_us = std::llround(spec.set_reset_period_s * 1e6);
    const std::int64_t last_pulse = (t_start_us / period_us) * period_us;
    last_pulse_us = last_pulse;
    for (std::size_t s = 0; s < chip_offset_T_.size(); ++s) {
      if (last_set_reset_us_[s] < last_pulse) {
        chip_offset_T_[s].setZero();
        last_set_reset_us_[s] = last_pulse;
      }
    }
  }

  // Magnet: Simpson's rule over the window (one pose for an instant); none without pose_at.
  if (!pose_at) {
    magnet_part_.setZero();
  } else if (w_us == 0) {
    MagnetReadings(pose_at(t_start_us), &magnet_part_);
  } else {
    MagnetReadings(pose_at(t_start_us), &magnet_part_);
    MagnetReadings(pose_at(t1_us), &scratch_);
    magnet_part_ += scratch_;
    MagnetReadings(pose_at(t_start_us + w_us / 2), &scratch_);
    magnet_part_ = (magnet_part_ + 4.0 * scratch_) / 6.0;
  }

  // Coils: the lagged currents averaged over the window, plus the amplifiers' own errors.
  coil_.setZero();
  if (G_.size() != 0 && !lagged_.empty()) {
    if (w_us == 0) {
      lagged_.At(t_start_us, &mean_I_);
    } else if (options_.eddy_tau_s <= 0.0) {
      raw_.Average(t_start_us, t1_us, &mean_I_);
    } else {
      raw_.Average(t_start_us, t1_us, &mean_I_);
      lagged_.At(t1_us, &err_I_);
      mean_I_ -= options_.eddy_tau_s * 1e6 / static_cast<double>(w_us) * err_I_;
      lagged_.At(t_start_us, &err_I_);
      mean_I_ += options_.eddy_tau_s * 1e6 / static_cast<double>(w_us) * err_I_;
    }
    amp_.Mean(1e-6 * static_cast<double>(t_start_us), 1e-6 * static_cast<double>(t1_us),
              options_.eddy_tau_s, &err_I_);
    mean_I_ += err_I_;
    coil_.noalias() = G_ * mean_I_;
  }

  truth_ = magnet_part_ + background_ + coil_;
  for (int s = 0; s < num_sensors(); ++s) {
    truth_.segment<3>(3 * s) += chip_offset_T_[static_cast<std::size_t>(s)];
  }
  frame->Reset(num_sensors(), t_start_us + w_us / 2);
  frame->window_us = w_us;
  frame->sequence = sequence_++;
  ApplyReadingErrors(spec, options_.noise, truth_, magnet_part_, &rng_, frame, &counts_);

  // A chip that saw more than its rated range takes a new offset from its next frame on. What
  // it saw is the instantaneous field, not the window's mean: the coils' field between the
  // frames too (an alternation window is quiet, the drive between two is not), since the last
  // frame or set/reset pulse, whichever is later.
  if (spec.overload_offset_sigma_T > 0.0 && spec.range_T > 0.0) {
    std::int64_t from_us = std::max(exposed_to_us_, last_pulse_us);
    if (from_us > t_start_us || from_us == INT64_MIN) from_us = t_start_us;
    scratch_ = magnet_part_ + background_;
    if (G_.size() != 0 && !lagged_.empty()) {
      amp_.Mean(1e-6 * static_cast<double>(from_us), 1e-6 * static_cast<double>(t1_us),
                options_.eddy_tau_s, &err_I_);
      PeakAbsField(lagged_, G_, scratch_, err_I_, from_us, t1_us, &mean_I_, &instant_, &peak_);
    } else {
      peak_ = scratch_.cwiseAbs();
    }
    exposed_to_us_ = t1_us;
    std::normal_distribution<double> normal(0.0, 1.0);
    for (int s = 0; s < num_sensors(); ++s) {
      if (peak_.segment<3>(3 * s).maxCoeff() > spec.range_T) {
        ++overload_events_;
        const double g = spec.overload_offset_sigma_T;
        chip_offset_T_[static_cast<std::size_t>(s)] =
            g * Eigen::Vector3d(normal(rng_), normal(rng_), normal(rng_));
      }
    }
  }
}

bool FrameWindowCurrents(const CurrentHistory& history, const SensorFrame& frame,
                         Eigen::VectorXd* out) {
  const std::int64_t half = frame.window_us / 2;
  const std::int64_t t0 = frame.utime_sample - half;
  return history.Average(t0, t0 + frame.window_us, out);
}

}  // namespace magloc::sensors
