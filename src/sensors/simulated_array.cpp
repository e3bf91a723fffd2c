#include "magloc/sensors/simulated_array.h"

#include <cmath>
#include <stdexcept>

#include <fmt/format.h>

#include "magloc/physics/coil_field.h"
#include "magloc/physics/dipole.h"

namespace magloc::sensors {

TruthModel TruthModelByName(const std::string& name) {
  if (name == "cylinder") return TruthModel::kCylinder;
  if (name == "dipole") return TruthModel::kDipole;
  throw std::invalid_argument("unknown truth model '" + name + "' (known: cylinder, dipole)");
}

SimulatedSensorArray::SimulatedSensorArray(const Rig& rig, SimulatedArrayConfig config,
                                           Eigen::MatrixXd gain_matrix)
    : sites_(rig.sensors),
      magnet_(rig.magnet),
      config_(std::move(config)),
      gain_(std::move(gain_matrix)),
      rng_(config_.seed) {
  if (num_sensors() > kMaxSensors || num_sensors() == 0) {
    throw std::invalid_argument(
        fmt::format("simulated array: {} sensors (need 1..{})", num_sensors(), kMaxSensors));
  }
  if (gain_.size() != 0 && gain_.rows() != 3 * num_sensors()) {
    throw std::invalid_argument(fmt::format("simulated array: gain matrix has {} rows, need {}",
                                            gain_.rows(), 3 * num_sensors()));
  }
  truth_readings_ = Eigen::VectorXd::Zero(3 * num_sensors());
  coil_readings_ = Eigen::VectorXd::Zero(3 * num_sensors());
  magnet_readings_ = Eigen::VectorXd::Zero(3 * num_sensors());
  MagnetPose pose;
  pose.position_m = Eigen::Vector3d(0, 0, 0.5 * (rig.workspace.z_min_m + rig.workspace.z_max_m));
  SetTruth(pose);
}

void SimulatedSensorArray::SetTruth(const MagnetPose& pose, const Eigen::VectorXd& currents_A) {
  const double moment = magnet_.Moment_Am2();
  for (int s = 0; s < num_sensors(); ++s) {
    const SensorSite& site = sites_[static_cast<std::size_t>(s)];
    Eigen::Vector3d b;
    if (config_.truth == TruthModel::kCylinder) {
      b = physics::CylinderMagnetField(magnet_, pose, site.position_m);
    } else {
      b = physics::DipoleField(moment * pose.direction, pose.position_m, site.position_m);
    }
    truth_readings_.segment<3>(3 * s) = site.axes * (b + config_.noise.background_T);
  }
  magnet_readings_ = truth_readings_;
  if (config_.noise.percent_of_magnet_only) {
    for (int s = 0; s < num_sensors(); ++s) {
      magnet_readings_.segment<3>(3 * s) -= sites_[static_cast<std::size_t>(s)].axes *
                                            config_.noise.background_T;
    }
  }
  if (currents_A.size() != 0) {
    if (gain_.size() == 0 || currents_A.size() != gain_.cols()) {
      throw std::invalid_argument(fmt::format("simulated array: {} currents for {} coils",
                                              currents_A.size(), gain_.cols()));
    }
    coil_readings_.noalias() = gain_ * currents_A;
    truth_readings_ += coil_readings_;
  }
}

void ApplyReadingErrors(const SensorSpec& spec, const NoiseModel& noise,
                        const Eigen::Ref<const Eigen::VectorXd>& truth_T,
                        const Eigen::Ref<const Eigen::VectorXd>& magnet_T, std::mt19937_64* rng,
                        SensorFrame* frame, ReadingCounts* counts) {
  const double p = noise.percent;
  std::uniform_real_distribution<double> uniform(-1.0, 1.0);
  std::normal_distribution<double> normal(0.0, 1.0);
  for (int i = 0; i < truth_T.size(); ++i) {
    double b = truth_T[i];
    if (p > 0) b += p * uniform(*rng) * (noise.percent_of_magnet_only ? magnet_T[i] : b);
    if (spec.noise_floor_T > 0) b += spec.noise_floor_T * normal(*rng);
    bool ok = true;
    if (spec.lsb_T > 0) {
      const double c = std::nearbyint(b / spec.lsb_T);
      if (c > spec.max_count || c < -spec.max_count - 1) {
        ok = false;
        b = spec.overflow_code * spec.lsb_T;
        if (counts != nullptr) ++counts->overflow;
      } else {
        b = c * spec.lsb_T;
      }
    }
    if (ok && spec.range_T > 0 && std::abs(b) > spec.range_T) {
      ok = false;
      if (counts != nullptr) ++counts->masked;
    }
    frame->field_T[i] = b;
    frame->valid[static_cast<std::size_t>(i)] = ok;
  }
}

ReadStatus SimulatedSensorArray::Read(SensorFrame* frame, double /*timeout_s*/) {
  const SensorSpec& spec = config_.spec;
  frame->Reset(num_sensors(), utime_);
  frame->sequence = sequence_++;
  const double rate = spec.rate_Hz > 0 ? spec.rate_Hz : 1000.0;
  utime_ += static_cast<std::int64_t>(std::llround(1e6 / rate));
  ApplyReadingErrors(spec, config_.noise, truth_readings_, magnet_readings_, &rng_, frame,
                     &counts_);
  return ReadStatus::kOk;
}

std::string SimulatedSensorArray::Describe() const {
  return fmt::format("sim {} {} noise {:g}% seed {}", config_.spec.name,
                     config_.truth == TruthModel::kCylinder ? "cylinder" : "dipole",
                     100.0 * config_.noise.percent, config_.seed);
}

}  // namespace magloc::sensors
